//! `dynaplan demo`: the whole story on the bundled library with built-in agents, offline.
//!
//! 1. Stage-1 synthesis: noisy `belief` proposals reviewed by the built-in DynaGuard, no
//!    perturbation, on training combinations.
//! 2. Stage-2 synthesis: the same loop with DynaPerturb on (only successful trajectories kept).
//! 3. Evaluation under DynaPerturb (no guard) of `belief` with and without episodic memory on
//!    the test split, paired on the same episodes and perturbations.
//! 4. The paired comparison and the reports.

use crate::jobs::{self, JobError};
use crate::runner::{self, GuardKind, PlannerKind, RunConfig};
use dynaplan_agents::context::MemoryConfig;
use dynaplan_core::assets::Library;
use std::path::{Path, PathBuf};

/// Where the demo wrote what, and the comparison text.
pub struct DemoOutput {
    pub stage1: PathBuf,
    pub stage2: PathBuf,
    pub evals: Vec<PathBuf>,
    pub comparison: String,
    pub report: PathBuf,
    pub stage_summaries: [serde_json::Value; 2],
}

/// Run the demo into `out`; `progress` is told each phase.
pub fn run(
    lib: &Library,
    out: &Path,
    mut progress: impl FnMut(&str),
) -> Result<DemoOutput, JobError> {
    let perturb = dynaplan_perturb::PerturbConfig::default();
    let train = jobs::select(lib, None, "train")?;
    let test = jobs::select(lib, None, "test")?;
    let base = RunConfig {
        planner: PlannerKind::Belief { noise: 0.3 },
        threads: 2,
        labels: Some(train.labels.clone()),
        combos: Some(train.combos.clone()),
        episodes: train.combos.len().min(24),
        perturb: Some(perturb.clone()),
        variation: jobs::SYNTHESIS_VARIATION,
        ..Default::default()
    };
    let mut summaries = vec![];
    let mut dirs = vec![];
    for (stage, seed) in [(1u8, 1u64), (2, 2)] {
        progress(&format!("stage-{stage} synthesis"));
        let dir = out.join(format!("stage{stage}"));
        std::fs::create_dir_all(&dir).map_err(|e| JobError::Io {
            path: dir.display().to_string(),
            message: e.to_string(),
        })?;
        let mut cfg = jobs::synthesis_config(
            RunConfig {
                seed,
                record: Some(dir.join("episodes.mcap")),
                ..base.clone()
            },
            stage,
            GuardKind::Builtin,
        );
        cfg.record_meta =
            serde_json::to_value(runner::RunSpec::of(&cfg, "synthesize", None)).expect("json");
        let (_, s) = jobs::synthesize(lib, &cfg, &dir, |_| {})?;
        summaries.push(s);
        dirs.push(dir);
    }
    let mut evals = vec![];
    for (name, episodic) in [("eval_belief", true), ("eval_belief_no_episodic", false)] {
        progress(&format!("evaluation: {name}"));
        let dir = out.join(name);
        std::fs::create_dir_all(&dir).map_err(|e| JobError::Io {
            path: dir.display().to_string(),
            message: e.to_string(),
        })?;
        let cfg = RunConfig {
            planner: PlannerKind::Belief { noise: 0.0 },
            threads: 2,
            seed: 7,
            labels: Some(test.labels.clone()),
            combos: Some(test.combos.clone()),
            episodes: test.combos.len() * 2,
            perturb: Some(perturb.clone()),
            memory: MemoryConfig {
                episodic,
                ..Default::default()
            },
            record: Some(dir.join("episodes.mcap")),
            ..Default::default()
        };
        let cfg = cfg.with_spec("eval", None);
        let results = runner::run(lib, &cfg, |_| {})?;
        jobs::write_eval(
            &dir,
            &results,
            &cfg,
            &dynaplan_metrics::MetricsConfig::default(),
        )?;
        evals.push(dir);
    }
    progress("comparison");
    let runs = evals
        .iter()
        .map(|d| jobs::load_run(d))
        .collect::<Result<Vec<_>, _>>()?;
    let c = dynaplan_metrics::compare(&runs, &dynaplan_metrics::MetricsConfig::default())
        .map_err(|e| JobError::Input(e.to_string()))?;
    let comparison = dynaplan_metrics::comparison_text(&c);
    let p = out.join("comparison.md");
    std::fs::write(&p, dynaplan_metrics::comparison_markdown(&c)).map_err(|e| JobError::Io {
        path: p.display().to_string(),
        message: e.to_string(),
    })?;
    let [s1, s2]: [serde_json::Value; 2] = summaries.try_into().expect("two stages");
    Ok(DemoOutput {
        stage1: dirs[0].clone(),
        stage2: dirs[1].clone(),
        report: evals[0].join("report.html"),
        evals,
        comparison,
        stage_summaries: [s1, s2],
    })
}
