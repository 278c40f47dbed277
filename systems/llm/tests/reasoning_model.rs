//! Reasoning models: `reasoning_model` sends `max_completion_tokens` and no temperature; a
//! server that rejects `max_tokens` the way OpenAI's o-series does gets that body, once
//! retried, and for the rest of the run.

mod support;

use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
use dynaplan_llm::{ChatRequest, LlmPool};

#[test]
fn configured_reasoning_model_body() {
    let server = ScriptedServer::always(ScriptedReply::chat("{}"));
    let mut cfg = support::config(&server);
    cfg.reasoning_model = true;
    cfg.max_tokens = 300;
    let pool = LlmPool::new(cfg).unwrap();
    assert!(support::one(&pool, ChatRequest::new("s", "u")).is_ok());
    let body = server.requests()[0].json().unwrap();
    assert_eq!(body["max_completion_tokens"], 300);
    assert!(body.get("max_tokens").is_none(), "{body}");
    assert!(body.get("temperature").is_none(), "{body}");
}

#[test]
fn detected_from_the_servers_error_and_kept() {
    let server = ScriptedServer::with_handler(|r| {
        let body = r.json().unwrap();
        if body.get("max_tokens").is_some() {
            ScriptedReply::error(
                400,
                "Unsupported parameter: 'max_tokens' is not supported with this model. Use 'max_completion_tokens' instead.",
                "invalid_request_error",
            )
        } else if body.get("temperature").is_some() {
            ScriptedReply::error(
                400,
                "Unsupported value: 'temperature' does not support 0 with this model. Only the default (1) value is supported.",
                "invalid_request_error",
            )
        } else {
            ScriptedReply::chat("{\"fine\": 1}")
        }
    });
    let mut cfg = support::config(&server);
    cfg.max_tokens = 64;
    let pool = LlmPool::new(cfg).unwrap();
    let first = support::one(&pool, ChatRequest::new("s", "one"));
    assert_eq!(first.content(), Some("{\"fine\": 1}"));
    assert_eq!(first.attempts(), 2, "one rejected attempt, one retry");
    let second = support::one(&pool, ChatRequest::new("s", "two"));
    assert_eq!(
        second.attempts(),
        1,
        "the second request goes right at once"
    );
    let reqs = server.requests();
    assert_eq!(reqs.len(), 3);
    let last = reqs[2].json().unwrap();
    assert_eq!(last["max_completion_tokens"], 64);
    assert!(pool.client().wire().reasoning);
}
