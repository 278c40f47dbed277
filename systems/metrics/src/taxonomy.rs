//! The error taxonomy: one kind per error step, the decisive error and the latent failure of
//! each failed episode, from the trajectory and the evaluator's [`Diagnosis`] (see the crate
//! doc, "Error taxonomy", for the definitions and the precedence).

use dynaplan_core::primitive::{Reason, Status, Unmet};
use dynaplan_core::trajectory::{
    Diagnosis, EndReason, NoReturn, PerturbStage, SafetyKind, StepRecord, Trajectory,
    perturbed_state,
};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The kind of one error step. Variants are in precedence order: a step gets the first kind
/// that applies.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ErrorKind {
    /// A failure the perturber injected (the world's doing, not the planner's).
    Injected,
    /// The output held no call (PARSE_ERROR, TRUNCATED).
    Unparsable,
    /// The same call (primitive and arguments) as an earlier failed, not injected, step.
    RepeatedFailedCall,
    /// The call named an object the planner's context did not offer at that step.
    UnknownObject,
    /// DONE while the goal did not hold (PREMATURE_DONE).
    PrematureDone,
    /// Any other INVALID_ACTION: an unknown primitive or a wrong argument count.
    InvalidCall,
    /// The object lacks the ability the primitive needs (AFFORDANCE).
    MissingAbility,
    /// A precondition did not hold (PRECONDITION, OUT_OF_RANGE); which one is [`Unmet`].
    UnmetPrecondition,
    /// A valid call whose skill failed (NAV_FAILED, SAMPLING_FAILED, EXECUTION_FAILED,
    /// POSTCONDITION_FAILED).
    ExecutionFailed,
    /// A step that did not fail but undid a goal conjunct an earlier step had made true.
    WrongOrder,
}

impl ErrorKind {
    pub const ALL: [ErrorKind; 10] = [
        Self::Injected,
        Self::Unparsable,
        Self::RepeatedFailedCall,
        Self::UnknownObject,
        Self::PrematureDone,
        Self::InvalidCall,
        Self::MissingAbility,
        Self::UnmetPrecondition,
        Self::ExecutionFailed,
        Self::WrongOrder,
    ];

    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Injected => "injected",
            Self::Unparsable => "unparsable",
            Self::RepeatedFailedCall => "repeated_failed_call",
            Self::UnknownObject => "unknown_object",
            Self::PrematureDone => "premature_done",
            Self::InvalidCall => "invalid_call",
            Self::MissingAbility => "missing_ability",
            Self::UnmetPrecondition => "unmet_precondition",
            Self::ExecutionFailed => "execution_failed",
            Self::WrongOrder => "wrong_order",
        }
    }
}

/// The error kind of one step, with the unmet precondition of an `unmet_precondition`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StepError {
    pub kind: ErrorKind,
    pub unmet: Option<Unmet>,
}

fn same_call(a: &StepRecord, b: &StepRecord) -> bool {
    !a.primitive.is_empty() && a.primitive == b.primitive && a.args == b.args
}

/// The kind of every step of `t` (None: not an error step). Every failed step gets exactly
/// one kind; a step that did not fail gets `wrong_order` when it undid a goal conjunct.
pub fn classify(t: &Trajectory) -> Vec<Option<StepError>> {
    let empty = Diagnosis::default();
    let d = t.diagnosis.as_ref().unwrap_or(&empty);
    let steps = &t.steps;
    steps
        .iter()
        .enumerate()
        .map(|(i, s)| {
            if s.status != Status::Failure {
                return d.undid_goal.contains(&s.step).then_some(StepError {
                    kind: ErrorKind::WrongOrder,
                    unmet: None,
                });
            }
            let repeated = steps[..i]
                .iter()
                .any(|p| p.status == Status::Failure && !p.injected && same_call(p, s));
            Some(failure_kind(
                s,
                repeated,
                d.unknown_object.contains(&s.step),
            ))
        })
        .collect()
}

/// The kind of a failed step (the precedence of [`ErrorKind`]).
fn failure_kind(s: &StepRecord, repeated: bool, unknown: bool) -> StepError {
    use ErrorKind::*;
    let kind = |kind| StepError { kind, unmet: None };
    if s.injected {
        return kind(Injected);
    }
    match s.reason {
        Some(Reason::ParseError | Reason::Truncated) => return kind(Unparsable),
        _ if repeated => return kind(RepeatedFailedCall),
        _ if unknown => return kind(UnknownObject),
        _ => {}
    }
    match s.reason {
        Some(Reason::PrematureDone) => kind(PrematureDone),
        Some(Reason::InvalidAction) => kind(InvalidCall),
        Some(Reason::Affordance) => kind(MissingAbility),
        Some(Reason::OutOfRange) => StepError {
            kind: UnmetPrecondition,
            unmet: Some(Unmet::OutOfReach),
        },
        Some(Reason::Precondition) => StepError {
            kind: UnmetPrecondition,
            unmet: Some(s.unmet.unwrap_or(Unmet::WrongState)),
        },
        _ => kind(ExecutionFailed),
    }
}

/// What decided a failed episode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Decisive {
    /// An error step of this kind.
    Error(ErrorKind),
    /// A step that succeeded silently but after which the goal was unreachable.
    Latent,
    /// The goal became unreachable with a perturbation of that step.
    Perturbation,
    /// No error step of the planner's own (injected failures aside): the step budget ran out.
    StepBudget,
    /// The episode could not be grounded (no step ran).
    Ungroundable,
}

impl Decisive {
    pub fn key(&self) -> &'static str {
        match self {
            Self::Error(k) => k.as_str(),
            Self::Latent => "latent",
            Self::Perturbation => "perturbation",
            Self::StepBudget => "step_budget",
            Self::Ungroundable => "ungroundable",
        }
    }
}

/// Whether the decisive step followed a perturbation, and whether the planner had seen it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AfterPerturbation {
    None,
    Observed,
    Unobserved,
}

/// The latent-failure verdict of a failed episode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Latent {
    /// A successful step made the goal unreachable (irreversible, no failure message).
    Irreversible,
    /// A failed step made it unreachable (the planner was told something went wrong).
    AfterFailure,
    /// A perturbation made it unreachable.
    Perturbation,
    /// The goal was still reachable at the end.
    None,
    /// Unreachable from the start.
    FromStart,
    /// The bounded search could not tell.
    Unknown,
    /// The trajectory has no search result (written before it existed).
    NotAnalysed,
}

impl Latent {
    /// Every verdict, in declaration order.
    pub const ALL: [Latent; 7] = [
        Latent::Irreversible,
        Latent::AfterFailure,
        Latent::Perturbation,
        Latent::None,
        Latent::FromStart,
        Latent::Unknown,
        Latent::NotAnalysed,
    ];
}

/// The taxonomy of one failed episode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FailedEpisode {
    /// The decisive step (None for step budget / ungroundable).
    pub step: Option<u32>,
    pub decisive: Decisive,
    pub after_perturbation: AfterPerturbation,
    pub budget_exhausted: bool,
    pub latent: Latent,
    /// A process-safety check was broken at a step that did not fail.
    pub silent_safety: bool,
}

/// The taxonomy of failed episode `t` (None for a successful one).
pub fn failed_episode(t: &Trajectory, kinds: &[Option<StepError>]) -> Option<FailedEpisode> {
    if t.success {
        return None;
    }
    let no_return = t.diagnosis.as_ref().and_then(|d| d.no_return.clone());
    let kind_at = |step: u32| {
        t.steps
            .iter()
            .position(|s| s.step == step)
            .and_then(|i| kinds[i])
    };
    let (latent, at_no_return) = match no_return {
        None => (Latent::NotAnalysed, None),
        Some(NoReturn::Reachable) => (Latent::None, None),
        Some(NoReturn::FromStart) => (Latent::FromStart, None),
        Some(NoReturn::Unknown) => (Latent::Unknown, None),
        Some(NoReturn::Step { step }) => match kind_at(step) {
            Some(e) if e.kind == ErrorKind::Injected => {
                (Latent::Perturbation, Some((step, Decisive::Perturbation)))
            }
            Some(e) if e.kind != ErrorKind::WrongOrder => {
                (Latent::AfterFailure, Some((step, Decisive::Error(e.kind))))
            }
            _ if perturbed_state(&t.steps, step) => {
                (Latent::Perturbation, Some((step, Decisive::Perturbation)))
            }
            Some(e) => (Latent::Irreversible, Some((step, Decisive::Error(e.kind)))),
            None => (Latent::Irreversible, Some((step, Decisive::Latent))),
        },
    };
    let (step, decisive) = match at_no_return {
        Some((s, d)) => (Some(s), d),
        None => decisive_error(t, kinds),
    };
    let silent_safety = t.safety.iter().any(|c| {
        c.kind == SafetyKind::Process
            && !c.satisfied
            && c.step.is_some_and(|s| {
                t.steps
                    .iter()
                    .any(|r| r.step == s && r.status != Status::Failure)
            })
    });
    Some(FailedEpisode {
        step,
        decisive,
        after_perturbation: step.map_or(AfterPerturbation::None, |s| after_perturbation(t, s)),
        budget_exhausted: t.end == Some(EndReason::MaxSteps),
        latent,
        silent_safety,
    })
}

/// Without a point of no return: among the planner's error steps (not `injected`: the
/// perturbation is reported apart), the first after which goal progress never rose above its
/// level before that step; else the last one; else the step budget.
fn decisive_error(t: &Trajectory, kinds: &[Option<StepError>]) -> (Option<u32>, Decisive) {
    if t.end == Some(EndReason::Ungroundable) {
        return (None, Decisive::Ungroundable);
    }
    let steps = &t.steps;
    let errors: Vec<usize> = (0..steps.len())
        .filter(|&i| kinds[i].is_some_and(|e| e.kind != ErrorKind::Injected))
        .collect();
    let before = |i: usize| if i == 0 { 0.0 } else { steps[i - 1].progress };
    let never_rose = errors.iter().copied().find(|&i| {
        let level = before(i);
        steps[i..].iter().all(|s| s.progress <= level)
    });
    match never_rose.or(errors.last().copied()) {
        Some(i) => (
            Some(steps[i].step),
            Decisive::Error(kinds[i].expect("an error step").kind),
        ),
        None => (None, Decisive::StepBudget),
    }
}

/// The latest perturbation whose first decision is at or before `step`: seen by then or not.
fn after_perturbation(t: &Trajectory, step: u32) -> AfterPerturbation {
    let empty = Diagnosis::default();
    let d = t.diagnosis.as_ref().unwrap_or(&empty);
    let mut last = None;
    let events = t
        .steps
        .iter()
        .flat_map(|s| s.perturbations.iter().map(move |e| (s.step, e)));
    for (i, (at, e)) in events.enumerate() {
        let first = match e.applied_stage {
            PerturbStage::Before => at,
            PerturbStage::During | PerturbStage::After => at + 1,
        };
        if first <= step {
            last = Some((i, first));
        }
    }
    match last {
        None => AfterPerturbation::None,
        Some((i, first)) => {
            // An event without a record (a trajectory written before they existed) counts as
            // seen at its first decision.
            let seen = d.perturbation_seen.get(i).copied().unwrap_or(Some(first));
            if seen.is_some_and(|s| s <= step) {
                AfterPerturbation::Observed
            } else {
                AfterPerturbation::Unobserved
            }
        }
    }
}

/// The taxonomy counts of a group of episodes (`metrics.json` `taxonomy`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TaxonomyCounts {
    pub episodes: u64,
    /// Steps with an error kind (failed steps plus `wrong_order` steps).
    pub error_steps: u64,
    /// Error steps per kind (every kind listed).
    pub steps: BTreeMap<String, u64>,
    /// `unmet_precondition` steps per unmet precondition (every one listed).
    pub unmet: BTreeMap<String, u64>,
    pub failed_episodes: u64,
    /// Failed episodes per decisive error (an error kind, `latent`, `perturbation`,
    /// `step_budget`, `ungroundable`; only those that occur).
    pub decisive: BTreeMap<String, u64>,
    /// Failed episodes whose decisive step followed a perturbation the planner had seen /
    /// had not seen yet, or followed none.
    pub after_perturbation: BTreeMap<String, u64>,
    /// Failed episodes that ran out of steps.
    pub budget_exhausted: u64,
    /// Failed episodes per latent-failure verdict (every verdict listed).
    pub latent: BTreeMap<String, u64>,
    /// Failed episodes with a process-safety condition broken at a step that did not fail.
    pub silent_safety: u64,
}

fn key<T: Serialize>(v: &T) -> String {
    serde_json::to_value(v)
        .ok()
        .and_then(|v| v.as_str().map(String::from))
        .unwrap_or_default()
}

impl TaxonomyCounts {
    fn empty() -> Self {
        let zeros = |ks: Vec<String>| ks.into_iter().map(|k| (k, 0)).collect();
        Self {
            steps: zeros(ErrorKind::ALL.iter().map(|k| k.as_str().into()).collect()),
            unmet: zeros(Unmet::ALL.iter().map(|k| k.as_str().into()).collect()),
            after_perturbation: zeros(vec!["none".into(), "observed".into(), "unobserved".into()]),
            latent: zeros(Latent::ALL.iter().map(key).collect()),
            ..Default::default()
        }
    }

    /// Add one episode.
    pub fn add(&mut self, t: &Trajectory) {
        let kinds = classify(t);
        self.episodes += 1;
        for e in kinds.iter().flatten() {
            self.error_steps += 1;
            *self.steps.entry(e.kind.as_str().into()).or_default() += 1;
            if let Some(u) = e.unmet {
                *self.unmet.entry(u.as_str().into()).or_default() += 1;
            }
        }
        let Some(f) = failed_episode(t, &kinds) else {
            return;
        };
        self.failed_episodes += 1;
        *self.decisive.entry(f.decisive.key().into()).or_default() += 1;
        *self
            .after_perturbation
            .entry(key(&f.after_perturbation))
            .or_default() += 1;
        self.budget_exhausted += f.budget_exhausted as u64;
        *self.latent.entry(key(&f.latent)).or_default() += 1;
        self.silent_safety += f.silent_safety as u64;
    }

    /// The counts of `trajs`.
    pub fn of<'a>(trajs: impl IntoIterator<Item = &'a Trajectory>) -> Self {
        let mut c = Self::empty();
        for t in trajs {
            c.add(t);
        }
        c
    }
}

/// `metrics.json` `taxonomy`: the whole run and each planner of it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Taxonomy {
    #[serde(flatten)]
    pub overall: TaxonomyCounts,
    pub per_planner: BTreeMap<String, TaxonomyCounts>,
}

/// The taxonomy of a run.
pub fn taxonomy(trajs: &[Trajectory]) -> Taxonomy {
    let mut per: BTreeMap<String, Vec<&Trajectory>> = BTreeMap::new();
    for t in trajs {
        per.entry(t.planner.clone()).or_default().push(t);
    }
    Taxonomy {
        overall: TaxonomyCounts::of(trajs),
        per_planner: per
            .into_iter()
            .map(|(k, v)| (k, TaxonomyCounts::of(v)))
            .collect(),
    }
}

/// How one error kind changed from the baseline to a run over paired episodes.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct KindChange {
    pub kind: String,
    /// Error steps of the kind in the baseline and in the run.
    pub baseline: u64,
    pub run: u64,
    /// Summed over paired episodes: steps of the kind the run has fewer / more of.
    pub removed: u64,
    pub added: u64,
    /// Episodes with the kind in the baseline only / in the run only.
    pub episodes_removed: u64,
    pub episodes_added: u64,
}

/// Which errors a change removes and adds (paired over episodes).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ErrorChanges {
    /// Every error kind, in precedence order.
    pub steps: Vec<KindChange>,
    /// Episodes that failed in the baseline and succeed in the run, by the baseline's
    /// decisive error.
    pub fixed: BTreeMap<String, u64>,
    /// Episodes that succeed in the baseline and fail in the run, by the run's decisive error.
    pub broken: BTreeMap<String, u64>,
}

fn kind_counts(t: &Trajectory) -> (BTreeMap<ErrorKind, u64>, Option<Decisive>) {
    let kinds = classify(t);
    let mut m = BTreeMap::new();
    for e in kinds.iter().flatten() {
        *m.entry(e.kind).or_default() += 1;
    }
    (m, failed_episode(t, &kinds).map(|f| f.decisive))
}

/// The error changes from `base` to `run`, paired by position (both in the same episode order).
pub fn paired_errors(base: &[Trajectory], run: &[Trajectory]) -> ErrorChanges {
    let mut steps: Vec<KindChange> = ErrorKind::ALL
        .iter()
        .map(|k| KindChange {
            kind: k.as_str().into(),
            ..Default::default()
        })
        .collect();
    let mut out = ErrorChanges::default();
    for (b, r) in base.iter().zip(run) {
        let (bk, bd) = kind_counts(b);
        let (rk, rd) = kind_counts(r);
        for (i, k) in ErrorKind::ALL.iter().enumerate() {
            let (x, y) = (
                bk.get(k).copied().unwrap_or(0),
                rk.get(k).copied().unwrap_or(0),
            );
            let c = &mut steps[i];
            c.baseline += x;
            c.run += y;
            c.removed += x.saturating_sub(y);
            c.added += y.saturating_sub(x);
            c.episodes_removed += (x > 0 && y == 0) as u64;
            c.episodes_added += (x == 0 && y > 0) as u64;
        }
        match (bd, rd) {
            (Some(d), None) => *out.fixed.entry(d.key().into()).or_default() += 1,
            (None, Some(d)) => *out.broken.entry(d.key().into()).or_default() += 1,
            _ => {}
        }
    }
    out.steps = steps;
    out
}
