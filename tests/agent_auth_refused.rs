//! A run whose every agent request is refused for authentication (HTTP 401) fails with an
//! error naming the endpoint and the key variable instead of reporting a success rate of 0;
//! naming an unset key variable is refused before anything runs.

mod support;
use dynaplan::runner::{PlannerKind, RunConfig, run};
use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
use support::*;

fn refusing_server() -> ScriptedServer {
    ScriptedServer::always(ScriptedReply::error(
        401,
        "Incorrect API key provided.",
        "invalid_request_error",
    ))
}

#[test]
fn all_requests_refused_is_an_error_not_a_zero_success_rate() {
    let lib = lib();
    let ci = combo(&lib, "clean_microwave");
    let server = refusing_server();
    let cfg = RunConfig {
        planner: PlannerKind::OpenAi(Box::new(client(&server.base_url()))),
        episodes: 2,
        combos: Some(vec![ci]),
        ..Default::default()
    };
    let err = run(&lib, &cfg, |_| {}).unwrap_err().to_string();
    assert!(err.contains("refused for authentication"), "{err}");
    assert!(err.contains(&server.base_url()), "{err}");
    assert!(err.contains("$DYNAPLAN_TEST_NO_KEY is unset"), "{err}");
}

#[test]
fn some_requests_refused_is_a_run_with_faults() {
    // One refusal among good replies: counted as a fault, the run succeeds.
    let lib = lib();
    let ci = combo(&lib, "clean_microwave");
    let plan = reference_plan(&lib, ci);
    let n = std::sync::atomic::AtomicUsize::new(0);
    let server = ScriptedServer::with_handler(move |r| {
        if n.fetch_add(1, std::sync::atomic::Ordering::SeqCst) == 0 {
            return ScriptedReply::error(401, "expired", "invalid_request_error");
        }
        plan_reply(&plan, r)
    });
    let cfg = RunConfig {
        planner: PlannerKind::OpenAi(Box::new(client(&server.base_url()))),
        episodes: 1,
        combos: Some(vec![ci]),
        ..Default::default()
    };
    let r = run(&lib, &cfg, |_| {}).unwrap().remove(0);
    assert_eq!(r.agent.as_ref().unwrap().faults, 1);
}

#[test]
fn the_cli_exits_non_zero_on_refusal_and_on_an_unset_key_variable() {
    let server = refusing_server();
    let tmp = tempfile::tempdir().unwrap();
    let base = |out: &str| {
        let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_dynaplan"));
        c.args(["run", "--planner", "openai", "--base-url"])
            .arg(server.base_url())
            .args([
                "--model",
                "m",
                "--retries",
                "0",
                "--episodes",
                "1",
                "--symbolic",
            ])
            .arg("--out")
            .arg(tmp.path().join(out))
            .env_remove("OPENAI_API_KEY")
            .env_remove("DYNAPLAN_TEST_NEVER_SET_KEY");
        c
    };
    let out = base("refused").output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(stderr.contains("refused for authentication"), "{stderr}");
    assert!(stderr.contains("$OPENAI_API_KEY is unset"), "{stderr}");

    let before = server.request_count();
    let out = base("unset")
        .args(["--api-key-env", "DYNAPLAN_TEST_NEVER_SET_KEY"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(
        stderr.contains("--api-key-env DYNAPLAN_TEST_NEVER_SET_KEY"),
        "{stderr}"
    );
    assert_eq!(server.request_count(), before, "nothing was sent");
}
