//! `metrics.json`: the run block, the per-group blocks and the extra statistics.

use crate::MetricsConfig;
use crate::accum::{Accum, CoreMetrics};
use crate::bootstrap::{bootstrap, group_seed};
use crate::episode::EpisodeStats;
use dynaplan_core::trajectory::{
    GuardDecision, GuardMode, Trajectory, TriggerCategory, horizon_group,
};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Key used for trajectories without a split or regime.
pub(crate) const UNASSIGNED: &str = "unassigned";

/// Everything `metrics.json` holds. The core block of the whole run is flattened into the top
/// level (`sr`, `steps`, `steps_raw`, `recovery`, `riar`, `srs`, `acs`, `goal_progress`,
/// `episodes`, `invalid_per_episode`, `repeated_invalid_per_episode`, `counts`, `ci95`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    #[serde(flatten)]
    pub overall: CoreMetrics,
    /// Mean non-injected invalid steps per episode, per task.
    pub invalid_per_task: BTreeMap<String, f64>,
    /// Mean non-injected repeated invalid steps per episode, per task.
    pub repeated_invalid_per_task: BTreeMap<String, f64>,
    pub recovery_latency: RecoveryLatency,
    pub guard: GuardStats,
    pub per_split: BTreeMap<String, CoreMetrics>,
    pub per_regime: BTreeMap<String, CoreMetrics>,
    pub per_horizon: BTreeMap<String, CoreMetrics>,
    pub per_task: BTreeMap<String, CoreMetrics>,
    /// IS-Bench's scores (success, safe success, process / termination safety recall; see
    /// [`crate::isbench`]).
    #[serde(default)]
    pub isbench: crate::isbench::IsBenchMetrics,
    /// The error taxonomy (see the crate doc, "Error taxonomy").
    #[serde(default)]
    pub taxonomy: crate::taxonomy::Taxonomy,
    /// The configuration these numbers were computed with.
    pub config: MetricsConfig,
}

/// Decisions until progress resumed after a perturbation.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RecoveryLatency {
    /// Perturbation events seen.
    pub perturbations: u64,
    /// Events after which a Success / DegradedSuccess step followed.
    pub resumed: u64,
    /// Events after which no step succeeded.
    pub never: u64,
    /// Mean latency over resumed events.
    pub mean: Option<f64>,
    pub max: Option<u32>,
    /// Latency → number of events.
    pub distribution: BTreeMap<u32, u64>,
}

/// Guard reviews of one mode.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GuardModeStats {
    pub reviews: u64,
    pub triggered: u64,
    pub corrections: u64,
    pub corrections_per_category: BTreeMap<String, u64>,
}

/// Guard statistics (SPEC §6; the paper's intervention table).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GuardStats {
    pub reviews: u64,
    pub triggered: u64,
    /// Reviews with `decision_type = replace`.
    pub corrections: u64,
    /// Reviews whose backend failed and fell back to allow.
    pub faults: u64,
    /// Episodes with at least one correction.
    pub corrected_trajectories: u64,
    /// Corrections / episodes.
    pub corrections_per_trajectory: f64,
    /// Corrections per trigger category.
    pub corrections_per_category: BTreeMap<String, u64>,
    /// Share of corrections per trigger category (empty without corrections).
    pub share_per_category: BTreeMap<String, f64>,
    /// `prevention` / `reflection` → counts.
    pub per_mode: BTreeMap<String, GuardModeStats>,
}

pub(crate) fn category_key(c: Option<TriggerCategory>) -> &'static str {
    c.map_or("uncategorized", |c| c.as_str())
}

fn mode_key(m: GuardMode) -> &'static str {
    match m {
        GuardMode::Prevention => "prevention",
        GuardMode::Reflection => "reflection",
    }
}

fn guard_stats(trajs: &[Trajectory]) -> GuardStats {
    let mut g = GuardStats::default();
    for c in TriggerCategory::ALL {
        g.corrections_per_category.insert(c.as_str().into(), 0);
    }
    for t in trajs {
        let mut corrected = false;
        for r in t.steps.iter().filter_map(|s| s.guard.as_ref()) {
            let mode = g.per_mode.entry(mode_key(r.mode).into()).or_default();
            g.reviews += 1;
            mode.reviews += 1;
            if r.triggered {
                g.triggered += 1;
                mode.triggered += 1;
            }
            if r.fault {
                g.faults += 1;
            }
            if r.decision_type == GuardDecision::Replace {
                corrected = true;
                g.corrections += 1;
                mode.corrections += 1;
                let k = category_key(r.category);
                *g.corrections_per_category.entry(k.into()).or_default() += 1;
                *mode.corrections_per_category.entry(k.into()).or_default() += 1;
            }
        }
        g.corrected_trajectories += corrected as u64;
    }
    if !trajs.is_empty() {
        g.corrections_per_trajectory = g.corrections as f64 / trajs.len() as f64;
    }
    if g.corrections > 0 {
        g.share_per_category = g
            .corrections_per_category
            .iter()
            .map(|(k, &v)| (k.clone(), v as f64 / g.corrections as f64))
            .collect();
    }
    g
}

fn latency_stats(stats: &[EpisodeStats]) -> RecoveryLatency {
    let mut l = RecoveryLatency::default();
    let mut sum = 0u64;
    for x in stats.iter().flat_map(|e| &e.latencies) {
        l.perturbations += 1;
        match x {
            Some(d) => {
                l.resumed += 1;
                sum += *d as u64;
                l.max = Some(l.max.map_or(*d, |m| m.max(*d)));
                *l.distribution.entry(*d).or_default() += 1;
            }
            None => l.never += 1,
        }
    }
    l.mean = (l.resumed > 0).then(|| sum as f64 / l.resumed as f64);
    l
}

/// The core block of `stats` with its bootstrap intervals; `name` picks the random stream.
pub(crate) fn block(stats: &[&EpisodeStats], cfg: &MetricsConfig, name: &str) -> CoreMetrics {
    let ci = bootstrap(stats, cfg.bootstrap, group_seed(cfg.seed, name));
    Accum::of(stats.iter().copied()).block(ci)
}

fn grouped(
    trajs: &[Trajectory],
    stats: &[EpisodeStats],
    cfg: &MetricsConfig,
    kind: &str,
    key: impl Fn(&Trajectory) -> String,
) -> BTreeMap<String, CoreMetrics> {
    let mut groups: BTreeMap<String, Vec<&EpisodeStats>> = BTreeMap::new();
    for (t, e) in trajs.iter().zip(stats) {
        groups.entry(key(t)).or_default().push(e);
    }
    groups
        .into_iter()
        .map(|(k, v)| {
            let b = block(&v, cfg, &format!("{kind}:{k}"));
            (k, b)
        })
        .collect()
}

/// Compute every metric of a run (see the crate doc for the definitions).
pub fn compute(trajs: &[Trajectory], cfg: &MetricsConfig) -> Metrics {
    let stats: Vec<EpisodeStats> = trajs
        .iter()
        .map(|t| EpisodeStats::from_trajectory(t, cfg.window))
        .collect();
    let all: Vec<&EpisodeStats> = stats.iter().collect();
    let per_task = grouped(trajs, &stats, cfg, "task", |t| t.task.clone());
    Metrics {
        overall: block(&all, cfg, "overall"),
        invalid_per_task: per_task
            .iter()
            .map(|(k, b)| (k.clone(), b.invalid_per_episode))
            .collect(),
        repeated_invalid_per_task: per_task
            .iter()
            .map(|(k, b)| (k.clone(), b.repeated_invalid_per_episode))
            .collect(),
        recovery_latency: latency_stats(&stats),
        guard: guard_stats(trajs),
        per_split: grouped(trajs, &stats, cfg, "split", |t| {
            t.split.clone().unwrap_or_else(|| UNASSIGNED.into())
        }),
        per_regime: grouped(trajs, &stats, cfg, "regime", |t| {
            t.regime.clone().unwrap_or_else(|| UNASSIGNED.into())
        }),
        per_horizon: grouped(trajs, &stats, cfg, "horizon", |t| {
            horizon_group(t.horizon_length).into()
        }),
        per_task,
        isbench: crate::isbench::isbench_metrics(trajs),
        taxonomy: crate::taxonomy::taxonomy(trajs),
        config: cfg.clone(),
    }
}
