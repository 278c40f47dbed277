//! A chat body with `choices: []` is an EmptyChoices fault.

mod support;

use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
use dynaplan_llm::{ChatRequest, FaultKind, LlmPool};

#[test]
fn empty_choices_is_a_fault() {
    let server = ScriptedServer::always(ScriptedReply::empty_choices());
    let pool = LlmPool::new(support::config(&server)).unwrap();
    let outcome = support::one(&pool, ChatRequest::new("s", "u"));
    assert_eq!(support::fault(&outcome), (FaultKind::EmptyChoices, 1));
    // The server really sent a well-formed completion with zero choices.
    assert_eq!(server.request_count(), 1);
}
