//! Client configuration.

use std::path::PathBuf;
use std::time::Duration;

use serde::{Deserialize, Serialize};

/// Name of the environment variable read for the API key when
/// [`ClientConfig::api_key_env`] is `None`.
pub const DEFAULT_API_KEY_ENV: &str = "OPENAI_API_KEY";

/// Constrained decoding of the reply.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Constrain {
    /// No `response_format`.
    #[default]
    None,
    /// `response_format: {"type": "json_object"}`: any JSON object.
    Json,
    /// The request's JSON schema ([`ChatRequest::schema`](crate::ChatRequest::schema)) as
    /// `response_format: {"type": "json_schema", "json_schema": {"name", "schema", "strict"}}`
    /// (OpenAI, vLLM, llama.cpp's `llama-server`). A server that rejects that form with a 400,
    /// 422 or 500 naming `response_format` or `json_schema` gets llama-cpp-python's form,
    /// `{"type": "json_object", "schema": ...}`, for the rest of the run (one warning). A
    /// request without a schema falls back to [`Constrain::Json`].
    Schema,
}

impl std::str::FromStr for Constrain {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "none" => Ok(Self::None),
            "json" => Ok(Self::Json),
            "schema" => Ok(Self::Schema),
            other => Err(format!(
                "unknown constraint `{other}` (expected schema, json or none)"
            )),
        }
    }
}

/// Whether requests carry their images.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ImageMode {
    /// Send image parts; when a server rejects a request with images (HTTP 400, 415, 422 or
    /// 500, with an error that names the content: image, list, content, multimodal, vision)
    /// and accepts the same request as text only, send text only for the rest of the run
    /// (one warning on stderr).
    #[default]
    Auto,
    /// Always send image parts.
    On,
    /// Never send image parts: the user content is a plain string.
    Off,
}

impl std::str::FromStr for ImageMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(Self::Auto),
            "on" => Ok(Self::On),
            "off" => Ok(Self::Off),
            other => Err(format!(
                "unknown image mode `{other}` (expected auto, on or off)"
            )),
        }
    }
}

/// Default time limit of one HTTP attempt, in seconds.
pub const DEFAULT_TIMEOUT_SECS: u64 = 300;

/// Configuration of an OpenAI-compatible chat-completions client.
///
/// The configuration never holds the API key itself, only the *name* of the
/// environment variable that holds it; the key is read once when a client is
/// built and is kept out of `Debug` output, logs, fault messages and the cache.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClientConfig {
    /// Base URL of the API, e.g. `http://127.0.0.1:8000/v1`. Requests go to
    /// `{base_url}/chat/completions` (a trailing `/` is ignored).
    pub base_url: String,
    /// Model name sent in every request body.
    pub model: String,
    /// Name of the environment variable that holds the API key;
    /// `None` means [`DEFAULT_API_KEY_ENV`]. An unset or empty variable means
    /// "no key": no `Authorization` header is sent.
    pub api_key_env: Option<String>,
    /// Sampling temperature sent in every request body.
    pub temperature: f64,
    /// `max_tokens` sent in every request body.
    pub max_tokens: u32,
    /// Time limit of one HTTP attempt (connect, send, and read the whole body).
    pub timeout: Duration,
    /// Retries after the first attempt, for 429, 5xx, timeouts and transport errors.
    pub max_retries: u32,
    /// Backoff before retry `n` (1-based) is `backoff_base * 2^(n-1)` plus up to 25 %
    /// jitter, unless the server sent `Retry-After`.
    pub backoff_base: Duration,
    /// Upper bound on any single wait between attempts (including `Retry-After`).
    pub max_backoff: Duration,
    /// Most HTTP requests in flight at once (a semaphore); at least 1.
    pub max_in_flight: usize,
    /// Constrained decoding: `response_format` sent with every request (see [`Constrain`]).
    #[serde(default)]
    pub constrain: Constrain,
    /// Whether image parts are sent (see [`ImageMode`]).
    #[serde(default)]
    pub images: ImageMode,
    /// A reasoning model (OpenAI o-series style): the body carries `max_completion_tokens`
    /// instead of `max_tokens` and no `temperature`. Also switched on for the rest of the run
    /// when a server rejects `max_tokens` or `temperature` in a way that names them.
    #[serde(default)]
    pub reasoning_model: bool,
    /// Persistent response cache file (redb); `None` disables the cache.
    pub cache_path: Option<PathBuf>,
    /// Largest reply body read, in bytes: a longer (or endless, streaming) body is cut there
    /// and the attempt ends in [`FaultKind::ReplyTooLarge`](crate::FaultKind::ReplyTooLarge).
    #[serde(
        default = "default_max_reply_bytes",
        skip_serializing_if = "is_default_max_reply_bytes"
    )]
    pub max_reply_bytes: usize,
}

/// Default of [`ClientConfig::max_reply_bytes`]: 8 MiB, far above any chat completion.
pub const DEFAULT_MAX_REPLY_BYTES: usize = 8 << 20;

fn default_max_reply_bytes() -> usize {
    DEFAULT_MAX_REPLY_BYTES
}

fn is_default_max_reply_bytes(n: &usize) -> bool {
    *n == DEFAULT_MAX_REPLY_BYTES
}

impl ClientConfig {
    /// A configuration with the given endpoint and model and default settings
    /// (temperature 0, 512 max tokens, 300 s timeout, 3 retries, 500 ms backoff base,
    /// 30 s max backoff, 256 in flight, no constraint, images auto, not a reasoning model,
    /// no cache, key from `OPENAI_API_KEY`, replies up to 8 MiB).
    pub fn new(base_url: impl Into<String>, model: impl Into<String>) -> Self {
        Self {
            base_url: base_url.into(),
            model: model.into(),
            ..Self::default()
        }
    }

    /// The environment variable name the key is read from.
    pub fn api_key_env_name(&self) -> &str {
        self.api_key_env.as_deref().unwrap_or(DEFAULT_API_KEY_ENV)
    }

    /// The full chat-completions endpoint URL.
    pub fn endpoint(&self) -> String {
        format!("{}/chat/completions", self.base_url.trim_end_matches('/'))
    }
}

impl Default for ClientConfig {
    fn default() -> Self {
        Self {
            base_url: "https://api.openai.com/v1".to_owned(),
            model: "gpt-4o-mini".to_owned(),
            api_key_env: None,
            temperature: 0.0,
            max_tokens: 512,
            // A CPU server behind llama.cpp takes minutes for a long prompt; a hosted API
            // answers in seconds, so a long limit costs nothing there.
            timeout: Duration::from_secs(DEFAULT_TIMEOUT_SECS),
            max_retries: 3,
            backoff_base: Duration::from_millis(500),
            max_backoff: Duration::from_secs(30),
            max_in_flight: 256,
            constrain: Constrain::None,
            images: ImageMode::Auto,
            reasoning_model: false,
            cache_path: None,
            max_reply_bytes: DEFAULT_MAX_REPLY_BYTES,
        }
    }
}
