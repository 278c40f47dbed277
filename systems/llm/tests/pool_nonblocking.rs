//! The pool face never blocks: submit returns at once, try_take polls, wait_any
//! sleeps until something is ready (or the timeout).

mod support;

use std::time::{Duration, Instant};

use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
use dynaplan_llm::{ChatRequest, LlmPool};

#[test]
fn submit_poll_and_wait() {
    let server = ScriptedServer::with_handler(|req| {
        let ms = if req.user_text().as_deref() == Some("slow") {
            600
        } else {
            50
        };
        ScriptedReply::chat(req.user_text().unwrap()).delayed(Duration::from_millis(ms))
    });
    let pool = LlmPool::new(support::config(&server)).unwrap();

    let t0 = Instant::now();
    let slow = pool.submit(ChatRequest::new("s", "slow"));
    let fast = pool.submit(ChatRequest::new("s", "fast"));
    assert!(t0.elapsed() < Duration::from_millis(50), "submit blocked");
    assert_ne!(slow, fast);
    assert_eq!(pool.in_flight(), 2);
    assert!(pool.try_take(slow).is_none());
    assert!(pool.try_take(fast).is_none());
    assert!(t0.elapsed() < Duration::from_millis(50), "try_take blocked");

    // wait_any wakes for the fast reply, well before the slow one.
    assert!(pool.wait_any(Duration::from_secs(5)));
    let woke = t0.elapsed();
    assert!(woke < Duration::from_millis(500), "{woke:?}");
    assert_eq!(pool.try_take(fast).unwrap().content(), Some("fast"));
    assert!(
        pool.try_take(fast).is_none(),
        "an outcome is handed out once"
    );
    assert_eq!(pool.in_flight(), 1);

    // Nothing ready: wait_any times out (sleeping, not returning early).
    let w = Instant::now();
    assert!(!pool.wait_any(Duration::from_millis(100)));
    let waited = w.elapsed();
    assert!(waited >= Duration::from_millis(100), "{waited:?}");

    assert!(pool.wait_any(Duration::from_secs(5)));
    let ready = pool.drain_ready();
    assert_eq!(ready.len(), 1);
    assert_eq!(ready[0].0, slow);
    assert_eq!(ready[0].1.content(), Some("slow"));
    assert_eq!(pool.in_flight(), 0);
    assert_eq!(pool.ready_count(), 0);
}

#[test]
#[should_panic(expected = "issued by another LlmPool")]
fn ticket_from_another_pool_is_rejected() {
    let server = ScriptedServer::always(ScriptedReply::chat("x"));
    let a = LlmPool::new(support::config(&server)).unwrap();
    let b = LlmPool::new(support::config(&server)).unwrap();
    let t = a.submit(ChatRequest::new("s", "u"));
    let _ = b.try_take(t);
}

#[test]
fn pools_sharing_a_cache_file_both_work() {
    let dir = tempfile::tempdir().unwrap();
    let server = ScriptedServer::always(ScriptedReply::chat("shared"));
    let mut cfg = support::config(&server);
    cfg.cache_path = Some(dir.path().join("shared.redb"));
    let planner = LlmPool::new(cfg.clone()).unwrap();
    cfg.model = "guard-model".into();
    let guard = LlmPool::new(cfg).unwrap();
    assert!(support::one(&planner, ChatRequest::new("s", "u")).is_ok());
    assert!(support::one(&guard, ChatRequest::new("s", "u")).is_ok());
}
