//! A rerun of the same requests is served from the cache file: zero HTTP calls,
//! identical content, `cached: true`.

mod support;

use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
use dynaplan_llm::{ChatOutcome, ChatRequest, ImagePng, LlmPool};

fn requests() -> Vec<ChatRequest> {
    (0..5)
        .map(|i| {
            let r = ChatRequest::new("planner", format!("step {i}"));
            if i % 2 == 0 {
                r.with_image(ImagePng::new(vec![i as u8; 64]))
            } else {
                r
            }
        })
        .collect()
}

fn run(pool: &LlmPool) -> Vec<ChatOutcome> {
    let tickets: Vec<_> = requests().into_iter().map(|r| pool.submit(r)).collect();
    tickets
        .into_iter()
        .map(|t| pool.wait(t, std::time::Duration::from_secs(30)).unwrap())
        .collect()
}

#[test]
fn rerun_makes_zero_http_calls() {
    let dir = tempfile::tempdir().unwrap();
    let server = ScriptedServer::with_handler(|req| {
        ScriptedReply::chat(format!("answer to {}", req.user_text().unwrap()))
    });
    let mut cfg = support::config(&server);
    cfg.cache_path = Some(dir.path().join("cache.redb"));

    let first = {
        let pool = LlmPool::new(cfg.clone()).unwrap();
        run(&pool)
    }; // dropping the pool flushes the cache
    assert_eq!(server.request_count(), 5);
    assert!(first.iter().all(|o| !o.reply().unwrap().cached));

    let pool = LlmPool::new(cfg.clone()).unwrap();
    let second = run(&pool);
    assert_eq!(server.request_count(), 5, "the rerun reached the server");
    for (a, b) in first.iter().zip(&second) {
        let (a, b) = (a.reply().unwrap(), b.reply().unwrap());
        assert_eq!(a.content, b.content);
        assert_eq!(a.finish_reason, b.finish_reason);
        assert!(b.cached);
        assert_eq!(b.attempts, 0);
    }
    assert_eq!(second[3].content(), Some("answer to step 3"));
    assert_eq!(pool.cache_stats().unwrap().hits, 5);

    // A different request (another model) is not a hit.
    drop(pool);
    cfg.model = "another-model".into();
    let pool = LlmPool::new(cfg).unwrap();
    let other = support::one(&pool, ChatRequest::new("planner", "step 0"));
    assert!(!other.reply().unwrap().cached);
    assert_eq!(server.request_count(), 6);
}
