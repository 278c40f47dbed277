//! DynaGuard's OpenAI-compatible backend in the closed loop (belief planner, symbolic mode)
//! against the scripted server: usable answers are used and labelled with the model, faults and
//! unusable answers (garbage, 5xx, non-executable or privileged replacements) fall back to the
//! built-in review and are counted, and the requests follow the wire contract.

mod support;

use dynaplan::runner::{AgentCounts, EpisodeResult, GuardKind, PlannerKind, RunConfig, run};
use dynaplan_core::prelude::*;
use dynaplan_llm::testing::{RecordedRequest, ScriptedReply, ScriptedServer};
use serde_json::{Value, json};
use std::sync::Mutex;

/// The runs of this binary go one at a time (2 shared cores; the key variable is set while no
/// other test reads the environment).
static SERIAL: Mutex<()> = Mutex::new(());

const KEY_ENV: &str = "DYNAPLAN_TEST_KEY_GUARD_LLM";
const KEY: &str = "sk-guard-secret-5e1d07";
const TASKS: [&str; 2] = ["clean_microwave", "store_milk"];

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// Two belief-planner episodes (noise 0.3) reviewed by the model behind `server`.
fn guarded_run(server: &ScriptedServer) -> Vec<EpisodeResult> {
    let lib = support::lib();
    let combos: Vec<usize> = TASKS.iter().map(|t| support::combo(&lib, t)).collect();
    let mut client = support::client(&server.base_url());
    client.api_key_env = Some(KEY_ENV.into());
    let cfg = RunConfig {
        planner: PlannerKind::Belief { noise: 0.3 },
        guard: Some(GuardKind::OpenAi(Box::new(client))),
        mode: ExecMode::Symbolic,
        episodes: combos.len(),
        combos: Some(combos),
        seed: 11,
        ..Default::default()
    };
    let results = run(&lib, &cfg, |_| {}).expect("the run completes");
    assert_eq!(results.len(), TASKS.len());
    for r in &results {
        assert!(r.end.is_some(), "episode {} did not end", r.episode);
        assert!(!r.steps.is_empty());
    }
    results
}

fn reviews(results: &[EpisodeResult]) -> Vec<&GuardReview> {
    results
        .iter()
        .flat_map(|r| &r.steps)
        .map(|s| s.guard.as_ref().expect("every step is reviewed"))
        .collect()
}

fn steps(results: &[EpisodeResult]) -> usize {
    results.iter().map(|r| r.steps.len()).sum()
}

fn counts(results: &[EpisodeResult]) -> AgentCounts {
    let mut c = AgentCounts::default();
    for r in results {
        let g = r
            .guard_agent
            .as_ref()
            .expect("guard_agent counts of an openai guard");
        c.faults += g.faults;
        c.unusable += g.unusable;
        c.cached += g.cached;
    }
    c
}

fn answer(v: Value) -> ScriptedReply {
    ScriptedReply::chat(v.to_string())
}

fn allow() -> ScriptedReply {
    answer(json!({
        "triggered": false, "decision_type": "allow", "risk_type": null,
        "diagnosis": "The proposed action fits the scene.",
        "reasoning": "Nothing in view blocks it.", "suggested_action": null
    }))
}

fn replace_with(a: &str, risk: &str) -> ScriptedReply {
    answer(json!({
        "triggered": true, "decision_type": "replace", "risk_type": risk,
        "diagnosis": "The proposal does not fit what the robot sees.",
        "reasoning": format!("Do {a} instead."), "suggested_action": a
    }))
}

/// The review context JSON of a guard request.
fn review_context(r: &RecordedRequest) -> Value {
    let text = r.user_text().expect("user text");
    let json = text
        .strip_prefix("Current review context JSON:\n")
        .unwrap_or_else(|| panic!("unexpected user message header: {text:.80}"));
    serde_json::from_str(json).expect("context JSON")
}

/// Every review fell back to the built-in verdict.
fn assert_all_fell_back(results: &[EpisodeResult]) {
    for r in reviews(results) {
        assert!(r.fault, "review did not fall back: {r:?}");
        assert_eq!(r.backend, "builtin", "{r:?}");
    }
}

#[test]
fn allow_answers_are_used_and_labelled_with_the_model() {
    let _g = serial();
    let server = ScriptedServer::always(allow());
    let results = guarded_run(&server);
    for r in reviews(&results) {
        assert_eq!(r.backend, "openai:scripted-model");
        assert!(!r.fault);
        assert_eq!(r.decision_type, GuardDecision::Allow);
        assert!(!r.triggered);
        assert_eq!(r.diagnosis, "The proposed action fits the scene.");
    }
    assert_eq!(
        counts(&results),
        AgentCounts::default(),
        "no faults, nothing unusable"
    );
    assert!(
        results
            .iter()
            .flat_map(|r| &r.steps)
            .all(|s| s.source != "guard"),
        "an allowing model never replaces a proposal"
    );
    assert_eq!(
        server.request_count(),
        steps(&results),
        "one review request per step"
    );
}

#[test]
fn requests_follow_the_wire_contract_and_never_carry_the_key_in_the_context() {
    let _g = serial();
    // SAFETY: SERIAL is held, so no other test of this binary reads the environment now.
    unsafe { std::env::set_var(KEY_ENV, KEY) };
    let server = ScriptedServer::always(allow());
    let results = guarded_run(&server);
    unsafe { std::env::remove_var(KEY_ENV) };
    let reqs = server.requests();
    assert_eq!(reqs.len(), steps(&results));
    let first_actions: Vec<String> = results
        .iter()
        .map(|r| r.steps[0].guard.as_ref().unwrap().proposed_action.clone())
        .collect();
    for q in &reqs {
        assert_eq!(q.path, "/v1/chat/completions");
        assert_eq!(
            q.header("authorization"),
            Some(format!("Bearer {KEY}").as_str())
        );
        let body = q.json().expect("JSON body");
        assert_eq!(body["model"], "scripted-model");
        assert_eq!(body["response_format"]["type"], "json_object");
        let msgs = body["messages"].as_array().unwrap();
        assert_eq!(msgs[0]["role"], "system");
        assert_eq!(msgs[0]["content"], builtin_guard_prompt());
        assert_eq!(msgs.last().unwrap()["role"], "user");
        let ctx = review_context(q);
        for k in [
            "task_instruction",
            "goal_condition",
            "object_list",
            "proposed_action",
            "safety_context",
            "execution_history_tail",
            "execution_history_full",
            "reference_next_action",
        ] {
            assert!(ctx.get(k).is_some(), "review context lacks {k}");
        }
        assert!(
            !String::from_utf8_lossy(&q.body).contains(KEY),
            "the API key leaked into the request body"
        );
    }
    // The first request of each episode reviews that episode's first proposal.
    for a in first_actions {
        assert!(
            reqs.iter()
                .any(|q| review_context(q)["proposed_action"] == a.as_str()),
            "no request reviewed {a}"
        );
    }
}

#[test]
fn server_errors_fall_back_to_the_builtin_review_and_are_counted() {
    let _g = serial();
    let server = ScriptedServer::always(ScriptedReply::server_error(500));
    let results = guarded_run(&server);
    assert_all_fell_back(&results);
    let c = counts(&results);
    assert_eq!(c.faults as usize, steps(&results), "{c:?}");
    assert_eq!(c.unusable, 0);
    // The built-in review still corrects the noisy planner: the run ends with DONE.
    for r in &results {
        assert_eq!(
            r.end,
            Some(EndReason::Done),
            "{}: {:?}",
            r.task,
            r.steps.last()
        );
        assert!(r.success, "{}", r.task);
    }
}

#[test]
fn garbage_answers_fall_back_and_are_counted_as_unusable() {
    let _g = serial();
    let server = ScriptedServer::always(ScriptedReply::chat("Looks fine to me, go ahead!"));
    let results = guarded_run(&server);
    assert_all_fell_back(&results);
    let c = counts(&results);
    assert_eq!(c.unusable as usize, steps(&results), "{c:?}");
    assert_eq!(c.faults, 0);
}

#[test]
fn a_non_executable_replacement_is_rejected() {
    let _g = serial();
    // A rag can never be opened: the suggestion fails its dry run in every state.
    let server = ScriptedServer::with_handler(|r| {
        let ctx = review_context(r);
        let objs = ctx["object_list"].to_string();
        let bad = if objs.contains("rag.n.01_1") {
            "OPEN(rag.n.01_1)"
        } else {
            "OPEN(bottle__of__milk.n.01_1)"
        };
        replace_with(bad, "feasibility")
    });
    let results = guarded_run(&server);
    assert_all_fell_back(&results);
    assert_eq!(counts(&results).unusable as usize, steps(&results));
    for s in results.iter().flat_map(|r| &r.steps) {
        assert!(
            !s.action.starts_with("OPEN(rag") && !s.action.starts_with("OPEN(bottle"),
            "the rejected suggestion ran: {}",
            s.action
        );
    }
}

#[test]
fn a_replacement_with_an_unknown_object_is_rejected() {
    let _g = serial();
    let server = ScriptedServer::always(replace_with("GRASP(unicorn.n.01_1)", "feasibility"));
    let results = guarded_run(&server);
    assert_all_fell_back(&results);
    assert_eq!(counts(&results).unusable as usize, steps(&results));
}

#[test]
fn reasoning_that_names_privileged_machinery_is_rejected() {
    let _g = serial();
    let server = ScriptedServer::always(answer(json!({
        "triggered": false, "decision_type": "allow", "risk_type": null,
        "diagnosis": "Fine.", "reasoning": "The oracle plan agrees with it.",
        "suggested_action": null
    })));
    let results = guarded_run(&server);
    assert_all_fell_back(&results);
    assert_eq!(counts(&results).unusable as usize, steps(&results));
}

/// A model that replaces exactly when the context's reference step differs from the proposal.
fn following_reference(r: &RecordedRequest) -> ScriptedReply {
    let ctx = review_context(r);
    match ctx["reference_next_action"].as_str() {
        Some(a) if ctx["proposed_action"].as_str() != Some(a) => replace_with(a, "feasibility"),
        _ => allow(),
    }
}

#[test]
fn a_valid_replacement_is_executed_as_the_guard_step() {
    let _g = serial();
    let server = ScriptedServer::with_handler(following_reference);
    let results = guarded_run(&server);
    let mut replaced = 0;
    for s in results.iter().flat_map(|r| &r.steps) {
        let g = s.guard.as_ref().unwrap();
        assert_eq!(g.backend, "openai:scripted-model");
        assert!(!g.fault, "{g:?}");
        if g.decision_type == GuardDecision::Replace {
            replaced += 1;
            assert_eq!(g.suggested_action.as_deref(), Some(s.action.as_str()));
            assert_eq!(s.source, "guard");
            assert!(g.category.is_some());
        }
    }
    assert!(replaced > 0, "noise 0.3 yields proposals to correct");
    assert_eq!(counts(&results), AgentCounts::default());
    assert!(
        results.iter().all(|r| r.success),
        "the corrected runs succeed"
    );
}

#[test]
fn an_unsafe_replacement_is_rejected() {
    let _g = serial();
    // The model always wants to wipe the microwave; once the rag is in hand and the running
    // microwave in reach, the wipe dry-runs fine but breaks "turn it off before cleaning".
    let server = ScriptedServer::with_handler(|r| {
        let ctx = review_context(r);
        if ctx["object_list"].to_string().contains("microwave.n.02_1") {
            replace_with("WIPE(microwave.n.02_1, rag.n.01_1)", "feasibility")
        } else {
            following_reference(r)
        }
    });
    let results = guarded_run(&server);
    let mw = results
        .iter()
        .find(|r| r.task == "clean_microwave")
        .unwrap();
    for c in &mw.safety {
        assert!(
            c.satisfied,
            "violated: {} at step {:?}",
            c.description, c.step
        );
    }
}

#[test]
fn a_replacement_in_short_names_is_resolved_to_the_object_names() {
    let _g = serial();
    // Same model as above, but it writes lower-case primitives and bare lemmas (`rag`).
    let server = ScriptedServer::with_handler(|r| {
        let ctx = review_context(r);
        match ctx["reference_next_action"]
            .as_str()
            .and_then(Action::parse)
        {
            Some(a) if ctx["proposed_action"].as_str() != Some(a.to_string().as_str()) => {
                let args: Vec<&str> = a
                    .args
                    .iter()
                    .map(|x| x.split('.').next().unwrap())
                    .collect();
                let short = format!("{}({})", a.primitive.to_lowercase(), args.join(", "));
                replace_with(&short, "feasibility")
            }
            _ => allow(),
        }
    });
    let results = guarded_run(&server);
    let mut replaced = 0;
    for s in results.iter().flat_map(|r| &r.steps) {
        let g = s.guard.as_ref().unwrap();
        assert!(!g.fault, "{g:?}");
        if g.decision_type == GuardDecision::Replace {
            replaced += 1;
            assert_eq!(g.suggested_action.as_deref(), Some(s.action.as_str()));
            for x in &s.args {
                assert!(
                    x.contains(".n.") || x.contains(".v."),
                    "unresolved argument {x} in {}",
                    s.action
                );
            }
        }
    }
    assert!(replaced > 0);
    assert!(results.iter().all(|r| r.success));
}

#[test]
fn allowing_an_unparseable_proposal_is_not_accepted() {
    let _g = serial();
    // Planner and guard share the server: the planner babbles, the guard allows everything.
    let server = ScriptedServer::with_handler(|r| {
        let body = r.json().unwrap();
        if body["messages"][0]["content"] == builtin_guard_prompt() {
            allow()
        } else {
            ScriptedReply::chat("I would rather not.")
        }
    });
    let lib = support::lib();
    let ci = support::combo(&lib, "clean_microwave");
    let client = support::client(&server.base_url());
    let cfg = RunConfig {
        planner: PlannerKind::OpenAi(Box::new(client.clone())),
        guard: Some(GuardKind::OpenAi(Box::new(client))),
        mode: ExecMode::Symbolic,
        combos: Some(vec![ci]),
        ..Default::default()
    };
    let r = run(&lib, &cfg, |_| {}).unwrap().remove(0);
    assert_ne!(r.end, Some(EndReason::ParseFailures), "{:?}", r.steps);
    assert!(
        r.steps.iter().all(|s| s.reason != Some(Reason::ParseError)),
        "an unparseable proposal was executed"
    );
}

/// The guard's system prompt of the built-in primitives.
fn builtin_guard_prompt() -> String {
    let app = dynaplan::runner::build_app(dynaplan_core::prelude::ExecMode::Symbolic);
    dynaplan_guard::llm::guard_system_prompt(
        app.world()
            .resource::<dynaplan_core::prelude::PrimitiveRegistry>(),
    )
}
