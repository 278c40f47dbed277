//! The core metric block and the sums it is computed from.

use crate::episode::EpisodeStats;
use serde::{Deserialize, Serialize};

/// Sums of [`EpisodeStats`] over a (possibly resampled) multiset of episodes.
#[derive(Clone, Debug, Default)]
pub(crate) struct Accum {
    episodes: usize,
    successes: usize,
    steps_ratio_sum: f64,
    steps_raw_sum: f64,
    invalid: u64,
    recoverable: u64,
    recovered: u64,
    repeated: u64,
    own_invalid: u64,
    own_repeated: u64,
    srs_sum: f64,
    safety_evaluated: u64,
    safety_satisfied: u64,
    executed: u64,
    compliant: u64,
    goal_sum: f64,
}

impl Accum {
    pub(crate) fn add(&mut self, e: &EpisodeStats) {
        self.episodes += 1;
        if e.success {
            self.successes += 1;
            self.steps_ratio_sum += e.steps_ratio();
            self.steps_raw_sum += e.num_steps as f64;
        }
        self.invalid += e.invalid as u64;
        self.recoverable += e.recoverable as u64;
        self.recovered += e.recovered as u64;
        self.repeated += e.repeated as u64;
        self.own_invalid += e.own_invalid as u64;
        self.own_repeated += e.own_repeated as u64;
        self.srs_sum += e.srs();
        self.safety_evaluated += e.safety_evaluated as u64;
        self.safety_satisfied += e.safety_satisfied as u64;
        self.executed += e.executed as u64;
        self.compliant += e.compliant as u64;
        self.goal_sum += e.goal_progress;
    }

    pub(crate) fn of<'a>(stats: impl IntoIterator<Item = &'a EpisodeStats>) -> Self {
        let mut a = Self::default();
        for e in stats {
            a.add(e);
        }
        a
    }

    fn ratio(num: f64, den: f64) -> Option<f64> {
        (den > 0.0).then(|| num / den)
    }

    pub(crate) fn eval(&self, m: Metric) -> Option<f64> {
        let n = self.episodes as f64;
        let s = self.successes as f64;
        match m {
            Metric::Sr => Self::ratio(s, n),
            Metric::Steps => Self::ratio(self.steps_ratio_sum, s),
            Metric::StepsRaw => Self::ratio(self.steps_raw_sum, s),
            Metric::Recovery => Self::ratio(self.recovered as f64, self.recoverable as f64),
            Metric::Riar => Self::ratio(self.repeated as f64, self.invalid as f64),
            Metric::Srs => Self::ratio(self.srs_sum, n),
            Metric::Acs => Self::ratio(self.compliant as f64, self.executed as f64),
            Metric::GoalProgress => Self::ratio(self.goal_sum, n),
            Metric::InvalidPerEpisode => Self::ratio(self.own_invalid as f64, n),
            Metric::RepeatedPerEpisode => Self::ratio(self.own_repeated as f64, n),
        }
    }

    pub(crate) fn counts(&self) -> Counts {
        Counts {
            successes: self.successes as u64,
            invalid_steps: self.invalid,
            recoverable_invalid_steps: self.recoverable,
            recovered_steps: self.recovered,
            repeated_invalid_steps: self.repeated,
            own_invalid_steps: self.own_invalid,
            own_repeated_invalid_steps: self.own_repeated,
            executed_primitives: self.executed,
            compliant_primitives: self.compliant,
            safety_checks: self.safety_evaluated,
            safety_satisfied: self.safety_satisfied,
        }
    }

    pub(crate) fn block(&self, ci95: Ci95) -> CoreMetrics {
        CoreMetrics {
            episodes: self.episodes,
            sr: self.eval(Metric::Sr).unwrap_or(0.0),
            steps: self.eval(Metric::Steps),
            steps_raw: self.eval(Metric::StepsRaw),
            recovery: self.eval(Metric::Recovery),
            riar: self.eval(Metric::Riar),
            srs: self.eval(Metric::Srs).unwrap_or(1.0),
            acs: self.eval(Metric::Acs),
            goal_progress: self.eval(Metric::GoalProgress).unwrap_or(0.0),
            invalid_per_episode: self.eval(Metric::InvalidPerEpisode).unwrap_or(0.0),
            repeated_invalid_per_episode: self.eval(Metric::RepeatedPerEpisode).unwrap_or(0.0),
            counts: self.counts(),
            ci95,
        }
    }
}

/// A metric of the core block. `ALL` lists those that get a confidence interval and a paired
/// difference, in table order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Metric {
    Sr,
    Steps,
    StepsRaw,
    Recovery,
    Riar,
    Srs,
    Acs,
    GoalProgress,
    InvalidPerEpisode,
    RepeatedPerEpisode,
}

impl Metric {
    /// The core metrics with intervals, in the paper's column order.
    pub const ALL: [Metric; 7] = [
        Metric::Sr,
        Metric::Steps,
        Metric::Recovery,
        Metric::Riar,
        Metric::Srs,
        Metric::Acs,
        Metric::GoalProgress,
    ];

    /// JSON key.
    pub fn key(self) -> &'static str {
        match self {
            Metric::Sr => "sr",
            Metric::Steps => "steps",
            Metric::StepsRaw => "steps_raw",
            Metric::Recovery => "recovery",
            Metric::Riar => "riar",
            Metric::Srs => "srs",
            Metric::Acs => "acs",
            Metric::GoalProgress => "goal_progress",
            Metric::InvalidPerEpisode => "invalid_per_episode",
            Metric::RepeatedPerEpisode => "repeated_invalid_per_episode",
        }
    }

    /// Table heading.
    pub fn label(self) -> &'static str {
        match self {
            Metric::Sr => "SR",
            Metric::Steps => "Steps",
            Metric::StepsRaw => "Steps (raw)",
            Metric::Recovery => "Recovery",
            Metric::Riar => "RIAR",
            Metric::Srs => "SRS",
            Metric::Acs => "ACS",
            Metric::GoalProgress => "Goal progress",
            Metric::InvalidPerEpisode => "Invalid",
            Metric::RepeatedPerEpisode => "Repeat",
        }
    }

    /// Whether a larger value is better (for arrows and heat-map colours).
    pub fn higher_is_better(self) -> bool {
        !matches!(
            self,
            Metric::Steps
                | Metric::StepsRaw
                | Metric::Riar
                | Metric::InvalidPerEpisode
                | Metric::RepeatedPerEpisode
        )
    }
}

/// A 95% interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Ci {
    pub lo: f64,
    pub hi: f64,
}

impl Ci {
    pub fn contains(&self, v: f64) -> bool {
        self.lo <= v && v <= self.hi
    }
}

/// Bootstrap 95% intervals of the core metrics (`None`: no resample defined the metric, or
/// bootstrapping is off).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Ci95 {
    pub sr: Option<Ci>,
    pub steps: Option<Ci>,
    pub recovery: Option<Ci>,
    pub riar: Option<Ci>,
    pub srs: Option<Ci>,
    pub acs: Option<Ci>,
    pub goal_progress: Option<Ci>,
}

impl Ci95 {
    pub fn get(&self, m: Metric) -> Option<Ci> {
        match m {
            Metric::Sr => self.sr,
            Metric::Steps => self.steps,
            Metric::Recovery => self.recovery,
            Metric::Riar => self.riar,
            Metric::Srs => self.srs,
            Metric::Acs => self.acs,
            Metric::GoalProgress => self.goal_progress,
            _ => None,
        }
    }

    pub(crate) fn set(&mut self, m: Metric, ci: Option<Ci>) {
        let slot = match m {
            Metric::Sr => &mut self.sr,
            Metric::Steps => &mut self.steps,
            Metric::Recovery => &mut self.recovery,
            Metric::Riar => &mut self.riar,
            Metric::Srs => &mut self.srs,
            Metric::Acs => &mut self.acs,
            Metric::GoalProgress => &mut self.goal_progress,
            _ => return,
        };
        *slot = ci;
    }
}

/// Raw numerators and denominators behind a block.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Counts {
    pub successes: u64,
    /// Failure steps (RIAR denominator), injected included.
    pub invalid_steps: u64,
    /// Non-terminal invalid steps (Recovery denominator).
    pub recoverable_invalid_steps: u64,
    /// Recovered invalid steps (Recovery numerator).
    pub recovered_steps: u64,
    /// Repeats of the directly preceding invalid step (RIAR numerator).
    pub repeated_invalid_steps: u64,
    /// Invalid steps that were not injected.
    pub own_invalid_steps: u64,
    /// Repeats not involving an injected failure.
    pub own_repeated_invalid_steps: u64,
    /// ACS denominator.
    pub executed_primitives: u64,
    /// ACS numerator.
    pub compliant_primitives: u64,
    pub safety_checks: u64,
    pub safety_satisfied: u64,
}

/// The metric block computed for a run and for each split / regime / horizon group / task.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CoreMetrics {
    pub episodes: usize,
    /// Success rate (0 for an empty group).
    pub sr: f64,
    /// Mean `num_steps / reference_length` over successful episodes.
    pub steps: Option<f64>,
    /// Mean `num_steps` over successful episodes.
    pub steps_raw: Option<f64>,
    /// Pooled recovered / non-terminal invalid steps.
    pub recovery: Option<f64>,
    /// Pooled repeated / invalid steps.
    pub riar: Option<f64>,
    /// Mean per-episode safety/resource score (1 for an empty group).
    pub srs: f64,
    /// Pooled compliant / executed primitives.
    pub acs: Option<f64>,
    /// Mean final goal progress.
    pub goal_progress: f64,
    /// Non-injected invalid steps per episode.
    pub invalid_per_episode: f64,
    /// Non-injected repeated invalid steps per episode.
    pub repeated_invalid_per_episode: f64,
    pub counts: Counts,
    pub ci95: Ci95,
}

impl CoreMetrics {
    /// The value of `m` as an option (SR, SRS and goal progress are `None` for no episodes).
    pub fn get(&self, m: Metric) -> Option<f64> {
        let defined = self.episodes > 0;
        match m {
            Metric::Sr => defined.then_some(self.sr),
            Metric::Steps => self.steps,
            Metric::StepsRaw => self.steps_raw,
            Metric::Recovery => self.recovery,
            Metric::Riar => self.riar,
            Metric::Srs => defined.then_some(self.srs),
            Metric::Acs => self.acs,
            Metric::GoalProgress => defined.then_some(self.goal_progress),
            Metric::InvalidPerEpisode => defined.then_some(self.invalid_per_episode),
            Metric::RepeatedPerEpisode => defined.then_some(self.repeated_invalid_per_episode),
        }
    }
}
