//! A perturbation budget the schedule cannot honour is refused with the file and the field
//! instead of being cut silently or hanging: 2 + 2 (one slot per level is what the engine
//! schedules), fields at u32::MAX, and the same budget built in code and handed to `run`.

use dynaplan::runner::{PlannerKind, RunConfig, RunError, run};
use dynaplan_core::prelude::*;
use dynaplan_perturb::PerturbConfig;
use std::time::{Duration, Instant};

fn eval_with(ron: &str) -> (Option<i32>, String, Duration) {
    let d = tempfile::tempdir().unwrap();
    let f = d.path().join("budget.ron");
    std::fs::write(&f, ron).unwrap();
    let t = Instant::now();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_dynaplan"))
        .args([
            "eval",
            "--planner",
            "oracle",
            "--symbolic",
            "--episodes",
            "1",
        ])
        .arg("--perturb")
        .arg(&f)
        .arg("--out")
        .arg(d.path().join("out"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    (out.status.code(), err, t.elapsed())
}

#[test]
fn two_plus_two_is_refused_naming_the_file_and_field() {
    let (code, err, _) = eval_with(
        "(red_force_total_target: 4, red_max_total: 4, red_max_step: 2, red_max_planner: 2)",
    );
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("budget.ron: red_max_step: 2 is not supported"),
        "{err}"
    );
}

#[test]
fn fields_at_u32_max_are_refused_at_once() {
    let m = u32::MAX;
    for ron in [
        format!("(red_max_planner: {m}, red_max_total: {m}, red_force_total_target: {m})"),
        format!("(red_max_step: {m})"),
        format!("(red_force_mode: at_most, red_max_total: {m})"),
    ] {
        let (code, err, took) = eval_with(&ron);
        assert_eq!(code, Some(1), "{ron}: {err}");
        assert!(err.contains("budget.ron:"), "{ron}: {err}");
        // Refused while loading, before any episode (a generous bound, not a speed test).
        assert!(took < Duration::from_secs(120), "{ron}: {took:?}");
    }
}

#[test]
fn a_budget_built_in_code_is_checked_by_run() {
    let lib = dynaplan::load_library(&dynaplan::default_assets()).unwrap();
    let cfg = RunConfig {
        planner: PlannerKind::Oracle,
        episodes: 1,
        mode: ExecMode::Symbolic,
        perturb: Some(PerturbConfig {
            red_max_planner: 2,
            red_max_total: 3,
            red_force_total_target: 3,
            ..Default::default()
        }),
        ..Default::default()
    };
    match run(&lib, &cfg, |_| {}) {
        Err(RunError::Perturb(e)) => assert!(e.to_string().contains("red_max_planner"), "{e}"),
        Err(e) => panic!("unexpected error {e}"),
        Ok(r) => panic!("ran {} episodes with a budget it cannot honour", r.len()),
    }
}
