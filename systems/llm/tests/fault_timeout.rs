//! A reply slower than the per-attempt timeout ends as a Timeout fault after the retries.

mod support;

use std::time::{Duration, Instant};

use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
use dynaplan_llm::{ChatRequest, FaultKind, LlmPool};

#[test]
fn slow_reply_times_out_after_retries() {
    let server =
        ScriptedServer::always(ScriptedReply::chat("late").delayed(Duration::from_secs(3)));
    let mut cfg = support::config(&server);
    cfg.timeout = Duration::from_millis(300);
    cfg.max_retries = 1;
    let pool = LlmPool::new(cfg).unwrap();

    let start = Instant::now();
    let outcome = support::one(&pool, ChatRequest::new("s", "u"));
    let elapsed = start.elapsed();
    assert_eq!(support::fault(&outcome), (FaultKind::Timeout, 2));
    assert_eq!(server.request_count(), 2);
    // Two 300 ms attempts, not a 3 s wait for the reply.
    assert!(elapsed >= Duration::from_millis(600), "{elapsed:?}");
    assert!(elapsed < Duration::from_millis(2500), "{elapsed:?}");
}
