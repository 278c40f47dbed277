//! A counting global allocator (installed by the `dynaplan` binary) so `bench` can report real
//! live heap bytes per episode.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

pub struct Counting;

/// The live byte count, alone on its cache line (every thread's allocations update it).
#[repr(align(64))]
struct Live(AtomicUsize);

static LIVE: Live = Live(AtomicUsize::new(0));
/// Set by the first allocation; read (not written) by every later one, so it stays shared
/// in every core's cache.
static INSTALLED: AtomicBool = AtomicBool::new(false);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if !INSTALLED.load(Ordering::Relaxed) {
            INSTALLED.store(true, Ordering::Relaxed);
        }
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            LIVE.0.fetch_add(layout.size(), Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        LIVE.0.fetch_sub(layout.size(), Ordering::Relaxed);
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            LIVE.0.fetch_add(new_size, Ordering::Relaxed);
            LIVE.0.fetch_sub(layout.size(), Ordering::Relaxed);
        }
        p
    }
}

/// Live heap bytes, if the counting allocator is the global allocator.
pub fn live_bytes() -> Option<usize> {
    INSTALLED
        .load(Ordering::Relaxed)
        .then(|| LIVE.0.load(Ordering::Relaxed))
}
