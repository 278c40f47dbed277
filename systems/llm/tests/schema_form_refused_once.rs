//! A server that refuses the `json_schema` form of `response_format` (llama-cpp-python 0.3
//! answers it with a 500, a status that is otherwise retried) sees that form once per run: the
//! refusal is not retried unchanged, and a request that was waiting for its slot meanwhile is
//! sent in the form the client has just learned. (Before this, with the default 3 retries and
//! two episodes in flight, the real server logged 8 such 500s at the start of every run.)

mod support;

use std::time::Duration;

use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
use dynaplan_llm::{ChatRequest, ClientConfig, Constrain, LlmPool};
use serde_json::json;

#[test]
fn the_refused_schema_form_is_sent_once_with_retries_and_a_queued_request() {
    let server = ScriptedServer::with_handler(|r| {
        let body = r.json().unwrap();
        match body["response_format"]["type"].as_str() {
            Some("json_object") if body["response_format"]["schema"].is_object() => {
                ScriptedReply::chat("{\"primitive\": \"DONE\"}")
            }
            // llama-cpp-python 0.3.38's answer (measured), slow enough that the second
            // request is queued behind the first when it comes.
            _ => ScriptedReply::raw(
                500,
                "application/json",
                r#"{"error":{"message":"1 validation error:\n  {'type': 'literal_error', 'loc': ('body', 'response_format', 'type'), 'msg': \"Input should be 'text' or 'json_object'\", 'input': 'json_schema'}","type":"internal_server_error","param":null,"code":null}}"#,
            )
            .delayed(Duration::from_millis(300)),
        }
    });
    let mut cfg: ClientConfig = support::config(&server);
    cfg.constrain = Constrain::Schema;
    cfg.max_retries = ClientConfig::new("http://x/v1", "m").max_retries;
    assert!(cfg.max_retries >= 1, "the default retries 5xx");
    cfg.max_in_flight = 1;
    let pool = LlmPool::new(cfg).unwrap();
    let schema = json!({"type": "object", "properties": {"primitive": {"enum": ["DONE"]}}, "required": ["primitive"]});
    let tickets: Vec<_> = (0..2)
        .map(|i| {
            pool.submit(
                ChatRequest::new("s", format!("episode {i}")).with_schema("act", schema.clone()),
            )
        })
        .collect();
    for t in tickets {
        let out = pool.wait(t, Duration::from_secs(30)).expect("an outcome");
        assert_eq!(out.content(), Some("{\"primitive\": \"DONE\"}"), "{out:?}");
    }
    let forms: Vec<String> = server
        .requests()
        .iter()
        .map(|r| r.json().unwrap()["response_format"]["type"].to_string())
        .collect();
    assert_eq!(
        forms,
        ["\"json_schema\"", "\"json_object\"", "\"json_object\""],
        "one refusal, then both requests in the llama-cpp-python form"
    );
}
