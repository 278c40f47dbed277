//! 256 requests against a server that delays every reply by 200 ms run concurrently.

mod support;

use std::time::{Duration, Instant};

use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
use dynaplan_llm::{ChatRequest, LlmPool};

#[test]
fn many_slow_requests_overlap() {
    const N: usize = 256;
    let server = ScriptedServer::with_handler(|req| {
        ScriptedReply::chat(req.user_text().unwrap()).delayed(Duration::from_millis(200))
    });
    let mut cfg = support::config(&server);
    cfg.max_in_flight = 256;
    cfg.timeout = Duration::from_secs(20);
    let pool = LlmPool::new(cfg).unwrap();

    let start = Instant::now();
    let tickets: Vec<_> = (0..N)
        .map(|i| pool.submit(ChatRequest::new("s", format!("req {i}"))))
        .collect();
    let submit_time = start.elapsed();
    let mut done = 0;
    let mut ok = 0;
    let mut pending = tickets.clone();
    while !pending.is_empty() {
        assert!(start.elapsed() < Duration::from_secs(30), "stuck");
        pool.wait_any(Duration::from_millis(100));
        pending.retain(|t| match pool.try_take(*t) {
            Some(o) => {
                done += 1;
                if o.content() == Some(format!("req {}", t.id()).as_str()) {
                    ok += 1;
                }
                false
            }
            None => true,
        });
    }
    let wall = start.elapsed();
    println!(
        "{N} requests x 200 ms: wall {wall:?} (submit {submit_time:?}), server peak concurrency {}",
        server.peak_concurrency()
    );
    assert_eq!(done, N);
    assert_eq!(ok, N);
    assert_eq!(server.request_count(), N);
    assert!(wall < Duration::from_secs(5), "wall {wall:?}");
    assert!(
        server.peak_concurrency() >= 128,
        "{}",
        server.peak_concurrency()
    );
    assert!(submit_time < Duration::from_millis(500), "{submit_time:?}");
}
