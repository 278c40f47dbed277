//! The budget in a default stage-2 synthesis (SPEC §4: two perturbations per episode when
//! possible): at least 95% of the episodes whose slots were both offered a candidate get exactly
//! one environment- and one execution-level perturbation, `summary.json` reports the shares, and
//! an environment slot reported `no_candidate` is honest: its task has no openable or
//! toggleable task object, so the paper's default set (the two flips) has nothing to change.

#[path = "support/engine.rs"]
mod engine;

use engine::*;
use serde_json::Value;

#[test]
fn default_stage_two_synthesis_meets_the_budget_where_it_is_possible() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("s2");
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_dynaplan"))
        .args([
            "synthesize",
            "--stage",
            "2",
            "--episodes",
            "64",
            "--seed",
            "5",
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let b = &summary["perturbation_budget"];
    let offered = b["episodes_offered_both"].as_u64().unwrap();
    assert!(
        offered >= 48,
        "only {offered} of 64 episodes were offered both slots: {b}"
    );
    let share = b["share_where_offered"].as_f64().unwrap();
    assert!(
        share >= 0.95,
        "budget met in {share} of the possible episodes: {b}"
    );
    assert_eq!(
        b["environment_events"], b["adverse_environment_events"],
        "{b}"
    );

    let lib = lib();
    let text = std::fs::read_to_string(out.join("trajectories.jsonl")).unwrap();
    let mut no_candidate = 0;
    for line in text.lines() {
        let t: Value = serde_json::from_str(line).unwrap();
        if t["perturb_slots"]["environment"] != "no_candidate" {
            continue;
        }
        no_candidate += 1;
        let task = t["task"].as_str().unwrap();
        let sp = episode(&lib, task, 0);
        let flippable: Vec<&str> = sp
            .data
            .objs
            .iter()
            .filter(|o| o.task_object && (o.abilities.openable || o.abilities.toggleable))
            .map(|o| o.name.as_str())
            .collect();
        assert!(
            flippable.is_empty(),
            "{task}: environment slot reported no candidate, but {flippable:?} could flip"
        );
    }
    assert_eq!(
        b["environment_slots"]["no_candidate"].as_u64().unwrap_or(0),
        no_candidate,
        "{b}"
    );
}
