//! `behavior solve` sizes a movable container for what the goal puts in it
//! (`dynaplan::behavior::goal_sizes`): `picking_up_trash` (three soda cans into an ashcan of
//! the default 12 cm size) solves with it, with a plan that replays to an accepted DONE, and
//! does not without it. Needs the installed `bddl==3.6.0` (skips with a printed reason when
//! absent, fails then when `CI=true`).

use dynaplan::behavior::{FailureClass, SolveOptions, installed_activities, solve};
use dynaplan_agents::oracle::SearchLimits;
use std::path::PathBuf;

fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("DYNAPLAN_PYTHON").filter(|p| !p.is_empty()) {
        return PathBuf::from(p);
    }
    let venv = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python");
    if venv.exists() {
        return venv;
    }
    PathBuf::from("python3")
}

#[test]
fn a_goal_filled_container_is_sized_for_its_load() {
    let dir = match installed_activities(&python()) {
        Ok(d) => d,
        Err(reason) => {
            if std::env::var("CI").is_ok_and(|v| v == "true") {
                panic!("cannot run on CI: {reason}");
            }
            println!("a_goal_filled_container_is_sized_for_its_load: SKIPPED: {reason}");
            return;
        }
    };
    let lib = dynaplan::load_library(&dynaplan::default_assets()).unwrap();
    let mut reg = dynaplan_core::prelude::PrimitiveRegistry::default();
    dynaplan_skills::primitives::register_builtins(&mut reg);
    let opts = SolveOptions {
        only: vec!["picking_up_trash".into()],
        limits: SearchLimits {
            max_depth: 24,
            max_nodes: 3_000,
        },
        scale_budget: false,
        ..Default::default()
    };
    let with = solve(&lib, &reg, &dir, &opts, |_| {}).unwrap();
    let r = &with.activities[0];
    assert!(r.grounded && r.solved, "{r:?}");
    // At least one placement per can, then DONE.
    assert!(r.plan_length.unwrap() >= 4, "{r:?}");
    let without = solve(
        &lib,
        &reg,
        &dir,
        &SolveOptions {
            goal_sizes: false,
            ..opts
        },
        |_| {},
    )
    .unwrap();
    let r = &without.activities[0];
    assert!(r.grounded && !r.solved, "{r:?}");
    assert_eq!(r.class, Some(FailureClass::UnsolvedInBudget));
    // The blocker names what the closest state missed.
    assert_eq!(r.blocker.as_deref(), Some("unmet: inside"), "{r:?}");
    assert!(
        r.error
            .as_deref()
            .unwrap()
            .contains("(inside can__of__soda.n.01_1 ashcan.n.01_1)"),
        "{r:?}"
    );
}
