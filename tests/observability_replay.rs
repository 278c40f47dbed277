//! The run spec records `observability`; `replay` re-runs a log with the recorded setting (its
//! contexts are rebuilt the same way) and reproduces every step.

mod support;
use dynaplan::jobs;
use dynaplan::runner::{GuardKind, PlannerKind, RunConfig, RunSpec};
use dynaplan_agents::context::{MemoryConfig, Observability};
use dynaplan_core::prelude::ExecMode;
use support::*;

fn graphs_have_last_seen(r: &dynaplan::runner::EpisodeResult) -> bool {
    r.contexts.iter().all(|c| {
        c.json["scene_graph"]["objects"]
            .as_array()
            .unwrap()
            .iter()
            .all(|o| o.get("last_seen_step").is_some())
    })
}

#[test]
fn replay_honours_the_recorded_observability() {
    let lib = lib();
    let tmp = tempfile::tempdir().unwrap();
    for (mode, name) in [
        (Observability::Full, "full"),
        (Observability::Observed, "observed"),
    ] {
        let dir = tmp.path().join(name);
        let base = RunConfig {
            planner: PlannerKind::Belief { noise: 0.3 },
            episodes: 3,
            seed: 4,
            mode: ExecMode::Symbolic,
            combos: Some(vec![combo(&lib, "cook_chicken"), combo(&lib, "store_milk")]),
            perturb: Some(dynaplan_perturb::PerturbConfig::default()),
            memory: MemoryConfig {
                observability: mode,
                ..Default::default()
            },
            ..Default::default()
        };
        let mut cfg = jobs::synthesis_config(base, 2, GuardKind::Builtin);
        cfg.record = Some(dir.join("episodes.mcap"));
        cfg.record_meta = serde_json::to_value(RunSpec::of(&cfg, "synthesize", None)).unwrap();
        assert_eq!(cfg.record_meta["memory"]["observability"], name);
        let (results, _) = jobs::synthesize(&lib, &cfg, &dir, |_| {}).unwrap();
        let log = dynaplan_record::read_log(dir.join("episodes.mcap")).unwrap();
        assert_eq!(
            log.meta["memory"]["observability"], name,
            "recorded in the spec"
        );
        let rep = jobs::replay(&lib, &dir.join("episodes.mcap"), true).unwrap();
        assert_eq!(rep.divergence, None, "{name}: replay diverged");
        assert_eq!(rep.episodes, 3);
        for (a, b) in results.iter().zip(&rep.results) {
            assert_eq!(a.steps, b.steps);
            assert!(!b.contexts.is_empty());
            // The replayed contexts are built the recorded way.
            assert_eq!(graphs_have_last_seen(b), mode == Observability::Observed);
            let ja: Vec<_> = a.contexts.iter().map(|c| &c.json).collect();
            let jb: Vec<_> = b.contexts.iter().map(|c| &c.json).collect();
            assert_eq!(ja, jb, "{name}: same contexts on replay");
        }
    }
}
