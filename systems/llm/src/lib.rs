//! `dynaplan_llm`: an OpenAI-compatible chat-completions client for the
//! dynaplan batch simulator.
//!
//! - [`LlmPool`]: non-blocking `submit` / `try_take` / `wait_any` over a private
//!   tokio runtime, for a bevy world that must keep stepping while hundreds of
//!   requests are in flight.
//! - [`LlmClient`]: the same client as a plain `async fn chat`.
//! - Retries with exponential backoff on 429, 5xx, timeouts and transport
//!   errors, honouring `Retry-After`; failures are [`AgentFault`] values.
//! - A persistent redb response cache keyed by the exact request.
//! - [`extract_json_object`]: tolerant parsing of a model's JSON answer.
//! - Feature `testing`: [`testing::ScriptedServer`], a scripted
//!   OpenAI-compatible HTTP/1.1 server for tests.

#![warn(missing_docs)]

mod cache;
mod client;
mod config;
mod extract;
mod outcome;
mod pool;
mod request;
mod response;
#[cfg(feature = "testing")]
pub mod testing;

pub use cache::CacheStats;
pub use client::{LlmClient, LlmError};
pub use config::{
    ClientConfig, Constrain, DEFAULT_API_KEY_ENV, DEFAULT_MAX_REPLY_BYTES, DEFAULT_TIMEOUT_SECS,
    ImageMode,
};
pub use extract::{ExtractError, extract_json_object, reasoning_block};
pub use outcome::{AgentFault, ChatOutcome, ChatReply, FINISH_LENGTH, FaultKind, RequestCounts};
pub use pool::{LlmPool, PoolInner, Ticket};
pub use request::{
    ChatRequest, ImagePng, JsonSchema, SchemaForm, Wire, request_body, request_body_with,
};
