//! `run --planner oracle` succeeds on every bundled task with all episodes in one world, and
//! `validate` passes (grounding, reference plans, oracle).

use dynaplan::runner::{RunConfig, run, summary_json};

#[test]
fn oracle_sr_is_one_with_all_episodes_in_one_world() {
    let lib = dynaplan::load_library(&dynaplan::default_assets()).unwrap();
    let cfg = RunConfig {
        episodes: lib.combos.len(),
        seed: 1,
        threads: 2,
        ..Default::default()
    };
    let r = run(&lib, &cfg, |_| {}).unwrap();
    for e in &r {
        assert!(
            e.success,
            "episode {} ({}) failed: {:?}",
            e.episode,
            e.task,
            e.steps.last()
        );
        assert_eq!(e.goal_progress, 1.0);
    }
    assert_eq!(summary_json(&r, &cfg)["success_rate"], 1.0);
}

#[test]
fn validate_passes_on_the_bundled_library() {
    let lib = dynaplan::load_library(&dynaplan::default_assets()).unwrap();
    let rep = dynaplan::validate::validate(&lib);
    assert!(!rep.combos.is_empty());
    for c in &rep.combos {
        assert!(
            c.error.is_none(),
            "{} in {}: {:?}",
            c.task,
            c.scene,
            c.error
        );
        assert!(c.grounded && c.reference_plan_ok && c.oracle_ok);
    }
}
