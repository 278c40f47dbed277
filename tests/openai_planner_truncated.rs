//! A reasoning model cut at its token limit before answering (`content: null`,
//! `finish_reason: "length"`, the thinking in `reasoning_content`, as vLLM's reasoning parsers
//! send it) makes a TRUNCATED step, not a PARSE_ERROR; the reasoning is kept in the log, and
//! the log replays to the same step.

mod support;
use dynaplan::jobs;
use dynaplan::runner::{PlannerKind, RunConfig, RunSpec, run};
use dynaplan_core::prelude::{Reason, Status};
use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
use std::sync::atomic::{AtomicUsize, Ordering};
use support::*;

const THINKING: &str = "The rag is on the counter; first I should walk there and";

#[test]
fn null_content_cut_at_the_limit_is_truncated_with_its_reasoning_logged() {
    let lib = lib();
    let ci = combo(&lib, "clean_microwave");
    let plan = reference_plan(&lib, ci);
    let n = AtomicUsize::new(0);
    let server = ScriptedServer::with_handler(move |r| {
        if n.fetch_add(1, Ordering::SeqCst) == 0 {
            let body = serde_json::json!({
                "choices": [{"index": 0,
                             "message": {"role": "assistant", "content": null,
                                         "reasoning_content": THINKING},
                             "finish_reason": "length"}],
                "usage": {"prompt_tokens": 2100, "completion_tokens": 1024}
            });
            return ScriptedReply::raw(200, "application/json", body.to_string());
        }
        plan_reply(&plan, r)
    });
    let tmp = tempfile::tempdir().unwrap();
    let log = tmp.path().join("episodes.mcap");
    let mut cfg = RunConfig {
        planner: PlannerKind::OpenAi(Box::new(client(&server.base_url()))),
        episodes: 1,
        combos: Some(vec![ci]),
        record: Some(log.clone()),
        ..Default::default()
    };
    cfg.record_meta = serde_json::to_value(RunSpec::of(&cfg, "run", None)).unwrap();
    let r = run(&lib, &cfg, |_| {}).unwrap().remove(0);
    let first = &r.steps[0];
    assert_eq!(first.status, Status::Failure);
    assert_eq!(first.reason, Some(Reason::Truncated), "{first:?}");
    assert!(first.message.contains("token limit"), "{}", first.message);
    assert!(
        first.message.contains("1024 completion tokens"),
        "{}",
        first.message
    );
    assert_eq!(r.agent.as_ref().unwrap().unusable, 1);
    assert!(r.success, "the episode recovers and completes");

    let contents = dynaplan_record::read_log(&log).unwrap();
    let reply = &contents.replies[&(0, 1)];
    assert!(
        reply.contains(THINKING),
        "the reasoning is in the log: {reply}"
    );
    assert_eq!(contents.requests[&(0, 1)]["prompt_tokens"], 2100);
    let rep = jobs::replay(&lib, &log, true).unwrap();
    assert_eq!(rep.divergence, None);
}
