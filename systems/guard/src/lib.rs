//! DynaGuard: privileged review of every proposal before it executes, in the `Guard` set.
//!
//! The review runs in one of two modes: *prevention* (the previous step went well; is this
//! proposal executable, safe and task-progressing?) and *reflection* (the previous step failed
//! or was degraded; does this proposal recover from it?). The outcome is `allow` or `replace`
//! with exactly one executable action, a risk type, one of five trigger categories, and a
//! diagnosis and reasoning written from what the robot can observe (no simulator field names).
//!
//! The built-in backend ([`builtin`]) uses privileged state: a symbolic dry run of the proposal,
//! the task's process-safety conditions and the oracle's shortest safe plan (whose next step is
//! the suggested correction). The `openai` backend ([`llm`]) asks a chat model with a review
//! context built from the same privileged facts, and validates its answer; an unusable answer
//! falls back to the built-in review and is counted.

pub mod builtin;
pub mod llm;
pub mod observe;
pub mod systems;

use bevy_app::{App, Plugin, Update};
use bevy_ecs::prelude::*;
use dynaplan_agents::role::{ChatModel, LlmRolePlugin};
use dynaplan_core::prelude::*;
use dynaplan_core::trajectory::AgentCounts;
use std::collections::{BTreeMap, VecDeque};

/// Guard state of one episode (present = the episode is guarded).
#[derive(Component, Clone, Debug, Default)]
pub struct Guarded {
    /// Oracle plan cache: the state key it starts from and (action, key after) pairs.
    pub(crate) plan_start: Option<u64>,
    pub(crate) plan: Vec<(Action, u64)>,
    /// Abstract keys of recently reviewed states (loop detection).
    pub(crate) recent: VecDeque<u64>,
    /// The step last reviewed and the state it was reviewed in (to tell what changed since).
    pub(crate) last_seen: Option<(u32, SimState)>,
    /// Step number whose proposal was last reviewed.
    pub reviewed: u32,
    /// Replacements per trigger category.
    pub corrections: BTreeMap<TriggerCategory, u32>,
    /// Reviews per mode.
    pub reviews: BTreeMap<&'static str, u32>,
    /// LLM backend: pending request and counters.
    pub(crate) pending: Option<(dynaplan_llm::Ticket, GuardReview, Option<Action>)>,
    pub agent: AgentCounts,
    /// LLM backend: the replies (or fault messages) used since the last publishing, which the
    /// MCAP log records for replay ([`dynaplan_agents::role`]).
    pub outbox: Vec<dynaplan_core::exchange::AgentExchange>,
    /// The episode's oracle search memo (the runner shares one handle between the planner,
    /// this review and the perturbation recoverability check).
    pub search: dynaplan_agents::oracle::SearchCache,
}

/// Adds the review systems (after the planner contexts are saved), and the chat-model guard's
/// role ([`llm::GuardRole`]; none until the run's assembly sets its [`ChatModel`]).
#[derive(Default)]
pub struct GuardPlugin;

impl Plugin for GuardPlugin {
    fn build(&self, app: &mut App) {
        app.add_plugins(LlmRolePlugin::<llm::GuardRole>::default())
            .add_systems(
                Update,
                (
                    systems::review_proposals,
                    llm::collect_reviews.run_if(ChatModel::<llm::GuardRole>::is_live),
                )
                    .chain()
                    .in_set(GuardSystems::Review),
            );
    }
}

/// Words the written diagnosis and reasoning must never contain (privileged machinery).
pub const PRIVILEGED_TERMS: &[&str] = &[
    "oracle",
    "simulator",
    "perturb",
    "red agent",
    "red-agent",
    "goal_satisfied",
    "injected",
    "privileged",
    "teacher",
    "bddl",
    "abstract key",
    "state hash",
];

/// Whether `text` is free of privileged terms.
pub fn is_observable_text(text: &str) -> bool {
    let t = text.to_ascii_lowercase();
    !PRIVILEGED_TERMS.iter().any(|w| t.contains(w))
}
