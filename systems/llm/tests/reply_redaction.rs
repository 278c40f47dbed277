//! A key the server echoes inside a successful reply (content or reasoning) is redacted before
//! the reply is returned or stored in the cache.

mod support;

use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
use dynaplan_llm::{ChatRequest, LlmPool};

const KEY_ENV: &str = "DYNAPLAN_LLM_TEST_KEY_REPLY_REDACTION";
const KEY: &str = "sk-ECHOED-dynaplan-5ca1ab1e-77";

// One test in this file, so nothing else in this process touches the environment.
#[test]
fn echoed_key_is_redacted_in_replies_and_cache() {
    // SAFETY: the only test of this binary; no other thread touches the environment yet.
    unsafe { std::env::set_var(KEY_ENV, KEY) };
    let server = ScriptedServer::with_handler(|r| {
        let auth = r.header("authorization").unwrap_or_default().to_string();
        let body = serde_json::json!({
            "choices": [{"message": {"content": format!("{{\"echo\": \"{auth}\"}}"),
                                     "reasoning_content": format!("the header was {auth}")},
                         "finish_reason": "stop"}]
        });
        ScriptedReply::raw(200, "application/json", body.to_string())
    });
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("c.redb");
    let mut cfg = support::config(&server);
    cfg.api_key_env = Some(KEY_ENV.into());
    cfg.cache_path = Some(cache.clone());
    {
        let pool = LlmPool::new(cfg.clone()).unwrap();
        let out = support::one(&pool, ChatRequest::new("s", "u"));
        let r = out.reply().unwrap();
        assert!(!r.content.contains(KEY), "{}", r.content);
        assert!(r.content.contains("Bearer <redacted>"), "{}", r.content);
        let reasoning = r.reasoning.as_deref().unwrap();
        assert!(!reasoning.contains(KEY) && reasoning.contains("<redacted>"));
    }
    // The stored reply is the redacted one: a rerun is served from the cache, and the file
    // holds no copy of the key.
    let pool = LlmPool::new(cfg).unwrap();
    let again = support::one(&pool, ChatRequest::new("s", "u"));
    let r = again.reply().unwrap();
    assert!(r.cached);
    assert!(r.content.contains("Bearer <redacted>"));
    drop(pool);
    let bytes = std::fs::read(&cache).unwrap();
    assert!(
        !bytes.windows(KEY.len()).any(|w| w == KEY.as_bytes()),
        "the key is in the cache file"
    );
    assert_eq!(server.request_count(), 1);
}
