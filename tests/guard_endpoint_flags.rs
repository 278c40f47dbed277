//! `--guard-retries` reaches the guard's client: a server that answers the first review with a
//! 500 gets that request retried by default, and not with `--guard-retries 0` (the review is
//! then a counted fault and the built-in review takes over). Real binary, real 127.0.0.1 server.

mod support;
use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Requests the guard's server received in a one-episode stage-1 synthesis.
fn requests_with(extra: &[&str]) -> usize {
    let seen = Arc::new(AtomicUsize::new(0));
    let counter = seen.clone();
    let server = ScriptedServer::with_handler(move |_| {
        if counter.fetch_add(1, Ordering::SeqCst) == 0 {
            ScriptedReply::server_error(500)
        } else {
            support::allow_review()
        }
    });
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("synth");
    let url = server.base_url();
    let mut args = vec![
        "synthesize",
        "--stage",
        "1",
        "--planner",
        "oracle",
        "--guard",
        "openai",
        "--guard-base-url",
        &url,
        "--guard-model",
        "g",
        "--guard-api-key-env",
        "DYNAPLAN_TEST_KEY",
        "--episodes",
        "1",
        "--split",
        "all",
        "--symbolic",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = Command::new(env!("CARGO_BIN_EXE_dynaplan"))
        .args(&args)
        .env("DYNAPLAN_TEST_KEY", "sk-test")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    server.request_count()
}

#[test]
fn guard_retries_flag_reaches_the_guards_client() {
    let retried = requests_with(&[]);
    let not_retried = requests_with(&["--guard-retries", "0"]);
    assert_eq!(
        retried,
        not_retried + 1,
        "by default the failed review is retried once more than with --guard-retries 0"
    );
}
