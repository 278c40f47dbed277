//! A run with seeded scene variants: every episode gets its own variant (recorded as
//! `scene_variant`), trajectories do not depend on batch size or threads, the oracle still
//! solves every episode with physics, and the MCAP log replays step for step (the variation is
//! part of the recorded run spec).

mod support;
use dynaplan::jobs;
use dynaplan::runner::{PlannerKind, RunConfig, RunSpec, run};
use dynaplan_core::prelude::ExecMode;
use dynaplan_core::variant::{SceneVariation, variant_id};
use support::*;

#[test]
fn variant_runs_are_labelled_deterministic_solvable_and_replayable() {
    let lib = lib();
    let variation = SceneVariation {
        jitter: 0.3,
        clutter: 4,
    };
    let combos: Vec<usize> = (0..lib.combos.len()).step_by(37).collect();
    let base = RunConfig {
        planner: PlannerKind::Oracle,
        episodes: 2 * combos.len(),
        seed: 11,
        mode: ExecMode::Physical,
        combos: Some(combos.clone()),
        variation: variation.clone(),
        ..Default::default()
    };
    let tmp = tempfile::tempdir().unwrap();
    let log = tmp.path().join("episodes.mcap");
    let mut one = RunConfig {
        batch: 1,
        threads: 1,
        record: Some(log.clone()),
        ..base.clone()
    };
    one.record_meta = serde_json::to_value(RunSpec::of(&one, "run", None)).unwrap();
    let a = run(&lib, &one, |_| {}).unwrap();
    let b = run(
        &lib,
        &RunConfig {
            batch: 0,
            threads: 2,
            ..base.clone()
        },
        |_| {},
    )
    .unwrap();
    let json = |r: &[dynaplan::runner::EpisodeResult]| {
        r.iter()
            .map(|e| serde_json::to_string(&e.traj).unwrap())
            .collect::<Vec<_>>()
    };
    assert_eq!(json(&a), json(&b), "trajectories depend on batching");

    for r in &a {
        assert_eq!(
            r.scene_variant,
            Some(variant_id(11, r.episode)),
            "episode {} ran without its variant",
            r.episode
        );
        assert!(
            r.success,
            "oracle failed episode {} ({} in {})",
            r.episode, r.task, r.scene
        );
    }
    let line = serde_json::to_value(&a[0].traj).unwrap();
    assert!(line["scene_variant"].is_u64());

    // Templates as authored carry no variant label.
    let plain = run(
        &lib,
        &RunConfig {
            episodes: 1,
            variation: SceneVariation::default(),
            ..base.clone()
        },
        |_| {},
    )
    .unwrap();
    assert_eq!(plain[0].scene_variant, None);
    assert!(
        serde_json::to_value(&plain[0].traj)
            .unwrap()
            .get("scene_variant")
            .is_none()
    );

    let rep = jobs::replay(&lib, &log, true).unwrap();
    assert_eq!(rep.divergence, None);
    assert_eq!(rep.episodes, a.len());
}
