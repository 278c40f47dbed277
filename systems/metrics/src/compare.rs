//! Paired comparison of runs over the same episodes.

use crate::MetricsConfig;
use crate::accum::{Ci, Metric};
use crate::bootstrap::{group_seed, paired_bootstrap};
use crate::compute::{Metrics, compute};
use crate::episode::EpisodeStats;
use dynaplan_core::trajectory::Trajectory;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::fmt;

/// One run to compare: a label (e.g. the run directory or planner variant) and its episodes.
#[derive(Clone, Debug)]
pub struct Run {
    pub label: String,
    pub trajs: Vec<Trajectory>,
}

/// What pairs episodes across runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct EpisodeKey {
    pub episode: u64,
    pub seed: u64,
    pub combo: usize,
}

impl EpisodeKey {
    pub fn of(t: &Trajectory) -> Self {
        Self {
            episode: t.episode,
            seed: t.seed,
            combo: t.combo,
        }
    }
}

impl fmt::Display for EpisodeKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "episode {} (seed {}, combo {})",
            self.episode, self.seed, self.combo
        )
    }
}

fn key_suffix(keys: &[EpisodeKey]) -> String {
    if keys.is_empty() {
        return String::new();
    }
    const SHOW: usize = 5;
    let mut s: Vec<String> = keys.iter().take(SHOW).map(|k| k.to_string()).collect();
    if keys.len() > SHOW {
        s.push(format!("and {} more", keys.len() - SHOW));
    }
    format!(" ({})", s.join(", "))
}

/// Why runs cannot be compared.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CompareError {
    #[error("nothing to compare: no runs given")]
    NoRuns,
    #[error("run `{label}` has no episodes")]
    EmptyRun { label: String },
    #[error("run `{label}` contains {key} more than once")]
    DuplicateEpisode { label: String, key: EpisodeKey },
    #[error(
        "runs `{baseline}` and `{label}` are not the same episode set: {} only in `{baseline}`{}, {} only in `{label}`{}",
        .missing.len(),
        key_suffix(.missing),
        .extra.len(),
        key_suffix(.extra)
    )]
    MismatchedEpisodes {
        baseline: String,
        label: String,
        /// Episodes of the baseline that the run lacks.
        missing: Vec<EpisodeKey>,
        /// Episodes of the run that the baseline lacks.
        extra: Vec<EpisodeKey>,
    },
    #[error("{key} is task `{baseline_task}` in `{baseline}` but `{task}` in `{label}`")]
    MismatchedTask {
        key: EpisodeKey,
        baseline: String,
        baseline_task: String,
        label: String,
        task: String,
    },
}

/// Per-episode wins / losses / ties of a run against the baseline.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct WinLoss {
    pub wins: u64,
    pub losses: u64,
    pub ties: u64,
    /// Pairs where the quantity is undefined on either side (recovery without opportunities).
    pub undefined: u64,
}

impl WinLoss {
    fn record(&mut self, base: Option<f64>, run: Option<f64>) {
        match (base, run) {
            (Some(b), Some(r)) if r > b => self.wins += 1,
            (Some(b), Some(r)) if r < b => self.losses += 1,
            (Some(_), Some(_)) => self.ties += 1,
            _ => self.undefined += 1,
        }
    }
}

/// One metric of a run against the baseline.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairedMetric {
    pub metric: Metric,
    pub baseline: Option<f64>,
    pub value: Option<f64>,
    /// value − baseline.
    pub diff: Option<f64>,
    /// Paired bootstrap 95% interval of the difference.
    pub ci95: Option<Ci>,
}

/// A run against the baseline.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairedComparison {
    pub label: String,
    pub baseline: String,
    pub metrics: Vec<PairedMetric>,
    /// Per-episode success (1 / 0).
    pub success: WinLoss,
    /// Per-episode recovery (recovered / opportunities of the episode).
    pub recovery: WinLoss,
    /// Which error kinds the run removes and adds against the baseline.
    #[serde(default)]
    pub errors: crate::taxonomy::ErrorChanges,
}

/// One run's metrics.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunMetrics {
    pub label: String,
    pub metrics: Metrics,
}

/// Result of [`compare`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    /// Label of the first run.
    pub baseline: String,
    /// Paired episodes.
    pub episodes: usize,
    pub window: u32,
    pub bootstrap: usize,
    pub seed: u64,
    /// Every run, baseline first, computed on the paired episode order.
    pub runs: Vec<RunMetrics>,
    /// Every run after the first against the baseline.
    pub paired: Vec<PairedComparison>,
}

fn keyed(run: &Run) -> Result<BTreeMap<EpisodeKey, &Trajectory>, CompareError> {
    let mut m = BTreeMap::new();
    for t in &run.trajs {
        let k = EpisodeKey::of(t);
        if m.insert(k, t).is_some() {
            return Err(CompareError::DuplicateEpisode {
                label: run.label.clone(),
                key: k,
            });
        }
    }
    Ok(m)
}

/// Compare runs on paired episodes; the first run is the baseline.
pub fn compare(runs: &[Run], cfg: &MetricsConfig) -> Result<Comparison, CompareError> {
    let base_run = runs.first().ok_or(CompareError::NoRuns)?;
    let mut maps = Vec::with_capacity(runs.len());
    for r in runs {
        if r.trajs.is_empty() {
            return Err(CompareError::EmptyRun {
                label: r.label.clone(),
            });
        }
        maps.push(keyed(r)?);
    }
    let base_keys: BTreeSet<EpisodeKey> = maps[0].keys().copied().collect();
    for (r, m) in runs.iter().zip(&maps).skip(1) {
        let keys: BTreeSet<EpisodeKey> = m.keys().copied().collect();
        if keys != base_keys {
            return Err(CompareError::MismatchedEpisodes {
                baseline: base_run.label.clone(),
                label: r.label.clone(),
                missing: base_keys.difference(&keys).copied().collect(),
                extra: keys.difference(&base_keys).copied().collect(),
            });
        }
        for (k, t) in m {
            let bt = maps[0][k];
            if bt.task != t.task {
                return Err(CompareError::MismatchedTask {
                    key: *k,
                    baseline: base_run.label.clone(),
                    baseline_task: bt.task.clone(),
                    label: r.label.clone(),
                    task: t.task.clone(),
                });
            }
        }
    }
    // Paired order: sorted by key, the same for every run.
    let ordered: Vec<Vec<Trajectory>> = maps
        .iter()
        .map(|m| m.values().map(|t| (*t).clone()).collect())
        .collect();
    let stats: Vec<Vec<EpisodeStats>> = ordered
        .iter()
        .map(|ts| {
            ts.iter()
                .map(|t| EpisodeStats::from_trajectory(t, cfg.window))
                .collect()
        })
        .collect();
    let run_metrics: Vec<RunMetrics> = runs
        .iter()
        .zip(&ordered)
        .map(|(r, ts)| RunMetrics {
            label: r.label.clone(),
            metrics: compute(ts, cfg),
        })
        .collect();
    let base_stats: Vec<&EpisodeStats> = stats[0].iter().collect();
    let mut paired = vec![];
    for (i, r) in runs.iter().enumerate().skip(1) {
        let run_stats: Vec<&EpisodeStats> = stats[i].iter().collect();
        let seed = group_seed(cfg.seed, &format!("paired:{}:{}", i, r.label));
        let ci = paired_bootstrap(&base_stats, &run_stats, cfg.bootstrap, seed);
        let bm = &run_metrics[0].metrics.overall;
        let rm = &run_metrics[i].metrics.overall;
        let metrics = Metric::ALL
            .iter()
            .map(|&m| {
                let (b, v) = (bm.get(m), rm.get(m));
                PairedMetric {
                    metric: m,
                    baseline: b,
                    value: v,
                    diff: b.zip(v).map(|(b, v)| v - b),
                    ci95: ci.get(m),
                }
            })
            .collect();
        let (mut success, mut recovery) = (WinLoss::default(), WinLoss::default());
        for (b, e) in base_stats.iter().zip(&run_stats) {
            success.record(Some(b.success as u8 as f64), Some(e.success as u8 as f64));
            recovery.record(b.recovery(), e.recovery());
        }
        paired.push(PairedComparison {
            label: r.label.clone(),
            baseline: base_run.label.clone(),
            metrics,
            success,
            recovery,
            errors: crate::taxonomy::paired_errors(&ordered[0], &ordered[i]),
        });
    }
    Ok(Comparison {
        baseline: base_run.label.clone(),
        episodes: base_keys.len(),
        window: cfg.window,
        bootstrap: cfg.bootstrap,
        seed: cfg.seed,
        runs: run_metrics,
        paired,
    })
}
