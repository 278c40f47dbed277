//! A real (tiny) stage-1 synthesis for the training tests, written by the real exporter.

use dynaplan::jobs;
use dynaplan::runner::{GuardKind, PlannerKind, RunConfig};
use dynaplan_core::prelude::ExecMode;

/// Synthesize `episodes` stage-1 episodes of the train split (noisy `belief`, seed 5) into `dir`.
pub fn tiny_synthesis(dir: &std::path::Path, episodes: usize) {
    let lib = dynaplan::load_library(&dynaplan::default_assets()).unwrap();
    let train = jobs::select(&lib, None, "train").unwrap();
    let cfg = jobs::synthesis_config(
        RunConfig {
            planner: PlannerKind::Belief { noise: 0.3 },
            episodes,
            seed: 5,
            mode: ExecMode::Symbolic,
            combos: Some(train.combos.clone()),
            labels: Some(train.labels.clone()),
            ..Default::default()
        },
        1,
        GuardKind::Builtin,
    );
    jobs::synthesize(&lib, &cfg, dir, |_| {}).unwrap();
}
