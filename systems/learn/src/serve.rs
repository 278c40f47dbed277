//! `dynaplan serve`: a checkpoint behind an OpenAI-compatible HTTP API (axum on tokio).
//!
//! * `GET /v1/models` lists the one model;
//! * `POST /v1/chat/completions` reads the last user message (a string or text parts; image
//!   parts are ignored), finds the context JSON in it as the `openai` planner sends it, and
//!   answers a `chat.completion` whose message content is the JSON action. Any `model` name is
//!   accepted; streaming is not offered (`stream: true` is refused with 400).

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

struct Served {
    policy: Arc<Policy>,
    counter: AtomicU64,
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

async fn chat(State(s): State<Arc<Served>>, body: axum::body::Bytes) -> Response {
    let req: Value = match serde_json::from_slice(&body) {
        Ok(v) => v,
        Err(e) => return error(StatusCode::BAD_REQUEST, format!("body is not JSON: {e}")),
    };
    if req["stream"].as_bool() == Some(true) {
        return error(
            StatusCode::BAD_REQUEST,
            "stream: true is not supported by this server".into(),
        );
    }
    let Some(user) = req["messages"]
        .as_array()
        .and_then(|m| m.iter().rev().find(|t| t["role"] == "user"))
    else {
        return error(
            StatusCode::BAD_REQUEST,
            "`messages` has no user message".into(),
        );
    };
    let text = content_text(&user["content"]);
    let policy = s.policy.clone();
    let reply = tokio::task::spawn_blocking(move || policy.reply_to_user_text(&text)).await;
    let content = match reply {
        Ok(Ok(c)) => c,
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

/// The API routes for a policy.
pub fn router(policy: Arc<Policy>) -> Router {
    let state = Arc::new(Served {
        policy,
        counter: AtomicU64::new(0),
    });
    Router::new()
        .route("/v1/models", get(models))
        .route("/v1/chat/completions", post(chat))
        .with_state(state)
}

/// Serve on a bound listener until the process ends.
pub async fn serve(policy: Arc<Policy>, listener: tokio::net::TcpListener) -> std::io::Result<()> {
    axum::serve(listener, router(policy)).await
}

/// Bind `host:port` and serve (blocking; builds its own runtime). `on_bound` is told the
/// address actually bound (port 0 picks a free one).
pub fn serve_blocking(
    policy: Arc<Policy>,
    host: &str,
    port: u16,
    on_bound: impl FnOnce(std::net::SocketAddr),
) -> std::io::Result<()> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    rt.block_on(async {
        let listener = tokio::net::TcpListener::bind((host, port)).await?;
        on_bound(listener.local_addr()?);
        serve(policy, listener).await
    })
}
