//! Client configuration.

use std::path::PathBuf;
use std::time::Duration;

use serde::{Deserialize, Serialize};

/// Name of the environment variable read for the API key when
/// [`ClientConfig::api_key_env`] is `None`.
pub const DEFAULT_API_KEY_ENV: &str = "OPENAI_API_KEY";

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
    /// Send `response_format: {"type": "json_object"}`.
    pub json_mode: bool,
    /// Persistent response cache file (redb); `None` disables the cache.
    pub cache_path: Option<PathBuf>,
}

impl ClientConfig {
    /// A configuration with the given endpoint and model and default settings
    /// (temperature 0, 512 max tokens, 60 s timeout, 3 retries, 500 ms backoff base,
    /// 30 s max backoff, 256 in flight, no JSON mode, no cache, key from `OPENAI_API_KEY`).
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
            timeout: Duration::from_secs(60),
            max_retries: 3,
            backoff_base: Duration::from_millis(500),
            max_backoff: Duration::from_secs(30),
            max_in_flight: 256,
            json_mode: false,
            cache_path: None,
        }
    }
}
