//! A key with characters that need escaping (`"`, `\`, `&`, space) is redacted in every form a
//! server can echo it in: JSON-escaped inside a content string that the planner later parses,
//! and percent-encoded, as well as raw.

mod support;

use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
use dynaplan_llm::{ChatRequest, LlmPool};

const KEY_ENV: &str = "DYNAPLAN_LLM_TEST_KEY_REDACTION_ENCODED";
const KEY: &str = r#"sk-"quoted"\back&slash key"#;

// One test in this file, so nothing else in this process touches the environment.
#[test]
fn escaped_and_percent_encoded_echoes_are_redacted() {
    // SAFETY: the only test of this binary; no other thread touches the environment yet.
    unsafe { std::env::set_var(KEY_ENV, KEY) };
    let server = ScriptedServer::with_handler(|r| {
        let auth = r.header("authorization").unwrap_or_default().to_string();
        let url: String = auth
            .bytes()
            .map(|b| match b {
                b'a'..=b'z' | b'A'..=b'Z' | b'0'..=b'9' => (b as char).to_string(),
                _ => format!("%{b:02X}"),
            })
            .collect();
        // The content is JSON text: the key inside it is JSON-escaped.
        let content = serde_json::json!({"echo": auth, "link": format!("https://x/?k={url}")});
        let body = serde_json::json!({
            "choices": [{"message": {"content": content.to_string(),
                                     "reasoning_content": format!("raw {auth} url {url}")},
                         "finish_reason": "stop"}]
        });
        ScriptedReply::raw(200, "application/json", body.to_string())
    });
    let mut cfg = support::config(&server);
    cfg.api_key_env = Some(KEY_ENV.into());
    let pool = LlmPool::new(cfg).unwrap();
    let out = support::one(&pool, ChatRequest::new("s", "u"));
    let r = out.reply().unwrap();
    let parsed: serde_json::Value = serde_json::from_str(&r.content).expect("still JSON");
    let echo = parsed["echo"].as_str().unwrap();
    assert_eq!(echo, "Bearer <redacted>", "{}", r.content);
    let link = parsed["link"].as_str().unwrap();
    assert_eq!(link, "https://x/?k=Bearer%20<redacted>", "{}", r.content);
    let reasoning = r.reasoning.as_deref().unwrap();
    assert_eq!(reasoning, "raw Bearer <redacted> url Bearer%20<redacted>");
    for text in [r.content.as_str(), reasoning] {
        assert!(!text.contains("quoted"), "{text}");
    }
}
