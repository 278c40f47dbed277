//! Results of a chat request: a reply or a fault, both plain values.

use serde::{Deserialize, Serialize};

/// The finish reason a server gives when output was cut at `max_tokens`.
pub const FINISH_LENGTH: &str = "length";

/// A successful chat completion (possibly cut: see [`ChatReply::is_cut`]).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ChatReply {
    /// `choices[0].message.content` (empty when the server sent `null`, as a reasoning
    /// model cut at the token limit does).
    pub content: String,
    /// `choices[0].finish_reason` (`"stop"`, `"length"`, ...).
    pub finish_reason: Option<String>,
    /// The reasoning text a server returned beside the content
    /// (`message.reasoning_content`, as vLLM's reasoning parsers and DeepSeek send it, or
    /// `message.reasoning`).
    #[serde(default)]
    pub reasoning: Option<String>,
    /// `usage.prompt_tokens`, when the server reported it.
    #[serde(default)]
    pub prompt_tokens: Option<u32>,
    /// `usage.completion_tokens`, when the server reported it.
    #[serde(default)]
    pub completion_tokens: Option<u32>,
    /// The request had images but was sent as text only (`ImageMode::Off`, or the `Auto`
    /// fallback after a server rejected image parts).
    #[serde(default)]
    pub images_dropped: bool,
    /// Served from the persistent cache (no HTTP call was made).
    pub cached: bool,
    /// HTTP attempts made (0 for a cache hit).
    pub attempts: u32,
    /// Wall time from the start of the call to its end, including waiting for a
    /// concurrency slot and backoff.
    pub latency_ms: u64,
}

impl ChatReply {
    /// `finish_reason == "length"`: the output was cut at `max_tokens`.
    pub fn is_cut(&self) -> bool {
        self.finish_reason.as_deref() == Some(FINISH_LENGTH)
    }
}

/// What went wrong with a request.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum FaultKind {
    /// An attempt exceeded [`ClientConfig::timeout`](crate::ClientConfig::timeout).
    Timeout,
    /// The server answered with this non-2xx status.
    Http(u16),
    /// Connection refused/reset, DNS, TLS or another transport error.
    Transport,
    /// A 2xx body that is not JSON or not the chat-completions shape.
    BadBody,
    /// A chat-completions body with an empty `choices` array.
    EmptyChoices,
    /// The reply body went past [`ClientConfig::max_reply_bytes`](crate::ClientConfig::max_reply_bytes)
    /// (declared or streamed); reading stopped there.
    ReplyTooLarge,
    /// The request task ended without an outcome (a bug or runtime shutdown).
    Internal,
}

impl FaultKind {
    /// HTTP 401 or 403: the server refused the credentials (or their absence).
    pub fn is_auth(self) -> bool {
        matches!(self, Self::Http(401 | 403))
    }
}

/// Counters of a client's finished requests.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RequestCounts {
    /// Requests that ended (a reply, a cache hit or a fault).
    pub finished: u64,
    /// Requests that ended in an HTTP 401 or 403.
    pub auth_failures: u64,
    /// Replies from the server (not the cache) that reported `usage.prompt_tokens`.
    pub with_usage: u64,
    /// The sum of their `usage.prompt_tokens`.
    pub prompt_tokens: u64,
}

impl RequestCounts {
    /// At least one request ended and every one was refused for authentication.
    pub fn all_auth_failures(&self) -> bool {
        self.finished > 0 && self.auth_failures == self.finished
    }

    /// Mean server-reported prompt tokens per request, if any reply reported them.
    pub fn mean_prompt_tokens(&self) -> Option<f64> {
        (self.with_usage > 0).then(|| self.prompt_tokens as f64 / self.with_usage as f64)
    }
}

/// A failed request, after all allowed attempts.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, thiserror::Error)]
#[error("{kind:?} after {attempts} attempt(s): {message}")]
pub struct AgentFault {
    /// Kind of the last failure.
    pub kind: FaultKind,
    /// HTTP attempts made.
    pub attempts: u32,
    /// Human-readable description of the last failure (never contains the API key).
    pub message: String,
    /// Wall time from the start of the call to its end.
    pub latency_ms: u64,
}

/// Outcome of one chat request.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum ChatOutcome {
    /// The server produced a completion (check [`ChatReply::is_cut`]).
    Ok(ChatReply),
    /// The request failed.
    Fault(AgentFault),
}

impl ChatOutcome {
    /// The reply, if any.
    pub fn reply(&self) -> Option<&ChatReply> {
        match self {
            Self::Ok(r) => Some(r),
            Self::Fault(_) => None,
        }
    }

    /// The fault, if any.
    pub fn fault(&self) -> Option<&AgentFault> {
        match self {
            Self::Ok(_) => None,
            Self::Fault(f) => Some(f),
        }
    }

    /// The reply content, if any.
    pub fn content(&self) -> Option<&str> {
        self.reply().map(|r| r.content.as_str())
    }

    /// `true` for [`ChatOutcome::Ok`].
    pub fn is_ok(&self) -> bool {
        matches!(self, Self::Ok(_))
    }

    /// HTTP attempts made.
    pub fn attempts(&self) -> u32 {
        match self {
            Self::Ok(r) => r.attempts,
            Self::Fault(f) => f.attempts,
        }
    }

    /// Converts into a `Result`.
    pub fn into_result(self) -> Result<ChatReply, AgentFault> {
        match self {
            Self::Ok(r) => Ok(r),
            Self::Fault(f) => Err(f),
        }
    }
}
