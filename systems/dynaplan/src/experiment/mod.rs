//! `dynaplan experiment staged-sft`: the paper's matched staged-SFT experiment with
//! DynaPlanner-small, offline (paper appendix "Matched Component Ablation", issue #24 item 6).
//!
//! 1. Stage-1 synthesis on the train split: noisy `belief` proposals reviewed by the built-in
//!    DynaGuard, no perturbation; train stage 1 from fresh weights. The untrained initial
//!    weights (same seed, same vocabulary) are the base model.
//! 2. Three stage-2 syntheses on the same train episodes (same seed), all with the stage-1
//!    model as planner: (a) nominal: guard, no perturbation; (b) DynaPerturb without the guard;
//!    (c) full recovery supervision: DynaPerturb and the guard.
//! 3. Matched data volume: every variant's SFT samples are subsampled (seeded, [`data`]) to the
//!    smallest variant's count; all three train from the stage-1 checkpoint with the same
//!    epochs (same optimizer steps). The learning curve trains (c) on 1/4 and 1/2 of that.
//! 4. Evaluation with DynaPerturb on val and test, `eval_repeats` episodes per combination, every
//!    model on the same episodes: base, `belief`, stage 1, (a), (b), (c); the curve's models;
//!    the memory ablation of (c) on test (without episodic memory, semantic map, scene graph,
//!    both semantic channels).
//! 5. `report.md` / `report.json` ([`report`], [`markdown`]): matched ablation, regimes, paired
//!    differences, Recovery/RIAR by failure kind, learning curve, memory, horizon, guard
//!    interventions. Wall times go to `timing.json` only, so the same seed gives the same
//!    report bytes.

pub mod data;
pub mod eval;
pub mod markdown;
pub mod report;

use crate::jobs::{self, JobError, Selection};
use crate::runner::{self, GuardKind, PlannerKind, RunConfig};
use dynaplan_core::assets::Library;
use dynaplan_core::trajectory::Trajectory;
use dynaplan_metrics::MetricsConfig;
use eval::Evaluator;
use report::*;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Options of the experiment.
#[derive(Clone, Debug)]
pub struct StagedSftOptions {
    pub seed: u64,
    /// Training epochs of every stage (stage 1, each stage-2 variant, the learning curve).
    pub epochs: usize,
    /// Episodes per synthesis run (None: one per train combination).
    pub episodes: Option<usize>,
    /// Evaluation episodes per val/test combination (different seeds).
    pub eval_repeats: usize,
    /// Evaluate at most this many combinations per split, evenly spread (None: all).
    pub eval_combos: Option<usize>,
    pub bootstrap: usize,
    /// Worker threads of the runs (the results do not depend on it).
    pub threads: usize,
    /// Rate of random actions of the stage-1 proposer.
    pub stage1_noise: f32,
}

impl Default for StagedSftOptions {
    fn default() -> Self {
        Self {
            seed: 0,
            epochs: 20,
            episodes: None,
            eval_repeats: 3,
            eval_combos: None,
            bootstrap: 2000,
            threads: 2,
            stage1_noise: 0.3,
        }
    }
}

impl StagedSftOptions {
    /// The smallest sizes that still run every phase (tests, smoke runs): 6 episodes per
    /// synthesis, 2 combinations per evaluation split once, 3 epochs, 50 resamples.
    pub fn quick() -> Self {
        Self {
            epochs: 3,
            episodes: Some(6),
            eval_repeats: 1,
            eval_combos: Some(2),
            bootstrap: 50,
            ..Default::default()
        }
    }
}

/// What the experiment wrote.
pub struct StagedSftOutput {
    /// `report.md`.
    pub table: String,
    pub report: Report,
    pub seconds: f64,
    /// Wall time of each phase, seconds (also in `timing.json`).
    pub phases: Vec<(String, f64)>,
}

/// The rows of the matched ablation, in table order.
pub const MODELS: [ModelSpec; 6] = [
    ModelSpec {
        key: "base",
        label: "Base (untrained weights)",
        supervision: None,
    },
    ModelSpec {
        key: "belief",
        label: "belief planner (reference)",
        supervision: None,
    },
    ModelSpec {
        key: "stage1",
        label: "SFT-stage1",
        supervision: None,
    },
    ModelSpec {
        key: "nominal",
        label: "Stage 2: matched nominal SFT",
        supervision: Some((false, true)),
    },
    ModelSpec {
        key: "perturbed_noguard",
        label: "Stage 2: perturbed SFT w/o DynaGuard",
        supervision: Some((true, false)),
    },
    ModelSpec {
        key: "full",
        label: "Stage 2: full recovery supervision",
        supervision: Some((true, true)),
    },
];

/// The paired differences: (name, model, baseline).
const PAIRS: [(&str, &str, &str); 5] = [
    ("full − nominal", "full", "nominal"),
    ("full − perturbed w/o guard", "full", "perturbed_noguard"),
    (
        "perturbed w/o guard − nominal",
        "perturbed_noguard",
        "nominal",
    ),
    ("stage 2 (full) − stage 1", "full", "stage1"),
    ("stage 1 − base", "stage1", "base"),
];

/// The stage-2 syntheses: (key, label, DynaPerturb, DynaGuard).
const STAGE2: [(&str, &str, bool, bool); 3] = [
    ("nominal", "stage 2 nominal", false, true),
    (
        "perturbed_noguard",
        "stage 2 perturbed w/o guard",
        true,
        false,
    ),
    ("full", "stage 2 full", true, true),
];

pub(crate) fn io_err(p: &Path, e: std::io::Error) -> JobError {
    JobError::Io {
        path: p.display().to_string(),
        message: e.to_string(),
    }
}

fn write(p: &Path, text: &str) -> Result<(), JobError> {
    std::fs::write(p, text).map_err(|e| io_err(p, e))
}

/// Wall time per phase.
struct Timer {
    t0: Instant,
    tp: Instant,
    phases: Vec<(String, f64)>,
}

impl Timer {
    fn new() -> Self {
        Self {
            t0: Instant::now(),
            tp: Instant::now(),
            phases: vec![],
        }
    }
    fn phase(&mut self, name: &str) {
        self.phases
            .push((name.into(), self.tp.elapsed().as_secs_f64()));
        self.tp = Instant::now();
    }
}

/// A finished synthesis run.
struct Synth {
    dir: PathBuf,
    trajs: Vec<Trajectory>,
    summary: Value,
    lines: Vec<String>,
}

/// What the phases share.
struct Ctx<'a> {
    lib: &'a Library,
    out: &'a Path,
    opts: &'a StagedSftOptions,
    train: Selection,
    episodes: usize,
}

impl Ctx<'_> {
    fn synth(
        &self,
        name: &str,
        planner: PlannerKind,
        perturb: bool,
        guard: Option<GuardKind>,
        stage: u8,
    ) -> Result<Synth, JobError> {
        let dir = self.out.join(format!("synth_{name}"));
        std::fs::create_dir_all(&dir).map_err(|e| io_err(&dir, e))?;
        let base = RunConfig {
            planner,
            threads: self.opts.threads,
            seed: self.opts.seed + stage as u64,
            labels: Some(self.train.labels.clone()),
            combos: Some(self.train.combos.clone()),
            episodes: self.episodes,
            perturb: perturb.then(dynaplan_perturb::PerturbConfig::default),
            variation: jobs::SYNTHESIS_VARIATION,
            record: Some(dir.join("episodes.mcap")),
            ..Default::default()
        };
        let mut cfg = jobs::synthesis_config(base, stage, GuardKind::Builtin);
        cfg.guard = guard;
        cfg.record_meta =
            serde_json::to_value(runner::RunSpec::of(&cfg, "synthesize", None)).expect("json");
        let (results, summary) = jobs::synthesize(self.lib, &cfg, &dir, |_| {})?;
        let lines = data::sample_lines(&dir)?;
        Ok(Synth {
            dir,
            trajs: results.into_iter().map(|r| r.traj).collect(),
            summary,
            lines,
        })
    }

    fn train(
        &self,
        name: &str,
        data: &Path,
        init: Option<&Path>,
        epochs: usize,
    ) -> Result<PathBuf, JobError> {
        let dir = self.out.join("models").join(name);
        let o = dynaplan_learn::TrainOptions {
            data: vec![data.to_path_buf()],
            out: dir.clone(),
            init: init.map(Path::to_path_buf),
            seed: self.opts.seed,
            epochs,
            name: Some(format!("dynaplanner-small-{name}")),
            ..Default::default()
        };
        dynaplan_learn::train(&o, |_, _| {}).map_err(|e| JobError::Input(e.to_string()))?;
        Ok(dir)
    }

    /// Train a stage-2 model from stage 1 on `n` samples of `lines` (written under
    /// `DIR/stage2_data`). With no sample it is a copy of stage 1 (0 epochs on stage-1 data).
    fn train_stage2(
        &self,
        name: &str,
        lines: &[String],
        n: usize,
        s1: (&Path, &Path),
    ) -> Result<PathBuf, JobError> {
        if n == 0 {
            return self.train(name, s1.1, Some(s1.0), 0);
        }
        let p = self.out.join("stage2_data").join(format!("{name}.jsonl"));
        let data = data::write_subsample(lines, n, self.opts.seed, &p)?;
        self.train(name, &data, Some(s1.0), self.opts.epochs)
    }
}

fn count(v: &Value) -> usize {
    match v {
        Value::Object(m) => m.values().filter_map(Value::as_u64).sum::<u64>() as usize,
        other => other.as_u64().unwrap_or(0) as usize,
    }
}

fn data_row(
    (key, label, perturb, guard): (&str, &str, bool, bool),
    planner: &str,
    s: &Synth,
    used: usize,
) -> DataRow {
    DataRow {
        key: key.into(),
        label: label.into(),
        planner: planner.into(),
        perturb,
        guard,
        episodes: s.trajs.len(),
        kept: count(&s.summary["kept"]),
        samples: s.lines.len(),
        used,
        perturbations: count(&s.summary["perturbations"]),
        kept_recovery_steps: count(&s.summary["kept_recovery_steps"]),
    }
}

/// The learning-curve sizes of `n` samples: 1/4 and 1/2 (at least one sample when n > 0).
fn curve_sizes(n: usize) -> [(&'static str, &'static str, usize); 2] {
    let part = |d: usize| if n == 0 { 0 } else { (n / d).max(1) };
    [
        ("full_quarter", "1/4", part(4)),
        ("full_half", "1/2", part(2)),
    ]
}

/// The learning curve's models: (key, fraction, samples, checkpoint).
type Curve = Vec<(&'static str, &'static str, usize, PathBuf)>;

/// Checkpoints by key.
type Models = Vec<(&'static str, PathBuf)>;

/// Stage-2 syntheses and training: the three variants on `matched` samples each, the curve.
fn stage2(
    ctx: &Ctx,
    s1: &Synth,
    m_s1: &Path,
    progress: &mut dyn FnMut(&str),
    timer: &mut Timer,
) -> Result<(Vec<Synth>, usize, Models, Curve), JobError> {
    let planner = PlannerKind::Model {
        dir: m_s1.to_path_buf(),
    };
    let mut s2 = vec![];
    for (key, label, perturb, guard) in STAGE2 {
        progress(&format!("{label} synthesis (stage-1 model as planner)"));
        let g = guard.then_some(GuardKind::Builtin);
        s2.push(ctx.synth(key, planner.clone(), perturb, g, 2)?);
    }
    timer.phase("stage-2 syntheses");
    let matched = s2.iter().map(|s| s.lines.len()).min().unwrap_or(0);
    progress(&format!(
        "training the stage-2 variants from stage 1 on {matched} samples each"
    ));
    let s1_paths = (m_s1, s1.dir.as_path());
    let mut models = vec![];
    for (v, s) in STAGE2.iter().zip(&s2) {
        models.push((v.0, ctx.train_stage2(v.0, &s.lines, matched, s1_paths)?));
    }
    let mut curve = vec![];
    for (key, fraction, n) in curve_sizes(matched) {
        let m = ctx.train_stage2(key, &s2[2].lines, n, s1_paths)?;
        curve.push((key, fraction, n, m));
    }
    timer.phase("stage-2 training (3 variants, learning curve)");
    Ok((s2, matched, models, curve))
}

/// Every evaluation: the matched rows and the curve on val and test, the memory ablation of
/// the full model on test.
fn evaluate(
    ev: &Evaluator,
    models: &[(&str, PathBuf)],
    curve: &Curve,
    progress: &mut dyn FnMut(&str),
) -> Result<Runs, JobError> {
    let mut runs = Runs::default();
    let all_memory = eval::memory(true, true, true);
    let model = |dir: &Path| PlannerKind::Model {
        dir: dir.to_path_buf(),
    };
    for split in eval::SPLITS {
        for m in &MODELS {
            progress(&format!("evaluating {} on {split}", m.key));
            let planner = match models.iter().find(|(k, _)| *k == m.key) {
                Some((_, dir)) => model(dir),
                None => PlannerKind::Belief { noise: 0.0 },
            };
            let r = ev.run(m.key, m.label, planner, all_memory.clone(), split)?;
            runs.insert(split, m.key, r);
        }
        for (key, fraction, _, dir) in curve {
            progress(&format!("evaluating the {fraction} curve model on {split}"));
            let r = ev.run(key, fraction, model(dir), all_memory.clone(), split)?;
            runs.insert(split, key, r);
        }
    }
    let full = &models
        .iter()
        .find(|(k, _)| *k == "full")
        .expect("the full model")
        .1;
    for (key, label, map, graph, epis) in eval::MEMORY_VARIANTS {
        progress(&format!("evaluating the full model {label} on test"));
        let name = format!("full_{key}");
        let mem = eval::memory(map, graph, epis);
        runs.insert(
            "test",
            &name,
            ev.run(&name, label, model(full), mem, "test")?,
        );
    }
    Ok(runs)
}

/// Run the experiment into `out`; `progress` is told each phase.
pub fn staged_sft(
    lib: &Library,
    out: &Path,
    opts: &StagedSftOptions,
    mut progress: impl FnMut(&str),
) -> Result<StagedSftOutput, JobError> {
    let mut timer = Timer::new();
    std::fs::create_dir_all(out).map_err(|e| io_err(out, e))?;
    let train = jobs::select(lib, None, "train")?;
    let episodes = opts.episodes.unwrap_or(train.combos.len());
    let ctx = Ctx {
        lib,
        out,
        opts,
        train,
        episodes,
    };
    progress("stage-1 synthesis (belief proposals, built-in guard, no perturbation)");
    let belief_noisy = PlannerKind::Belief {
        noise: opts.stage1_noise,
    };
    let s1 = ctx.synth("stage1", belief_noisy, false, Some(GuardKind::Builtin), 1)?;
    timer.phase("stage-1 synthesis");
    progress("training stage 1 (fresh weights) and the base model (0 epochs)");
    let m_s1 = ctx.train("stage1", &s1.dir, None, opts.epochs)?;
    let m_base = ctx.train("base", &s1.dir, None, 0)?;
    timer.phase("stage-1 training");
    let (s2, matched, variants, curve) = stage2(&ctx, &s1, &m_s1, &mut progress, &mut timer)?;
    let mut models = vec![("base", m_base), ("stage1", m_s1)];
    models.extend(variants);

    let mcfg = MetricsConfig {
        bootstrap: opts.bootstrap,
        seed: opts.seed,
        ..Default::default()
    };
    let ev = Evaluator::new(lib, out, opts, &mcfg)?;
    let runs = evaluate(&ev, &models, &curve, &mut progress)?;
    timer.phase("evaluation");

    progress("computing the report");
    let settings = Settings {
        seed: opts.seed,
        epochs: opts.epochs,
        episodes_per_synthesis: episodes,
        eval_repeats: opts.eval_repeats.max(1),
        eval_combos: opts.eval_combos,
        val_episodes: ev.episodes("val"),
        test_episodes: ev.episodes("test"),
        bootstrap: opts.bootstrap,
        recovery_window: mcfg.window,
        stage1_noise: opts.stage1_noise,
        matched_samples: matched,
    };
    let noisy = format!("belief (noise {})", opts.stage1_noise);
    let s1_row = ("stage1", "stage 1", false, true);
    let mut data = vec![data_row(s1_row, &noisy, &s1, s1.lines.len())];
    for (v, s) in STAGE2.iter().zip(&s2) {
        data.push(data_row(*v, "stage-1 model", s, matched));
    }
    let mut notes = vec![];
    if matched == 0 {
        notes.push(
            "a stage-2 variant kept no SFT sample: every stage-2 model is the stage-1 model \
             (raise --episodes)"
                .to_string(),
        );
    }
    let report = build_report(settings, data, &runs, &curve, &s1, &s2, notes, &mcfg)?;
    let md = markdown::render(&report);
    write(&out.join("report.md"), &md)?;
    let json = serde_json::to_string_pretty(&report).expect("json") + "\n";
    write(&out.join("report.json"), &json)?;
    timer.phase("report");
    let seconds = write_timing(out, opts, &timer)?;
    Ok(StagedSftOutput {
        table: md,
        report,
        seconds,
        phases: timer.phases,
    })
}

/// `timing.json`: the thread count and the wall time of each phase; returns the total.
fn write_timing(out: &Path, opts: &StagedSftOptions, timer: &Timer) -> Result<f64, JobError> {
    let total = timer.t0.elapsed().as_secs_f64();
    let phases: Vec<Value> = timer
        .phases
        .iter()
        .map(|(p, s)| json!({"phase": p, "seconds": s}))
        .collect();
    let timing = json!({
        "threads": opts.threads,
        "phases": phases,
        "total_seconds": total,
    });
    let text = serde_json::to_string_pretty(&timing).expect("json") + "\n";
    write(&out.join("timing.json"), &text)?;
    Ok(total)
}

/// The report from the runs and the synthesis trajectories.
#[allow(clippy::too_many_arguments)]
fn build_report(
    settings: Settings,
    data: Vec<DataRow>,
    runs: &Runs,
    curve: &[(&str, &str, usize, PathBuf)],
    s1: &Synth,
    s2: &[Synth],
    notes: Vec<String>,
    mcfg: &MetricsConfig,
) -> Result<Report, JobError> {
    let mut learning_curve = vec![];
    for (key, fraction, n, _) in curve {
        learning_curve.push(CurveRow {
            fraction: fraction.to_string(),
            samples: *n,
            val: overall(runs.get("val", key)?, mcfg),
            test: overall(runs.get("test", key)?, mcfg),
        });
    }
    learning_curve.push(CurveRow {
        fraction: "all".into(),
        samples: settings.matched_samples,
        val: overall(runs.get("val", "full")?, mcfg),
        test: overall(runs.get("test", "full")?, mcfg),
    });
    let full = runs.get("test", "full")?;
    let mut memory = vec![MemoryRow {
        key: "full".into(),
        label: "Full model (all memory)".into(),
        semantic_map: true,
        scene_graph: true,
        episodic: true,
        test: overall(full, mcfg),
        sr_vs_full: None,
    }];
    for (key, label, map, graph, epis) in eval::MEMORY_VARIANTS {
        let r = runs.get("test", &format!("full_{key}"))?;
        memory.push(MemoryRow {
            key: key.into(),
            label: label.into(),
            semantic_map: map,
            scene_graph: graph,
            episodic: epis,
            test: overall(r, mcfg),
            sr_vs_full: Some(sr_diff(full, r, mcfg)?),
        });
    }
    let guard = vec![
        guard_row("stage1", "Stage 1", &s1.trajs),
        guard_row("nominal", "Stage 2 nominal", &s2[0].trajs),
        guard_row("full", "Stage 2 full", &s2[2].trajs),
    ];
    Ok(Report {
        settings,
        data,
        models: model_rows(&MODELS, runs, mcfg)?,
        regimes: regime_rows(&MODELS, runs, mcfg)?,
        paired: paired_rows(&PAIRS, runs, mcfg)?,
        failure_kinds: failure_kind_rows(&MODELS, runs, mcfg)?,
        learning_curve,
        memory,
        horizon: horizon_rows(&MODELS, runs, mcfg)?,
        guard,
        notes,
    })
}
