//! Opt-in tier: real episodes through a real small model served by `scripts/serve-smollm2.sh`.
//! Asserts structure only (a 135M model's decisions are noise). Skipped, with a message, unless
//! `DYNAPLAN_REAL_MODEL_URL` points at the server.

use dynaplan::runner::{PlannerKind, RunConfig, run};
use std::time::Duration;

#[test]
fn episodes_run_through_a_real_model() {
    let Ok(url) = std::env::var("DYNAPLAN_REAL_MODEL_URL") else {
        println!(
            "skipped: set DYNAPLAN_REAL_MODEL_URL (see scripts/serve-smollm2.sh) to run this opt-in test"
        );
        return;
    };
    let lib = dynaplan::load_library(&dynaplan::default_assets()).unwrap();
    let ci = lib
        .combos
        .iter()
        .position(|c| lib.tasks[c.task].name == "clean_microwave")
        .unwrap();
    let mut cfg = dynaplan_llm::ClientConfig::new(url, "smollm2");
    cfg.constrain = dynaplan_llm::Constrain::Json;
    cfg.max_tokens = 128;
    cfg.timeout = Duration::from_secs(300);
    cfg.max_in_flight = 1;
    let rc = RunConfig {
        planner: PlannerKind::OpenAi(Box::new(cfg)),
        episodes: 2,
        combos: Some(vec![ci]),
        memory: dynaplan_agents::context::MemoryConfig {
            images: false,
            ..Default::default()
        },
        ..Default::default()
    };
    let results = run(&lib, &rc, |_| {}).unwrap();
    assert_eq!(results.len(), 2);
    for r in &results {
        assert!(!r.steps.is_empty());
        assert!(r.end.is_some(), "every episode ends");
        let a = r.agent.as_ref().unwrap();
        println!(
            "episode {}: {} steps, success {}, {} faults, {} unusable replies",
            r.episode, r.num_steps, r.success, a.faults, a.unusable
        );
        for s in &r.steps {
            assert!(s.reason.is_some() || s.status != dynaplan_core::prelude::Status::Failure);
        }
    }
}
