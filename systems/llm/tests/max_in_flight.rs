//! The semaphore caps concurrent HTTP requests at max_in_flight (and uses all of it).

mod support;

use std::time::{Duration, Instant};

use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
use dynaplan_llm::{ChatRequest, LlmPool};

#[test]
fn concurrency_is_capped() {
    let server =
        ScriptedServer::always(ScriptedReply::chat("x").delayed(Duration::from_millis(150)));
    let mut cfg = support::config(&server);
    cfg.max_in_flight = 8;
    let pool = LlmPool::new(cfg).unwrap();
    let start = Instant::now();
    let tickets: Vec<_> = (0..32)
        .map(|i| pool.submit(ChatRequest::new("s", format!("{i}"))))
        .collect();
    assert_eq!(pool.in_flight(), 32); // queued ones count as in flight
    for t in tickets {
        assert!(pool.wait(t, Duration::from_secs(30)).unwrap().is_ok());
    }
    let wall = start.elapsed();
    assert_eq!(server.peak_concurrency(), 8);
    // 32 / 8 = 4 waves of 150 ms.
    assert!(wall >= Duration::from_millis(600), "{wall:?}");
    assert_eq!(pool.in_flight(), 0);
}
