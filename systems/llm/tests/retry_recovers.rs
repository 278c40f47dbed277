//! Transient 5xx failures followed by success end as Ok with the attempts counted,
//! and the backoff between attempts grows.

mod support;

use std::time::Duration;

use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
use dynaplan_llm::{ChatRequest, LlmPool};

#[test]
fn recovers_after_transient_errors_with_growing_backoff() {
    let server = ScriptedServer::with_replies([
        ScriptedReply::server_error(500),
        ScriptedReply::server_error(503),
        ScriptedReply::chat("recovered"),
    ]);
    let mut cfg = support::config(&server);
    cfg.max_retries = 3;
    cfg.backoff_base = Duration::from_millis(100);
    let pool = LlmPool::new(cfg).unwrap();
    let outcome = support::one(&pool, ChatRequest::new("s", "u"));
    assert_eq!(outcome.content(), Some("recovered"));
    assert_eq!(outcome.attempts(), 3);
    let reqs = server.requests();
    assert_eq!(reqs.len(), 3);
    let gap1 = reqs[1].received_at - reqs[0].received_at;
    let gap2 = reqs[2].received_at - reqs[1].received_at;
    assert!(gap1 >= Duration::from_millis(100), "{gap1:?}");
    assert!(gap2 >= Duration::from_millis(200), "{gap2:?}");
}
