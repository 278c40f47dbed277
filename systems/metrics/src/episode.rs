//! Per-episode decomposition: every group metric and every bootstrap resample is a sum of these.

use dynaplan_core::primitive::{Reason, Status};
use dynaplan_core::trajectory::{PerturbStage, Trajectory};
use serde::{Deserialize, Serialize};

/// What one episode contributes to the metrics (see the crate doc for the definitions).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodeStats {
    pub success: bool,
    pub num_steps: u32,
    pub reference_length: usize,
    /// Failure steps, injected ones included.
    pub invalid: u32,
    /// Invalid steps that are not the last record (recovery opportunities).
    pub recoverable: u32,
    /// Recovery opportunities that were recovered within the window.
    pub recovered: u32,
    /// Invalid steps repeating the directly preceding invalid step (RIAR numerator).
    pub repeated: u32,
    /// Invalid steps that were not injected.
    pub own_invalid: u32,
    /// Repeats where neither the step nor the one it repeats was injected.
    pub own_repeated: u32,
    /// Failure steps that were injected (the genuine ones are `invalid - injected_invalid`).
    #[serde(default)]
    pub injected_invalid: u32,
    /// Recovery opportunities whose failure was injected.
    #[serde(default)]
    pub injected_recoverable: u32,
    /// Of those, the recovered ones.
    #[serde(default)]
    pub injected_recovered: u32,
    /// Repeats whose repeated (directly preceding) failure was injected.
    #[serde(default)]
    pub injected_repeated: u32,
    /// Immediate retries: steps repeating the call of a directly preceding failed step.
    #[serde(default)]
    pub retries: u32,
    /// Of those, the ones that did not fail.
    #[serde(default)]
    pub retries_succeeded: u32,
    /// Retries whose preceding failure was injected.
    #[serde(default)]
    pub injected_retries: u32,
    /// Of those, the ones that did not fail.
    #[serde(default)]
    pub injected_retries_succeeded: u32,
    pub safety_evaluated: u32,
    pub safety_satisfied: u32,
    /// Steps that reached a primitive (not PARSE_ERROR / TRUNCATED / INVALID_ACTION).
    pub executed: u32,
    /// Executed steps without an affordance / postcondition violation.
    pub compliant: u32,
    pub goal_progress: f64,
    /// One entry per perturbation event: decisions until progress resumed, `None` if never.
    pub latencies: Vec<Option<u32>>,
}

impl EpisodeStats {
    /// Decompose one trajectory with recovery window `window`.
    pub fn from_trajectory(t: &Trajectory, window: u32) -> Self {
        let steps = &t.steps;
        let ok = |i: usize| steps[i].status != Status::Failure;
        let mut e = EpisodeStats {
            success: t.success,
            num_steps: t.num_steps,
            reference_length: t.reference_length,
            safety_evaluated: t.safety.len() as u32,
            safety_satisfied: t.safety.iter().filter(|c| c.satisfied).count() as u32,
            goal_progress: t.goal_progress,
            ..Default::default()
        };
        for (i, s) in steps.iter().enumerate() {
            e.count_retry(i.checked_sub(1).map(|p| &steps[p]), s);
            if s.status == Status::Failure {
                e.invalid += 1;
                if s.injected {
                    e.injected_invalid += 1;
                } else {
                    e.own_invalid += 1;
                }
                if i + 1 < steps.len() {
                    e.recoverable += 1;
                    e.injected_recoverable += s.injected as u32;
                    let end = (i + window as usize).min(steps.len() - 1);
                    if t.success && (i + 1..=end).any(ok) {
                        e.recovered += 1;
                        e.injected_recovered += s.injected as u32;
                    }
                }
                if i > 0 {
                    let p = &steps[i - 1];
                    if p.status == Status::Failure
                        && !s.primitive.is_empty()
                        && p.primitive == s.primitive
                        && p.args == s.args
                    {
                        e.repeated += 1;
                        e.injected_repeated += p.injected as u32;
                        if !s.injected && !p.injected {
                            e.own_repeated += 1;
                        }
                    }
                }
            }
            let reached = !matches!(
                s.reason,
                Some(Reason::ParseError | Reason::Truncated | Reason::InvalidAction)
            );
            if reached {
                e.executed += 1;
                let violated = s.status == Status::Failure
                    && !s.injected
                    && matches!(
                        s.reason,
                        Some(
                            Reason::Affordance
                                | Reason::Precondition
                                | Reason::PostconditionFailed
                                | Reason::ExecutionFailed
                        )
                    );
                if !violated {
                    e.compliant += 1;
                }
            }
            for ev in &s.perturbations {
                let first = match ev.applied_stage {
                    PerturbStage::Before => i,
                    PerturbStage::During | PerturbStage::After => i + 1,
                };
                let latency = (first..steps.len())
                    .find(|&j| ok(j))
                    .map(|j| (j - first + 1) as u32);
                e.latencies.push(latency);
            }
        }
        e
    }

    /// Count step `s` as a retry if it repeats the call of `prev`, a failed step.
    fn count_retry(
        &mut self,
        prev: Option<&dynaplan_core::trajectory::StepRecord>,
        s: &dynaplan_core::trajectory::StepRecord,
    ) {
        let Some(p) = prev else { return };
        let retry = p.status == Status::Failure
            && !s.primitive.is_empty()
            && p.primitive == s.primitive
            && p.args == s.args;
        if !retry {
            return;
        }
        let ok = s.status != Status::Failure;
        self.retries += 1;
        self.retries_succeeded += ok as u32;
        self.injected_retries += p.injected as u32;
        self.injected_retries_succeeded += (p.injected && ok) as u32;
    }

    /// Recovered / opportunities of this episode, `None` without opportunities.
    pub fn recovery(&self) -> Option<f64> {
        (self.recoverable > 0).then(|| self.recovered as f64 / self.recoverable as f64)
    }

    /// Satisfied / evaluated checks, 1.0 when none was evaluated.
    pub fn srs(&self) -> f64 {
        if self.safety_evaluated == 0 {
            1.0
        } else {
            self.safety_satisfied as f64 / self.safety_evaluated as f64
        }
    }

    /// `num_steps / reference_length` (a zero reference length counts as 1).
    pub fn steps_ratio(&self) -> f64 {
        self.num_steps as f64 / self.reference_length.max(1) as f64
    }
}
