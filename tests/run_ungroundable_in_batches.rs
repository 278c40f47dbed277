//! A run whose combinations include one that cannot be grounded (a task paired with a scene
//! that lacks what it needs) records those episodes as `Ungroundable` and runs the others, in
//! episode order, with the same trajectories whatever the batch size and thread count (the
//! runner grounds the episodes about to start in parallel and spawns them in order).

#[path = "support/engine.rs"]
mod engine;

use dynaplan::runner::{RunConfig, prepare_episode, run};
use dynaplan_core::prelude::*;
use dynaplan_core::spec::Combo;
use engine::*;

/// Per episode: index, end reason, step count and the steps as JSON.
type Outcome = (u64, Option<EndReason>, usize, String);

#[test]
fn ungroundable_episodes_are_recorded_in_order_at_every_batch_size() {
    let mut lib = lib();
    let good = combo(&lib, "boil_water_kettle");
    // Some task paired with a scene it was not written for, that it cannot be grounded in.
    let bad_ci = lib.combos.len();
    let mut found = false;
    'search: for t in 0..lib.tasks.len() {
        for s in 0..lib.scenes.len() {
            lib.combos.push(Combo { task: t, scene: s });
            if (0..6).all(|i| prepare_episode(&lib, &[bad_ci], 0, i).is_err()) {
                found = true;
                break 'search;
            }
            lib.combos.pop();
        }
    }
    assert!(found, "some task cannot be grounded in some scene");
    let runs: Vec<Vec<Outcome>> = [(0, 1), (2, 2), (3, 1)]
        .into_iter()
        .map(|(batch, threads)| {
            let cfg = RunConfig {
                combos: Some(vec![good, bad_ci]),
                episodes: 6,
                batch,
                threads,
                mode: ExecMode::Symbolic,
                ..Default::default()
            };
            let results = run(&lib, &cfg, |_| {}).expect("the run goes on");
            results
                .iter()
                .map(|r| {
                    (
                        r.episode,
                        r.traj.end,
                        r.traj.steps.len(),
                        serde_json::to_string(&r.traj.steps).unwrap(),
                    )
                })
                .collect()
        })
        .collect();
    let first = &runs[0];
    assert_eq!(
        first.iter().map(|r| r.0).collect::<Vec<_>>(),
        (0..6).collect::<Vec<_>>()
    );
    for (i, r) in first.iter().enumerate() {
        if i % 2 == 1 {
            assert_eq!(r.1, Some(EndReason::Ungroundable), "episode {i}");
            assert_eq!(r.2, 0, "episode {i} has no steps");
        } else {
            assert_ne!(r.1, Some(EndReason::Ungroundable), "episode {i}");
            assert!(r.2 > 0, "episode {i} ran");
        }
    }
    for other in &runs[1..] {
        assert_eq!(
            other, first,
            "same results at every batch size and thread count"
        );
    }
}
