//! Non-blocking submit/poll face over a private tokio runtime.

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use crate::cache::CacheStats;
use crate::client::{LlmClient, LlmError};
use crate::config::ClientConfig;
use crate::outcome::{AgentFault, ChatOutcome, FaultKind};
use crate::request::ChatRequest;

/// Worker threads of the pool's runtime (network I/O only; the work is waiting).
const WORKER_THREADS: usize = 2;

/// Handle for one submitted request; redeem it with [`PoolInner::try_take`] on
/// the pool that issued it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Ticket {
    pool: u64,
    seq: u64,
}

impl Ticket {
    /// The ticket's number within its pool: 0, 1, 2, ... in submit order.
    pub fn id(self) -> u64 {
        self.seq
    }
}

static NEXT_POOL_ID: AtomicU64 = AtomicU64::new(1);

#[derive(Default)]
struct State {
    ready: HashMap<u64, ChatOutcome>,
    in_flight: usize,
}

#[derive(Default)]
struct Shared {
    state: Mutex<State>,
    changed: Condvar,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        // A panic while holding this lock cannot leave State inconsistent.
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn complete(&self, id: u64, outcome: ChatOutcome) {
        let mut st = self.lock();
        st.ready.insert(id, outcome);
        st.in_flight -= 1;
        drop(st);
        self.changed.notify_all();
    }
}

/// Delivers an `Internal` fault if the request task ends without an outcome
/// (panic or runtime shutdown), so a ticket never hangs.
struct CompletionGuard {
    shared: Arc<Shared>,
    id: u64,
    started: Instant,
    done: bool,
}

impl Drop for CompletionGuard {
    fn drop(&mut self) {
        if !self.done {
            let latency_ms = u64::try_from(self.started.elapsed().as_millis()).unwrap_or(u64::MAX);
            self.shared.complete(
                self.id,
                ChatOutcome::Fault(AgentFault {
                    kind: FaultKind::Internal,
                    attempts: 0,
                    message: "request task ended without an outcome".into(),
                    latency_ms,
                }),
            );
        }
    }
}

/// A chat client for synchronous callers (e.g. a bevy schedule): `submit`
/// returns at once, `try_take` polls without blocking, and `wait_any` lets an
/// idle driver sleep until something completes.
///
/// Owns a small multi-thread tokio runtime (2 worker threads). A clone is another handle on
/// the same pool (one runtime, one queue); dropping the last handle cancels requests still
/// in flight.
#[derive(Clone)]
pub struct LlmPool(Arc<PoolInner>);

impl std::ops::Deref for LlmPool {
    type Target = PoolInner;
    fn deref(&self) -> &PoolInner {
        &self.0
    }
}

/// The pool behind every [`LlmPool`] handle (its methods are the pool's).
pub struct PoolInner {
    runtime: Option<tokio::runtime::Runtime>,
    client: Arc<LlmClient>,
    shared: Arc<Shared>,
    pool_id: u64,
    next_seq: AtomicU64,
}

impl std::fmt::Debug for LlmPool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LlmPool")
            .field("client", &self.client)
            .field("in_flight", &self.in_flight())
            .field("ready", &self.ready_count())
            .finish()
    }
}

impl LlmPool {
    /// Builds the client (reads the key, opens the cache) and starts the runtime.
    pub fn new(config: ClientConfig) -> Result<Self, LlmError> {
        PoolInner::new(config).map(|p| Self(Arc::new(p)))
    }
}

impl PoolInner {
    fn new(config: ClientConfig) -> Result<Self, LlmError> {
        let client = LlmClient::new(config)?;
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(WORKER_THREADS)
            .thread_name("dynaplan-llm")
            .enable_all()
            .build()?;
        Ok(Self {
            runtime: Some(runtime),
            client: Arc::new(client),
            shared: Arc::default(),
            pool_id: NEXT_POOL_ID.fetch_add(1, Ordering::Relaxed),
            next_seq: AtomicU64::new(0),
        })
    }

    /// The underlying async client.
    pub fn client(&self) -> &LlmClient {
        &self.client
    }

    /// The configuration.
    pub fn config(&self) -> &ClientConfig {
        self.client.config()
    }

    /// Cache counters, if a cache is configured.
    pub fn cache_stats(&self) -> Option<CacheStats> {
        self.client.cache_stats()
    }

    /// Queues a request and returns at once; the request starts as soon as a
    /// concurrency slot is free.
    pub fn submit(&self, request: ChatRequest) -> Ticket {
        let id = self.next_seq.fetch_add(1, Ordering::Relaxed);
        self.shared.lock().in_flight += 1;
        let mut guard = CompletionGuard {
            shared: Arc::clone(&self.shared),
            id,
            started: Instant::now(),
            done: false,
        };
        let client = Arc::clone(&self.client);
        self.runtime().spawn(async move {
            let outcome = client.chat(&request).await;
            guard.done = true;
            guard.shared.complete(guard.id, outcome);
        });
        Ticket {
            pool: self.pool_id,
            seq: id,
        }
    }

    fn own(&self, ticket: Ticket) -> u64 {
        assert_eq!(
            ticket.pool, self.pool_id,
            "ticket {ticket:?} was issued by another LlmPool"
        );
        ticket.seq
    }

    /// Takes the outcome of `ticket` if it is ready (never blocks). Each
    /// outcome is handed out once.
    ///
    /// # Panics
    /// If `ticket` was issued by another pool (a caller bug that would
    /// otherwise wait forever).
    pub fn try_take(&self, ticket: Ticket) -> Option<ChatOutcome> {
        let seq = self.own(ticket);
        self.shared.lock().ready.remove(&seq)
    }

    /// Blocks until `ticket`'s outcome is ready or `timeout` passes.
    ///
    /// # Panics
    /// If `ticket` was issued by another pool.
    pub fn wait(&self, ticket: Ticket, timeout: Duration) -> Option<ChatOutcome> {
        let seq = self.own(ticket);
        let deadline = Instant::now() + timeout;
        let mut st = self.shared.lock();
        loop {
            if let Some(outcome) = st.ready.remove(&seq) {
                return Some(outcome);
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return None;
            }
            st = self
                .shared
                .changed
                .wait_timeout(st, left)
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
    }

    /// Blocks until at least one outcome is ready to take (returns at once if
    /// one already is) or `timeout` passes; returns whether one is ready.
    /// Outcomes that are never taken keep this returning at once: take or
    /// [`drain_ready`](Self::drain_ready) them.
    pub fn wait_any(&self, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        let mut st = self.shared.lock();
        while st.ready.is_empty() {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return false;
            }
            st = self
                .shared
                .changed
                .wait_timeout(st, left)
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
        true
    }

    /// Takes every ready outcome, in ticket order.
    pub fn drain_ready(&self) -> Vec<(Ticket, ChatOutcome)> {
        let mut out: Vec<_> = self
            .shared
            .lock()
            .ready
            .drain()
            .map(|(seq, o)| {
                (
                    Ticket {
                        pool: self.pool_id,
                        seq,
                    },
                    o,
                )
            })
            .collect();
        out.sort_by_key(|(t, _)| *t);
        out
    }

    /// Submitted requests whose outcome is not ready yet (queued or running).
    pub fn in_flight(&self) -> usize {
        self.shared.lock().in_flight
    }

    /// Outcomes ready and not yet taken.
    pub fn ready_count(&self) -> usize {
        self.shared.lock().ready.len()
    }

    fn runtime(&self) -> &tokio::runtime::Runtime {
        self.runtime
            .as_ref()
            .expect("runtime is present until drop")
    }
}

impl Drop for PoolInner {
    fn drop(&mut self) {
        if let Some(rt) = self.runtime.take() {
            if tokio::runtime::Handle::try_current().is_ok() {
                // Blocking is not allowed inside an async context.
                rt.shutdown_background();
            } else {
                // Cancels requests still in flight; waits briefly for cache lookups.
                rt.shutdown_timeout(Duration::from_secs(2));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_clone_is_a_handle_on_the_same_pool() {
        fn clone_of<T: Clone>(t: &T) -> T {
            t.clone()
        }
        let p = LlmPool::new(ClientConfig::new("http://127.0.0.1:9/v1", "m")).unwrap();
        let q = clone_of(&p);
        assert!(Arc::ptr_eq(&p.0, &q.0));
        drop(p);
        // The remaining handle still owns the runtime and the queue.
        assert_eq!(q.in_flight(), 0);
        assert!(q.runtime.is_some());
    }
}
