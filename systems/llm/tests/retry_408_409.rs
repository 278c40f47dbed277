//! 408 Request Timeout and 409 Conflict are retried like 429 and 5xx; other 4xx are not.

mod support;

use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
use dynaplan_llm::{ChatRequest, FaultKind, LlmPool};

#[test]
fn request_timeout_and_conflict_are_retried() {
    let server = ScriptedServer::with_replies([
        ScriptedReply::error(408, "request timeout", "timeout"),
        ScriptedReply::error(409, "conflict", "conflict"),
        ScriptedReply::chat("done"),
    ]);
    let mut cfg = support::config(&server);
    cfg.max_retries = 2;
    let pool = LlmPool::new(cfg).unwrap();
    let out = support::one(&pool, ChatRequest::new("s", "u"));
    assert_eq!(out.content(), Some("done"));
    assert_eq!(out.attempts(), 3);
}

#[test]
fn bad_request_is_not_retried() {
    let server = ScriptedServer::with_replies([
        ScriptedReply::error(400, "bad", "invalid_request_error"),
        ScriptedReply::chat("never"),
    ]);
    let mut cfg = support::config(&server);
    cfg.max_retries = 2;
    let pool = LlmPool::new(cfg).unwrap();
    let out = support::one(&pool, ChatRequest::new("s", "u"));
    assert_eq!(support::fault(&out), (FaultKind::Http(400), 1));
    assert_eq!(server.request_count(), 1);
}
