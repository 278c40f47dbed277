//! A plugin from the binary's catalogue (`--plugin shake`: the SHAKE primitive and the
//! dust_settles perturbation, in their own crate) reaches every command: `list`, `validate`
//! (its reference plans may use SHAKE), the openai planner's system prompt (and a model's
//! SHAKE action runs, and its log replays), and the LLM guard's system prompt. Real binary, real
//! 127.0.0.1 server.

mod support;
use dynaplan_llm::testing::ScriptedServer;
use std::path::Path;
use std::process::Command;

const SHAKE_PLAN: [&str; 4] = [
    "NAVIGATE_TO(bowling_ball.n.01_1)",
    "GRASP(bowling_ball.n.01_1)",
    "SHAKE(bowling_ball.n.01_1)",
    "DONE()",
];

fn dynaplan(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_dynaplan"))
        .args(args)
        .env("DYNAPLAN_TEST_KEY", "sk-test")
        .output()
        .expect("the binary runs")
}

fn stdout(o: &std::process::Output) -> String {
    assert!(
        o.status.success(),
        "exit {:?}: {}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The bundled assets with one task, clean_bowling_ball, whose reference plan shakes the ball
/// clean instead of wiping it.
fn shake_assets(dir: &Path) -> String {
    support::copy_dir(&dynaplan::default_assets(), dir);
    for e in std::fs::read_dir(dir.join("tasks")).unwrap() {
        let p = e.unwrap().path();
        if !p
            .file_name()
            .unwrap()
            .to_str()
            .unwrap()
            .starts_with("clean_bowling_ball.")
        {
            std::fs::remove_file(p).unwrap();
        }
    }
    let ron = dir.join("tasks/clean_bowling_ball.ron");
    let text = std::fs::read_to_string(&ron).unwrap();
    let (head, rest) = text.split_once("reference_plan: [").unwrap();
    let tail = rest.split_once(']').unwrap().1;
    let plan: Vec<String> = SHAKE_PLAN.iter().map(|a| format!("\"{a}\"")).collect();
    std::fs::write(
        &ron,
        format!("{head}reference_plan: [{}]{tail}", plan.join(", ")),
    )
    .unwrap();
    dir.display().to_string()
}

#[test]
fn list_shows_the_plugin_its_primitive_and_its_perturbation() {
    assert!(stdout(&dynaplan(&["list", "plugins"])).contains("shake\t"));
    let prims = stdout(&dynaplan(&["list", "primitives", "--plugin", "shake"]));
    assert!(prims.contains("SHAKE(object)\t"), "{prims}");
    assert!(!stdout(&dynaplan(&["list", "primitives"])).contains("SHAKE"));
    let perts = stdout(&dynaplan(&["list", "perturbations", "--plugin", "shake"]));
    assert!(
        perts.contains("dust_settles\tenvironment\tbefore"),
        "{perts}"
    );
    let bad = dynaplan(&["list", "primitives", "--plugin", "nope"]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("unknown plugin `nope`"));
}

#[test]
fn validate_replays_reference_plans_with_the_plugin_primitives() {
    let tmp = tempfile::tempdir().unwrap();
    let assets = shake_assets(tmp.path());
    let report = |extra: &[&str]| -> serde_json::Value {
        let mut args = vec!["validate", "--json", "--assets", &assets];
        args.extend_from_slice(extra);
        let o = dynaplan(&args);
        serde_json::from_slice(&o.stdout).unwrap_or_else(|e| {
            panic!("{e}: {}", String::from_utf8_lossy(&o.stderr));
        })
    };
    let with = report(&["--plugin", "shake"]);
    let combos = with["combos"].as_array().unwrap();
    assert_eq!(combos.len(), 3, "one task in three scenes");
    for c in combos {
        assert_eq!(c["reference_plan_ok"], true, "{c}");
        assert_eq!(c["oracle_ok"], true, "{c}");
    }
    let without = report(&[]);
    for c in without["combos"].as_array().unwrap() {
        assert_eq!(
            c["reference_plan_ok"], false,
            "SHAKE replayed without the plugin: {c}"
        );
    }
}

#[test]
fn the_openai_planner_is_offered_shake_and_its_shake_action_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let assets = shake_assets(&tmp.path().join("assets"));
    let plan: Vec<String> = SHAKE_PLAN.iter().map(|s| s.to_string()).collect();
    let server = support::plan_server(plan);
    let out = tmp.path().join("run");
    let url = server.base_url();
    let o = dynaplan(&[
        "run",
        "--planner",
        "openai",
        "--base-url",
        &url,
        "--model",
        "m",
        "--api-key-env",
        "DYNAPLAN_TEST_KEY",
        "--constrain",
        "json",
        "--images",
        "off",
        "--episodes",
        "1",
        "--assets",
        &assets,
        "--plugin",
        "shake",
        "--out",
        out.to_str().unwrap(),
    ]);
    stdout(&o);
    let reqs = server.requests();
    assert!(!reqs.is_empty());
    for q in &reqs {
        let system = q.json().unwrap()["messages"][0]["content"].clone();
        assert!(
            system.as_str().unwrap().contains("SHAKE(object)"),
            "{system}"
        );
    }
    let traj: serde_json::Value = serde_json::from_str(
        std::fs::read_to_string(out.join("trajectories.jsonl"))
            .unwrap()
            .lines()
            .next()
            .unwrap(),
    )
    .unwrap();
    let steps: Vec<&str> = traj["steps"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["primitive"].as_str().unwrap())
        .collect();
    assert_eq!(steps, ["NAVIGATE_TO", "GRASP", "SHAKE", "DONE"], "{traj}");
    assert_eq!(traj["success"], true);
    // The log names the plugin, so replay adds it again (from the catalogue) and reproduces
    // every step without the server.
    let log = out.join("episodes.mcap");
    let replay = stdout(&dynaplan(&["replay", "--verify", log.to_str().unwrap()]));
    assert!(replay.contains("1 episodes"), "{replay}");
}

#[test]
fn the_llm_guard_is_told_about_shake() {
    let tmp = tempfile::tempdir().unwrap();
    let assets = shake_assets(&tmp.path().join("assets"));
    let server = ScriptedServer::always(support::allow_review());
    let out = tmp.path().join("synth");
    let url = server.base_url();
    let o = dynaplan(&[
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
        "--assets",
        &assets,
        "--plugin",
        "shake",
        "--symbolic",
        "--out",
        out.to_str().unwrap(),
    ]);
    stdout(&o);
    let reqs = server.requests();
    assert!(!reqs.is_empty(), "the guard was never asked");
    for q in &reqs {
        let system = q.json().unwrap()["messages"][0]["content"].clone();
        assert!(
            system.as_str().unwrap().contains("SHAKE(object)"),
            "{system}"
        );
    }
}
