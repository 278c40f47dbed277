//! HTTP error statuses: 5xx is retried up to max_retries, other 4xx is not.

mod support;

use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
use dynaplan_llm::{ChatRequest, FaultKind, LlmPool};

#[test]
fn server_errors_retried_then_fault_with_last_status() {
    let server = ScriptedServer::with_replies([
        ScriptedReply::server_error(503),
        ScriptedReply::server_error(500),
        ScriptedReply::server_error(503),
        ScriptedReply::chat("never reached"),
    ]);
    let mut cfg = support::config(&server);
    cfg.max_retries = 2;
    let pool = LlmPool::new(cfg).unwrap();
    let outcome = support::one(&pool, ChatRequest::new("s", "u"));
    assert_eq!(support::fault(&outcome), (FaultKind::Http(503), 3));
    assert_eq!(server.request_count(), 3);
    assert!(outcome.fault().unwrap().message.contains("server_error"));
}

#[test]
fn client_error_is_not_retried() {
    let server = ScriptedServer::with_replies([
        ScriptedReply::error(400, "bad request", "invalid_request_error"),
        ScriptedReply::chat("never reached"),
    ]);
    let mut cfg = support::config(&server);
    cfg.max_retries = 3;
    let pool = LlmPool::new(cfg).unwrap();
    let outcome = support::one(&pool, ChatRequest::new("s", "u"));
    assert_eq!(support::fault(&outcome), (FaultKind::Http(400), 1));
    assert_eq!(server.request_count(), 1);
}
