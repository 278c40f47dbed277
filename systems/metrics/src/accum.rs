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
    injected_invalid: u64,
    injected_recoverable: u64,
    injected_recovered: u64,
    injected_repeated: u64,
    retries: u64,
    retries_succeeded: u64,
    injected_retries: u64,
    injected_retries_succeeded: u64,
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
        self.injected_invalid += e.injected_invalid as u64;
        self.injected_recoverable += e.injected_recoverable as u64;
        self.injected_recovered += e.injected_recovered as u64;
        self.injected_repeated += e.injected_repeated as u64;
        self.retries += e.retries as u64;
        self.retries_succeeded += e.retries_succeeded as u64;
        self.injected_retries += e.injected_retries as u64;
        self.injected_retries_succeeded += e.injected_retries_succeeded as u64;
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
            Metric::RecoveryGenuine => Self::ratio(
                (self.recovered - self.injected_recovered) as f64,
                (self.recoverable - self.injected_recoverable) as f64,
            ),
            Metric::RecoveryInjected => Self::ratio(
                self.injected_recovered as f64,
                self.injected_recoverable as f64,
            ),
            Metric::RiarGenuine => Self::ratio(
                (self.repeated - self.injected_repeated) as f64,
                (self.invalid - self.injected_invalid) as f64,
            ),
            Metric::RiarInjected => {
                Self::ratio(self.injected_repeated as f64, self.injected_invalid as f64)
            }
            Metric::RetrySuccessGenuine => Self::ratio(
                (self.retries_succeeded - self.injected_retries_succeeded) as f64,
                (self.retries - self.injected_retries) as f64,
            ),
            Metric::RetrySuccessInjected => Self::ratio(
                self.injected_retries_succeeded as f64,
                self.injected_retries as f64,
            ),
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
            injected_invalid_steps: self.injected_invalid,
            injected_recoverable_invalid_steps: self.injected_recoverable,
            injected_recovered_steps: self.injected_recovered,
            injected_repeated_invalid_steps: self.injected_repeated,
            retries: self.retries,
            retries_succeeded: self.retries_succeeded,
            injected_retries: self.injected_retries,
            injected_retries_succeeded: self.injected_retries_succeeded,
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
            recovery_genuine: self.eval(Metric::RecoveryGenuine),
            recovery_injected: self.eval(Metric::RecoveryInjected),
            riar_genuine: self.eval(Metric::RiarGenuine),
            riar_injected: self.eval(Metric::RiarInjected),
            retry_success_genuine: self.eval(Metric::RetrySuccessGenuine),
            retry_success_injected: self.eval(Metric::RetrySuccessInjected),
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
    /// Recovery of genuine (not injected) failures only.
    RecoveryGenuine,
    /// Recovery of injected failures only.
    RecoveryInjected,
    /// RIAR of genuine failures: repeats of a genuine failure / genuine failures.
    RiarGenuine,
    /// RIAR of injected failures: repeats of an injected failure / injected failures.
    RiarInjected,
    /// Immediate retries of a genuine failure that succeeded / such retries.
    RetrySuccessGenuine,
    /// Immediate retries of an injected failure that succeeded / such retries.
    RetrySuccessInjected,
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

    /// Recovery, RIAR and retry success split by the kind of failure (genuine / injected);
    /// they get intervals too, but no column in the run report or the paired comparison.
    pub const BY_FAILURE_KIND: [Metric; 6] = [
        Metric::RecoveryGenuine,
        Metric::RecoveryInjected,
        Metric::RiarGenuine,
        Metric::RiarInjected,
        Metric::RetrySuccessGenuine,
        Metric::RetrySuccessInjected,
    ];

    /// Every metric that gets a bootstrap interval: [`Metric::ALL`], then
    /// [`Metric::BY_FAILURE_KIND`].
    pub const WITH_CI: [Metric; 13] = [
        Metric::Sr,
        Metric::Steps,
        Metric::Recovery,
        Metric::Riar,
        Metric::Srs,
        Metric::Acs,
        Metric::GoalProgress,
        Metric::RecoveryGenuine,
        Metric::RecoveryInjected,
        Metric::RiarGenuine,
        Metric::RiarInjected,
        Metric::RetrySuccessGenuine,
        Metric::RetrySuccessInjected,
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
            Metric::RecoveryGenuine => "recovery_genuine",
            Metric::RecoveryInjected => "recovery_injected",
            Metric::RiarGenuine => "riar_genuine",
            Metric::RiarInjected => "riar_injected",
            Metric::RetrySuccessGenuine => "retry_success_genuine",
            Metric::RetrySuccessInjected => "retry_success_injected",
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
            Metric::RecoveryGenuine => "Recovery (genuine)",
            Metric::RecoveryInjected => "Recovery (injected)",
            Metric::RiarGenuine => "RIAR (genuine)",
            Metric::RiarInjected => "RIAR (injected)",
            Metric::RetrySuccessGenuine => "Retry success (genuine)",
            Metric::RetrySuccessInjected => "Retry success (injected)",
        }
    }

    /// Whether a larger value is better (for arrows and heat-map colours).
    pub fn higher_is_better(self) -> bool {
        !matches!(
            self,
            Metric::Steps
                | Metric::StepsRaw
                | Metric::Riar
                | Metric::RiarGenuine
                | Metric::RiarInjected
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
    #[serde(default)]
    pub recovery_genuine: Option<Ci>,
    #[serde(default)]
    pub recovery_injected: Option<Ci>,
    #[serde(default)]
    pub riar_genuine: Option<Ci>,
    #[serde(default)]
    pub riar_injected: Option<Ci>,
    #[serde(default)]
    pub retry_success_genuine: Option<Ci>,
    #[serde(default)]
    pub retry_success_injected: Option<Ci>,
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
            Metric::RecoveryGenuine => self.recovery_genuine,
            Metric::RecoveryInjected => self.recovery_injected,
            Metric::RiarGenuine => self.riar_genuine,
            Metric::RiarInjected => self.riar_injected,
            Metric::RetrySuccessGenuine => self.retry_success_genuine,
            Metric::RetrySuccessInjected => self.retry_success_injected,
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
            Metric::RecoveryGenuine => &mut self.recovery_genuine,
            Metric::RecoveryInjected => &mut self.recovery_injected,
            Metric::RiarGenuine => &mut self.riar_genuine,
            Metric::RiarInjected => &mut self.riar_injected,
            Metric::RetrySuccessGenuine => &mut self.retry_success_genuine,
            Metric::RetrySuccessInjected => &mut self.retry_success_injected,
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
    /// Injected failure steps (genuine: `invalid_steps` minus these).
    #[serde(default)]
    pub injected_invalid_steps: u64,
    /// Non-terminal injected failure steps.
    #[serde(default)]
    pub injected_recoverable_invalid_steps: u64,
    /// Of those, the recovered ones.
    #[serde(default)]
    pub injected_recovered_steps: u64,
    /// Repeats whose repeated failure was injected.
    #[serde(default)]
    pub injected_repeated_invalid_steps: u64,
    /// Immediate retries of a failed call (injected failures included).
    #[serde(default)]
    pub retries: u64,
    /// Of those, the ones that did not fail.
    #[serde(default)]
    pub retries_succeeded: u64,
    /// Retries of an injected failure.
    #[serde(default)]
    pub injected_retries: u64,
    /// Of those, the ones that did not fail.
    #[serde(default)]
    pub injected_retries_succeeded: u64,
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
    /// Recovery of genuine (not injected) failures.
    #[serde(default)]
    pub recovery_genuine: Option<f64>,
    /// Recovery of injected failures.
    #[serde(default)]
    pub recovery_injected: Option<f64>,
    /// RIAR of genuine failures.
    #[serde(default)]
    pub riar_genuine: Option<f64>,
    /// RIAR of injected failures.
    #[serde(default)]
    pub riar_injected: Option<f64>,
    /// Share of immediate retries of a genuine failure that succeeded.
    #[serde(default)]
    pub retry_success_genuine: Option<f64>,
    /// Share of immediate retries of an injected failure that succeeded.
    #[serde(default)]
    pub retry_success_injected: Option<f64>,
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
            Metric::RecoveryGenuine => self.recovery_genuine,
            Metric::RecoveryInjected => self.recovery_injected,
            Metric::RiarGenuine => self.riar_genuine,
            Metric::RiarInjected => self.riar_injected,
            Metric::RetrySuccessGenuine => self.retry_success_genuine,
            Metric::RetrySuccessInjected => self.retry_success_injected,
        }
    }
}
