//! `Authorization: Bearer KEY` is sent exactly when the configured variable holds a key.

mod support;

use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
use dynaplan_llm::{ChatRequest, LlmPool};

const KEY_ENV: &str = "DYNAPLAN_LLM_TEST_KEY_AUTH_HEADER";

// One test in this file, so nothing else in this process touches the environment.
#[test]
fn bearer_header_only_with_a_key() {
    // SAFETY: the only test of this binary; no other thread reads or writes the
    // environment while this runs (no runtime or server exists yet).
    unsafe { std::env::set_var(KEY_ENV, "sk-test-auth-header-123") };

    let server = ScriptedServer::always(ScriptedReply::chat("ok"));
    let mut with_key = support::config(&server);
    with_key.api_key_env = Some(KEY_ENV.to_owned());
    let pool = LlmPool::new(with_key).unwrap();
    assert!(pool.client().has_api_key());
    assert!(support::one(&pool, ChatRequest::new("s", "u")).is_ok());

    let no_key = support::config(&server);
    let pool2 = LlmPool::new(no_key).unwrap();
    assert!(!pool2.client().has_api_key());
    assert!(support::one(&pool2, ChatRequest::new("s", "u")).is_ok());

    let reqs = server.requests();
    assert_eq!(reqs.len(), 2);
    assert_eq!(
        reqs[0].header("authorization"),
        Some("Bearer sk-test-auth-header-123")
    );
    assert_eq!(reqs[1].header("authorization"), None);
}
