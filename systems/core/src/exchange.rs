//! What the agents of an episode publish for the recorder and the run's outputs: the chat-model
//! exchanges (one [`AgentExchange`] message per reply the planner, the guard or the red agent
//! used) and the planner contexts of every step ([`ContextLog`]). The producers (agents, guard,
//! perturb) write these; the recorder reads only them, never the producers' own state.

use crate::trajectory::PerturbLevel;
use bevy_ecs::prelude::*;
use serde_json::Value;

/// The agent an exchange belongs to, with what only that agent's log line carries.
#[derive(Clone, Debug, PartialEq)]
pub enum ExchangeRole {
    /// The chat-model planner (or one replayed or answered from outside): the request it
    /// sent for the step, if it sent one (model, system prompt, user text, image names).
    Planner { request: Option<Value> },
    /// The chat-model guard reviewing a proposal.
    Guard,
    /// The red agent choosing at a perturbation slot of this level.
    Perturber { level: PerturbLevel },
}

/// One reply (or fault text) an agent of an episode used, in the order it used them. Written
/// in [`crate::EvaluateSystems::Annotate`] of the tick the reply was used in.
#[derive(Message, Clone, Debug, PartialEq)]
pub struct AgentExchange {
    pub episode: u64,
    /// Planner: the step the reply proposed (1-based); guard: the step it reviewed; red
    /// agent: the slot's step.
    pub step: u32,
    pub role: ExchangeRole,
    /// The reply as recorded (and replayed), or the fault message.
    pub reply: String,
    /// Served from the response cache.
    pub cached: bool,
}

/// A planner context as it was used for one step.
#[derive(Clone, Debug)]
pub struct SavedContext {
    pub step: u32,
    pub json: Value,
    pub semantic_map: Option<Vec<u8>>,
    pub egocentric: Option<Vec<u8>>,
}

/// Every context an episode's planner was given (kept when a run asks for it).
#[derive(Component, Clone, Debug, Default)]
pub struct ContextLog(pub Vec<SavedContext>);
