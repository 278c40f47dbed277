//! The data jobs behind `run`, `synthesize`, `eval` and `merge`: episode selection from a split,
//! sharding, and the output folders of SPEC §7.

use crate::runner::{self, ComboLabels, EpisodeResult, GuardKind, RunConfig, RunError};
use crate::splits::{self, Split, Splits};
use dynaplan_core::assets::Library;
use dynaplan_core::prelude::*;
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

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

/// `summary.json` of a synthesis folder, computed from its trajectories alone (so a merge of
/// shards reproduces it exactly).
pub fn synth_summary(trajs: &[Trajectory], samples: usize) -> Value {
    let kept: Vec<&Trajectory> = trajs.iter().filter(|t| t.success).collect();
    let steps = |ts: &[&Trajectory]| ts.iter().map(|t| t.steps.len()).sum::<usize>();
    let all: Vec<&Trajectory> = trajs.iter().collect();
    let events = count_by(
        trajs
            .iter()
            .flat_map(|t| &t.steps)
            .flat_map(|s| &s.perturbations)
            .map(|e| e.noise_type.clone()),
    );
    let kept_events = count_by(
        kept.iter()
            .flat_map(|t| &t.steps)
            .flat_map(|s| &s.perturbations)
            .map(|e| e.noise_type.clone()),
    );
    let reviews: Vec<&GuardReview> = trajs
        .iter()
        .flat_map(|t| &t.steps)
        .filter_map(|s| s.guard.as_ref())
        .collect();
    let corrections: Vec<&&GuardReview> = reviews
        .iter()
        .filter(|r| r.decision_type == GuardDecision::Replace)
        .collect();
    let per_cat = count_by(
        corrections
            .iter()
            .filter_map(|r| r.category)
            .map(|c| c.as_str().to_string()),
    );
    let per_mode = count_by(corrections.iter().map(|r| match r.mode {
        GuardMode::Prevention => "prevention",
        GuardMode::Reflection => "reflection",
    }));
    let n = trajs.len().max(1) as f64;
    json!({
        "episodes": trajs.len(),
        "success_rate": kept.len() as f64 / n,
        "kept": kept.len(),
        "filtered": trajs.len() - kept.len(),
        "filter_reason": "trajectories that did not end in an accepted DONE with the goal satisfied",
        "steps": steps(&all),
        "kept_steps": steps(&kept),
        "sft_samples": samples,
        "planner": trajs.first().map(|t| t.planner.clone()),
        "stage": trajs.first().and_then(|t| t.stage),
        "seed": trajs.first().map(|t| t.seed),
        "perturbations": events,
        "kept_perturbations": kept_events,
        "perturbed_episodes": trajs.iter().filter(|t| t.steps.iter().any(|s| !s.perturbations.is_empty())).count(),
        "recovery_steps": all.iter().map(|t| recovery_steps(t)).sum::<usize>(),
        "kept_recovery_steps": kept.iter().map(|t| recovery_steps(t)).sum::<usize>(),
        "guard": {
            "reviews": reviews.len(),
            "corrections": corrections.len(),
            "corrections_per_trajectory": corrections.len() as f64 / n,
            "per_category": per_cat,
            "per_mode": per_mode,
            "llm_fallbacks": reviews.iter().filter(|r| r.fault).count(),
            "detours": reviews.iter().filter(|r| r.detour).count(),
            "kept_detours": kept
                .iter()
                .flat_map(|t| &t.steps)
                .filter(|s| s.guard.as_ref().is_some_and(|g| g.detour))
                .count(),
        },
    })
}

/// `trajectories.jsonl` lines of a result set.
pub fn trajectories_text(trajs: &[Trajectory]) -> String {
    let mut s = String::new();
    for t in trajs {
        s.push_str(&serde_json::to_string(t).expect("serialisable"));
        s.push('\n');
    }
    s
}

/// Write the synthesis outputs of SPEC §7 (the MCAP log is written by the run itself).
pub fn write_synthesis(
    out: &Path,
    results: &[EpisodeResult],
    stage: u8,
    format: &crate::sft::SftFormat,
) -> Result<Value, JobError> {
    std::fs::create_dir_all(out).map_err(io(out))?;
    let mut sft = crate::sft::SftWriter::new(out, stage, format).map_err(io(out))?;
    for (i, r) in results.iter().filter(|r| r.success).enumerate() {
        sft.add(i, r).map_err(io(out))?;
    }
    finish_synthesis(out, results, sft)
}

/// Write trajectories.jsonl, the SFT lines and summary.json of a synthesis whose kept
/// episodes were added to `sft`.
fn finish_synthesis(
    out: &Path,
    results: &[EpisodeResult],
    sft: crate::sft::SftWriter,
) -> Result<Value, JobError> {
    let trajs: Vec<Trajectory> = results.iter().map(|r| r.traj.clone()).collect();
    let p = out.join("trajectories.jsonl");
    std::fs::write(&p, trajectories_text(&trajs)).map_err(io(&p))?;
    let samples = sft.finish().map_err(io(out))?;
    let summary = synth_summary(&trajs, samples);
    let p = out.join("summary.json");
    std::fs::write(
        &p,
        serde_json::to_string_pretty(&summary).expect("json") + "\n",
    )
    .map_err(io(&p))?;
    Ok(summary)
}

/// The SFT layout of a run: its image URLs and context encoding, with reasoning `mode`.
fn sft_format(cfg: &RunConfig, mode: crate::sft::ReasoningMode) -> crate::sft::SftFormat {
    crate::sft::SftFormat {
        reasoning: mode,
        image_urls: cfg.image_urls,
        encoding: cfg.memory.context_encoding,
        images_dir: None,
        system_prompt: Some(dynaplan_agents::openai::planner_system_prompt(
            cfg.setup
                .build_app(dynaplan_core::prelude::ExecMode::Symbolic)
                .world()
                .resource::<dynaplan_core::prelude::PrimitiveRegistry>(),
        )),
    }
}

/// Read `trajectories.jsonl`; errors name the file and line.
pub fn read_trajectories(path: &Path) -> Result<Vec<Trajectory>, JobError> {
    let text = std::fs::read_to_string(path).map_err(io(path))?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l).map_err(|e| {
                JobError::Input(format!(
                    "{}:{}: not a trajectory: {e}",
                    path.display(),
                    i + 1
                ))
            })
        })
        .collect()
}

fn read_lines(path: &Path) -> Result<Vec<String>, JobError> {
    if !path.exists() {
        return Ok(vec![]);
    }
    let text = std::fs::read_to_string(path).map_err(io(path))?;
    Ok(text
        .lines()
        .filter(|l| !l.is_empty())
        .map(str::to_string)
        .collect())
}

fn line_id(path: &Path, n: usize, l: &str) -> Result<String, JobError> {
    let v: Value = serde_json::from_str(l)
        .map_err(|e| JobError::Input(format!("{}:{}: {e}", path.display(), n + 1)))?;
    v["id"].as_str().map(str::to_string).ok_or_else(|| {
        JobError::Input(format!(
            "{}:{}: sample without \"id\"",
            path.display(),
            n + 1
        ))
    })
}

/// Combine shard folders into the output of one unsharded run: trajectories sorted by episode
/// (a duplicate episode is an error), SFT lines sorted by sample id, images copied, summary
/// recomputed; eval shards also get metrics.json, report.md and report.html of the merge.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Value, JobError> {
    if dirs.is_empty() {
        return Err(JobError::Input("merge needs at least one folder".into()));
    }
    let mut trajs = vec![];
    let mut seen = BTreeMap::new();
    for d in dirs {
        for t in read_trajectories(&d.join("trajectories.jsonl"))? {
            if let Some(prev) = seen.insert(t.episode, d.clone()) {
                return Err(JobError::Input(format!(
                    "episode {} appears in both {} and {}",
                    t.episode,
                    prev.display(),
                    d.display()
                )));
            }
            trajs.push(t);
        }
    }
    trajs.sort_by_key(|t| t.episode);
    std::fs::create_dir_all(out).map_err(io(out))?;
    let p = out.join("trajectories.jsonl");
    std::fs::write(&p, trajectories_text(&trajs)).map_err(io(&p))?;
    let synth = dirs.iter().any(|d| d.join("sft").is_dir());
    let mut samples = 0;
    if synth {
        let sft = out.join("sft");
        let images = sft.join("images");
        std::fs::create_dir_all(&images).map_err(io(&images))?;
        let to_images = std::path::absolute(&images).map_err(io(&images))?;
        for file in ["messages.jsonl", "sharegpt.jsonl"] {
            let mut lines = vec![];
            for d in dirs {
                let p = d.join("sft").join(file);
                // messages.jsonl names images by absolute path: the merge's own folder.
                let from = d.join("sft").join("images");
                let from = std::path::absolute(&from).map_err(io(&from))?;
                for (n, l) in read_lines(&p)?.into_iter().enumerate() {
                    let l = crate::sft::rebase_images(&l, &from, &to_images);
                    lines.push((line_id(&p, n, &l)?, l));
                }
            }
            lines.sort();
            samples = lines.len();
            let text: String = lines.into_iter().map(|(_, l)| l + "\n").collect();
            let p = sft.join(file);
            std::fs::write(&p, text).map_err(io(&p))?;
        }
        for d in dirs {
            let src = d.join("sft").join("images");
            if let Ok(rd) = std::fs::read_dir(&src) {
                for e in rd.flatten() {
                    let to = images.join(e.file_name());
                    std::fs::copy(e.path(), &to).map_err(io(&to))?;
                }
            }
            let info = d.join("sft").join("dataset_info.json");
            if info.exists() {
                let to = sft.join("dataset_info.json");
                std::fs::copy(&info, &to).map_err(io(&to))?;
            }
        }
    }
    let eval = !synth && dirs[0].join("metrics.json").exists();
    let summary = if synth {
        synth_summary(&trajs, samples)
    } else if eval {
        // Eval shards: metrics and reports of the merged episodes, labelled like the shards.
        let first: Value = std::fs::read_to_string(dirs[0].join("summary.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .unwrap_or_default();
        let label = first["label"].as_str().unwrap_or("merged").to_string();
        let mcfg = dynaplan_metrics::MetricsConfig {
            seed: trajs.first().map_or(0, |t| t.seed),
            ..Default::default()
        };
        let m = dynaplan_metrics::compute(&trajs, &mcfg);
        let title = format!("dynaplan eval: {label}");
        for (name, text) in [
            (
                "metrics.json",
                serde_json::to_string_pretty(&m).expect("json") + "\n",
            ),
            ("report.md", dynaplan_metrics::report_md(&title, &m, &trajs)),
            (
                "report.html",
                dynaplan_metrics::report_html(&title, &m, &trajs),
            ),
        ] {
            let p = out.join(name);
            std::fs::write(&p, text).map_err(io(&p))?;
        }
        let mut s = run_summary(&trajs);
        s["label"] = json!(label);
        s["perturbed"] = first["perturbed"].clone();
        s
    } else {
        run_summary(&trajs)
    };
    let p = out.join("summary.json");
    std::fs::write(
        &p,
        serde_json::to_string_pretty(&summary).expect("json") + "\n",
    )
    .map_err(io(&p))?;
    Ok(summary)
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
    if m.observability == dynaplan_agents::context::Observability::Full {
        s.push_str(", full observability");
    }
    if cfg.perturb.is_none() {
        s.push_str(", unperturbed");
    }
    s
}

use crate::runner::PlannerKind as dynaplan_agents_kind;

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

/// What `replay` found.
#[derive(Debug, Default)]
pub struct ReplayReport {
    pub episodes: usize,
    pub steps_checked: usize,
    /// The first step whose state hash differs from the log.
    pub divergence: Option<String>,
    pub results: Vec<EpisodeResult>,
    pub truncated: bool,
}

fn spec_of(log: &dynaplan_record::LogContents, path: &Path) -> Result<runner::RunSpec, JobError> {
    serde_json::from_value(log.meta.clone()).map_err(|e| {
        JobError::Input(format!(
            "{}: the log's dynaplan.run metadata is not a run description ({e})",
            path.display()
        ))
    })
}

fn read_any_log(path: &Path) -> Result<dynaplan_record::LogContents, JobError> {
    dynaplan_record::read_log_partial(path).map_err(|e| JobError::Input(e.to_string()))
}

/// A log read for replay (tolerant of a cut; images are not needed).
fn read_log_for_replay(path: &Path) -> Result<dynaplan_record::LogContents, JobError> {
    dynaplan_record::read_log_with(
        path,
        &dynaplan_record::ReadOptions {
            tolerant: true,
            images: false,
        },
    )
    .map_err(|e| JobError::Input(e.to_string()))
}

/// [`replay`] of a log file with the assets it was recorded with (or `assets`, or the bundled
/// ones), reading the log once.
pub fn replay_file(
    path: &Path,
    assets: Option<&Path>,
    verify: bool,
    plugins: &crate::PluginCatalogue,
) -> Result<ReplayReport, JobError> {
    let log = read_log_for_replay(path)?;
    let root = match assets {
        Some(a) => a.to_path_buf(),
        None => spec_of(&log, path)?
            .assets
            .map(PathBuf::from)
            .unwrap_or_else(crate::default_assets),
    };
    let lib = crate::load_library(&root).map_err(|e| JobError::Input(e.to_string()))?;
    replay_log(&lib, &log, path, verify, plugins)
}

/// Re-run the finished episodes of a log from their seeds and the recorded agent replies (no
/// agent server), and with `verify` compare every step's state hash with the log. A log
/// recorded with `--plugin`s needs [`replay_with`] and a catalogue that has them.
pub fn replay(lib: &Library, path: &Path, verify: bool) -> Result<ReplayReport, JobError> {
    replay_with(lib, path, verify, &crate::PluginCatalogue::new())
}

/// [`replay`], resolving the log's plugin names through `plugins`.
pub fn replay_with(
    lib: &Library,
    path: &Path,
    verify: bool,
    plugins: &crate::PluginCatalogue,
) -> Result<ReplayReport, JobError> {
    replay_log(lib, &read_log_for_replay(path)?, path, verify, plugins)
}

fn replay_log(
    lib: &Library,
    log: &dynaplan_record::LogContents,
    path: &Path,
    verify: bool,
    plugins: &crate::PluginCatalogue,
) -> Result<ReplayReport, JobError> {
    let spec = spec_of(log, path)?;
    let mut cfg = spec.config();
    cfg.setup = plugins.setup(&spec.plugins)?;
    if let runner::PlannerKind::OpenAi(c) = &cfg.planner {
        cfg.planner = runner::PlannerKind::Replay {
            model: c.model.clone(),
            replies: Arc::new(log.replies.clone()),
        };
    }
    if matches!(cfg.guard, Some(GuardKind::OpenAi(_))) {
        cfg.guard_replay = Some(Arc::new(log.guard_replies.clone()));
    }
    if cfg.perturber.is_some() {
        cfg.perturber_replay = Some(Arc::new(log.red_replies.clone()));
    }
    let finished: Vec<u64> = log.episodes.iter().map(|e| e.trajectory.episode).collect();
    if finished.is_empty() {
        return Err(JobError::Input(format!(
            "{}: no finished episode in the log",
            path.display()
        )));
    }
    cfg.only = Some(finished);
    cfg.threads = 2;
    let results = runner::run(lib, &cfg, |_| {})?;
    let mut report = ReplayReport {
        episodes: results.len(),
        truncated: log.truncated,
        ..Default::default()
    };
    if verify {
        'outer: for r in &results {
            let recorded: Vec<&(u32, String)> = log
                .state_hashes
                .get(&r.episode)
                .map(|v| v.iter().filter(|(s, _)| *s > 0).collect())
                .unwrap_or_default();
            let logged_steps = log.steps.get(&r.episode);
            for (i, s) in r.steps.iter().enumerate() {
                let Some((_, h)) = recorded.get(i) else {
                    report.divergence = Some(format!(
                        "episode {} step {}: the replay ran a step the log does not have ({})",
                        r.episode, s.step, s.action
                    ));
                    break 'outer;
                };
                report.steps_checked += 1;
                if *h != s.state_hash {
                    let was = logged_steps
                        .and_then(|v| v.get(i))
                        .map_or("?".to_string(), |l| l.action.clone());
                    report.divergence = Some(format!(
                        "episode {} step {}: state hash {} in the log, {} in the replay (logged action {}, replayed {})",
                        r.episode, s.step, h, s.state_hash, was, s.action
                    ));
                    break 'outer;
                }
            }
            if recorded.len() > r.steps.len() {
                report.divergence = Some(format!(
                    "episode {}: the log has {} steps, the replay ended after {}",
                    r.episode,
                    recorded.len(),
                    r.steps.len()
                ));
                break;
            }
        }
    }
    report.results = results;
    Ok(report)
}

/// The finished episodes of a log as results (trajectories and planner contexts).
pub fn logged_results(log: &dynaplan_record::LogContents) -> Vec<EpisodeResult> {
    log.episodes
        .iter()
        .map(|e| {
            let t = &e.trajectory;
            let contexts = t
                .steps
                .iter()
                .filter_map(|s| {
                    log.contexts.get(&(t.episode, s.step)).map(|c| {
                        dynaplan_agents::context::SavedContext {
                            step: s.step,
                            json: c.json.clone(),
                            semantic_map: c.semantic_map.clone(),
                            egocentric: c.egocentric.clone(),
                        }
                    })
                })
                .collect();
            EpisodeResult {
                traj: t.clone(),
                contexts,
            }
        })
        .collect()
}

/// Keys of a recorded run spec that do not change what a run produces (how an agent client
/// waits, retries and caches): a resume may change them.
const OPERATIONAL_KEYS: [&str; 7] = [
    "timeout",
    "max_retries",
    "backoff_base",
    "max_backoff",
    "max_in_flight",
    "cache_path",
    "api_key_env",
];

fn without_operational(v: &Value) -> Value {
    match v {
        Value::Object(m) => Value::Object(
            m.iter()
                .filter(|(k, _)| !OPERATIONAL_KEYS.contains(&k.as_str()))
                .map(|(k, v)| (k.clone(), without_operational(v)))
                .collect(),
        ),
        Value::Array(a) => Value::Array(a.iter().map(without_operational).collect()),
        other => other.clone(),
    }
}

/// Refuse to resume a log recorded with another run spec (seed, stage, planner, split...):
/// its episodes would be mixed with episodes of this configuration. Lists what differs.
pub fn check_resume_spec(log_meta: &Value, now: &Value, log: &Path) -> Result<(), JobError> {
    if log_meta.is_null() || now.is_null() {
        return Ok(());
    }
    let (a, b) = (without_operational(log_meta), without_operational(now));
    if a == b {
        return Ok(());
    }
    let empty = serde_json::Map::new();
    let (ma, mb) = (
        a.as_object().unwrap_or(&empty),
        b.as_object().unwrap_or(&empty),
    );
    let mut keys: Vec<&String> = ma.keys().chain(mb.keys()).collect();
    keys.sort();
    keys.dedup();
    let diff: Vec<String> = keys
        .into_iter()
        .filter(|k| ma.get(*k) != mb.get(*k))
        .map(|k| {
            let show = |v: Option<&Value>| {
                let t = v.map_or("(absent)".to_string(), Value::to_string);
                if t.len() > 80 {
                    format!("{}...", &t[..t.floor_char_boundary(77)])
                } else {
                    t
                }
            };
            format!(
                "{k}: {} in the log, {} now",
                show(ma.get(k)),
                show(mb.get(k))
            )
        })
        .collect();
    Err(JobError::Input(format!(
        "{}: --resume refused: the log was recorded with another run configuration ({}); resume \
         with the same flags, or write to another --out",
        log.display(),
        if diff.is_empty() {
            "its run spec differs".to_string()
        } else {
            diff.join("; ")
        }
    )))
}

/// Where `--resume` keeps the log it continues from.
pub fn interrupted_path(log: &Path) -> PathBuf {
    log.with_extension("mcap.interrupted")
}

/// A name next to `log` that no file has yet (`episodes.mcap.partial`, `.partial.2`, ...).
fn unused_partial_path(log: &Path) -> PathBuf {
    let first = log.with_extension("mcap.partial");
    if !first.exists() {
        return first;
    }
    (2..)
        .map(|i| log.with_extension(format!("mcap.partial.{i}")))
        .find(|p| !p.exists())
        .expect("some name is free")
}

/// Run a job, resuming from its interrupted log when `resume` is set: the log is moved to
/// `episodes.mcap.interrupted`, its finished episodes are carried into the new log and into
/// the results, and only the others run. The results equal those of an uninterrupted run.
///
/// The interrupted log is never overwritten by a log with fewer finished episodes: when a
/// previous `--resume` was itself killed (both `episodes.mcap` and `episodes.mcap.interrupted`
/// exist), the new `episodes.mcap` replaces the interrupted one only if it holds every episode
/// the interrupted one finished; otherwise it is kept as `episodes.mcap.partial[.N]` and the run
/// resumes from the interrupted log again. A log recorded with another run spec (seed, stage,
/// planner, ...; see [`check_resume_spec`]) is refused before any file is moved.
pub fn run_resumable(
    lib: &Library,
    cfg: &RunConfig,
    resume: bool,
    mut on_done: impl FnMut(&EpisodeResult),
) -> Result<Vec<EpisodeResult>, JobError> {
    let Some(path) = cfg.record.clone().filter(|_| resume) else {
        return Ok(runner::run(lib, cfg, on_done)?);
    };
    let old = interrupted_path(&path);
    // What each log finished (None: no such file; a log cut inside its header has nothing
    // finished and no spec), and the spec checks, before anything moves.
    let finished = |p: &Path| -> Result<Option<std::collections::BTreeSet<u64>>, JobError> {
        if !p.exists() {
            return Ok(None);
        }
        Ok(Some(match dynaplan_record::finished_episodes(p) {
            Ok((log, done)) => {
                check_resume_spec(&log.meta, &cfg.record_meta, p)?;
                done
            }
            Err(_) => Default::default(),
        }))
    };
    let (now, before) = (finished(&path)?, finished(&old)?);
    match (now, before) {
        (None, None) => return Ok(runner::run(lib, cfg, on_done)?),
        (Some(_), None) => std::fs::rename(&path, &old).map_err(io(&path))?,
        (Some(new), Some(prev)) => {
            if new.is_superset(&prev) {
                // The newer log holds every episode the interrupted one has: it may replace it.
                std::fs::rename(&path, &old).map_err(io(&path))?;
            } else {
                // A resume killed during its copy-over: keep both, continue from the old one.
                let keep = unused_partial_path(&path);
                std::fs::rename(&path, &keep).map_err(io(&path))?;
                eprintln!(
                    "resume: {} holds fewer finished episodes than {} (a resume was interrupted); \
                     kept it as {} and resuming from {}",
                    path.display(),
                    old.display(),
                    keep.display(),
                    old.display()
                );
            }
        }
        (None, Some(_)) => {}
    }
    let (carry, carried) = match dynaplan_record::CarryOver::finished_in(&old) {
        Ok((c, _)) => {
            // Read again with the images (the SFT export needs them).
            let log = dynaplan_record::read_log_with(
                &old,
                &dynaplan_record::ReadOptions {
                    tolerant: true,
                    images: true,
                },
            )
            .map_err(|e| JobError::Input(e.to_string()))?;
            let r: Vec<EpisodeResult> = logged_results(&log)
                .into_iter()
                .filter(|r| c.episodes.contains(&r.episode))
                .collect();
            (Some(c), r)
        }
        // Cut inside its header: nothing finished.
        Err(_) => (None, vec![]),
    };
    let done: std::collections::BTreeSet<u64> = carried.iter().map(|r| r.episode).collect();
    let order: Vec<u64> = cfg
        .only
        .clone()
        .unwrap_or_else(|| (0..cfg.episodes as u64).collect());
    let rest: Vec<u64> = order
        .iter()
        .copied()
        .filter(|e| !done.contains(e))
        .collect();
    let mut carried_cfg_errors = vec![];
    for r in &carried {
        if !order.contains(&r.episode) {
            carried_cfg_errors.push(r.episode);
        }
    }
    if !carried_cfg_errors.is_empty() {
        return Err(JobError::Input(format!(
            "{}: episodes {:?} of the interrupted log are not part of this run (different flags?)",
            old.display(),
            carried_cfg_errors
        )));
    }
    let cfg = RunConfig {
        only: Some(rest),
        carry: carry.filter(|c| !c.episodes.is_empty()),
        ..cfg.clone()
    };
    let fresh = runner::run(lib, &cfg, &mut on_done)?;
    let mut all: Vec<EpisodeResult> = carried.into_iter().chain(fresh).collect();
    let pos: std::collections::HashMap<u64, usize> =
        order.iter().enumerate().map(|(i, &e)| (e, i)).collect();
    all.sort_by_key(|r| pos[&r.episode]);
    Ok(all)
}

/// Rebuild a run's output files from its log alone: trajectories.jsonl and summary.json, plus
/// sft/ for synthesis logs and metrics.json / report.md / report.html for eval logs.
///
/// `reasoning` overrides where the SFT targets carry their reasoning (default: as recorded).
pub fn export(
    path: &Path,
    out: &Path,
    reasoning: Option<crate::sft::ReasoningMode>,
) -> Result<String, JobError> {
    let log = read_any_log(path)?;
    let spec = spec_of(&log, path)?;
    let cfg = spec.config();
    let results = logged_results(&log);
    match (spec.command.as_str(), spec.stage) {
        (_, Some(stage)) => {
            let format = sft_format(&cfg, reasoning.unwrap_or(spec.reasoning));
            write_synthesis(out, &results, stage, &format)?;
        }
        ("eval", None) | ("demo", None) => {
            write_eval(
                out,
                &results,
                &cfg,
                &dynaplan_metrics::MetricsConfig::default(),
            )?;
        }
        _ => {
            std::fs::create_dir_all(out).map_err(io(out))?;
            let p = out.join("trajectories.jsonl");
            std::fs::write(&p, runner::trajectories_jsonl(&results)).map_err(io(&p))?;
            let p = out.join("summary.json");
            let s = runner::summary_json(&results, &cfg);
            std::fs::write(&p, serde_json::to_string_pretty(&s).expect("json") + "\n")
                .map_err(io(&p))?;
        }
    }
    Ok(format!(
        "{} episodes{}",
        results.len(),
        if log.truncated {
            " (the log was cut; complete chunks only)"
        } else {
            ""
        }
    ))
}

/// What each command writes into its output folder (`--out`): file and folder names, a
/// trailing `*` matching a prefix. `--force` removes these (and nothing else) before writing.
pub mod outputs {
    pub const RUN: &[&str] = &[
        "trajectories.jsonl",
        "summary.json",
        "episodes.mcap",
        "steps",
    ];
    pub const SYNTHESIZE: &[&str] = &[
        "trajectories.jsonl",
        "summary.json",
        "sft",
        "episodes.mcap",
        "episodes.mcap.interrupted",
        "episodes.mcap.partial*",
    ];
    pub const EVAL: &[&str] = &[
        "trajectories.jsonl",
        "summary.json",
        "metrics.json",
        "report.md",
        "report.html",
        "episodes.mcap",
        "episodes.mcap.interrupted",
        "episodes.mcap.partial*",
    ];
    /// `export` and `merge`: the files of a synthesis or an eval folder, without the log.
    pub const EXPORT: &[&str] = &[
        "trajectories.jsonl",
        "summary.json",
        "sft",
        "metrics.json",
        "report.md",
        "report.html",
    ];
    pub const REPLAY: &[&str] = &["trajectories.jsonl"];
    pub const DEMO: &[&str] = &[
        "stage1",
        "stage2",
        "eval_belief",
        "eval_belief_no_episodic",
        "comparison.md",
    ];
    pub const EXPERIMENT: &[&str] = &["models", "synth_*", "eval_*", "report.md"];
}

fn owned_by(name: &str, owned: &[&str]) -> bool {
    owned.iter().any(|o| match o.strip_suffix('*') {
        Some(prefix) => name.starts_with(prefix),
        None => name == *o,
    })
}

/// Make `dir` ready for a command's outputs. A missing or empty folder is created / used; with
/// `resume`, the folder is continued as it is. A non-empty folder is refused (an old results
/// folder would keep stale files, such as `sft/images` of a larger run) unless `force`: then
/// the entries the command writes (`owned`, see [`outputs`]) are removed first and every other
/// entry is left alone.
pub fn prepare_out(dir: &Path, owned: &[&str], force: bool, resume: bool) -> Result<(), JobError> {
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    if resume {
        return Ok(());
    }
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .map_err(io(dir))?
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    if names.is_empty() {
        return Ok(());
    }
    names.sort();
    if !force {
        let shown: Vec<&str> = names.iter().take(5).map(String::as_str).collect();
        return Err(JobError::Input(format!(
            "{} is not empty ({}{}): refusing to write over an old results folder (its stale \
             files would stay); choose another --out, or pass --force to delete this command's \
             outputs there ({}) first",
            dir.display(),
            shown.join(", "),
            if names.len() > shown.len() {
                ", ..."
            } else {
                ""
            },
            owned.join(", ")
        )));
    }
    for n in names.iter().filter(|n| owned_by(n, owned)) {
        let p = dir.join(n);
        let r = if p.is_dir() && !p.is_symlink() {
            std::fs::remove_dir_all(&p)
        } else {
            std::fs::remove_file(&p)
        };
        r.map_err(io(&p))?;
    }
    Ok(())
}

#[cfg(test)]
mod out_tests {
    use super::*;

    #[test]
    fn owned_names_match_exactly_or_by_prefix() {
        assert!(owned_by("sft", outputs::SYNTHESIZE));
        assert!(owned_by("episodes.mcap.partial.2", outputs::SYNTHESIZE));
        assert!(!owned_by("sft2", outputs::SYNTHESIZE));
        assert!(owned_by("eval_test_base", outputs::EXPERIMENT));
        assert!(!owned_by("notes.txt", outputs::EVAL));
    }

    #[test]
    fn resume_specs_compare_without_operational_keys() {
        let a = json!({"seed": 1, "planner": {"OpenAi": {"model": "m", "timeout": {"secs": 60}}}});
        let b = json!({"seed": 1, "planner": {"OpenAi": {"model": "m", "timeout": {"secs": 5}}}});
        check_resume_spec(&a, &b, Path::new("x.mcap")).unwrap();
        let c = json!({"seed": 2, "planner": {"OpenAi": {"model": "m", "timeout": {"secs": 5}}}});
        let e = check_resume_spec(&a, &c, Path::new("x.mcap"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("seed: 1 in the log, 2 now"), "{e}");
        assert!(!e.contains("planner"), "{e}");
        check_resume_spec(&Value::Null, &c, Path::new("x.mcap")).unwrap();
    }
}
