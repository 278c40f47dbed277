//! `dynaplan serve`: a checkpoint behind an OpenAI-compatible HTTP API (axum on tokio).
//!
//! * `GET /v1/models` lists the one model;
//! * `POST /v1/chat/completions` reads the last user message (a string or text parts; image
//!   parts are ignored), finds the context JSON in it as the `openai` planner sends it, and
//!   answers a `chat.completion` whose message content is the JSON action. Any `model` name is
//!   accepted; streaming is not offered (`stream: true` is refused with 400).
//!
//! Every input that sizes memory or holds a connection is bounded ([`ServeLimits`]): a
//! request's headers must arrive within `header_timeout` and its body within `body_timeout`
//! (408 after that), a body over `max_body_bytes` is refused with 413, a context that lists
//! more objects or encodes to more tokens than the model accepts with 422, at most
//! `max_connections` connections are open at once (more are closed on accept), and at most
//! `max_inflight` decisions run at once (the rest wait their turn).

use crate::data::content_text;
use crate::model::Policy;
use axum::Json;
use axum::Router;
use axum::extract::State;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use serde_json::{Value, json};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;
use tokio::sync::Semaphore;

/// The bounds `serve` keeps (see the module docs).
#[derive(Clone, Debug)]
pub struct ServeLimits {
    pub header_timeout: Duration,
    pub body_timeout: Duration,
    pub max_body_bytes: usize,
    pub max_connections: usize,
    pub max_inflight: usize,
}

impl Default for ServeLimits {
    fn default() -> Self {
        Self {
            header_timeout: Duration::from_secs(10),
            body_timeout: Duration::from_secs(30),
            max_body_bytes: 16 << 20,
            max_connections: 256,
            max_inflight: std::thread::available_parallelism().map_or(2, |n| n.get()),
        }
    }
}

struct Served {
    policy: Arc<Policy>,
    counter: AtomicU64,
    limits: ServeLimits,
    inflight: Semaphore,
}

fn error(status: StatusCode, message: String) -> Response {
    (
        status,
        Json(json!({"error": {"message": message, "type": "invalid_request_error"}})),
    )
        .into_response()
}

async fn models(State(s): State<Arc<Served>>) -> Json<Value> {
    Json(json!({
        "object": "list",
        "data": [{"id": s.policy.name, "object": "model", "created": 0, "owned_by": "dynaplan"}],
    }))
}

/// The request body, read within the body timeout and size limit.
async fn read_body(s: &Served, body: axum::body::Body) -> Result<axum::body::Bytes, Response> {
    let limit = s.limits.max_body_bytes;
    match tokio::time::timeout(s.limits.body_timeout, axum::body::to_bytes(body, limit)).await {
        Ok(Ok(b)) => Ok(b),
        Ok(Err(e)) => Err(error(
            StatusCode::PAYLOAD_TOO_LARGE,
            format!("request body unreadable or over {limit} bytes ({e})"),
        )),
        Err(_) => Err(error(
            StatusCode::REQUEST_TIMEOUT,
            format!(
                "request body not received within {:?}",
                s.limits.body_timeout
            ),
        )),
    }
}

/// The context JSON of a chat-completions request body (the last user message's context), or
/// what is wrong with the body (answered with 400).
pub fn request_context(body: &[u8]) -> Result<Value, String> {
    let req: Value = serde_json::from_slice(body).map_err(|e| format!("body is not JSON: {e}"))?;
    if req["stream"].as_bool() == Some(true) {
        return Err("stream: true is not supported by this server".into());
    }
    let user = req["messages"]
        .as_array()
        .and_then(|m| m.iter().rev().find(|t| t["role"] == "user"))
        .ok_or("`messages` has no user message")?;
    let text = content_text(&user["content"]);
    crate::data::context_from_text(&text)
        .ok_or_else(|| "the user message holds no context JSON object".into())
}

async fn chat(State(s): State<Arc<Served>>, body: axum::body::Body) -> Response {
    let body = match read_body(&s, body).await {
        Ok(b) => b,
        Err(r) => return r,
    };
    let ctx = match request_context(&body) {
        Ok(c) => c,
        Err(m) => return error(StatusCode::BAD_REQUEST, m),
    };
    let Ok(_turn) = s.inflight.acquire().await else {
        return error(StatusCode::SERVICE_UNAVAILABLE, "server closing".into());
    };
    let policy = s.policy.clone();
    let reply = tokio::task::spawn_blocking(move || policy.reply_to_context(&ctx)).await;
    let content = match reply {
        Ok(Ok(c)) => c,
        Ok(Err(e @ crate::LearnError::TooLarge(_))) => {
            return error(StatusCode::UNPROCESSABLE_ENTITY, e.to_string());
        }
        Ok(Err(e)) => return error(StatusCode::BAD_REQUEST, e.to_string()),
        Err(e) => return error(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()),
    };
    let n = s.counter.fetch_add(1, Ordering::Relaxed);
    let prompt_tokens = body.len() / 4;
    let completion_tokens = content.len() / 4;
    Json(json!({
        "id": format!("chatcmpl-{n}"),
        "object": "chat.completion",
        "created": 0,
        "model": s.policy.name,
        "choices": [{
            "index": 0,
            "message": {"role": "assistant", "content": content},
            "finish_reason": "stop",
        }],
        "usage": {
            "prompt_tokens": prompt_tokens,
            "completion_tokens": completion_tokens,
            "total_tokens": prompt_tokens + completion_tokens,
        },
    }))
    .into_response()
}

/// The API routes for a policy, with the default limits.
pub fn router(policy: Arc<Policy>) -> Router {
    router_with(policy, ServeLimits::default())
}

/// The API routes for a policy.
pub fn router_with(policy: Arc<Policy>, limits: ServeLimits) -> Router {
    let state = Arc::new(Served {
        policy,
        counter: AtomicU64::new(0),
        inflight: Semaphore::new(limits.max_inflight.max(1)),
        limits,
    });
    Router::new()
        .route("/v1/models", get(models))
        .route("/v1/chat/completions", post(chat))
        .with_state(state)
}

/// Serve on a bound listener until the process ends, with the default limits.
pub async fn serve(policy: Arc<Policy>, listener: tokio::net::TcpListener) -> std::io::Result<()> {
    serve_with(policy, listener, ServeLimits::default()).await
}

/// Serve on a bound listener until the process ends: one task per connection, each with a
/// header-read timeout, at most `max_connections` of them open (a connection beyond that is
/// closed at once).
pub async fn serve_with(
    policy: Arc<Policy>,
    listener: tokio::net::TcpListener,
    limits: ServeLimits,
) -> std::io::Result<()> {
    use hyper_util::rt::{TokioIo, TokioTimer};
    let open = Arc::new(Semaphore::new(limits.max_connections.max(1)));
    let app = router_with(policy, limits.clone());
    loop {
        let stream = match listener.accept().await {
            Ok((stream, _)) => stream,
            // Out of file descriptors and the like: wait and accept again.
            Err(_) => {
                tokio::time::sleep(Duration::from_millis(50)).await;
                continue;
            }
        };
        let Ok(permit) = open.clone().try_acquire_owned() else {
            drop(stream);
            continue;
        };
        let service = hyper_util::service::TowerToHyperService::new(app.clone());
        let header_timeout = limits.header_timeout;
        tokio::spawn(async move {
            let mut http = hyper::server::conn::http1::Builder::new();
            http.timer(TokioTimer::new())
                .header_read_timeout(header_timeout);
            let _ = http.serve_connection(TokioIo::new(stream), service).await;
            drop(permit);
        });
    }
}

/// Bind `host:port` and serve (blocking; builds its own runtime). `on_bound` is told the
/// address actually bound (port 0 picks a free one).
pub fn serve_blocking(
    policy: Arc<Policy>,
    host: &str,
    port: u16,
    limits: ServeLimits,
    on_bound: impl FnOnce(std::net::SocketAddr),
) -> std::io::Result<()> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    rt.block_on(async {
        let listener = tokio::net::TcpListener::bind((host, port)).await?;
        on_bound(listener.local_addr()?);
        serve_with(policy, listener, limits).await
    })
}
