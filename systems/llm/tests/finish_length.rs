//! `finish_reason: "length"` is an Ok reply marked as cut; its cut JSON does not extract.

mod support;

use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
use dynaplan_llm::{ChatOutcome, ChatRequest, ExtractError, LlmPool, extract_json_object};

#[test]
fn length_finish_is_ok_and_cut() {
    let cut = r#"{"primitive": "pick", "args": ["apple"], "rationale": "the apple is on the cou"#;
    let server = ScriptedServer::with_replies([ScriptedReply::cut(cut)]);
    let pool = LlmPool::new(support::config(&server)).unwrap();
    let outcome = support::one(&pool, ChatRequest::new("s", "u"));
    let ChatOutcome::Ok(reply) = outcome else {
        panic!("expected Ok, got {outcome:?}");
    };
    assert_eq!(reply.content, cut);
    assert_eq!(reply.finish_reason.as_deref(), Some("length"));
    assert!(reply.is_cut());
    assert_eq!(reply.attempts, 1);
    assert!(!reply.cached);
    assert!(matches!(
        extract_json_object(&reply.content),
        Err(ExtractError::Unterminated { .. })
    ));
}
