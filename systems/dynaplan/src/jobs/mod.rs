//! The data jobs behind `run`, `synthesize`, `eval` and `merge`: episode selection from a split,
//! sharding, and the output folders of SPEC §7.

use crate::runner::{
    self, ComboLabels, EpisodeResult, GuardKind, PlannerKind as dynaplan_agents_kind, RunConfig,
    RunError,
};
use crate::splits::{self, Split, Splits};
use dynaplan_core::assets::Library;
use dynaplan_core::prelude::*;
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

mod files;
mod merge;
mod merge_check;
mod outdir;
mod replay;
mod resume;
pub use files::*;
pub use merge::*;
pub use merge_check::check_merge_inputs;
pub use outdir::*;
pub use replay::*;
pub use resume::*;

#[derive(Debug, thiserror::Error)]
pub enum JobError {
    #[error("{0}")]
    Input(String),
    #[error("{path}: {message}")]
    Io { path: String, message: String },
    #[error(transparent)]
    Run(#[from] RunError),
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> JobError + '_ {
    move |e| JobError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// Which combinations a job runs, with their split labels.
#[derive(Clone, Debug)]
pub struct Selection {
    pub combos: Vec<usize>,
    pub labels: Arc<ComboLabels>,
}

/// Select the combinations of `split` (train | val | test | all) from a split file, or from the
/// default split (seed 0) computed on the fly when no file is given.
pub fn select(
    lib: &Library,
    splits_file: Option<&Path>,
    split: &str,
) -> Result<Selection, JobError> {
    let s: Splits = match splits_file {
        Some(p) => splits::read_splits(p).map_err(io(p))?,
        None => splits::make_splits(lib, 0, &splits::SplitConfig::default()),
    };
    if s.combos.len() != lib.combos.len()
        || s.combos.iter().any(|c| {
            let lc = &lib.combos[c.combo.min(lib.combos.len() - 1)];
            lib.tasks[lc.task].name != c.task || lib.scenes[lc.scene].name != c.scene
        })
    {
        return Err(JobError::Input(format!(
            "{}: the split file does not match this assets folder's combinations (regenerate it with `dynaplan splits`)",
            splits_file.map_or("default split".into(), |p| p.display().to_string())
        )));
    }
    let want: Option<Split> = match split {
        "all" => None,
        "train" => Some(Split::Train),
        "val" => Some(Split::Val),
        "test" => Some(Split::Test),
        other => {
            return Err(JobError::Input(format!(
                "--split `{other}`: expected train, val, test or all"
            )));
        }
    };
    let mut labels = ComboLabels::new();
    let mut combos = vec![];
    for c in &s.combos {
        if want.is_none_or(|w| w == c.split) {
            combos.push(c.combo);
        }
        // Training combinations carry the regime `train`.
        let regime = Some(c.regime.as_str().to_string());
        labels.insert(c.combo, (c.split.as_str().to_string(), regime));
    }
    combos.sort_unstable();
    if combos.is_empty() {
        return Err(JobError::Input(format!(
            "split `{split}` has no combinations"
        )));
    }
    Ok(Selection {
        combos,
        labels: Arc::new(labels),
    })
}

/// Parse `I/N` (0 ≤ I < N).
pub fn parse_shard(s: &str) -> Result<(u64, u64), JobError> {
    let bad = || JobError::Input(format!("--shard `{s}`: expected I/N with 0 <= I < N"));
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let i: u64 = i.trim().parse().map_err(|_| bad())?;
    let n: u64 = n.trim().parse().map_err(|_| bad())?;
    if n == 0 || i >= n {
        return Err(bad());
    }
    Ok((i, n))
}

/// Episode indices of shard `(i, n)` of a run of `episodes`: every index ≡ i (mod n).
pub fn shard_indices(episodes: usize, shard: Option<(u64, u64)>) -> Option<Vec<u64>> {
    shard.map(|(i, n)| (0..episodes as u64).filter(|e| e % n == i).collect())
}

/// What kind of job wrote a folder.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JobKind {
    Run,
    Synthesize(u8),
    Eval,
}

fn count_by<T: Ord>(it: impl Iterator<Item = T>) -> BTreeMap<T, usize> {
    let mut m = BTreeMap::new();
    for x in it {
        *m.entry(x).or_insert(0) += 1;
    }
    m
}

/// Steps that follow a failed or degraded step and succeed (recovery supervision).
pub fn recovery_steps(t: &Trajectory) -> usize {
    t.steps
        .windows(2)
        .filter(|w| w[0].status != Status::Success && w[1].status != Status::Failure)
        .count()
}

/// `summary.json` of a run or eval folder, from its trajectories.
pub fn run_summary(trajs: &[Trajectory]) -> Value {
    let n = trajs.len().max(1) as f64;
    json!({
        "planner": trajs.first().map(|t| t.planner.clone()),
        "episodes": trajs.len(),
        "seed": trajs.first().map(|t| t.seed),
        "success_rate": trajs.iter().filter(|t| t.success).count() as f64 / n,
        "total_steps": trajs.iter().map(|t| t.num_steps as u64).sum::<u64>(),
        "perturbations": count_by(trajs.iter().flat_map(|t| &t.steps).flat_map(|s| &s.perturbations).map(|e| e.noise_type.clone())),
    })
}

/// Scene variation `synthesize` uses unless told otherwise: training data comes from many
/// seeded variants of each template.
pub const SYNTHESIS_VARIATION: dynaplan_core::variant::SceneVariation =
    dynaplan_core::variant::SceneVariation {
        jitter: 0.3,
        clutter: 4,
    };

/// Configuration of a synthesis job.
pub fn synthesis_config(base: RunConfig, stage: u8, guard: GuardKind) -> RunConfig {
    RunConfig {
        stage: Some(stage),
        guard: Some(guard),
        save_contexts: true,
        perturb: if stage == 2 {
            base.perturb.clone()
        } else {
            None
        },
        ..base
    }
}

/// Run a synthesis job and write its folder. Kept episodes' SFT images are written as each
/// episode finishes; the returned results keep their contexts' JSON, not their images.
pub fn synthesize(
    lib: &Library,
    cfg: &RunConfig,
    out: &Path,
    on_done: impl FnMut(&EpisodeResult),
) -> Result<(Vec<EpisodeResult>, Value), JobError> {
    synthesize_resumable(lib, cfg, out, false, on_done)
}

/// [`synthesize`], resuming from an interrupted log when `resume` is set.
pub fn synthesize_resumable(
    lib: &Library,
    cfg: &RunConfig,
    out: &Path,
    resume: bool,
    on_done: impl FnMut(&EpisodeResult),
) -> Result<(Vec<EpisodeResult>, Value), JobError> {
    let stage = cfg.stage.unwrap_or(1);
    std::fs::create_dir_all(out).map_err(io(out))?;
    // Kept episodes go to sft/ as they finish (their images are not held until the end; the
    // returned results keep the context JSON only).
    let mut sft =
        crate::sft::SftWriter::new(out, stage, &sft_format(cfg, cfg.reasoning)).map_err(io(out))?;
    let order: Vec<u64> = cfg
        .only
        .clone()
        .unwrap_or_else(|| (0..cfg.episodes as u64).collect());
    let pos: std::collections::HashMap<u64, usize> =
        order.iter().enumerate().map(|(i, &e)| (e, i)).collect();
    let mut failed = None;
    let mut on_done = on_done;
    let streamed = RunConfig {
        stream_images: true,
        ..cfg.clone()
    };
    let results = run_resumable(lib, &streamed, resume, |r| {
        if r.success
            && failed.is_none()
            && let Err(e) = sft.add(pos[&r.episode], r)
        {
            failed = Some(e);
        }
        on_done(r)
    })?;
    if let Some(e) = failed {
        return Err(io(out)(e));
    }
    // Episodes carried over from an interrupted log come back with their contexts.
    for r in &results {
        let p = pos[&r.episode];
        if r.success && !sft.has(p) {
            sft.add(p, r).map_err(io(out))?;
        }
    }
    let summary = finish_synthesis(out, &results, sft)?;
    Ok((results, summary))
}

/// A short label of a run's planner and memory settings (used by `compare`).
pub fn run_label(cfg: &RunConfig) -> String {
    let m = &cfg.memory;
    let mut off = vec![];
    if !m.semantic_map {
        off.push("semantic map");
    }
    if !m.scene_graph {
        off.push("scene graph");
    }
    if !m.episodic {
        off.push("episodic memory");
    }
    if !m.images {
        off.push("images");
    }
    let mut s = cfg.planner.name();
    if let dynaplan_agents_kind::Belief { noise } = &cfg.planner
        && *noise > 0.0
    {
        s.push_str(&format!(" (noise {noise})"));
    }
    if !off.is_empty() {
        s.push_str(&format!(" without {}", off.join(", ")));
    }
    match m.observability {
        dynaplan_agents::context::Observability::Full => s.push_str(", full observability"),
        dynaplan_agents::context::Observability::Room => s.push_str(", room observability"),
        dynaplan_agents::context::Observability::Observed => {}
    }
    if cfg.perturb.is_none() {
        s.push_str(", unperturbed");
    }
    s
}

/// Write an eval folder: trajectories, summary, metrics.json, report.md, report.html.
pub fn write_eval(
    out: &Path,
    results: &[EpisodeResult],
    cfg: &RunConfig,
    mcfg: &dynaplan_metrics::MetricsConfig,
) -> Result<dynaplan_metrics::Metrics, JobError> {
    std::fs::create_dir_all(out).map_err(io(out))?;
    let trajs: Vec<Trajectory> = results.iter().map(|r| r.traj.clone()).collect();
    let p = out.join("trajectories.jsonl");
    std::fs::write(&p, trajectories_text(&trajs)).map_err(io(&p))?;
    let label = run_label(cfg);
    let m = dynaplan_metrics::compute(&trajs, mcfg);
    let mut summary = run_summary(&trajs);
    summary["label"] = json!(label);
    summary["perturbed"] = json!(cfg.perturb.is_some());
    let p = out.join("summary.json");
    std::fs::write(
        &p,
        serde_json::to_string_pretty(&summary).expect("json") + "\n",
    )
    .map_err(io(&p))?;
    let p = out.join("metrics.json");
    std::fs::write(&p, serde_json::to_string_pretty(&m).expect("json") + "\n").map_err(io(&p))?;
    let title = format!("dynaplan eval: {label}");
    let p = out.join("report.md");
    std::fs::write(&p, dynaplan_metrics::report_md(&title, &m, &trajs)).map_err(io(&p))?;
    let p = out.join("report.html");
    std::fs::write(&p, dynaplan_metrics::report_html(&title, &m, &trajs)).map_err(io(&p))?;
    Ok(m)
}

/// Load an eval (or run) folder for `compare`: its trajectories and its label.
pub fn load_run(dir: &Path) -> Result<dynaplan_metrics::Run, JobError> {
    let trajs = read_trajectories(&dir.join("trajectories.jsonl"))?;
    let label = std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<Value>(&t).ok())
        .and_then(|v| v["label"].as_str().map(str::to_string))
        .unwrap_or_else(|| dir.display().to_string());
    Ok(dynaplan_metrics::Run { label, trajs })
}
