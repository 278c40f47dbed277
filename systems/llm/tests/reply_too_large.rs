//! An endless (chunked, streaming) reply body is cut at `max_reply_bytes` and counted as its
//! own fault kind, not buffered without limit; a reply still streaming when the timeout ends
//! says that data was arriving.

mod support;

use std::time::Duration;

use dynaplan_llm::testing::endless_reply_server as endless_server;
use dynaplan_llm::{ChatOutcome, ChatRequest, ClientConfig, FaultKind, LlmPool};

fn config(base: String, timeout: Duration, max_reply_bytes: usize) -> ClientConfig {
    let mut c = ClientConfig::new(base, "m");
    c.api_key_env = Some(support::UNSET_KEY_ENV.to_owned());
    c.timeout = timeout;
    c.max_retries = 2;
    c.max_reply_bytes = max_reply_bytes;
    c
}

#[test]
fn an_endless_reply_is_cut_at_the_limit_and_counted() {
    let base = endless_server(64 << 10, Duration::ZERO);
    let pool = LlmPool::new(config(base, Duration::from_secs(60), 1 << 20)).unwrap();
    let out = support::one(&pool, ChatRequest::new("s", "u"));
    // Not retried: the same server would stream again.
    assert_eq!(support::fault(&out), (FaultKind::ReplyTooLarge, 1));
    let ChatOutcome::Fault(f) = out else {
        unreachable!()
    };
    assert!(f.message.contains("1048576-byte limit"), "{}", f.message);
}

#[test]
fn a_timeout_while_streaming_says_data_was_arriving() {
    let base = endless_server(1024, Duration::from_millis(50));
    let mut cfg = config(base, Duration::from_millis(600), 8 << 20);
    cfg.max_retries = 0;
    let pool = LlmPool::new(cfg).unwrap();
    let out = support::one(&pool, ChatRequest::new("s", "u"));
    assert_eq!(support::fault(&out), (FaultKind::Timeout, 1));
    let ChatOutcome::Fault(f) = out else {
        unreachable!()
    };
    assert!(
        f.message
            .contains("body bytes had arrived and more were coming"),
        "{}",
        f.message
    );
}
