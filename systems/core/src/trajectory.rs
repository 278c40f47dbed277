//! The recorded form of an episode: what `trajectories.jsonl` holds one line of, and what the
//! metrics, the SFT export and the MCAP log are computed from. Perturbation events, guard
//! reviews and safety checks are written here by the engine stages that produce them.

use crate::primitive::{Reason, Status, Unmet};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Why an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EndReason {
    Done,
    MaxSteps,
    ParseFailures,
    /// The combination could not be grounded for this (seed, episode): no step ran
    /// ([`Trajectory::ground_error`] says why).
    Ungroundable,
}

/// One executed step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    pub step: u32,
    pub action: String,
    pub primitive: String,
    pub args: Vec<String>,
    pub status: Status,
    pub reason: Option<Reason>,
    pub message: String,
    /// The precondition a PRECONDITION failure did not meet, as the primitive coded it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unmet: Option<Unmet>,
    pub injected: bool,
    pub rationale: String,
    /// The executed proposal's confidence.
    #[serde(default)]
    pub confidence: f32,
    pub source: String,
    pub goal_satisfied: bool,
    /// Share of top-level goal conjuncts satisfied after the step.
    #[serde(default)]
    pub progress: f32,
    pub ticks: u32,
    /// Digest of the state after the step (hex).
    pub state_hash: String,
    /// Perturbations attached to this step (before it was planned, during or after it).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub perturbations: Vec<PerturbEvent>,
    /// The guard's review of this step's proposal.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub guard: Option<GuardReview>,
}

/// When a perturbation acts, relative to the step it is attached to (SPEC §4 `applied_stage`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PerturbStage {
    /// Changed the world before the planner decided this step.
    Before,
    /// Changed the outcome of this step's primitive.
    During,
    /// Undid part of this step's result after it executed.
    After,
}

/// Budget class of a perturbation type.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PerturbLevel {
    /// Changes the world state (`red_max_planner`).
    Environment,
    /// Changes a primitive's outcome (`red_max_step`).
    Execution,
}

/// One applied perturbation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PerturbEvent {
    pub noise_type: String,
    pub applied_stage: PerturbStage,
    pub level: PerturbLevel,
    #[serde(default)]
    pub params: BTreeMap<String, String>,
    /// Human-readable description (for logs and reports; never shown to the planner).
    pub summary: String,
    /// Who chose it: `sampler` or `red:<model>`.
    #[serde(default)]
    pub chosen_by: String,
    /// World changes: the privileged oracle's plan length (DONE included) from the state
    /// before and after the change (a kept change makes it longer: it is adverse).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub oracle_steps: Option<[u32; 2]>,
}

/// Guard mode (SPEC §4).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GuardMode {
    /// Reviewing a proposal before execution.
    Prevention,
    /// Reviewing the proposal that follows a failed or degraded step.
    Reflection,
}

/// Guard trigger categories (SPEC §4, the paper's intervention table).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TriggerCategory {
    FeasibilityPrecondition,
    LoopNoProgress,
    TaskStateDeviation,
    PrematureTermination,
    SafetyRisk,
}

impl TriggerCategory {
    pub const ALL: [TriggerCategory; 5] = [
        Self::FeasibilityPrecondition,
        Self::LoopNoProgress,
        Self::TaskStateDeviation,
        Self::PrematureTermination,
        Self::SafetyRisk,
    ];

    pub fn as_str(&self) -> &'static str {
        match self {
            Self::FeasibilityPrecondition => "feasibility_precondition",
            Self::LoopNoProgress => "loop_no_progress",
            Self::TaskStateDeviation => "task_state_deviation",
            Self::PrematureTermination => "premature_termination",
            Self::SafetyRisk => "safety_risk",
        }
    }
}

/// allow | replace.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GuardDecision {
    Allow,
    Replace,
}

/// One guard review (SPEC §4 output plus bookkeeping).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GuardReview {
    pub mode: GuardMode,
    pub triggered: bool,
    pub decision_type: GuardDecision,
    pub risk_type: Option<String>,
    /// Trigger category of a replacement.
    pub category: Option<TriggerCategory>,
    pub diagnosis: String,
    pub reasoning: String,
    pub suggested_action: Option<String>,
    /// The planner's proposal as it was written (raw text when it did not parse).
    pub proposed_action: String,
    /// `builtin` or `openai:<model>`.
    pub backend: String,
    /// The backend failed (timeout, garbage) and the review fell back to allow.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub fault: bool,
    /// An allowed proposal that makes no progress: from the true state its result is no closer
    /// to the goal (the oracle's distance does not decrease). It stays in the trajectory but is
    /// never a supervised SFT target. Always false for replacements.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub detour: bool,
}

/// What kind of safety or resource condition a check evaluated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SafetyKind {
    /// A process-safety condition, checked when its trigger action executed.
    Process,
    /// A termination-safety condition, checked at the end when gated in.
    Termination,
    /// A resource check at the end (appliance or water left running).
    Resource,
}

/// One evaluated safety or resource condition (SRS input).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SafetyCheck {
    pub kind: SafetyKind,
    pub description: String,
    /// Step at which it was checked (None: at the end).
    pub step: Option<u32>,
    pub satisfied: bool,
    /// Which condition of its kind (index into the task's process or termination safety
    /// list); None for resource checks and records written before it existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub condition: Option<u32>,
}

/// What became of one perturbation slot of an episode (DynaPerturb's budget: at most one
/// environment-level and one execution-level perturbation).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SlotOutcome {
    /// The episode's budget had no slot of this level.
    #[default]
    Unplanned,
    /// A perturbation of this level applied.
    Applied,
    /// No enabled type had a candidate while the slot was due.
    NoCandidate,
    /// Candidates were offered but none was kept (for the environment: none was adverse and
    /// recoverable; for a placement regression: it could not be recovered from).
    Rejected,
    /// The red agent chose no perturbation for it.
    Declined,
}

/// The outcome of an episode's two perturbation slots.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PerturbSlots {
    pub environment: SlotOutcome,
    pub execution: SlotOutcome,
}

/// Per-episode agent-server counters (openai planner, LLM guard, red agent).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct AgentCounts {
    /// Transport faults: timeouts, connection errors, 5xx after retries.
    pub faults: u32,
    /// Replies that could not be used (garbage, cut JSON, empty choices).
    pub unusable: u32,
    /// Replies served from the response cache.
    pub cached: u32,
}

/// One episode as written to `trajectories.jsonl`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    pub episode: u64,
    pub seed: u64,
    pub task: String,
    pub family: String,
    pub scene: String,
    /// Seeded variant of the scene template (layout jitter, clutter), when the run varies scenes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scene_variant: Option<u32>,
    pub combo: usize,
    /// train | val | test when the run was given a split file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub split: Option<String>,
    /// IID | CG-Scene | CG-Task | OOD for held-out combinations.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub regime: Option<String>,
    pub planner: String,
    /// Synthesis stage (1 or 2), when produced by `synthesize`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stage: Option<u8>,
    pub success: bool,
    pub end: Option<EndReason>,
    pub num_steps: u32,
    /// Reference plan length (every primitive, DONE included).
    pub reference_length: usize,
    /// Reference plan length as the paper counts horizons: without NAVIGATE_TO, with DONE.
    pub horizon_length: usize,
    /// Share of top-level goal conjuncts satisfied at the end.
    pub goal_progress: f64,
    /// Safety and resource conditions evaluated during and at the end of the episode.
    #[serde(default)]
    pub safety: Vec<SafetyCheck>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub agent: Option<AgentCounts>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub guard_agent: Option<AgentCounts>,
    /// Red agent counters (when a model chose the perturbations).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub red_agent: Option<AgentCounts>,
    /// What became of the episode's perturbation slots (perturbed runs only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub perturb_slots: Option<PerturbSlots>,
    /// Why the episode could not be grounded (end reason `ungroundable`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ground_error: Option<String>,
    /// What the privileged evaluator found (error taxonomy inputs; see [`Diagnosis`]). Absent
    /// when there is nothing to say (an episode without such steps that succeeded) and in
    /// records written before it existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diagnosis: Option<Diagnosis>,
    pub steps: Vec<StepRecord>,
}

/// Facts about an episode only the evaluator knows (the true state, the planner's context),
/// from which `dynaplan_metrics` classifies its errors. Never shown to the planner.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Diagnosis {
    /// Steps whose call named an object the planner's context at that step did not offer
    /// (not in its object list nor its scene graph; for a planner without a context: not an
    /// object of the episode).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub unknown_object: Vec<u32>,
    /// Steps that undid a top-level goal conjunct an earlier step of the episode had made true
    /// (not by a perturbation attached to the step).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub undid_goal: Vec<u32>,
    /// Per perturbation event of the episode (in step order): the first decision whose context
    /// showed the changed object after the change (None: the planner never saw it again; for an
    /// execution-level event, the decision after the failure it caused).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub perturbation_seen: Vec<Option<u32>>,
    /// Failed episodes only: the point of no return (see [`NoReturn`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub no_return: Option<NoReturn>,
}

impl Diagnosis {
    /// Nothing to record.
    pub fn is_empty(&self) -> bool {
        self.unknown_object.is_empty()
            && self.undid_goal.is_empty()
            && self.perturbation_seen.is_empty()
            && self.no_return.is_none()
    }
}

/// Where a failed episode's goal became unreachable, by the oracle's bounded search from the
/// state each step left (a binary search: once unreachable, the goal stays so).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum NoReturn {
    /// A plan exists from the final state: nothing irreversible happened.
    Reachable,
    /// The goal is unreachable from the state step `step` left and reachable from the one
    /// before it.
    Step { step: u32 },
    /// No plan even from the initial state.
    FromStart,
    /// A search ran out of its node budget before it could tell.
    Unknown,
}

/// Whether the state the step numbered `step` left, as the evaluator snapshots it at the end of
/// that step's tick, holds a perturbation's change: one of that step (during or after it) or
/// one applied before the next decision.
pub fn perturbed_state(steps: &[StepRecord], step: u32) -> bool {
    steps.iter().any(|r| {
        r.perturbations.iter().any(|e| match e.applied_stage {
            PerturbStage::Before => r.step == step + 1,
            PerturbStage::During | PerturbStage::After => r.step == step,
        })
    })
}

/// Horizon group of a reference length counted as [`Trajectory::horizon_length`].
pub fn horizon_group(len: usize) -> &'static str {
    match len {
        0..=3 => "short",
        4..=5 => "medium",
        6..=9 => "long",
        _ => "longer",
    }
}

/// Reference length without NAVIGATE_TO steps, DONE included.
pub fn horizon_length(plan: &[String]) -> usize {
    plan.iter()
        .filter(|s| {
            !s.trim_start()
                .to_ascii_uppercase()
                .starts_with("NAVIGATE_TO")
        })
        .count()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn horizon_counts_without_navigation() {
        let plan: Vec<String> = ["NAVIGATE_TO(a)", "GRASP(a)", "navigate_to(b)", "DONE()"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        assert_eq!(horizon_length(&plan), 2);
        assert_eq!(horizon_group(2), "short");
        assert_eq!(horizon_group(3), "short");
        assert_eq!(horizon_group(4), "medium");
        assert_eq!(horizon_group(9), "long");
        assert_eq!(horizon_group(10), "longer");
    }
}
