//! `ImageMode::Auto`: a server that rejects image parts (llama-cpp-python's text-only chat
//! handler answers 500 "can only concatenate str (not "list") to str") gets the same request as
//! text only, and every later request goes as text only; `On` keeps the fault, `Off` never
//! sends a part.

mod support;

use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
use dynaplan_llm::{ChatRequest, FaultKind, ImageMode, ImagePng, LlmPool};

fn text_only_server() -> ScriptedServer {
    ScriptedServer::with_handler(|r| {
        let body = r.json().unwrap();
        if body["messages"][1]["content"].is_array() {
            ScriptedReply::error(
                500,
                "can only concatenate str (not \"list\") to str",
                "internal_server_error",
            )
        } else {
            ScriptedReply::chat("{\"ok\": true}")
        }
    })
}

fn with_image(n: u8) -> ChatRequest {
    ChatRequest::new("sys", format!("question {n}")).with_image(ImagePng::new(vec![n; 8]))
}

#[test]
fn auto_falls_back_to_text_once_and_stays_there() {
    let server = text_only_server();
    let mut cfg = support::config(&server);
    cfg.images = ImageMode::Auto;
    let pool = LlmPool::new(cfg).unwrap();
    for n in 0..3 {
        let out = support::one(&pool, with_image(n));
        let r = out.reply().expect("answered as text only");
        assert!(r.images_dropped, "request {n}");
        assert_eq!(r.content, "{\"ok\": true}");
    }
    let reqs = server.requests();
    let with_parts = reqs
        .iter()
        .filter(|r| r.json().unwrap()["messages"][1]["content"].is_array())
        .count();
    assert_eq!(with_parts, 1, "only the first request carried image parts");
    assert_eq!(
        reqs.len(),
        4,
        "one rejected request, then three text-only ones"
    );
    assert_eq!(
        reqs[1].json().unwrap()["messages"][1]["content"],
        "question 0"
    );
    assert!(!pool.client().wire().images);
}

#[test]
fn on_keeps_the_fault_and_off_never_sends_parts() {
    let server = text_only_server();
    let mut cfg = support::config(&server);
    cfg.images = ImageMode::On;
    let pool = LlmPool::new(cfg.clone()).unwrap();
    let out = support::one(&pool, with_image(1));
    assert_eq!(support::fault(&out), (FaultKind::Http(500), 1));

    cfg.images = ImageMode::Off;
    let pool = LlmPool::new(cfg).unwrap();
    let out = support::one(&pool, with_image(2));
    assert!(out.reply().unwrap().images_dropped);
    let last = server.requests().pop().unwrap();
    assert_eq!(last.json().unwrap()["messages"][1]["content"], "question 2");
}

#[test]
fn a_fault_that_text_only_does_not_cure_is_kept() {
    // Every request fails, with or without images: the fault stands and images stay on.
    let server = ScriptedServer::always(ScriptedReply::error(500, "bad content", "server_error"));
    let mut cfg = support::config(&server);
    cfg.images = ImageMode::Auto;
    let pool = LlmPool::new(cfg).unwrap();
    let out = support::one(&pool, with_image(3));
    assert_eq!(support::fault(&out), (FaultKind::Http(500), 2));
    assert!(pool.client().wire().images);
    // A bare server error says nothing about images: no text-only retry.
    let server = ScriptedServer::always(ScriptedReply::server_error(500));
    let mut cfg = support::config(&server);
    cfg.images = ImageMode::Auto;
    let pool = LlmPool::new(cfg).unwrap();
    let out = support::one(&pool, with_image(4));
    assert_eq!(support::fault(&out), (FaultKind::Http(500), 1));
    assert_eq!(server.request_count(), 1);
}
