//! `dynaplan demo`: the paper's story on the bundled library with built-in agents, offline:
//! from failures to supervision, and what the supervision buys.
//!
//! 1. Stage-1 synthesis: noisy `belief` proposals reviewed by the built-in DynaGuard, no
//!    perturbation, on training combinations.
//! 2. Stage-1 SFT: DynaPlanner-small (`dynaplan_learn`) trained from fresh weights on it.
//! 3. Stage-2 synthesis: the stage-1 model proposes, DynaGuard reviews, DynaPerturb changes the
//!    world and makes actions fail (true failures: the world shows what the message says).
//! 4. Stage-2 SFT: the stage-1 checkpoint trained further on the stage-2 data.
//! 5. Evaluation under DynaPerturb (no guard) of both models on the test split, paired on the
//!    same episodes and perturbations, and their paired comparison with bootstrap CIs.

use crate::jobs::{self, JobError};
use crate::runner::{self, GuardKind, PlannerKind, RunConfig};
use dynaplan_core::assets::Library;
use std::path::{Path, PathBuf};

/// Where the demo wrote what, and the comparison text.
pub struct DemoOutput {
    pub stage1: PathBuf,
    pub stage2: PathBuf,
    /// The stage-1 and stage-2 checkpoints.
    pub models: [PathBuf; 2],
    pub evals: Vec<PathBuf>,
    pub comparison: String,
    pub report: PathBuf,
    pub stage_summaries: [serde_json::Value; 2],
}

/// Training combinations synthesized per stage, at most.
const SYNTH_EPISODES: usize = 32;
/// Training epochs of each stage.
const EPOCHS: usize = 20;

fn mkdir(dir: &Path) -> Result<(), JobError> {
    std::fs::create_dir_all(dir).map_err(|e| JobError::Io {
        path: dir.display().to_string(),
        message: e.to_string(),
    })
}

/// Synthesize stage `stage` with `planner` into `out/stage{stage}`; returns its summary.
fn synthesize(
    lib: &Library,
    out: &Path,
    stage: u8,
    planner: PlannerKind,
) -> Result<(PathBuf, serde_json::Value), JobError> {
    let train = jobs::select(lib, None, "train")?;
    let dir = out.join(format!("stage{stage}"));
    mkdir(&dir)?;
    let base = RunConfig {
        planner,
        threads: 2,
        seed: stage as u64,
        labels: Some(train.labels.clone()),
        combos: Some(train.combos.clone()),
        episodes: train.combos.len().min(SYNTH_EPISODES),
        perturb: Some(dynaplan_perturb::PerturbConfig::default()),
        variation: jobs::SYNTHESIS_VARIATION,
        record: Some(dir.join("episodes.mcap")),
        ..Default::default()
    };
    let mut cfg = jobs::synthesis_config(base, stage, GuardKind::Builtin);
    cfg.record_meta =
        serde_json::to_value(runner::RunSpec::of(&cfg, "synthesize", None)).expect("json");
    let (_, s) = jobs::synthesize(lib, &cfg, &dir, |_| {})?;
    Ok((dir, s))
}

/// Train `out/models/{name}` on `data`, from `init` if given.
fn train(out: &Path, name: &str, data: &Path, init: Option<&Path>) -> Result<PathBuf, JobError> {
    let dir = out.join("models").join(name);
    let o = dynaplan_learn::TrainOptions {
        data: vec![data.to_path_buf()],
        out: dir.clone(),
        init: init.map(Path::to_path_buf),
        seed: 1,
        epochs: EPOCHS,
        name: Some(format!("dynaplanner-small-{name}")),
        ..Default::default()
    };
    dynaplan_learn::train(&o, |_, _| {}).map_err(|e| JobError::Input(e.to_string()))?;
    Ok(dir)
}

/// Evaluate the checkpoint `model` under DynaPerturb on the test split into `out/{name}`.
fn evaluate(lib: &Library, out: &Path, name: &str, model: &Path) -> Result<PathBuf, JobError> {
    let test = jobs::select(lib, None, "test")?;
    let dir = out.join(name);
    mkdir(&dir)?;
    let cfg = RunConfig {
        planner: PlannerKind::Model {
            dir: model.to_path_buf(),
        },
        threads: 2,
        seed: 7,
        labels: Some(test.labels.clone()),
        combos: Some(test.combos.clone()),
        episodes: test.combos.len() * 2,
        perturb: Some(dynaplan_perturb::PerturbConfig::default()),
        record: Some(dir.join("episodes.mcap")),
        ..Default::default()
    };
    let cfg = cfg.with_spec("eval", None);
    let results = runner::run(lib, &cfg, |_| {})?;
    let mcfg = dynaplan_metrics::MetricsConfig::default();
    jobs::write_eval(&dir, &results, &cfg, &mcfg)?;
    Ok(dir)
}

/// Run the demo into `out`; `progress` is told each phase.
pub fn run(
    lib: &Library,
    out: &Path,
    mut progress: impl FnMut(&str),
) -> Result<DemoOutput, JobError> {
    progress("stage-1 synthesis (noisy belief proposals, DynaGuard, no perturbation)");
    let (d1, s1) = synthesize(lib, out, 1, PlannerKind::Belief { noise: 0.3 })?;
    progress("stage-1 SFT (DynaPlanner-small, fresh weights)");
    let m1 = train(out, "stage1", &d1, None)?;
    progress("stage-2 synthesis (stage-1 model proposals, DynaGuard, DynaPerturb)");
    let (d2, s2) = synthesize(lib, out, 2, PlannerKind::Model { dir: m1.clone() })?;
    progress("stage-2 SFT (from the stage-1 checkpoint)");
    let m2 = train(out, "stage2", &d2, Some(&m1))?;
    let mut evals = vec![];
    for (name, model) in [("eval_stage1", &m1), ("eval_stage2", &m2)] {
        progress(&format!("evaluation under DynaPerturb: {name}"));
        evals.push(evaluate(lib, out, name, model)?);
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
    Ok(DemoOutput {
        stage1: d1,
        stage2: d2,
        models: [m1, m2],
        report: evals[1].join("report.html"),
        evals,
        comparison,
        stage_summaries: [s1, s2],
    })
}
