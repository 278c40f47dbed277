//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::time::Duration;

use dynaplan_llm::testing::ScriptedServer;
use dynaplan_llm::{ChatOutcome, ClientConfig, FaultKind};

/// An environment variable name no test sets: clients built from `config` send no key.
pub const UNSET_KEY_ENV: &str = "DYNAPLAN_LLM_TEST_KEY_NEVER_SET";

/// A config pointed at `server`: no key, 5 s timeout, no retries, 1 ms backoff.
pub fn config(server: &ScriptedServer) -> ClientConfig {
    let mut c = ClientConfig::new(server.base_url(), "test-model");
    c.api_key_env = Some(UNSET_KEY_ENV.to_owned());
    c.timeout = Duration::from_secs(5);
    c.max_retries = 0;
    c.backoff_base = Duration::from_millis(1);
    c
}

/// The fault kind and attempts of a fault outcome; panics on Ok.
pub fn fault(outcome: &ChatOutcome) -> (FaultKind, u32) {
    match outcome {
        ChatOutcome::Fault(f) => (f.kind, f.attempts),
        ChatOutcome::Ok(r) => panic!("expected a fault, got Ok({r:?})"),
    }
}

/// Waits at most 30 s for one outcome from a pool.
pub fn one(pool: &dynaplan_llm::LlmPool, req: dynaplan_llm::ChatRequest) -> ChatOutcome {
    let t = pool.submit(req);
    pool.wait(t, Duration::from_secs(30))
        .expect("outcome within 30 s")
}
