//! A 2xx body that is not JSON, or not the chat shape, is a BadBody fault (not retried).

mod support;

use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
use dynaplan_llm::{ChatRequest, FaultKind, LlmPool};

#[test]
fn non_json_body_is_bad_body() {
    let server = ScriptedServer::with_replies([
        ScriptedReply::non_json("<html><body>502 Bad Gateway</body></html>"),
        ScriptedReply::chat("never reached"),
    ]);
    let mut cfg = support::config(&server);
    cfg.max_retries = 3;
    let pool = LlmPool::new(cfg).unwrap();
    let outcome = support::one(&pool, ChatRequest::new("s", "u"));
    assert_eq!(support::fault(&outcome), (FaultKind::BadBody, 1));
    assert!(outcome.fault().unwrap().message.contains("not JSON"));
    assert_eq!(server.request_count(), 1);
}

#[test]
fn json_without_chat_shape_is_bad_body() {
    let server = ScriptedServer::with_replies([
        ScriptedReply::raw(200, "application/json", r#"{"object": "list", "data": []}"#),
        ScriptedReply::raw(
            200,
            "application/json",
            r#"{"choices": [{"index": 0, "message": {"role": "assistant"}}]}"#,
        ),
    ]);
    let pool = LlmPool::new(support::config(&server)).unwrap();
    let a = support::one(&pool, ChatRequest::new("s", "no choices"));
    let b = support::one(&pool, ChatRequest::new("s", "no content"));
    assert_eq!(support::fault(&a), (FaultKind::BadBody, 1));
    assert_eq!(support::fault(&b), (FaultKind::BadBody, 1));
}
