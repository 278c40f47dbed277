//! The API key never shows in Debug output, fault messages or the cache file.

mod support;

use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
use dynaplan_llm::{ChatRequest, FaultKind, LlmPool};

const KEY_ENV: &str = "DYNAPLAN_LLM_TEST_KEY_SECRECY";
const KEY: &str = "sk-SECRET-dynaplan-c0ffee-42";

// One test in this file, so nothing else in this process touches the environment.
#[test]
fn key_absent_from_debug_faults_and_cache() {
    // SAFETY: the only test of this binary; no other thread reads or writes the
    // environment while this runs (no runtime or server exists yet).
    unsafe { std::env::set_var(KEY_ENV, KEY) };

    let dir = tempfile::tempdir().unwrap();
    let cache_path = dir.path().join("responses.redb");
    let server = ScriptedServer::with_replies([
        ScriptedReply::chat("cached-answer-marker-7781"),
        // A server that echoes the key back in its error text.
        ScriptedReply::error(
            401,
            &format!("Incorrect API key provided: {KEY}."),
            "invalid_request_error",
        ),
    ]);
    let mut cfg = support::config(&server);
    cfg.api_key_env = Some(KEY_ENV.to_owned());
    cfg.cache_path = Some(cache_path.clone());
    let pool = LlmPool::new(cfg).unwrap();

    let ok = support::one(&pool, ChatRequest::new("s", "first"));
    assert_eq!(ok.content(), Some("cached-answer-marker-7781"));
    let bad = support::one(&pool, ChatRequest::new("s", "second"));
    let fault = bad.fault().expect("401 is a fault").clone();
    assert_eq!(fault.kind, FaultKind::Http(401));
    assert!(!fault.message.contains(KEY), "{}", fault.message);
    assert!(fault.message.contains("<redacted>"), "{}", fault.message);
    assert!(!format!("{bad:?}").contains(KEY));

    // The key was really read and sent...
    assert_eq!(
        server.requests()[0].header("authorization"),
        Some(format!("Bearer {KEY}").as_str())
    );
    // ...but no Debug output shows it.
    for dbg in [
        format!("{pool:?}"),
        format!("{:?}", pool.client()),
        format!("{:?}", pool.config()),
        format!("{:#?}", pool),
    ] {
        assert!(!dbg.contains(KEY), "key in Debug output: {dbg}");
        assert!(
            !dbg.contains("c0ffee"),
            "key fragment in Debug output: {dbg}"
        );
    }

    drop(pool); // flushes the cache
    let bytes = std::fs::read(&cache_path).unwrap();
    let contains = |needle: &[u8]| bytes.windows(needle.len()).any(|w| w == needle);
    // The check can see stored text (the cached content is in the file)...
    assert!(contains(b"cached-answer-marker-7781"));
    // ...and the key is not there.
    assert!(!contains(KEY.as_bytes()));
}
