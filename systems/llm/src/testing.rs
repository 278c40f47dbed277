//! A scripted OpenAI-compatible HTTP/1.1 server for tests (feature `testing`).
//!
//! The server listens on `127.0.0.1` on an ephemeral port, runs on its own
//! small tokio runtime (so it works from sync and async tests alike), answers
//! every `POST .../chat/completions` from a script, and records every request.
//!
//! ```no_run
//! use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
//! let server = ScriptedServer::with_replies([
//!     ScriptedReply::rate_limited(1),
//!     ScriptedReply::chat(r#"{"primitive": "pick"}"#),
//! ]);
//! let base_url = server.base_url(); // "http://127.0.0.1:PORT/v1"
//! # let _ = base_url;
//! ```

use std::collections::VecDeque;
use std::convert::Infallible;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use bytes::Bytes;
use http_body_util::{BodyExt, Full};
use hyper::body::Incoming;
use hyper::{Request, Response};
use serde_json::{Value, json};

/// One request as the server received it.
#[derive(Clone, Debug)]
pub struct RecordedRequest {
    /// 0-based arrival order.
    pub index: usize,
    /// HTTP method.
    pub method: String,
    /// Request path, e.g. `/v1/chat/completions`.
    pub path: String,
    /// Headers with lower-case names, in arrival order.
    pub headers: Vec<(String, String)>,
    /// Raw body bytes.
    pub body: Vec<u8>,
    /// When the request (headers and body) had arrived.
    pub received_at: Instant,
}

impl RecordedRequest {
    /// First header value with this (case-insensitive) name.
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.as_str())
    }

    /// The body as JSON, if it is JSON.
    pub fn json(&self) -> Option<Value> {
        serde_json::from_slice(&self.body).ok()
    }

    /// The text of the last user message (a plain string or the first text part).
    pub fn user_text(&self) -> Option<String> {
        let body = self.json()?;
        let msg = body
            .get("messages")?
            .as_array()?
            .iter()
            .rev()
            .find(|m| m.get("role").and_then(Value::as_str) == Some("user"))?;
        match msg.get("content")? {
            Value::String(s) => Some(s.clone()),
            Value::Array(parts) => parts
                .iter()
                .find(|p| p.get("type").and_then(Value::as_str) == Some("text"))
                .and_then(|p| p.get("text")?.as_str().map(str::to_owned)),
            _ => None,
        }
    }
}

#[derive(Clone, Debug)]
enum ReplyBody {
    Chat {
        content: String,
        finish_reason: Option<String>,
    },
    EmptyChoices,
    Raw {
        content_type: String,
        bytes: Vec<u8>,
    },
}

/// One scripted answer: status, extra headers, body, and a delay before answering.
#[derive(Clone, Debug)]
pub struct ScriptedReply {
    status: u16,
    headers: Vec<(String, String)>,
    body: ReplyBody,
    delay: Duration,
}

impl ScriptedReply {
    /// 200 with a chat completion whose content is `content` and finish reason `stop`.
    pub fn chat(content: impl Into<String>) -> Self {
        Self::chat_with_finish(content, Some("stop"))
    }

    /// 200 with a chat completion and the given finish reason (`null` for `None`).
    pub fn chat_with_finish(content: impl Into<String>, finish_reason: Option<&str>) -> Self {
        Self {
            status: 200,
            headers: Vec::new(),
            body: ReplyBody::Chat {
                content: content.into(),
                finish_reason: finish_reason.map(str::to_owned),
            },
            delay: Duration::ZERO,
        }
    }

    /// 200 with `finish_reason: "length"` (output cut at `max_tokens`).
    pub fn cut(content: impl Into<String>) -> Self {
        Self::chat_with_finish(content, Some("length"))
    }

    /// 200 with a valid chat-completions body whose `choices` is `[]`.
    pub fn empty_choices() -> Self {
        Self {
            body: ReplyBody::EmptyChoices,
            ..Self::chat("")
        }
    }

    /// 429 with `Retry-After: secs` and an OpenAI rate-limit error body.
    pub fn rate_limited(retry_after_secs: u64) -> Self {
        Self::error(429, "Rate limit reached for requests", "requests")
            .header("retry-after", retry_after_secs.to_string())
    }

    /// `status` with an OpenAI-style error body.
    pub fn error(status: u16, message: &str, error_type: &str) -> Self {
        let body = json!({
            "error": {"message": message, "type": error_type, "param": null, "code": null}
        });
        Self::raw(status, "application/json", body.to_string())
    }

    /// A 5xx (or any status) with a generic server-error body.
    pub fn server_error(status: u16) -> Self {
        Self::error(
            status,
            "The server had an error while processing your request.",
            "server_error",
        )
    }

    /// 200 with a non-JSON (HTML) body.
    pub fn non_json(text: impl Into<String>) -> Self {
        Self::raw(200, "text/html; charset=utf-8", text.into())
    }

    /// Any status, content type and body bytes.
    pub fn raw(status: u16, content_type: &str, body: impl Into<Vec<u8>>) -> Self {
        Self {
            status,
            headers: Vec::new(),
            body: ReplyBody::Raw {
                content_type: content_type.to_owned(),
                bytes: body.into(),
            },
            delay: Duration::ZERO,
        }
    }

    /// What the server answers once a sequence script has run out: 418, which
    /// the client does not retry, so an unexpected extra request is visible.
    pub fn exhausted() -> Self {
        Self::error(418, "scripted server: no reply left in the script", "test")
    }

    /// Waits `delay` before answering (e.g. past the client's timeout).
    pub fn delayed(mut self, delay: Duration) -> Self {
        self.delay = delay;
        self
    }

    /// Adds a response header.
    pub fn header(mut self, name: impl Into<String>, value: impl Into<String>) -> Self {
        self.headers.push((name.into(), value.into()));
        self
    }

    fn render(&self, req: &RecordedRequest) -> (String, Vec<u8>) {
        let model = req
            .json()
            .and_then(|b| b.get("model")?.as_str().map(str::to_owned))
            .unwrap_or_else(|| "scripted-model".to_owned());
        let envelope = |choices: Value, completion_tokens: usize| {
            let prompt_tokens = req.body.len() / 4;
            json!({
                "id": format!("chatcmpl-scripted-{}", req.index),
                "object": "chat.completion",
                "created": 1_700_000_000u64,
                "model": model,
                "choices": choices,
                "usage": {
                    "prompt_tokens": prompt_tokens,
                    "completion_tokens": completion_tokens,
                    "total_tokens": prompt_tokens + completion_tokens
                },
                "system_fingerprint": null
            })
            .to_string()
            .into_bytes()
        };
        match &self.body {
            ReplyBody::Chat {
                content,
                finish_reason,
            } => (
                "application/json".into(),
                envelope(
                    json!([{
                        "index": 0,
                        "message": {"role": "assistant", "content": content, "refusal": null},
                        "logprobs": null,
                        "finish_reason": finish_reason
                    }]),
                    content.len().div_ceil(4),
                ),
            ),
            ReplyBody::EmptyChoices => ("application/json".into(), envelope(json!([]), 0)),
            ReplyBody::Raw {
                content_type,
                bytes,
            } => (content_type.clone(), bytes.clone()),
        }
    }
}

type Handler = dyn Fn(&RecordedRequest) -> ScriptedReply + Send + Sync;

enum Script {
    Sequence(VecDeque<ScriptedReply>),
    Handler(Box<Handler>),
}

struct ServerShared {
    script: Mutex<Script>,
    requests: Mutex<Vec<RecordedRequest>>,
    active: AtomicUsize,
    peak: AtomicUsize,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

struct ActiveGuard<'a>(&'a AtomicUsize);

impl Drop for ActiveGuard<'_> {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::SeqCst);
    }
}

/// The scripted server; stops when dropped.
pub struct ScriptedServer {
    addr: SocketAddr,
    shared: Arc<ServerShared>,
    runtime: Option<tokio::runtime::Runtime>,
}

impl ScriptedServer {
    /// Answers requests with `replies` in order, then with [`ScriptedReply::exhausted`].
    pub fn with_replies(replies: impl IntoIterator<Item = ScriptedReply>) -> Self {
        Self::start(Script::Sequence(replies.into_iter().collect()))
    }

    /// Answers every request with a copy of `reply`.
    pub fn always(reply: ScriptedReply) -> Self {
        Self::with_handler(move |_| reply.clone())
    }

    /// Answers each request with `handler(request)` (called on the server's threads).
    pub fn with_handler(
        handler: impl Fn(&RecordedRequest) -> ScriptedReply + Send + Sync + 'static,
    ) -> Self {
        Self::start(Script::Handler(Box::new(handler)))
    }

    fn start(script: Script) -> Self {
        let listener = std::net::TcpListener::bind("127.0.0.1:0")
            .expect("bind 127.0.0.1 on an ephemeral port");
        listener
            .set_nonblocking(true)
            .expect("make the listener non-blocking");
        let addr = listener.local_addr().expect("listener address");
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name("scripted-llm-server")
            .enable_all()
            .build()
            .expect("start the scripted server runtime");
        let shared = Arc::new(ServerShared {
            script: Mutex::new(script),
            requests: Mutex::new(Vec::new()),
            active: AtomicUsize::new(0),
            peak: AtomicUsize::new(0),
        });
        let accept_shared = Arc::clone(&shared);
        runtime.spawn(async move {
            let listener =
                tokio::net::TcpListener::from_std(listener).expect("register the listener");
            loop {
                let Ok((stream, _)) = listener.accept().await else {
                    continue;
                };
                let shared = Arc::clone(&accept_shared);
                tokio::spawn(async move {
                    let service = hyper::service::service_fn(move |req| {
                        let shared = Arc::clone(&shared);
                        async move { Ok::<_, Infallible>(handle(&shared, req).await) }
                    });
                    let _ = hyper::server::conn::http1::Builder::new()
                        .serve_connection(hyper_util::rt::TokioIo::new(stream), service)
                        .await;
                });
            }
        });
        Self {
            addr,
            shared,
            runtime: Some(runtime),
        }
    }

    /// Listening address.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Base URL to put in [`ClientConfig::base_url`](crate::ClientConfig::base_url):
    /// `http://127.0.0.1:PORT/v1`.
    pub fn base_url(&self) -> String {
        format!("http://{}/v1", self.addr)
    }

    /// Every request received so far, in arrival order.
    pub fn requests(&self) -> Vec<RecordedRequest> {
        lock(&self.shared.requests).clone()
    }

    /// Number of requests received so far.
    pub fn request_count(&self) -> usize {
        lock(&self.shared.requests).len()
    }

    /// Most requests that were being handled at the same time.
    pub fn peak_concurrency(&self) -> usize {
        self.shared.peak.load(Ordering::SeqCst)
    }
}

impl Drop for ScriptedServer {
    fn drop(&mut self) {
        if let Some(rt) = self.runtime.take() {
            rt.shutdown_background();
        }
    }
}

async fn handle(shared: &ServerShared, req: Request<Incoming>) -> Response<Full<Bytes>> {
    let now_active = shared.active.fetch_add(1, Ordering::SeqCst) + 1;
    let _active = ActiveGuard(&shared.active);
    shared.peak.fetch_max(now_active, Ordering::SeqCst);

    let (parts, body) = req.into_parts();
    let body = body
        .collect()
        .await
        .map(|c| c.to_bytes().to_vec())
        .unwrap_or_default();
    let recorded = {
        let mut requests = lock(&shared.requests);
        let recorded = RecordedRequest {
            index: requests.len(),
            method: parts.method.to_string(),
            path: parts.uri.path().to_owned(),
            headers: parts
                .headers
                .iter()
                .map(|(k, v)| {
                    (
                        k.as_str().to_owned(),
                        String::from_utf8_lossy(v.as_bytes()).into_owned(),
                    )
                })
                .collect(),
            body,
            received_at: Instant::now(),
        };
        requests.push(recorded.clone());
        recorded
    };

    let reply = if recorded.method != "POST" || !recorded.path.ends_with("/chat/completions") {
        ScriptedReply::error(
            404,
            "scripted server: unknown route",
            "invalid_request_error",
        )
    } else {
        match &mut *lock(&shared.script) {
            Script::Sequence(replies) => {
                replies.pop_front().unwrap_or_else(ScriptedReply::exhausted)
            }
            Script::Handler(handler) => handler(&recorded),
        }
    };
    if !reply.delay.is_zero() {
        tokio::time::sleep(reply.delay).await;
    }
    let (content_type, bytes) = reply.render(&recorded);
    let mut builder = Response::builder()
        .status(reply.status)
        .header("content-type", content_type);
    for (k, v) in &reply.headers {
        builder = builder.header(k.as_str(), v.as_str());
    }
    builder
        .body(Full::new(Bytes::from(bytes)))
        .unwrap_or_else(|_| Response::new(Full::new(Bytes::from_static(b"bad scripted reply"))))
}

/// A server that answers every request with a chunked 200 whose body never ends: `chunk`
/// bytes at a time, `pause` between chunks. Its base URL.
pub fn endless_reply_server(chunk: usize, pause: std::time::Duration) -> String {
    use std::io::{Read, Write};
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = l.local_addr().unwrap();
    std::thread::spawn(move || {
        for s in l.incoming() {
            let Ok(mut s) = s else { continue };
            std::thread::spawn(move || {
                let mut buf = [0u8; 4096];
                let _ = s.read(&mut buf);
                let head = "HTTP/1.1 200 OK\r\nContent-Type: application/json\r\n\
                            Transfer-Encoding: chunked\r\n\r\n";
                if s.write_all(head.as_bytes()).is_err() {
                    return;
                }
                let data = vec![b' '; chunk];
                loop {
                    let frame = format!("{chunk:x}\r\n");
                    if s.write_all(frame.as_bytes()).is_err()
                        || s.write_all(&data).is_err()
                        || s.write_all(b"\r\n").is_err()
                    {
                        return;
                    }
                    std::thread::sleep(pause);
                }
            });
        }
    });
    format!("http://{addr}/v1")
}
