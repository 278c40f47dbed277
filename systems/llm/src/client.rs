//! The async chat-completions client.

use std::hash::{BuildHasher, Hasher};
use std::sync::{Arc, Once};
use std::time::{Duration, Instant};

use reqwest::header::CONTENT_TYPE;
use tokio::sync::Semaphore;

use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

use crate::cache::{CacheKey, CacheStats, CachedReply, ResponseCache, cache_key};
use crate::config::{ClientConfig, Constrain, ImageMode};
use crate::outcome::{AgentFault, ChatOutcome, ChatReply, FINISH_LENGTH, FaultKind, RequestCounts};
use crate::request::{ChatRequest, SchemaForm, Wire, request_body_with};
use crate::response::{AttemptError, parse_chat_body, retry_after, snippet};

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

impl ApiKey {
    /// The forms in which a server could echo the key: as it is, escaped inside a JSON string
    /// (`"` and `\` and control characters), and percent-encoded (in a URL or a form body);
    /// longest first, so no form is cut by a shorter one.
    fn forms(&self) -> Vec<String> {
        let k = &self.0;
        let json = serde_json::to_string(k).unwrap_or_default();
        let json = json
            .strip_prefix('"')
            .and_then(|j| j.strip_suffix('"'))
            .unwrap_or_default()
            .to_string();
        let url = percent_encoding::utf8_percent_encode(k, percent_encoding::NON_ALPHANUMERIC)
            .to_string();
        let mut v = vec![k.clone(), json, url];
        v.retain(|f| !f.is_empty());
        v.sort_by_key(|f| std::cmp::Reverse(f.len()));
        v.dedup();
        v
    }

    /// `message` with every form of the key replaced by `<redacted>`.
    fn redact(&self, mut message: String) -> String {
        for f in self.forms() {
            if message.contains(f.as_str()) {
                message = message.replace(f.as_str(), "<redacted>");
            }
        }
        message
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
    /// What the server has taught this client (see [`Learned`]).
    learned: Mutex<Learned>,
    finished: AtomicU64,
    auth_failures: AtomicU64,
    with_usage: AtomicU64,
    prompt_tokens: AtomicU64,
}

/// Adjustments to what a server accepts, made at most once per run each, with one warning.
#[derive(Clone, Copy, Debug, Default)]
struct Learned {
    /// A request with images succeeded: never fall back to text only.
    images_ok: bool,
    /// The server rejected image parts and accepted the same request as text only.
    text_only: bool,
    /// The server rejected `max_tokens` / `temperature`: reasoning-model body.
    reasoning: bool,
    /// The server rejected the `json_schema` form of `response_format`.
    json_object_schema: bool,
}

/// Why a request is sent again with other wire options.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Adjust {
    Reasoning,
    SchemaForm,
    TextOnly,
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
            learned: Mutex::new(Learned::default()),
            finished: AtomicU64::new(0),
            auth_failures: AtomicU64::new(0),
            with_usage: AtomicU64::new(0),
            prompt_tokens: AtomicU64::new(0),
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

    /// Counters of the requests this client finished.
    pub fn request_counts(&self) -> RequestCounts {
        RequestCounts {
            finished: self.finished.load(Ordering::Relaxed),
            auth_failures: self.auth_failures.load(Ordering::Relaxed),
            with_usage: self.with_usage.load(Ordering::Relaxed),
            prompt_tokens: self.prompt_tokens.load(Ordering::Relaxed),
        }
    }

    /// The wire options requests are sent with now: the configuration as adjusted by what
    /// the server said so far.
    pub fn wire(&self) -> Wire {
        self.wire_for(false)
    }

    /// [`Self::wire`], with images off while a request is being tried as text only.
    fn wire_for(&self, probing_text_only: bool) -> Wire {
        let l = *self.learned.lock().unwrap_or_else(|e| e.into_inner());
        let base = Wire::of(&self.config);
        Wire {
            images: base.images && !l.text_only && !probing_text_only,
            reasoning: base.reasoning || l.reasoning,
            schema_form: if l.json_object_schema {
                SchemaForm::JsonObjectSchema
            } else {
                SchemaForm::JsonSchema
            },
        }
    }

    /// Sends one request (or answers it from the cache); never panics, never
    /// returns early on a retryable failure before `max_retries` retries.
    ///
    /// A request the server rejects in a way that names an adjustment is not retried as it
    /// was, but sent once more with the adjustment (each at most once per request): `max_tokens` / `temperature` rejected → the
    /// reasoning-model body; the `json_schema` response format rejected → llama-cpp-python's
    /// form; under [`ImageMode::Auto`], a request with images refused with 400, 415, 422 or
    /// 500 whose error names the content (image, list, content, multimodal, vision) → the same
    /// request as text only. An adjustment that works holds for the rest of the
    /// run and is announced once on stderr; a request queued for a slot meanwhile is sent
    /// adjusted too.
    pub async fn chat(&self, req: &ChatRequest) -> ChatOutcome {
        let outcome = self.chat_inner(req).await;
        self.finished.fetch_add(1, Ordering::Relaxed);
        if outcome.fault().is_some_and(|f| f.kind.is_auth()) {
            self.auth_failures.fetch_add(1, Ordering::Relaxed);
        }
        if let Some(n) = outcome
            .reply()
            .filter(|r| !r.cached)
            .and_then(|r| r.prompt_tokens)
        {
            self.with_usage.fetch_add(1, Ordering::Relaxed);
            self.prompt_tokens
                .fetch_add(u64::from(n), Ordering::Relaxed);
        }
        outcome
    }

    async fn chat_inner(&self, req: &ChatRequest) -> ChatOutcome {
        let start = Instant::now();
        let mut attempts = 0u32;
        let mut tried: Vec<Adjust> = Vec::new();
        // The server's answer to this request with images, while it is tried as text only.
        let mut probe_text_only: Option<String> = None;
        'request: loop {
            let wire = self.wire_for(probe_text_only.is_some());
            let images_dropped = !req.images.is_empty() && !wire.images;
            let body = bytes::Bytes::from(request_body_with(&self.config, req, wire));
            let key = cache_key(&self.endpoint, &body);

            if let Some(hit) = self.cache_get(key).await {
                return ChatOutcome::Ok(ChatReply {
                    content: hit.content,
                    finish_reason: hit.finish_reason,
                    reasoning: hit.reasoning,
                    prompt_tokens: hit.prompt_tokens,
                    completion_tokens: hit.completion_tokens,
                    images_dropped,
                    cached: true,
                    attempts,
                    latency_ms: elapsed_ms(start),
                });
            }

            let first = attempts;
            let (error, adjust) = loop {
                let result = {
                    let _permit = match self.permits.acquire().await {
                        Ok(p) => p,
                        Err(_) => {
                            return self.fault(
                                FaultKind::Internal,
                                attempts,
                                "concurrency semaphore closed".into(),
                                start,
                            );
                        }
                    };
                    // Another request may have taught the client something (a schema form,
                    // text only, the reasoning body) while this one waited for its slot: then
                    // this body is stale and is built again rather than refused again.
                    if self.wire_for(probe_text_only.is_some()) != wire {
                        None
                    } else {
                        attempts += 1;
                        Some(self.attempt(body.clone()).await)
                    }
                };
                let Some(result) = result else {
                    continue 'request;
                };
                match result {
                    Ok(reply) => {
                        let reply = CachedReply {
                            content: self.redact(reply.content),
                            reasoning: reply.reasoning.map(|r| self.redact(r)),
                            ..reply
                        };
                        self.learn_success(req, wire, probe_text_only.as_deref());
                        if let Some(cache) = &self.cache
                            && reply.finish_reason.as_deref() != Some(FINISH_LENGTH)
                        {
                            cache.put(key, &reply);
                        }
                        return ChatOutcome::Ok(ChatReply {
                            content: reply.content,
                            finish_reason: reply.finish_reason,
                            reasoning: reply.reasoning,
                            prompt_tokens: reply.prompt_tokens,
                            completion_tokens: reply.completion_tokens,
                            images_dropped,
                            cached: false,
                            attempts,
                            latency_ms: elapsed_ms(start),
                        });
                    }
                    Err(e) => {
                        // A refusal that names an adjustment is not sent again unchanged: the
                        // same body would be refused the same way (llama-cpp-python answers
                        // the json_schema form with a 500, which is otherwise retryable).
                        let adjust = self.adjustment(req, wire, &e, &tried);
                        if adjust.is_none()
                            && e.retryable
                            && attempts - first <= self.config.max_retries
                        {
                            tokio::time::sleep(self.backoff(attempts - first, e.retry_after)).await;
                            continue;
                        }
                        break (e, adjust);
                    }
                }
            };
            match adjust {
                Some(a) => {
                    tried.push(a);
                    match a {
                        Adjust::TextOnly => probe_text_only = Some(error.message.clone()),
                        Adjust::Reasoning | Adjust::SchemaForm => self.learn(a, &error),
                    }
                }
                None => return self.fault(error.kind, attempts, error.message, start),
            }
        }
    }

    /// The adjustment a failure asks for, if any (and not tried yet for this request).
    fn adjustment(
        &self,
        req: &ChatRequest,
        wire: Wire,
        e: &AttemptError,
        tried: &[Adjust],
    ) -> Option<Adjust> {
        let FaultKind::Http(status) = e.kind else {
            return None;
        };
        let body = e.body.to_ascii_lowercase();
        let untried = |a: Adjust| !tried.contains(&a);
        if status == 400
            && !wire.reasoning
            && untried(Adjust::Reasoning)
            && ((body.contains("max_tokens") && body.contains("max_completion_tokens"))
                || (body.contains("temperature")
                    && (body.contains("unsupported") || body.contains("not support"))))
        {
            return Some(Adjust::Reasoning);
        }
        // llama-cpp-python answers the json_schema form with a 500 carrying pydantic's
        // "Input should be 'text' or 'json_object'" for `response_format.type`.
        if matches!(status, 400 | 422 | 500)
            && self.config.constrain == Constrain::Schema
            && req.schema.is_some()
            && wire.schema_form == SchemaForm::JsonSchema
            && untried(Adjust::SchemaForm)
            && (body.contains("response_format") || body.contains("json_schema"))
        {
            return Some(Adjust::SchemaForm);
        }
        let images_ok = self
            .learned
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .images_ok;
        // Only a refusal that points at the content: a bare 500 is an ordinary fault (and
        // must not switch images off for the whole run).
        const IMAGE_WORDS: [&str; 6] =
            ["image", "list", "content", "multimodal", "vision", "modal"];
        if matches!(status, 400 | 415 | 422 | 500)
            && IMAGE_WORDS.iter().any(|w| body.contains(w))
            && self.config.images == ImageMode::Auto
            && wire.images
            && !req.images.is_empty()
            && !images_ok
            && untried(Adjust::TextOnly)
        {
            return Some(Adjust::TextOnly);
        }
        None
    }

    fn learn(&self, a: Adjust, e: &AttemptError) {
        let mut l = self.learned.lock().unwrap_or_else(|e| e.into_inner());
        let what = match a {
            Adjust::Reasoning if !l.reasoning => {
                l.reasoning = true;
                "it rejects max_tokens or temperature: sending max_completion_tokens and no temperature from now on (a reasoning model; --reasoning-model says so up front)"
            }
            Adjust::SchemaForm if !l.json_object_schema => {
                l.json_object_schema = true;
                "it rejects response_format json_schema: sending the schema as {\"type\": \"json_object\", \"schema\": ...} from now on"
            }
            Adjust::TextOnly if !l.text_only => {
                l.text_only = true;
                "it rejected a request with images and accepted it as text only: sending text only from now on (--images off says so up front)"
            }
            _ => return,
        };
        drop(l);
        eprintln!(
            "warning: {} ({}): {what}; the server said: {}",
            self.endpoint,
            self.config.model,
            self.redact(e.message.clone())
        );
    }

    fn learn_success(&self, req: &ChatRequest, wire: Wire, probe_text_only: Option<&str>) {
        if let Some(refusal) = probe_text_only {
            let e = AttemptError::fatal(FaultKind::Http(0), refusal.to_owned());
            self.learn(Adjust::TextOnly, &e);
        } else if wire.images && !req.images.is_empty() {
            self.learned
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .images_ok = true;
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
            Some(k) => k.redact(message),
            None => message,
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
        let limit = self.config.max_reply_bytes;
        let received = std::sync::atomic::AtomicUsize::new(0);
        let exchange = async {
            let mut resp = rb.send().await?;
            let status = resp.status().as_u16();
            let retry_after = retry_after(resp.headers());
            let mut body = Vec::new();
            while let Some(chunk) = resp.chunk().await? {
                let n = body.len() + chunk.len();
                received.store(n, std::sync::atomic::Ordering::Relaxed);
                if n > limit {
                    return Ok(Err(n));
                }
                body.extend_from_slice(&chunk);
            }
            Ok::<_, reqwest::Error>(Ok((status, retry_after, bytes::Bytes::from(body))))
        };
        let (status, retry_after, bytes) = match tokio::time::timeout(self.config.timeout, exchange)
            .await
        {
            Err(_) => {
                let n = received.load(std::sync::atomic::Ordering::Relaxed);
                let streaming = if n > 0 {
                    format!(", {n} body bytes had arrived and more were coming")
                } else {
                    String::new()
                };
                return Err(AttemptError::retry(
                    FaultKind::Timeout,
                    format!(
                        "no complete response within {:?}{streaming} (raise --timeout for a slow server)",
                        self.config.timeout
                    ),
                ));
            }
            Ok(Ok(Err(n))) => {
                return Err(AttemptError::fatal(
                    FaultKind::ReplyTooLarge,
                    format!(
                        "the reply body passed the {limit}-byte limit ({n} bytes read, reading stopped; raise --max-reply-bytes if a reply can be this long)"
                    ),
                ));
            }
            Ok(Err(e)) => {
                let kind = if e.is_timeout() {
                    FaultKind::Timeout
                } else {
                    FaultKind::Transport
                };
                return Err(AttemptError::retry(kind, error_chain(&e)));
            }
            Ok(Ok(Ok(parts))) => parts,
        };
        if !(200..300).contains(&status) {
            // 408 Request Timeout and 409 Conflict are transient by definition; so are 429 and
            // server errors.
            let retryable = matches!(status, 408 | 409 | 429) || (500..600).contains(&status);
            let hint = if matches!(status, 401 | 403) {
                if self.api_key.is_some() {
                    format!(
                        " (the key in ${} was refused)",
                        self.config.api_key_env_name()
                    )
                } else {
                    format!(
                        " (no key sent: ${} is unset or empty)",
                        self.config.api_key_env_name()
                    )
                }
            } else {
                String::new()
            };
            return Err(AttemptError {
                kind: FaultKind::Http(status),
                message: format!("HTTP {status}{hint}: {}", snippet(&bytes)),
                body: String::from_utf8_lossy(&bytes).into_owned(),
                retryable,
                retry_after: if retryable { retry_after } else { None },
            });
        }
        parse_chat_body(&bytes)
    }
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

fn elapsed_ms(start: Instant) -> u64 {
    u64::try_from(start.elapsed().as_millis()).unwrap_or(u64::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;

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
