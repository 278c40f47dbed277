//! `serve`'s request parsing (body → context JSON) on arbitrary bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|body: &[u8]| {
    if let Ok(ctx) = dynaplan_learn::serve::request_context(body) {
        assert!(ctx.is_object());
        let _ = dynaplan_learn::features::check_bounds(&ctx);
    }
});
