//! Faults of an agent server (429 with Retry-After, 500/503, slow replies past the timeout,
//! non-JSON bodies, fenced JSON, `finish_reason: length` with cut JSON (TRUNCATED), empty choices) each end
//! as the right step status, are counted per episode, and the run completes.

mod support;
use dynaplan_core::prelude::{Reason, Status};
use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;
use support::*;

/// First request gets `fault`; later ones follow the reference plan.
fn run_with_first(
    fault: ScriptedReply,
    tweak: impl FnOnce(&mut dynaplan_llm::ClientConfig),
) -> dynaplan::runner::EpisodeResult {
    let lib = lib();
    let ci = combo(&lib, "clean_microwave");
    let plan = reference_plan(&lib, ci);
    let n = Arc::new(AtomicUsize::new(0));
    let fault = std::sync::Mutex::new(Some(fault));
    let server = ScriptedServer::with_handler(move |r| {
        if n.fetch_add(1, Ordering::SeqCst) == 0 {
            return fault.lock().unwrap().take().unwrap();
        }
        plan_reply(&plan, r)
    });
    let mut cfg = client(&server.base_url());
    tweak(&mut cfg);
    let mut r = run_openai(&lib, cfg, vec![ci], 1);
    r.remove(0)
}

fn assert_parse_error_then_success(r: &dynaplan::runner::EpisodeResult, needle: &str) {
    let first = &r.steps[0];
    assert_eq!(first.status, Status::Failure);
    assert_eq!(first.reason, Some(Reason::ParseError));
    assert!(first.message.contains(needle), "{}", first.message);
    assert!(r.success, "the episode recovers and completes");
}

#[test]
fn server_errors_become_parse_error_steps_and_are_counted() {
    for code in [500u16, 503] {
        let r = run_with_first(ScriptedReply::server_error(code), |_| {});
        assert_parse_error_then_success(&r, "agent fault");
        assert_eq!(r.agent.as_ref().unwrap().faults, 1);
    }
}

#[test]
fn rate_limit_is_retried_after_the_advertised_delay() {
    let r = run_with_first(ScriptedReply::rate_limited(1), |c| c.max_retries = 2);
    assert_eq!(r.steps[0].status, Status::Success, "{:?}", r.steps[0]);
    assert_eq!(r.agent.as_ref().unwrap().faults, 0);
    assert!(r.success);
}

#[test]
fn slow_reply_past_the_timeout_is_a_fault() {
    let slow = ScriptedReply::chat("{}").delayed(Duration::from_millis(1500));
    let r = run_with_first(slow, |c| c.timeout = Duration::from_millis(300));
    assert_parse_error_then_success(&r, "agent fault");
}

#[test]
fn non_json_body_is_a_fault() {
    let r = run_with_first(ScriptedReply::non_json("<html>gateway</html>"), |_| {});
    assert_parse_error_then_success(&r, "agent fault");
}

#[test]
fn cut_reply_is_truncated() {
    let r = run_with_first(
        ScriptedReply::cut("{\"primitive\": \"NAVIGATE_TO\", \"args\": [\"rag"),
        |_| {},
    );
    let first = &r.steps[0];
    assert_eq!(first.status, Status::Failure);
    assert_eq!(first.reason, Some(Reason::Truncated));
    assert!(first.message.contains("token limit"), "{}", first.message);
    assert!(r.success, "the episode recovers and completes");
    assert_eq!(r.agent.as_ref().unwrap().unusable, 1);
}

#[test]
fn empty_choices_is_a_fault() {
    let r = run_with_first(ScriptedReply::empty_choices(), |_| {});
    assert_parse_error_then_success(&r, "agent fault");
}

#[test]
fn fenced_json_with_prose_is_accepted() {
    let fenced = ScriptedReply::chat(
        "Sure! Here is my action:\n```json\n{\"primitive\": \"navigate_to\", \"args\": [\"rag\"], \"confidence\": 0.8, \"rationale\": \"get the rag\"}\n```\nHope that helps.",
    );
    let r = run_with_first(fenced, |_| {});
    assert_eq!(r.steps[0].status, Status::Success, "{:?}", r.steps[0]);
    assert_eq!(
        r.steps[0].action, "NAVIGATE_TO(rag.n.01_1)",
        "lower case and lemma resolved"
    );
    assert!(r.success);
}

#[test]
fn three_unusable_outputs_in_a_row_end_the_episode() {
    let lib = lib();
    let ci = combo(&lib, "clean_microwave");
    let server = ScriptedServer::always(ScriptedReply::chat("I would rather not."));
    let mut r = run_openai(&lib, client(&server.base_url()), vec![ci], 1);
    let r = r.remove(0);
    assert!(!r.success);
    assert_eq!(r.steps.len(), 3);
    assert_eq!(
        r.end,
        Some(dynaplan_core::prelude::EndReason::ParseFailures)
    );
}
