//! Each ticket gets its own request's outcome, whatever order replies finish in.

mod support;

use std::time::Duration;

use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
use dynaplan_llm::{ChatRequest, LlmPool};

#[test]
fn outcomes_match_tickets_under_reordering() {
    let server = ScriptedServer::with_handler(|req| {
        let text = req.user_text().unwrap();
        let i: u64 = text.trim_start_matches("episode ").parse().unwrap();
        // Later submissions often finish first.
        let delay = Duration::from_millis((64 - i) * 3 + (i * 37 % 11) * 10);
        ScriptedReply::chat(format!("reply for {text}")).delayed(delay)
    });
    let pool = LlmPool::new(support::config(&server)).unwrap();
    let tickets: Vec<_> = (0..64)
        .map(|i| {
            (
                i,
                pool.submit(ChatRequest::new("s", format!("episode {i}"))),
            )
        })
        .collect();
    let mut order = Vec::new();
    let mut pending = tickets.clone();
    while !pending.is_empty() {
        assert!(pool.wait_any(Duration::from_secs(30)));
        pending.retain(|(i, t)| match pool.try_take(*t) {
            Some(o) => {
                assert_eq!(o.content(), Some(format!("reply for episode {i}").as_str()));
                order.push(*i);
                false
            }
            None => true,
        });
    }
    assert_eq!(order.len(), 64);
    assert_ne!(
        order,
        (0..64).collect::<Vec<_>>(),
        "replies did not reorder"
    );
}
