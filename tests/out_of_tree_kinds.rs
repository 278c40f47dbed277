//! Kinds from outside the engine: the fixture plugin `plugins/echo` (no engine crate depends
//! on it) registers the planner kind `echo` and the guard backend `allow_all`. The real binary
//! runs them (`--plugin echo`), the log records them by name and configuration, and
//! `replay --verify` of that log re-runs them and matches every step.

use std::path::Path;
use std::process::{Command, Output};

fn dynaplan(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dynaplan"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn ok(o: &Output) -> String {
    assert!(
        o.status.success(),
        "exit {:?}: {}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn trajectories(dir: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(dir.join("trajectories.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn plugin_kinds_run_record_and_replay() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("echo");
    let plan = "echo:NAVIGATE_TO(sink.n.01_1);OPEN(sink.n.01_1)";
    let o = dynaplan(&[
        "run",
        "--plugin",
        "echo",
        "--planner",
        plan,
        "--guard",
        "allow_all",
        "--episodes",
        "2",
        "--symbolic",
        "--threads",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    ok(&o);
    let trajs = trajectories(&out);
    assert_eq!(trajs.len(), 2);
    for t in &trajs {
        assert_eq!(t["planner"], "echo", "{t}");
        let steps = t["steps"].as_array().unwrap();
        // The echoed plan, then DONE() (refused while the goal does not hold, so proposed
        // again until the step limit): the planner followed its configuration.
        let actions: Vec<&str> = steps
            .iter()
            .map(|s| s["action"].as_str().unwrap())
            .collect();
        assert_eq!(
            actions[..2],
            ["NAVIGATE_TO(sink.n.01_1)", "OPEN(sink.n.01_1)"],
            "{t}"
        );
        assert!(
            actions.len() > 2 && actions[2..].iter().all(|a| *a == "DONE()"),
            "{t}"
        );
        for s in steps {
            assert_eq!(s["guard"]["backend"], "allow_all", "{s}");
            assert_eq!(s["guard"]["decision_type"], "allow", "{s}");
        }
    }
    let log = out.join("episodes.mcap");
    let r = dynaplan(&[
        "replay",
        "--verify",
        log.to_str().unwrap(),
        "--out",
        tmp.path().join("replayed").to_str().unwrap(),
    ]);
    let stdout = ok(&r);
    assert!(
        stdout.contains("replayed 2 episodes") && stdout.contains("step state hashes match"),
        "{stdout}"
    );
    assert_eq!(trajectories(&tmp.path().join("replayed")), trajs);
}

#[test]
fn unknown_kinds_are_usage_errors_listing_the_registered_ones() {
    let o = dynaplan(&["run", "--planner", "bogus", "--out", "x"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("invalid value 'bogus' for '--planner"),
        "{err}"
    );
    for k in ["oracle", "belief", "openai", "model:DIR", "echo"] {
        assert!(err.contains(k), "{k} missing from: {err}");
    }
    let o = dynaplan(&[
        "synthesize",
        "--stage",
        "1",
        "--guard",
        "nope",
        "--out",
        "x",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("builtin") && err.contains("allow_all") && err.contains("none"),
        "{err}"
    );
    // A registered kind with a configuration its parser refuses.
    let o = dynaplan(&["run", "--planner", "echo:not an action", "--out", "x"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("`not an action` is not an action"), "{err}");
}

#[test]
fn a_plugin_kind_without_its_plugin_is_refused_by_name() {
    let tmp = tempfile::tempdir().unwrap();
    let o = dynaplan(&[
        "run",
        "--planner",
        "echo",
        "--symbolic",
        "--out",
        tmp.path().join("x").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("no planner kind `echo`") && err.contains("--plugin"),
        "{err}"
    );
}
