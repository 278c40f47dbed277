//! The numbers of the experiment (`report.json`), computed from the evaluation runs and the
//! synthesis trajectories with the metrics crate. `markdown.rs` renders them as `report.md`.

use crate::jobs::JobError;
use dynaplan_core::trajectory::{Trajectory, horizon_group};
use dynaplan_metrics::{
    Ci, CoreMetrics, GuardStats, Metric, MetricsConfig, PairedMetric, RecoveryLatency, Run,
    WinLoss, compare, compute,
};
use serde::Serialize;
use std::collections::BTreeMap;

/// The sizes of the run (everything that decides the numbers besides the code).
#[derive(Clone, Debug, Serialize)]
pub struct Settings {
    pub seed: u64,
    pub epochs: usize,
    pub episodes_per_synthesis: usize,
    pub eval_repeats: usize,
    pub eval_combos: Option<usize>,
    pub val_episodes: usize,
    pub test_episodes: usize,
    pub bootstrap: usize,
    pub recovery_window: u32,
    pub stage1_noise: f32,
    /// SFT samples every stage-2 variant is trained on (the smallest variant's count).
    pub matched_samples: usize,
}

/// One synthesis run and how much of it was trained on.
#[derive(Clone, Debug, Serialize)]
pub struct DataRow {
    pub key: String,
    pub label: String,
    pub planner: String,
    pub perturb: bool,
    pub guard: bool,
    pub episodes: usize,
    pub kept: usize,
    pub samples: usize,
    /// Samples the model trained on (after matching).
    pub used: usize,
    pub perturbations: usize,
    pub kept_recovery_steps: usize,
}

/// A model of the matched ablation.
#[derive(Clone, Debug)]
pub struct ModelSpec {
    pub key: &'static str,
    pub label: &'static str,
    /// Stage-2 supervision: DynaPerturb, DynaGuard (None for the references).
    pub supervision: Option<(bool, bool)>,
}

#[derive(Clone, Debug, Serialize)]
pub struct ModelRow {
    pub key: String,
    pub label: String,
    pub dynaperturb: Option<bool>,
    pub dynaguard: Option<bool>,
    pub val: CoreMetrics,
    pub test: CoreMetrics,
}

#[derive(Clone, Debug, Serialize)]
pub struct RegimeRow {
    pub regime: String,
    pub model: String,
    pub label: String,
    pub metrics: CoreMetrics,
}

#[derive(Clone, Debug, Serialize)]
pub struct PairedRow {
    pub name: String,
    pub split: String,
    pub model: String,
    pub baseline: String,
    pub episodes: usize,
    pub metrics: Vec<PairedMetric>,
    pub success: WinLoss,
    pub recovery: WinLoss,
}

/// A value with its bootstrap interval.
#[derive(Clone, Debug, Serialize)]
pub struct Cell {
    pub value: Option<f64>,
    pub ci95: Option<Ci>,
}

impl Cell {
    pub fn of(m: &CoreMetrics, metric: Metric) -> Self {
        Self {
            value: m.get(metric),
            ci95: m.ci95.get(metric),
        }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct FailureKindRow {
    pub model: String,
    pub label: String,
    pub split: String,
    pub genuine_failures: u64,
    pub injected_failures: u64,
    pub recovery_genuine: Cell,
    pub recovery_injected: Cell,
    pub riar_genuine: Cell,
    pub riar_injected: Cell,
    /// Immediate retries of a failed call, after genuine and after injected failures.
    pub retries_genuine: u64,
    pub retries_injected: u64,
    pub retry_success_genuine: Cell,
    pub retry_success_injected: Cell,
    /// Perturbation events after which progress resumed (recovery latency defined).
    pub perturbations: u64,
    pub perturbations_resumed: u64,
}

#[derive(Clone, Debug, Serialize)]
pub struct CurveRow {
    pub fraction: String,
    pub samples: usize,
    pub val: CoreMetrics,
    pub test: CoreMetrics,
}

#[derive(Clone, Debug, Serialize)]
pub struct MemoryRow {
    pub key: String,
    pub label: String,
    pub semantic_map: bool,
    pub scene_graph: bool,
    pub episodic: bool,
    pub test: CoreMetrics,
    /// Paired SR difference against the full model with all memory (None for that row).
    pub sr_vs_full: Option<PairedMetric>,
}

#[derive(Clone, Debug, Serialize)]
pub struct HorizonRow {
    pub model: String,
    pub label: String,
    pub group: String,
    pub episodes: usize,
    pub sr: Cell,
    pub invalid_per_episode: f64,
    pub repeated_invalid_per_episode: f64,
    pub latency: RecoveryLatency,
}

#[derive(Clone, Debug, Serialize)]
pub struct GuardRow {
    pub key: String,
    pub label: String,
    pub episodes: usize,
    pub stats: GuardStats,
}

/// Everything `report.md` shows, and more (full metric blocks with counts and intervals).
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub settings: Settings,
    pub data: Vec<DataRow>,
    pub models: Vec<ModelRow>,
    pub regimes: Vec<RegimeRow>,
    pub paired: Vec<PairedRow>,
    pub failure_kinds: Vec<FailureKindRow>,
    pub learning_curve: Vec<CurveRow>,
    pub memory: Vec<MemoryRow>,
    pub horizon: Vec<HorizonRow>,
    pub guard: Vec<GuardRow>,
    pub notes: Vec<String>,
}

/// Evaluation runs by (split, key).
#[derive(Default)]
pub struct Runs(pub BTreeMap<(String, String), Run>);

impl Runs {
    pub fn insert(&mut self, split: &str, key: &str, run: Run) {
        self.0.insert((split.into(), key.into()), run);
    }

    pub fn get(&self, split: &str, key: &str) -> Result<&Run, JobError> {
        self.0
            .get(&(split.into(), key.into()))
            .ok_or_else(|| JobError::Input(format!("no evaluation of {key} on {split}")))
    }
}

fn cmp_err(e: dynaplan_metrics::CompareError) -> JobError {
    JobError::Input(e.to_string())
}

/// The overall block of a run.
pub fn overall(run: &Run, mcfg: &MetricsConfig) -> CoreMetrics {
    compute(&run.trajs, mcfg).overall
}

pub fn model_rows(
    models: &[ModelSpec],
    runs: &Runs,
    mcfg: &MetricsConfig,
) -> Result<Vec<ModelRow>, JobError> {
    models
        .iter()
        .map(|m| {
            Ok(ModelRow {
                key: m.key.into(),
                label: m.label.into(),
                dynaperturb: m.supervision.map(|s| s.0),
                dynaguard: m.supervision.map(|s| s.1),
                val: overall(runs.get("val", m.key)?, mcfg),
                test: overall(runs.get("test", m.key)?, mcfg),
            })
        })
        .collect()
}

/// The regimes of the held-out splits, in the paper's order.
pub const REGIMES: [&str; 4] = ["IID", "CG-Scene", "CG-Task", "OOD"];

/// Per regime, every model on val and test together (the paper's held-out pairs).
pub fn regime_rows(
    models: &[ModelSpec],
    runs: &Runs,
    mcfg: &MetricsConfig,
) -> Result<Vec<RegimeRow>, JobError> {
    let mut per_model = vec![];
    for m in models {
        let mut trajs: Vec<Trajectory> = runs.get("val", m.key)?.trajs.clone();
        trajs.extend(runs.get("test", m.key)?.trajs.iter().cloned());
        per_model.push((m, compute(&trajs, mcfg).per_regime));
    }
    let mut rows = vec![];
    for r in REGIMES {
        for (m, per) in &per_model {
            if let Some(b) = per.get(r) {
                rows.push(RegimeRow {
                    regime: r.into(),
                    model: m.key.into(),
                    label: m.label.into(),
                    metrics: b.clone(),
                });
            }
        }
    }
    Ok(rows)
}

/// Paired differences `model − baseline` on both splits: (name, model key, baseline key).
pub fn paired_rows(
    pairs: &[(&str, &str, &str)],
    runs: &Runs,
    mcfg: &MetricsConfig,
) -> Result<Vec<PairedRow>, JobError> {
    let mut rows = vec![];
    for split in super::eval::SPLITS {
        for (name, model, base) in pairs {
            let (b, m) = (runs.get(split, base)?, runs.get(split, model)?);
            let c = compare(&[b.clone(), m.clone()], mcfg).map_err(cmp_err)?;
            let p = c.paired.into_iter().next().expect("one paired run");
            rows.push(PairedRow {
                name: name.to_string(),
                split: split.into(),
                model: model.to_string(),
                baseline: base.to_string(),
                episodes: c.episodes,
                metrics: p.metrics,
                success: p.success,
                recovery: p.recovery,
            });
        }
    }
    Ok(rows)
}

pub fn failure_kind_rows(
    models: &[ModelSpec],
    runs: &Runs,
    mcfg: &MetricsConfig,
) -> Result<Vec<FailureKindRow>, JobError> {
    let mut rows = vec![];
    for split in super::eval::SPLITS {
        for m in models {
            let all = compute(&runs.get(split, m.key)?.trajs, mcfg);
            let o = &all.overall;
            rows.push(FailureKindRow {
                model: m.key.into(),
                label: m.label.into(),
                split: split.into(),
                genuine_failures: o.counts.invalid_steps - o.counts.injected_invalid_steps,
                injected_failures: o.counts.injected_invalid_steps,
                recovery_genuine: Cell::of(o, Metric::RecoveryGenuine),
                recovery_injected: Cell::of(o, Metric::RecoveryInjected),
                riar_genuine: Cell::of(o, Metric::RiarGenuine),
                riar_injected: Cell::of(o, Metric::RiarInjected),
                retries_genuine: o.counts.retries - o.counts.injected_retries,
                retries_injected: o.counts.injected_retries,
                retry_success_genuine: Cell::of(o, Metric::RetrySuccessGenuine),
                retry_success_injected: Cell::of(o, Metric::RetrySuccessInjected),
                perturbations: all.recovery_latency.perturbations,
                perturbations_resumed: all.recovery_latency.resumed,
            });
        }
    }
    Ok(rows)
}

/// Horizon groups in table order, then `all`.
const HORIZONS: [&str; 5] = ["short", "medium", "long", "longer", "all"];

/// Per model and horizon group on test: SR, own invalid and repeated-invalid steps per
/// episode, recovery latency after perturbations.
pub fn horizon_rows(
    models: &[ModelSpec],
    runs: &Runs,
    mcfg: &MetricsConfig,
) -> Result<Vec<HorizonRow>, JobError> {
    let mut rows = vec![];
    for m in models {
        let run = runs.get("test", m.key)?;
        for g in HORIZONS {
            let trajs: Vec<Trajectory> = run
                .trajs
                .iter()
                .filter(|t| g == "all" || horizon_group(t.horizon_length) == g)
                .cloned()
                .collect();
            if trajs.is_empty() {
                continue;
            }
            let c = compute(&trajs, mcfg);
            rows.push(HorizonRow {
                model: m.key.into(),
                label: m.label.into(),
                group: g.into(),
                episodes: trajs.len(),
                sr: Cell::of(&c.overall, Metric::Sr),
                invalid_per_episode: c.overall.invalid_per_episode,
                repeated_invalid_per_episode: c.overall.repeated_invalid_per_episode,
                latency: c.recovery_latency,
            });
        }
    }
    Ok(rows)
}

/// The paired SR difference `run − base` of two runs on the same episodes.
pub fn sr_diff(base: &Run, run: &Run, mcfg: &MetricsConfig) -> Result<PairedMetric, JobError> {
    let c = compare(&[base.clone(), run.clone()], mcfg).map_err(cmp_err)?;
    let p = c.paired.into_iter().next().expect("one paired run");
    Ok(p.metrics
        .into_iter()
        .find(|x| x.metric == Metric::Sr)
        .expect("SR is compared"))
}

/// Guard statistics of a synthesis run's trajectories.
pub fn guard_row(key: &str, label: &str, trajs: &[Trajectory]) -> GuardRow {
    let m = compute(
        trajs,
        &MetricsConfig {
            bootstrap: 0,
            ..Default::default()
        },
    );
    GuardRow {
        key: key.into(),
        label: label.into(),
        episodes: trajs.len(),
        stats: m.guard,
    }
}
