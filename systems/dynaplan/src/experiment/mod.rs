//! `dynaplan experiment staged-sft`: the paper's staged SFT with DynaPlanner-small, offline.
//!
//! 1. Stage-1 synthesis on the train split: noisy `belief` proposals reviewed by the built-in
//!    DynaGuard, no perturbation.
//! 2. Train the stage-1 model on it (fresh weights).
//! 3. Stage-2 synthesis on the train split with the stage-1 model as planner, the built-in guard
//!    and DynaPerturb (successful trajectories kept), and the ablation without the guard.
//! 4. Train stage 2 (and the ablation) from the stage-1 weights on the stage-2 samples.
//! 5. Evaluate base (the untrained initial weights), stage 1, stage 2 and the ablation on the
//!    val and test splits with DynaPerturb on, all on the same episodes and perturbations.
//! 6. Paired comparisons with bootstrap 95% intervals (overall, per regime, per horizon group)
//!    and a table in the paper's layout: `DIR/report.md`.

use crate::jobs::{self, JobError};
use crate::runner::{self, GuardKind, PlannerKind, RunConfig};
use dynaplan_core::assets::Library;
use dynaplan_core::trajectory::{Trajectory, horizon_group};
use dynaplan_metrics::{Metric, MetricsConfig, Run};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Options of the experiment.
#[derive(Clone, Debug)]
pub struct StagedSftOptions {
    pub seed: u64,
    pub epochs: usize,
    /// Episodes per synthesis stage (None: one per train combination).
    pub episodes: Option<usize>,
    /// Evaluation episodes per val/test combination.
    pub eval_repeats: usize,
    pub bootstrap: usize,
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
            eval_repeats: 1,
            bootstrap: 2000,
            threads: 2,
            stage1_noise: 0.3,
        }
    }
}

/// What the experiment wrote.
pub struct StagedSftOutput {
    /// The paper-layout table and the paired comparisons (Markdown, also in report.md).
    pub table: String,
    pub seconds: f64,
    /// Wall time of each phase, seconds.
    pub phases: Vec<(String, f64)>,
}

/// A named subset of trajectories (a regime, a horizon group).
type TrajectoryFilter = Box<dyn Fn(&Trajectory) -> bool>;

fn mkdir(p: &Path) -> Result<(), JobError> {
    std::fs::create_dir_all(p).map_err(|e| JobError::Io {
        path: p.display().to_string(),
        message: e.to_string(),
    })
}

fn learn_err(e: dynaplan_learn::LearnError) -> JobError {
    JobError::Input(e.to_string())
}

/// The models of the table, in row order: (folder name, label).
const MODELS: [(&str, &str); 4] = [
    ("base", "base (untrained weights)"),
    ("stage1", "SFT-stage1"),
    ("stage2", "SFT-stage2 (DynaPlanner-small)"),
    ("stage2_noguard", "SFT-stage2 w/o DynaGuard"),
];

/// Run the experiment into `out`; `progress` is told each phase.
pub fn staged_sft(
    lib: &Library,
    out: &Path,
    opts: &StagedSftOptions,
    mut progress: impl FnMut(&str),
) -> Result<StagedSftOutput, JobError> {
    let t0 = std::time::Instant::now();
    let mut phases: Vec<(String, f64)> = vec![];
    let mut phase = |name: &str, t: &mut std::time::Instant| {
        phases.push((name.to_string(), t.elapsed().as_secs_f64()));
        *t = std::time::Instant::now();
    };
    let mut tp = std::time::Instant::now();
    mkdir(out)?;
    let perturb = dynaplan_perturb::PerturbConfig::default();
    let train = jobs::select(lib, None, "train")?;
    let models = out.join("models");
    let synth = |name: &str,
                 stage: u8,
                 planner: PlannerKind,
                 guard: Option<GuardKind>,
                 seed: u64|
     -> Result<PathBuf, JobError> {
        let dir = out.join(name);
        mkdir(&dir)?;
        let base = RunConfig {
            planner,
            threads: opts.threads,
            seed,
            labels: Some(train.labels.clone()),
            combos: Some(train.combos.clone()),
            episodes: opts.episodes.unwrap_or(train.combos.len()),
            perturb: Some(perturb.clone()),
            variation: jobs::SYNTHESIS_VARIATION,
            record: Some(dir.join("episodes.mcap")),
            ..Default::default()
        };
        let mut cfg = jobs::synthesis_config(base, stage, GuardKind::Builtin);
        cfg.guard = guard;
        cfg.record_meta =
            serde_json::to_value(runner::RunSpec::of(&cfg, "synthesize", None)).expect("json");
        jobs::synthesize(lib, &cfg, &dir, |_| {})?;
        Ok(dir)
    };
    let train_model = |name: &str,
                       data: &Path,
                       init: Option<PathBuf>,
                       epochs: usize|
     -> Result<PathBuf, JobError> {
        let dir = models.join(name);
        let o = dynaplan_learn::TrainOptions {
            data: vec![data.to_path_buf()],
            out: dir.clone(),
            init,
            seed: opts.seed,
            epochs,
            name: Some(format!("dynaplanner-small-{name}")),
            ..Default::default()
        };
        dynaplan_learn::train(&o, |_, _| {}).map_err(learn_err)?;
        Ok(dir)
    };

    progress("stage-1 synthesis (belief proposals, built-in guard, no perturbation)");
    let s1_data = synth(
        "synth_stage1",
        1,
        PlannerKind::Belief {
            noise: opts.stage1_noise,
        },
        Some(GuardKind::Builtin),
        opts.seed + 1,
    )?;
    phase("stage-1 synthesis", &mut tp);
    progress("training stage 1");
    let m_s1 = train_model("stage1", &s1_data, None, opts.epochs)?;
    // The base model: the same initial weights and vocabulary, never updated.
    let m_base = train_model("base", &s1_data, None, 0)?;
    phase("stage-1 training", &mut tp);
    progress("stage-2 synthesis (stage-1 model, built-in guard, DynaPerturb)");
    let stage1_planner = PlannerKind::Model { dir: m_s1.clone() };
    let s2_data = synth(
        "synth_stage2",
        2,
        stage1_planner.clone(),
        Some(GuardKind::Builtin),
        opts.seed + 2,
    )?;
    progress("stage-2 synthesis without the guard (ablation)");
    let s2n_data = synth(
        "synth_stage2_noguard",
        2,
        stage1_planner,
        None,
        opts.seed + 2,
    )?;
    phase("stage-2 synthesis (with and without guard)", &mut tp);
    progress("training stage 2 from stage 1");
    let m_s2 = train_model("stage2", &s2_data, Some(m_s1.clone()), opts.epochs)?;
    let m_s2n = train_model("stage2_noguard", &s2n_data, Some(m_s1.clone()), opts.epochs)?;
    phase("stage-2 training (with and without guard)", &mut tp);

    let dirs = [m_base, m_s1, m_s2, m_s2n];
    let mcfg = MetricsConfig {
        bootstrap: opts.bootstrap,
        seed: opts.seed,
        ..Default::default()
    };
    let mut runs: Vec<Vec<Run>> = vec![];
    for split in ["val", "test"] {
        let sel = jobs::select(lib, None, split)?;
        let mut split_runs = vec![];
        for ((name, label), model) in MODELS.iter().zip(&dirs) {
            progress(&format!("evaluating {name} on {split} (DynaPerturb on)"));
            let dir = out.join(format!("eval_{split}_{name}"));
            mkdir(&dir)?;
            let cfg = RunConfig {
                planner: PlannerKind::Model { dir: model.clone() },
                threads: opts.threads,
                seed: opts.seed + 7,
                labels: Some(sel.labels.clone()),
                combos: Some(sel.combos.clone()),
                episodes: sel.combos.len() * opts.eval_repeats.max(1),
                perturb: Some(perturb.clone()),
                record: Some(dir.join("episodes.mcap")),
                ..Default::default()
            };
            let cfg = cfg.with_spec("eval", None);
            let results = runner::run(lib, &cfg, |_| {})?;
            jobs::write_eval(&dir, &results, &cfg, &mcfg)?;
            split_runs.push(Run {
                label: label.to_string(),
                trajs: results.into_iter().map(|r| r.traj).collect(),
            });
        }
        runs.push(split_runs);
    }
    phase("evaluation (4 models x val, test)", &mut tp);
    let mut md = report(&runs[0], &runs[1], &mcfg)?;
    let total = t0.elapsed().as_secs_f64();
    let _ = writeln!(md, "\n## Wall time\n\n| phase | seconds |\n|---|---:|");
    for (p, s) in &phases {
        let _ = writeln!(md, "| {p} | {s:.0} |");
    }
    let _ = writeln!(md, "| total | {total:.0} |");
    let p = out.join("report.md");
    std::fs::write(&p, &md).map_err(|e| JobError::Io {
        path: p.display().to_string(),
        message: e.to_string(),
    })?;
    Ok(StagedSftOutput {
        table: md,
        seconds: total,
        phases,
    })
}

fn f3(v: Option<f64>) -> String {
    v.map_or("-".into(), |x| format!("{x:.3}"))
}

fn ci(v: Option<dynaplan_metrics::Ci>) -> String {
    v.map_or(String::new(), |c| format!(" [{:.2}, {:.2}]", c.lo, c.hi))
}

/// Runs restricted to the episodes a predicate keeps.
fn subset(runs: &[Run], keep: &dyn Fn(&Trajectory) -> bool) -> Vec<Run> {
    runs.iter()
        .map(|r| Run {
            label: r.label.clone(),
            trajs: r.trajs.iter().filter(|t| keep(t)).cloned().collect(),
        })
        .collect()
}

/// The report: the paper-layout table (SR on val and test, the rest on test, with 95% CIs),
/// and paired differences (stage 1 vs base, stage 2 vs stage 1, ablation vs stage 2) overall,
/// per regime and per horizon group on the test split.
pub fn report(val: &[Run], test: &[Run], mcfg: &MetricsConfig) -> Result<String, JobError> {
    let cmp_err = |e: dynaplan_metrics::CompareError| JobError::Input(e.to_string());
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Staged SFT of DynaPlanner-small (this project's tasks, DynaPerturb on)\n\n\
         A compact transformer policy (dynaplan_learn) trained on this project's synthesized data; \
         not Qwen3-VL-4B. Test episodes: {}, val episodes: {}. 95% bootstrap intervals in brackets.\n",
        test.first().map_or(0, |r| r.trajs.len()),
        val.first().map_or(0, |r| r.trajs.len()),
    );
    let _ = writeln!(
        md,
        "| Model | SR (Validation) ↑ | SR (Test) ↑ | Steps ↓ | Recovery ↑ | RIAR ↓ | SRS ↑ | ACS ↑ |\n|---|---|---|---|---|---|---|---|"
    );
    for (v, t) in val.iter().zip(test) {
        let mv = dynaplan_metrics::compute(&v.trajs, mcfg).overall;
        let mt = dynaplan_metrics::compute(&t.trajs, mcfg).overall;
        let _ = writeln!(
            md,
            "| {} | {:.3}{} | {:.3}{} | {}{} | {}{} | {}{} | {:.3}{} | {}{} |",
            t.label,
            mv.sr,
            ci(mv.ci95.sr),
            mt.sr,
            ci(mt.ci95.sr),
            f3(mt.steps),
            ci(mt.ci95.steps),
            f3(mt.recovery),
            ci(mt.ci95.recovery),
            f3(mt.riar),
            ci(mt.ci95.riar),
            mt.srs,
            ci(mt.ci95.srs),
            f3(mt.acs),
            ci(mt.ci95.acs),
        );
    }
    // Paired differences on the test split.
    let pairs: [(usize, usize); 3] = [(0, 1), (1, 2), (2, 3)];
    let mut groups: Vec<(String, TrajectoryFilter)> =
        vec![("all".into(), Box::new(|_: &Trajectory| true))];
    for r in ["IID", "CG-Scene", "CG-Task", "OOD"] {
        groups.push((
            format!("regime {r}"),
            Box::new(move |t: &Trajectory| t.regime.as_deref() == Some(r)),
        ));
    }
    for h in ["short", "medium", "long", "longer"] {
        groups.push((
            format!("horizon {h}"),
            Box::new(move |t: &Trajectory| horizon_group(t.horizon_length) == h),
        ));
    }
    let metrics = [
        Metric::Sr,
        Metric::Steps,
        Metric::Recovery,
        Metric::Riar,
        Metric::Srs,
        Metric::Acs,
    ];
    for (a, b) in pairs {
        let _ = writeln!(
            md,
            "\n## Paired on test: {} minus {}\n\n| group | episodes | SR | Steps | Recovery | RIAR | SRS | ACS | success wins/losses |\n|---|---:|---|---|---|---|---|---|---|",
            test[b].label, test[a].label
        );
        for (g, keep) in &groups {
            let s = subset(&[test[a].clone(), test[b].clone()], keep.as_ref());
            if s[0].trajs.is_empty() {
                continue;
            }
            let c = dynaplan_metrics::compare(&s, mcfg).map_err(cmp_err)?;
            let p = &c.paired[0];
            let mut row = format!("| {g} | {} |", c.episodes);
            for m in metrics {
                let pm = p.metrics.iter().find(|x| x.metric == m);
                let cell = match pm {
                    Some(pm) => match pm.diff {
                        Some(d) => format!(" {d:+.3}{} |", ci(pm.ci95)),
                        None => " - |".into(),
                    },
                    None => " - |".into(),
                };
                row.push_str(&cell);
            }
            let _ = writeln!(md, "{row} {}/{} |", p.success.wins, p.success.losses);
        }
    }
    Ok(md)
}
