//! 429 with Retry-After: the client waits what the server asked, then retries.

mod support;

use std::time::{Duration, Instant};

use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
use dynaplan_llm::{ChatRequest, FaultKind, LlmPool};

#[test]
fn waits_retry_after_then_succeeds() {
    let server = ScriptedServer::with_replies([
        ScriptedReply::rate_limited(1),
        ScriptedReply::chat("after the wait"),
    ]);
    let mut cfg = support::config(&server);
    cfg.max_retries = 2;
    cfg.backoff_base = Duration::from_millis(1); // so any real wait comes from Retry-After
    let pool = LlmPool::new(cfg).unwrap();
    let start = Instant::now();
    let outcome = support::one(&pool, ChatRequest::new("s", "u"));
    let elapsed = start.elapsed();
    assert_eq!(outcome.content(), Some("after the wait"));
    assert_eq!(outcome.attempts(), 2);
    let reqs = server.requests();
    assert_eq!(reqs.len(), 2);
    let gap = reqs[1].received_at - reqs[0].received_at;
    assert!(gap >= Duration::from_millis(990), "gap {gap:?}");
    assert!(elapsed < Duration::from_secs(5), "{elapsed:?}");
}

#[test]
fn rate_limit_that_never_lifts_ends_as_http_429() {
    let server = ScriptedServer::always(ScriptedReply::rate_limited(0));
    let mut cfg = support::config(&server);
    cfg.max_retries = 2;
    let pool = LlmPool::new(cfg).unwrap();
    let outcome = support::one(&pool, ChatRequest::new("s", "u"));
    assert_eq!(support::fault(&outcome), (FaultKind::Http(429), 3));
    assert_eq!(server.request_count(), 3);
}
