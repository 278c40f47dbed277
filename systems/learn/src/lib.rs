//! dynaplan learn: DynaPlanner-small, a compact trainable planner on the CPU.
//!
//! * [`features`] turns a planner context (SPEC §4 JSON, the only input) into tokens;
//! * [`model`] is the policy: a small transformer encoder with a primitive head and
//!   argument-pointer heads over the context's `object_list`, built on candle;
//! * [`train`] fits it to the SFT samples `dynaplan synthesize` writes ([`data`]), seeded and
//!   deterministic, optionally starting from an earlier checkpoint (staged SFT);
//! * [`planner`] runs a checkpoint in-process as a planner in the Decide set (`--planner
//!   model:DIR`), reading only its [`PlannerContext`](dynaplan_agents::context::PlannerContext);
//! * [`serve`] exposes it as an OpenAI-compatible `/v1/chat/completions` server.
//!
//! In-process and served decisions go through the same function
//! ([`model::Policy::reply_to_user_text`]) and the same reply parser, so both give the same
//! trajectories.

pub mod data;
pub mod features;
pub mod model;
pub mod planner;
pub mod serve;
pub mod train;

pub use model::{Decision, ModelConfig, Policy, Vocab};
pub use planner::{LearnPlugin, ModelBackend, ModelPlanner};
pub use train::{TrainOptions, TrainReport, train};

#[derive(Debug, thiserror::Error)]
pub enum LearnError {
    #[error("{0}")]
    Input(String),
    #[error("{path}: {message}")]
    Io { path: String, message: String },
    #[error("model: {0}")]
    Model(String),
    /// A context over the model's size bounds (`features::MAX_OBJECTS`, `MAX_TOKENS`).
    #[error("{0}")]
    TooLarge(String),
}
