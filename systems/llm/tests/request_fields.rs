//! The request on the wire: endpoint, model, messages, text and image parts,
//! sampling fields and response_format.

mod support;

use base64::Engine as _;
use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
use dynaplan_llm::{ChatRequest, ImagePng, LlmPool};
use serde_json::json;

const PNG_A: &[u8] = b"\x89PNG\r\n\x1a\n-fake-image-A";
const PNG_B: &[u8] = b"\x89PNG\r\n\x1a\n-fake-image-B-longer";

#[test]
fn body_has_model_messages_image_parts_and_response_format() {
    let server = ScriptedServer::always(ScriptedReply::chat("{}"));
    let mut cfg = support::config(&server);
    cfg.model = "planner-model-x".into();
    cfg.temperature = 0.25;
    cfg.max_tokens = 77;
    cfg.constrain = dynaplan_llm::Constrain::Json;
    let pool = LlmPool::new(cfg).unwrap();
    let req = ChatRequest::new("You are a planner.", "Next action?")
        .with_image(ImagePng::new(PNG_A.to_vec()))
        .with_image(ImagePng::new(PNG_B.to_vec()));
    assert!(support::one(&pool, req).is_ok());

    let recorded = server.requests();
    assert_eq!(recorded.len(), 1);
    let r = &recorded[0];
    assert_eq!(r.method, "POST");
    assert_eq!(r.path, "/v1/chat/completions");
    assert_eq!(r.header("content-type"), Some("application/json"));
    let body = r.json().expect("JSON body");
    assert_eq!(body["model"], "planner-model-x");
    assert_eq!(body["temperature"], 0.25);
    assert_eq!(body["max_tokens"], 77);
    assert_eq!(body["response_format"], json!({"type": "json_object"}));
    let b64 = base64::engine::general_purpose::STANDARD;
    assert_eq!(
        body["messages"],
        json!([
            {"role": "system", "content": "You are a planner."},
            {"role": "user", "content": [
                {"type": "text", "text": "Next action?"},
                {"type": "image_url", "image_url": {"url": format!("data:image/png;base64,{}", b64.encode(PNG_A))}},
                {"type": "image_url", "image_url": {"url": format!("data:image/png;base64,{}", b64.encode(PNG_B))}}
            ]}
        ])
    );
    // The data URL decodes back to the exact PNG bytes.
    let url = body["messages"][1]["content"][2]["image_url"]["url"]
        .as_str()
        .unwrap();
    let decoded = b64
        .decode(url.strip_prefix("data:image/png;base64,").unwrap())
        .unwrap();
    assert_eq!(decoded, PNG_B);
}

#[test]
fn text_only_request_without_json_mode() {
    let server = ScriptedServer::always(ScriptedReply::chat("hi"));
    let mut cfg = support::config(&server);
    cfg.base_url = format!("{}/", server.base_url()); // trailing slash is ignored
    cfg.constrain = dynaplan_llm::Constrain::None;
    let pool = LlmPool::new(cfg).unwrap();
    assert!(support::one(&pool, ChatRequest::new("sys", "plain question")).is_ok());
    let r = &server.requests()[0];
    assert_eq!(r.path, "/v1/chat/completions");
    let body = r.json().unwrap();
    assert!(body.get("response_format").is_none(), "{body}");
    assert_eq!(
        body["messages"],
        json!([
            {"role": "system", "content": "sys"},
            {"role": "user", "content": "plain question"}
        ])
    );
}
