//! `Constrain::Schema`: the request's schema goes as `response_format` json_schema; a server
//! that rejects that form (llama-cpp-python 0.3 answers 500 with its pydantic error naming
//! `response_format`) gets `{"type": "json_object", "schema": ...}` from then on.

mod support;

use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
use dynaplan_llm::{ChatRequest, Constrain, LlmPool, SchemaForm};
use serde_json::json;

fn schema() -> serde_json::Value {
    json!({"type": "object", "properties": {"primitive": {"type": "string", "enum": ["WAIT", "DONE"]}},
           "required": ["primitive"], "additionalProperties": false})
}

#[test]
fn json_schema_form_is_sent_to_a_server_that_takes_it() {
    let server = ScriptedServer::always(ScriptedReply::chat("{\"primitive\": \"WAIT\"}"));
    let mut cfg = support::config(&server);
    cfg.constrain = Constrain::Schema;
    let pool = LlmPool::new(cfg).unwrap();
    let out = support::one(
        &pool,
        ChatRequest::new("s", "u").with_schema("act", schema()),
    );
    assert!(out.is_ok());
    let body = server.requests()[0].json().unwrap();
    assert_eq!(body["response_format"]["type"], "json_schema");
    assert_eq!(body["response_format"]["json_schema"]["name"], "act");
    assert_eq!(body["response_format"]["json_schema"]["schema"], schema());
    assert_eq!(body["response_format"]["json_schema"]["strict"], true);
}

#[test]
fn a_server_that_rejects_json_schema_gets_the_llama_cpp_python_form() {
    let server = ScriptedServer::with_handler(|r| {
        let body = r.json().unwrap();
        match body["response_format"]["type"].as_str() {
            Some("json_object") if body["response_format"]["schema"].is_object() => {
                ScriptedReply::chat("{\"primitive\": \"DONE\"}")
            }
            // What llama-cpp-python 0.3.38's server answers (measured).
            _ => ScriptedReply::raw(
                500,
                "application/json",
                r#"{"error":{"message":"1 validation error:\n  {'type': 'literal_error', 'loc': ('body', 'response_format', 'type'), 'msg': \"Input should be 'text' or 'json_object'\", 'input': 'json_schema'}","type":"internal_server_error","param":null,"code":null}}"#,
            ),
        }
    });
    let mut cfg = support::config(&server);
    cfg.constrain = Constrain::Schema;
    let pool = LlmPool::new(cfg).unwrap();
    for _ in 0..2 {
        let out = support::one(
            &pool,
            ChatRequest::new("s", "u").with_schema("act", schema()),
        );
        assert_eq!(out.content(), Some("{\"primitive\": \"DONE\"}"));
    }
    let reqs = server.requests();
    assert_eq!(
        reqs.len(),
        3,
        "one rejected request, then the llama form twice"
    );
    assert_eq!(
        reqs[2].json().unwrap()["response_format"],
        json!({"type": "json_object", "schema": schema()})
    );
    assert_eq!(
        pool.client().wire().schema_form,
        SchemaForm::JsonObjectSchema
    );
}
