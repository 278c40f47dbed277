//! `--observability room` keeps the visibility rule `observed` had before the camera decided
//! what is seen (issue 29): every object of the robot's room not shut in a closed container
//! (contents of an openable one seen only while open and in reach). The fixture
//! `tests/fixtures/observability_room.txt` was written on 2026-12-25 by the binary before that
//! change, with `observed`: per episode of a `belief` run (noise 0.2, DynaPerturb, symbolic and
//! physical), the trajectory JSON and a hash of every context the planner was given (JSON and
//! both images). A `room` run today must reproduce it byte for byte, with the history window
//! of then (`sliding`) and without the context's `current_step` (added later the same day for
//! the compact encoding's `in_view_now`), which the hash leaves out. It was re-recorded once
//! the same day when the evaluator's error taxonomy added fields to the trajectories (`unmet`
//! on precondition failures, `diagnosis`); with those two fields removed, every line of the
//! new fixture equals the old one (checked when it was re-recorded).
//!
//! Re-record (only when a change elsewhere is meant to alter these runs):
//! `DYNAPLAN_RECORD_ROOM=1 cargo test --workspace --test observability_room`.

mod support;
use dynaplan::runner::{PlannerKind, RunConfig, run};
use dynaplan_agents::context::{MemoryConfig, Observability};
use dynaplan_core::prelude::*;
use std::fmt::Write;
use support::*;

const FIXTURE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/fixtures/observability_room.txt"
);

/// The runs: (execution mode, seed, episodes).
const RUNS: [(ExecMode, u64, usize); 2] = [(ExecMode::Symbolic, 1, 6), (ExecMode::Physical, 2, 3)];

fn transcript(observability: Observability) -> String {
    let lib = lib();
    let mut out = String::new();
    for (mode, seed, episodes) in RUNS {
        let cfg = RunConfig {
            planner: PlannerKind::Belief { noise: 0.2 },
            episodes,
            seed,
            mode,
            memory: MemoryConfig {
                observability,
                history_window: dynaplan_agents::context::HistoryWindow::Sliding,
                ..Default::default()
            },
            perturb: Some(dynaplan_perturb::PerturbConfig::default()),
            save_contexts: true,
            ..Default::default()
        };
        for r in run(&lib, &cfg, |_| {}).unwrap() {
            let mut h = xxhash_rust::xxh3::Xxh3Default::new();
            for c in &r.contexts {
                h.update(&c.step.to_le_bytes());
                let mut json = c.json.clone();
                json.as_object_mut().unwrap().remove("current_step");
                h.update(serde_json::to_string(&json).unwrap().as_bytes());
                for png in [&c.semantic_map, &c.egocentric].into_iter().flatten() {
                    h.update(png);
                }
            }
            writeln!(out, "{}", serde_json::to_string(&r.traj).unwrap()).unwrap();
            writeln!(
                out,
                "contexts {:?} {} {:016x}",
                mode,
                r.contexts.len(),
                h.digest()
            )
            .unwrap();
        }
    }
    out
}

#[test]
fn room_reproduces_the_observed_trajectories_recorded_before_the_camera() {
    let now = transcript(Observability::Room);
    if std::env::var_os("DYNAPLAN_RECORD_ROOM").is_some() {
        std::fs::write(FIXTURE, &now).unwrap();
        return;
    }
    let want = std::fs::read_to_string(FIXTURE).expect("fixture");
    assert!(now.lines().count() >= 18, "nine episodes, two lines each");
    for (i, (a, b)) in want.lines().zip(now.lines()).enumerate() {
        assert_eq!(a, b, "line {} of {FIXTURE} differs", i + 1);
    }
    assert_eq!(want, now);
}
