//! The async chat-completions client.

use std::hash::{BuildHasher, Hasher};
use std::sync::{Arc, Once};
use std::time::{Duration, Instant};

use reqwest::header::{CONTENT_TYPE, HeaderMap};
use serde_json::Value;
use tokio::sync::Semaphore;

use crate::cache::{CacheKey, CacheStats, CachedReply, ResponseCache, cache_key};
use crate::config::ClientConfig;
use crate::outcome::{AgentFault, ChatOutcome, ChatReply, FINISH_LENGTH, FaultKind};
use crate::request::{ChatRequest, request_body};

/// Errors building a client or pool (request failures are [`AgentFault`] values instead).
#[derive(Debug, thiserror::Error)]
pub enum LlmError {
    /// The configuration cannot work.
    #[error("invalid LLM client config: {0}")]
    Config(String),
    /// The HTTP client could not be built.
    #[error("cannot build the HTTP client: {0}")]
    HttpClient(String),
    /// The response cache file could not be opened.
    #[error("cannot open the response cache {path}: {message}")]
    Cache {
        /// Cache file path.
        path: std::path::PathBuf,
        /// Underlying error.
        message: String,
    },
    /// The pool's tokio runtime could not start.
    #[error("cannot start the LLM runtime: {0}")]
    Runtime(#[from] std::io::Error),
}

/// The API key; never printed.
struct ApiKey(String);

impl std::fmt::Debug for ApiKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("ApiKey(<redacted>)")
    }
}

static RUSTLS_PROVIDER: Once = Once::new();

fn install_crypto_provider() {
    RUSTLS_PROVIDER.call_once(|| {
        // Fails only if another provider is already installed, which is just as good.
        // rustls 0.23.48 deprecates the ring provider (no post-quantum key exchange);
        // it is kept because aws-lc-rs costs a ~70 s C build (see STACK.md).
        #[allow(deprecated)]
        let _ = rustls::crypto::ring::default_provider().install_default();
    });
}

/// An async OpenAI-compatible chat-completions client with retries, a
/// concurrency limit and an optional persistent cache.
///
/// `chat` must run inside a tokio runtime (for a non-blocking face over a
/// runtime of its own, see [`LlmPool`](crate::LlmPool)).
pub struct LlmClient {
    config: ClientConfig,
    endpoint: String,
    http: reqwest::Client,
    api_key: Option<ApiKey>,
    permits: Arc<Semaphore>,
    cache: Option<Arc<ResponseCache>>,
}

impl std::fmt::Debug for LlmClient {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LlmClient")
            .field("endpoint", &self.endpoint)
            .field("model", &self.config.model)
            .field("api_key_env", &self.config.api_key_env_name())
            .field("has_api_key", &self.api_key.is_some())
            .field("max_in_flight", &self.config.max_in_flight)
            .field("cache", &self.cache.as_ref().map(|c| c.path().to_owned()))
            .finish_non_exhaustive()
    }
}

struct AttemptError {
    kind: FaultKind,
    message: String,
    retryable: bool,
    retry_after: Option<Duration>,
}

impl AttemptError {
    fn fatal(kind: FaultKind, message: String) -> Self {
        Self {
            kind,
            message,
            retryable: false,
            retry_after: None,
        }
    }
}

impl LlmClient {
    /// Builds a client: reads the API key from the configured environment
    /// variable and opens the cache file, if any.
    pub fn new(config: ClientConfig) -> Result<Self, LlmError> {
        if config.max_in_flight == 0 {
            return Err(LlmError::Config("max_in_flight must be at least 1".into()));
        }
        if config.timeout.is_zero() {
            return Err(LlmError::Config("timeout must be positive".into()));
        }
        let endpoint = config.endpoint();
        let url = reqwest::Url::parse(&endpoint)
            .map_err(|e| LlmError::Config(format!("bad base_url {:?}: {e}", config.base_url)))?;
        if !matches!(url.scheme(), "http" | "https") {
            return Err(LlmError::Config(format!(
                "base_url must be http(s), got {:?}",
                config.base_url
            )));
        }
        let api_key = std::env::var(config.api_key_env_name())
            .ok()
            .map(|k| k.trim().to_owned())
            .filter(|k| !k.is_empty())
            .map(ApiKey);

        install_crypto_provider();
        let mut builder = reqwest::Client::builder()
            .connect_timeout(config.timeout)
            .pool_max_idle_per_host(config.max_in_flight);
        if is_loopback(&url) {
            // A proxy can never reach this machine's loopback.
            builder = builder.no_proxy();
        }
        let http = builder
            .build()
            .map_err(|e| LlmError::HttpClient(error_chain(&e)))?;

        let cache = match &config.cache_path {
            Some(path) => {
                Some(
                    ResponseCache::open_shared(path).map_err(|message| LlmError::Cache {
                        path: path.clone(),
                        message,
                    })?,
                )
            }
            None => None,
        };
        Ok(Self {
            permits: Arc::new(Semaphore::new(config.max_in_flight)),
            config,
            endpoint,
            http,
            api_key,
            cache,
        })
    }

    /// The configuration this client was built with.
    pub fn config(&self) -> &ClientConfig {
        &self.config
    }

    /// Whether an API key was found (the key itself is not accessible).
    pub fn has_api_key(&self) -> bool {
        self.api_key.is_some()
    }

    /// Cache counters, if a cache is configured.
    pub fn cache_stats(&self) -> Option<CacheStats> {
        self.cache.as_ref().map(|c| c.stats())
    }

    /// HTTP requests currently holding a concurrency slot.
    pub fn active_requests(&self) -> usize {
        self.config.max_in_flight - self.permits.available_permits()
    }

    /// Sends one request (or answers it from the cache); never panics, never
    /// returns early on a retryable failure before `max_retries` retries.
    pub async fn chat(&self, req: &ChatRequest) -> ChatOutcome {
        let start = Instant::now();
        let body = bytes::Bytes::from(request_body(&self.config, req));
        let key = cache_key(&self.endpoint, &body);

        if let Some(hit) = self.cache_get(key).await {
            return ChatOutcome::Ok(ChatReply {
                content: hit.content,
                finish_reason: hit.finish_reason,
                cached: true,
                attempts: 0,
                latency_ms: elapsed_ms(start),
            });
        }

        let mut attempts = 0u32;
        loop {
            attempts += 1;
            let result = {
                let _permit = match self.permits.acquire().await {
                    Ok(p) => p,
                    Err(_) => {
                        return self.fault(
                            FaultKind::Internal,
                            attempts - 1,
                            "concurrency semaphore closed".into(),
                            start,
                        );
                    }
                };
                self.attempt(body.clone()).await
            };
            match result {
                Ok(reply) => {
                    if let Some(cache) = &self.cache
                        && reply.finish_reason.as_deref() != Some(FINISH_LENGTH)
                    {
                        cache.put(key, &reply);
                    }
                    return ChatOutcome::Ok(ChatReply {
                        content: reply.content,
                        finish_reason: reply.finish_reason,
                        cached: false,
                        attempts,
                        latency_ms: elapsed_ms(start),
                    });
                }
                Err(e) if e.retryable && attempts <= self.config.max_retries => {
                    tokio::time::sleep(self.backoff(attempts, e.retry_after)).await;
                }
                Err(e) => return self.fault(e.kind, attempts, e.message, start),
            }
        }
    }

    fn fault(
        &self,
        kind: FaultKind,
        attempts: u32,
        message: String,
        start: Instant,
    ) -> ChatOutcome {
        ChatOutcome::Fault(AgentFault {
            kind,
            attempts,
            message: self.redact(message),
            latency_ms: elapsed_ms(start),
        })
    }

    fn redact(&self, message: String) -> String {
        match &self.api_key {
            Some(ApiKey(k)) if message.contains(k.as_str()) => {
                message.replace(k.as_str(), "<redacted>")
            }
            _ => message,
        }
    }

    async fn cache_get(&self, key: CacheKey) -> Option<CachedReply> {
        let cache = Arc::clone(self.cache.as_ref()?);
        tokio::task::spawn_blocking(move || cache.get(&key))
            .await
            .ok()
            .flatten()
    }

    /// Wait before retry number `retry` (1-based).
    fn backoff(&self, retry: u32, retry_after: Option<Duration>) -> Duration {
        if let Some(d) = retry_after {
            return d.min(self.config.max_backoff);
        }
        let exp = self
            .config
            .backoff_base
            .saturating_mul(1u32 << (retry - 1).min(20));
        let jitter = std::hash::RandomState::new().build_hasher().finish() % 1024;
        let with_jitter = exp.saturating_add(exp.mul_f64(jitter as f64 / 4096.0));
        with_jitter.min(self.config.max_backoff)
    }

    async fn attempt(&self, body: bytes::Bytes) -> Result<CachedReply, AttemptError> {
        let mut rb = self
            .http
            .post(&self.endpoint)
            .header(CONTENT_TYPE, "application/json")
            .body(body);
        if let Some(ApiKey(k)) = &self.api_key {
            rb = rb.bearer_auth(k);
        }
        let exchange = async {
            let resp = rb.send().await?;
            let status = resp.status().as_u16();
            let retry_after = retry_after(resp.headers());
            let bytes = resp.bytes().await?;
            Ok::<_, reqwest::Error>((status, retry_after, bytes))
        };
        let (status, retry_after, bytes) =
            match tokio::time::timeout(self.config.timeout, exchange).await {
                Err(_) => {
                    return Err(AttemptError {
                        kind: FaultKind::Timeout,
                        message: format!("no complete response within {:?}", self.config.timeout),
                        retryable: true,
                        retry_after: None,
                    });
                }
                Ok(Err(e)) => {
                    let kind = if e.is_timeout() {
                        FaultKind::Timeout
                    } else {
                        FaultKind::Transport
                    };
                    return Err(AttemptError {
                        kind,
                        message: error_chain(&e),
                        retryable: true,
                        retry_after: None,
                    });
                }
                Ok(Ok(parts)) => parts,
            };
        if !(200..300).contains(&status) {
            let retryable = status == 429 || (500..600).contains(&status);
            return Err(AttemptError {
                kind: FaultKind::Http(status),
                message: format!("HTTP {status}: {}", snippet(&bytes)),
                retryable,
                retry_after: if retryable { retry_after } else { None },
            });
        }
        parse_chat_body(&bytes)
    }
}

fn parse_chat_body(bytes: &[u8]) -> Result<CachedReply, AttemptError> {
    let bad = |m: String| AttemptError::fatal(FaultKind::BadBody, m);
    let value: Value = serde_json::from_slice(bytes)
        .map_err(|e| bad(format!("response is not JSON ({e}): {}", snippet(bytes))))?;
    if let Some(err) = value.get("error").filter(|e| !e.is_null()) {
        return Err(bad(format!("response carries an error: {err}")));
    }
    let choices = value
        .get("choices")
        .and_then(Value::as_array)
        .ok_or_else(|| {
            bad(format!(
                "response has no `choices` array: {}",
                snippet(bytes)
            ))
        })?;
    let Some(first) = choices.first() else {
        return Err(AttemptError::fatal(
            FaultKind::EmptyChoices,
            "response has an empty `choices` array".into(),
        ));
    };
    let finish_reason = first
        .get("finish_reason")
        .and_then(Value::as_str)
        .map(str::to_owned);
    let content = match first.get("message").and_then(|m| m.get("content")) {
        Some(Value::String(s)) => s.clone(),
        // Some servers send content as an array of text parts.
        Some(Value::Array(parts)) => parts
            .iter()
            .filter_map(|p| p.get("text").and_then(Value::as_str))
            .collect(),
        Some(other) => {
            return Err(bad(format!(
                "choices[0].message.content is not text: {other}"
            )));
        }
        None => return Err(bad("choices[0].message.content is missing".into())),
    };
    Ok(CachedReply {
        content,
        finish_reason,
    })
}

/// `retry-after-ms` (milliseconds) or `Retry-After` (seconds); HTTP dates are ignored.
fn retry_after(headers: &HeaderMap) -> Option<Duration> {
    let parse = |name: &str| {
        headers
            .get(name)?
            .to_str()
            .ok()?
            .trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite() && *v >= 0.0)
    };
    if let Some(ms) = parse("retry-after-ms") {
        return Some(Duration::from_secs_f64(ms / 1000.0));
    }
    parse("retry-after").map(Duration::from_secs_f64)
}

fn is_loopback(url: &reqwest::Url) -> bool {
    let Some(host) = url.host_str() else {
        return false;
    };
    let host = host.trim_start_matches('[').trim_end_matches(']');
    host.eq_ignore_ascii_case("localhost")
        || host
            .parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback())
}

fn error_chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut source = e.source();
    while let Some(inner) = source {
        s.push_str(": ");
        s.push_str(&inner.to_string());
        source = inner.source();
    }
    s
}

fn snippet(bytes: &[u8]) -> String {
    const MAX: usize = 300;
    let text = String::from_utf8_lossy(bytes);
    if text.chars().count() <= MAX {
        text.into_owned()
    } else {
        let cut: String = text.chars().take(MAX).collect();
        format!("{cut}...")
    }
}

fn elapsed_ms(start: Instant) -> u64 {
    u64::try_from(start.elapsed().as_millis()).unwrap_or(u64::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;
    use reqwest::header::HeaderValue;

    #[test]
    fn retry_after_prefers_ms_and_ignores_dates() {
        let mut h = HeaderMap::new();
        assert_eq!(retry_after(&h), None);
        h.insert("retry-after", HeaderValue::from_static("2"));
        assert_eq!(retry_after(&h), Some(Duration::from_secs(2)));
        h.insert("retry-after-ms", HeaderValue::from_static("250"));
        assert_eq!(retry_after(&h), Some(Duration::from_millis(250)));
        let mut d = HeaderMap::new();
        d.insert(
            "retry-after",
            HeaderValue::from_static("Wed, 21 Oct 2015 07:28:00 GMT"),
        );
        assert_eq!(retry_after(&d), None);
    }

    #[test]
    fn backoff_grows_and_is_capped() {
        let mut cfg = ClientConfig::new("http://127.0.0.1:1/v1", "m");
        cfg.backoff_base = Duration::from_millis(100);
        cfg.max_backoff = Duration::from_millis(450);
        let c = LlmClient::new(cfg).unwrap();
        let b1 = c.backoff(1, None);
        let b2 = c.backoff(2, None);
        assert!(b1 >= Duration::from_millis(100) && b1 <= Duration::from_millis(125));
        assert!(b2 >= Duration::from_millis(200) && b2 <= Duration::from_millis(250));
        assert_eq!(c.backoff(5, None), Duration::from_millis(450));
        assert_eq!(
            c.backoff(1, Some(Duration::from_secs(9))),
            Duration::from_millis(450)
        );
        assert_eq!(
            c.backoff(3, Some(Duration::from_millis(7))),
            Duration::from_millis(7)
        );
    }

    #[test]
    fn parses_content_parts_and_rejects_null_content() {
        let ok = parse_chat_body(
            br#"{"choices":[{"message":{"content":[{"type":"text","text":"a"},{"type":"text","text":"b"}]},"finish_reason":"stop"}]}"#,
        )
        .ok()
        .unwrap();
        assert_eq!(ok.content, "ab");
        let err = parse_chat_body(br#"{"choices":[{"message":{"content":null}}]}"#)
            .err()
            .unwrap();
        assert_eq!(err.kind, FaultKind::BadBody);
    }

    #[test]
    fn rejects_bad_config() {
        let mut cfg = ClientConfig::new("ftp://x/v1", "m");
        assert!(matches!(
            LlmClient::new(cfg.clone()),
            Err(LlmError::Config(_))
        ));
        cfg.base_url = "http://127.0.0.1:1/v1".into();
        cfg.max_in_flight = 0;
        assert!(matches!(LlmClient::new(cfg), Err(LlmError::Config(_))));
    }
}
