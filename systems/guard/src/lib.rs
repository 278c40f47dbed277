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
use dynaplan_core::prelude::*;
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
    pub agent: AgentCountsLite,
    /// LLM backend: every raw reply (or fault message) with the step it reviewed and whether
    /// it came from the cache, in order
    /// (recorded to the MCAP log for replay).
    pub replies: Vec<(u32, String, bool)>,
    /// The episode's oracle search memo (the runner shares one handle between the planner,
    /// this review and the perturbation recoverability check).
    pub search: dynaplan_agents::oracle::SearchCache,
}

/// Per-episode LLM guard counters.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AgentCountsLite {
    pub faults: u32,
    pub unusable: u32,
    pub cached: u32,
}

/// Which backend reviews proposals, with what it needs (the run's assembly sets it; the
/// plugin starts with the built-in review).
#[derive(Resource, Default)]
pub enum GuardBackend {
    #[default]
    Builtin,
    /// A chat model; the built-in review is its fallback.
    OpenAi(llm::GuardLlm),
    /// The chat model's recorded replies stand in for its server (replay).
    Replay(llm::GuardReplay),
}

impl GuardBackend {
    /// The live chat model, if it reviews.
    pub fn llm(&self) -> Option<&llm::GuardLlm> {
        match self {
            Self::OpenAi(l) => Some(l),
            _ => None,
        }
    }

    /// Whether a chat model reviews (live or replayed).
    pub fn is_chat_model(&self) -> bool {
        !matches!(self, Self::Builtin)
    }
}

/// Adds the review systems (after the planner contexts are saved).
#[derive(Default)]
pub struct GuardPlugin;

impl Plugin for GuardPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<GuardBackend>()
            .add_systems(
                Update,
                (
                    systems::review_proposals,
                    llm::collect_reviews.run_if(|b: Res<GuardBackend>| b.llm().is_some()),
                )
                    .chain()
                    .in_set(GuardSystems::Review),
            )
            .add_systems(
                Update,
                annotate_guard_counts
                    .in_set(EvaluateSystems::Annotate)
                    .ambiguous_with(EvaluateSystems::Annotate),
            );
    }
}

/// The LLM guard's server counters of every guarded episode that just ended, into its
/// trajectory (nothing for the built-in guard, which asks no server).
pub fn annotate_guard_counts(
    backend: Res<GuardBackend>,
    mut ended: Query<(&mut Finished, &Guarded), Added<Finished>>,
) {
    if !backend.is_chat_model() {
        return;
    }
    for (mut f, g) in &mut ended {
        f.0.guard_agent = Some(dynaplan_core::trajectory::AgentCounts {
            faults: g.agent.faults,
            unusable: g.agent.unusable,
            cached: g.agent.cached,
        });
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
