//! A refused connection is a Transport fault, retried up to max_retries.

mod support;

use std::time::Duration;

use dynaplan_llm::{ChatRequest, ClientConfig, FaultKind, LlmPool};

#[test]
fn refused_connection_is_transport_fault_after_retries() {
    // A port that was just free: nothing listens there.
    let port = {
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        l.local_addr().unwrap().port()
    };
    let mut cfg = ClientConfig::new(format!("http://127.0.0.1:{port}/v1"), "m");
    cfg.api_key_env = Some(support::UNSET_KEY_ENV.into());
    cfg.timeout = Duration::from_secs(2);
    cfg.max_retries = 2;
    cfg.backoff_base = Duration::from_millis(1);
    let pool = LlmPool::new(cfg).unwrap();
    let outcome = support::one(&pool, ChatRequest::new("s", "u"));
    assert_eq!(support::fault(&outcome), (FaultKind::Transport, 3));
}
