//! The error taxonomy of a real run: a scripted planner behind a real OpenAI-compatible HTTP
//! server on 127.0.0.1 injects each error kind into `pour_milk`, then pours the only milk onto
//! the counter (a successful step after which the mug can never be filled: a latent failure).
//! Every failed step gets exactly one kind, each the one injected; the failed episode's
//! decisive error is that latent step; an episode that fails without an irreversible step is
//! not a latent failure. The eval folder's `metrics.json`, read back as JSON, says the same.

mod support;
use dynaplan::runner::{EpisodeResult, PlannerKind, RunConfig, run};
use dynaplan_agents::context::MemoryConfig;
use dynaplan_core::prelude::*;
use dynaplan_llm::testing::{RecordedRequest, ScriptedReply, ScriptedServer};
use dynaplan_metrics::taxonomy::{Decisive, Latent, classify, failed_episode};
use support::*;

const CARTON: &str = "milk__carton.n.01_1";
const FRIDGE: &str = "electric_refrigerator.n.01_1";
const MUG: &str = "mug.n.04_1";

/// (call, the error kind it must get; None: no error).
fn script() -> Vec<(String, Option<&'static str>)> {
    let c = |s: &str| s.to_string();
    vec![
        (c("GRASP(unicorn.n.01_1)"), Some("unknown_object")),
        (c("GRASP(unicorn.n.01_1)"), Some("repeated_failed_call")),
        (format!("FLY({MUG})"), Some("invalid_call")),
        (c("GRASP(countertop.n.01_1)"), Some("missing_ability")),
        (c("DONE()"), Some("premature_done")),
        (c("RELEASE()"), Some("unmet_precondition:not_held")),
        (format!("NAVIGATE_TO({CARTON})"), None),
        (
            format!("GRASP({CARTON})"),
            Some("unmet_precondition:closed"),
        ),
        (format!("OPEN({FRIDGE})"), None),
        (
            format!("OPEN({FRIDGE})"),
            Some("unmet_precondition:wrong_state"),
        ),
        (format!("GRASP({CARTON})"), None),
        (
            format!("GRASP({MUG})"),
            Some("unmet_precondition:hand_full"),
        ),
        // Closing makes "the fridge is closed" true; opening it again undoes it.
        (format!("CLOSE({FRIDGE})"), None),
        (format!("OPEN({FRIDGE})"), Some("wrong_order")),
        (
            format!("POUR_INTO({CARTON}, {MUG})"),
            Some("unmet_precondition:out_of_reach"),
        ),
        (format!("NAVIGATE_TO({MUG})"), None),
        // The only milk onto the counter: it succeeds, and the mug can never be filled.
        (format!("POUR_INTO({CARTON}, countertop.n.01_1)"), None),
        (
            format!("FILL_WITH({MUG}, {CARTON})"),
            Some("unmet_precondition:wrong_state"),
        ),
        // The call that failed out of reach (step 15), now in reach: still a repeat.
        (
            format!("POUR_INTO({CARTON}, {MUG})"),
            Some("repeated_failed_call"),
        ),
    ]
}

/// Replies `calls[i]` to the request made after `i` steps.
fn server(calls: Vec<String>) -> ScriptedServer {
    ScriptedServer::with_handler(move |r: &RecordedRequest| {
        // Steps taken so far (the compact context's full history leaves out the tail's steps).
        let done = context_of(r)["current_step"].as_u64().unwrap_or(0) as usize;
        let a = Action::parse(&calls[done.min(calls.len() - 1)]).unwrap();
        ScriptedReply::chat(
            serde_json::json!({"primitive": a.primitive, "args": a.args, "confidence": 0.9,
                "rationale": "scripted"})
            .to_string(),
        )
    })
}

fn run_script(calls: Vec<String>) -> EpisodeResult {
    let lib = lib();
    let s = server(calls);
    let cfg = RunConfig {
        planner: PlannerKind::OpenAi(Box::new(client(&s.base_url()))),
        episodes: 1,
        combos: Some(vec![combo(&lib, "pour_milk")]),
        mode: ExecMode::Symbolic,
        memory: MemoryConfig {
            images: false,
            ..Default::default()
        },
        ..Default::default()
    };
    run(&lib, &cfg, |_| {}).unwrap().remove(0)
}

fn kind_names(t: &Trajectory) -> Vec<Option<String>> {
    classify(t)
        .iter()
        .map(|k| {
            k.map(|e| match e.unmet {
                Some(u) => format!("{}:{}", e.kind.as_str(), u.as_str()),
                None => e.kind.as_str().to_string(),
            })
        })
        .collect()
}

#[test]
fn each_injected_error_gets_its_kind_and_the_spilt_milk_is_a_latent_failure() {
    let script = script();
    let r = run_script(script.iter().map(|(c, _)| c.clone()).collect());
    let t = &r.traj;
    assert!(!t.success);
    assert_eq!(t.steps.len(), script.len(), "the step budget: {:?}", t.end);
    let got = kind_names(t);
    for (i, ((call, want), s)) in script.iter().zip(&t.steps).enumerate() {
        assert_eq!(
            got[i].as_deref(),
            *want,
            "step {} {call}: {:?} {}",
            s.step,
            s.reason,
            s.message
        );
        if s.status == Status::Failure {
            assert!(got[i].is_some(), "a failed step without a kind");
        }
    }
    let f = failed_episode(t, &classify(t)).expect("a failed episode");
    assert_eq!(f.latent, Latent::Irreversible, "{:?}", t.diagnosis);
    assert_eq!(f.step, Some(17), "the pour onto the counter");
    assert_eq!(f.decisive, Decisive::Latent);
    assert!(f.budget_exhausted);

    // The eval folder's metrics.json, read back.
    let dir = tempfile::tempdir().unwrap();
    let mcfg = dynaplan_metrics::MetricsConfig {
        bootstrap: 0,
        ..Default::default()
    };
    dynaplan::jobs::write_eval(dir.path(), &[r], &RunConfig::default(), &mcfg).unwrap();
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("metrics.json")).unwrap()).unwrap();
    let tax = &m["taxonomy"];
    let errors = script.iter().filter(|(_, k)| k.is_some()).count() as u64;
    assert_eq!(tax["error_steps"], errors);
    let sum: u64 = tax["steps"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(sum, errors, "one kind per error step");
    assert_eq!(tax["latent"]["irreversible"], 1);
    assert_eq!(tax["decisive"]["latent"], 1);
    assert_eq!(tax["unmet"]["wrong_state"], 2);
    let html = std::fs::read_to_string(dir.path().join("report.html")).unwrap();
    assert!(html.contains("id=\"taxonomy-chart\""));
}

#[test]
fn a_failure_without_an_irreversible_step_is_not_latent() {
    let r = run_script(vec![format!("NAVIGATE_TO({MUG})"), format!("GRASP({MUG})")]);
    let t = &r.traj;
    assert!(!t.success);
    let f = failed_episode(t, &classify(t)).expect("a failed episode");
    assert_eq!(f.latent, Latent::None, "{:?}", t.diagnosis);
    assert_ne!(f.decisive, Decisive::Latent);
}
