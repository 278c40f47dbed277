//! Agent calls never block the world: 256 episodes against a server that answers every request
//! after 200 ms finish far faster than the requests would take one after another.

mod support;
use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
use std::time::{Duration, Instant};
use support::*;

#[test]
fn many_episodes_keep_requests_in_flight() {
    let lib = lib();
    let ci = combo(&lib, "clean_microwave");
    let reply = ScriptedReply::chat(
        r#"{"primitive":"WAIT","args":[],"confidence":0.5,"rationale":"waiting"}"#,
    )
    .delayed(Duration::from_millis(200));
    let server = ScriptedServer::always(reply);
    let t = Instant::now();
    let results = run_openai(&lib, client(&server.base_url()), vec![ci], 256);
    let wall = t.elapsed();
    let requests = server.request_count();
    let serial = Duration::from_millis(200) * requests as u32;
    println!(
        "256 episodes, {requests} requests, wall {:.2} s (serial would be {:.0} s), peak {} in flight",
        wall.as_secs_f64(),
        serial.as_secs_f64(),
        server.peak_concurrency()
    );
    assert_eq!(results.len(), 256);
    assert!(results.iter().all(|r| r.steps.len() as u32 == r.num_steps));
    assert!(
        server.peak_concurrency() >= 200,
        "peak {}",
        server.peak_concurrency()
    );
    assert!(wall < serial / 20, "wall {wall:?} vs serial {serial:?}");
}
