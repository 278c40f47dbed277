//! DynaPerturb's red agent (a chat model behind the scripted 127.0.0.1 server) chooses the
//! perturbation of each budget slot from the engine's menu: listed choices are applied and
//! labelled with the model; garbage, faults, unlisted choices and a forbidden `none` fall back
//! to the budgeted sampler (the run is then the sampler's run) and are counted per episode;
//! the replies are logged, so `replay --verify` re-simulates the run without the server.

mod support;

use dynaplan::runner::{EpisodeResult, PlannerKind, RunConfig, run};
use dynaplan_core::prelude::*;
use dynaplan_llm::testing::{RecordedRequest, ScriptedReply, ScriptedServer};
use serde_json::{Value, json};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

const TASKS: [&str; 3] = ["store_milk", "cook_chicken", "clean_microwave"];
/// Tasks whose first adverse world change comes right after a placement.
const AFTER_PLACE_TASKS: [&str; 2] = ["freeze_fish", "freeze_steak"];

fn slot(r: &RecordedRequest) -> Value {
    let text = r.user_text().expect("user text");
    let json = text.split_once('\n').expect("header line").1;
    serde_json::from_str(json).expect("slot JSON")
}

fn perturbed_run(red: Option<&ScriptedServer>) -> Vec<EpisodeResult> {
    perturbed_run_logged(red, None, ExecMode::Symbolic)
}

fn perturbed_run_logged(
    red: Option<&ScriptedServer>,
    log: Option<&std::path::Path>,
    mode: ExecMode,
) -> Vec<EpisodeResult> {
    let perturb = dynaplan_perturb::PerturbConfig::default();
    perturbed_run_with(red, log, mode, 5, perturb, &TASKS)
}

fn perturbed_run_with(
    red: Option<&ScriptedServer>,
    log: Option<&std::path::Path>,
    mode: ExecMode,
    seed: u64,
    perturb: dynaplan_perturb::PerturbConfig,
    tasks: &[&str],
) -> Vec<EpisodeResult> {
    let lib = support::lib();
    let combos: Vec<usize> = tasks.iter().map(|t| support::combo(&lib, t)).collect();
    let cfg = RunConfig {
        planner: PlannerKind::Oracle,
        mode,
        episodes: 2 * combos.len(),
        combos: Some(combos),
        seed,
        perturb: Some(perturb),
        perturber: red.map(|s| {
            dynaplan::runner::PerturberKind::OpenAi(Box::new(support::client(&s.base_url())))
        }),
        record: log.map(|p| p.to_path_buf()),
        ..Default::default()
    };
    let cfg = RunConfig {
        record_meta: serde_json::to_value(dynaplan::runner::RunSpec::of(&cfg, "eval", None))
            .unwrap(),
        ..cfg
    };
    let results = run(&lib, &cfg, |_| {}).expect("the run completes");
    for r in &results {
        assert!(r.end.is_some(), "episode {} did not end", r.episode);
    }
    results
}

/// The shipped `assets/perturb/broad.ron` (every built-in type).
fn broad() -> dynaplan_perturb::PerturbConfig {
    dynaplan_perturb::PerturbConfig::load(&dynaplan::default_assets().join("perturb/broad.ron"))
        .expect("the shipped broad set loads")
}

fn events(results: &[EpisodeResult]) -> Vec<&PerturbEvent> {
    results
        .iter()
        .flat_map(|r| &r.steps)
        .flat_map(|s| &s.perturbations)
        .collect()
}

/// One step: action, status, and its perturbations (type, params).
type StepBehaviour = (String, Status, Vec<(String, String)>);

/// What the runs did, without who chose it.
fn behaviour(results: &[EpisodeResult]) -> Vec<StepBehaviour> {
    results
        .iter()
        .flat_map(|r| &r.steps)
        .map(|s| {
            let p = s
                .perturbations
                .iter()
                .map(|e| (e.noise_type.clone(), format!("{:?}", e.params)))
                .collect();
            (s.action.clone(), s.status, p)
        })
        .collect()
}

/// A red agent that always picks the last menu entry and its last parameter set (rarely the
/// sampler's pick); `sent` collects its choices.
fn last_choice_server(sent: Arc<Mutex<Vec<(String, Value)>>>) -> ScriptedServer {
    ScriptedServer::with_handler(move |r| {
        let slot = slot(r);
        let menu = slot["menu"].as_array().expect("menu");
        assert!(!menu.is_empty(), "an empty menu is never sent");
        assert_eq!(slot["none_allowed"], json!(false));
        let m = menu.last().unwrap();
        let params = m["params"].as_array().unwrap().last().unwrap().clone();
        let name = m["noise_type"].as_str().unwrap().to_string();
        sent.lock().unwrap().push((name.clone(), params.clone()));
        ScriptedReply::chat(
            json!({"noise_type": name, "applied_stage": m["applied_stage"], "params": params})
                .to_string(),
        )
    })
}

#[test]
fn red_agent_runs_replay_from_their_log_without_the_server() {
    let tmp = tempfile::tempdir().unwrap();
    let log = tmp.path().join("episodes.mcap");
    let server = last_choice_server(Arc::default());
    // With physics: placements settle while the episode waits for the red agent's reply, and
    // the replay (which never waits) must settle them the same way.
    // The case that matters: an environment slot right after a placement that had to settle.
    // Slots open early and fire at the first adverse change, so the tasks are ones whose first
    // adverse change comes right after a placement: nothing in them can flip, and with the
    // shipped broad set the object just placed can be moved away again.
    // The first seed from 3 on whose run has one is used (a seed's schedule depends on which
    // world changes are adverse).
    let after_place = |results: &[EpisodeResult]| {
        results.iter().any(|r| {
            r.steps.windows(2).any(|w| {
                w[0].action.starts_with("PLACE")
                    && w[1].perturbations.iter().any(|e| {
                        e.applied_stage == PerturbStage::Before && e.chosen_by.starts_with("red:")
                    })
            })
        })
    };
    let mut results = vec![];
    for seed in 3..12 {
        let (red, mode) = (Some(&server), ExecMode::Physical);
        results = perturbed_run_with(red, Some(&log), mode, seed, broad(), &AFTER_PLACE_TASKS);
        if after_place(&results) {
            break;
        }
    }
    assert!(
        events(&results)
            .iter()
            .any(|e| e.chosen_by.starts_with("red:"))
    );
    let after_place = after_place(&results);
    assert!(after_place, "no environment slot right after a placement");
    drop(server);
    let logged = dynaplan_record::read_log(&log).unwrap();
    assert!(!logged.red_replies.is_empty(), "the replies are in the log");
    assert!(logged.channels.iter().any(|c| c.topic.ends_with("/red")));
    let lib = support::lib();
    let rep = dynaplan::jobs::replay(&lib, &log, true).expect("replays");
    assert_eq!(rep.divergence, None);
    assert_eq!(rep.episodes, results.len());
}

#[test]
fn menu_choices_are_applied_and_labelled() {
    let sent: Arc<Mutex<Vec<(String, Value)>>> = Arc::default();
    let server = last_choice_server(sent.clone());
    let results = perturbed_run(Some(&server));
    let evs = events(&results);
    assert!(!evs.is_empty());
    let red: Vec<_> = evs
        .iter()
        .filter(|e| e.chosen_by == "red:scripted-model")
        .collect();
    assert!(
        red.len() * 2 >= evs.len(),
        "most perturbations come from the red agent: {} of {}",
        red.len(),
        evs.len()
    );
    let sent = sent.lock().unwrap();
    for e in &red {
        assert!(
            sent.iter().any(|(n, p)| {
                n == &e.noise_type
                    && (e.applied_stage == PerturbStage::After
                        || p.as_object()
                            .unwrap()
                            .iter()
                            .all(|(k, v)| e.params.get(k).map(String::as_str) == v.as_str()))
            }),
            "{} {:?} was never answered",
            e.noise_type,
            e.params
        );
    }
    for r in &results {
        let c = r.red_agent.as_ref().expect("red agent counters");
        assert_eq!((c.faults, c.unusable), (0, 0), "episode {}", r.episode);
        assert!(r.success, "the oracle recovers (episode {})", r.episode);
    }
    // The requests follow the contract.
    for q in server.requests() {
        let body = q.json().unwrap();
        assert_eq!(body["response_format"]["type"], "json_object");
        let s = slot(&q);
        assert!(s["task_instruction"].is_string());
        for m in s["menu"].as_array().unwrap() {
            assert!(["before", "during", "after"].contains(&m["applied_stage"].as_str().unwrap()));
        }
    }
}

#[test]
fn unusable_answers_fall_back_to_the_sampler_and_are_counted() {
    let n = AtomicUsize::new(0);
    let server = ScriptedServer::with_handler(move |r| {
        let slot = slot(r);
        match n.fetch_add(1, Ordering::SeqCst) % 5 {
            0 => ScriptedReply::chat("I would knock the milk over, obviously."),
            1 => ScriptedReply::server_error(500),
            2 => ScriptedReply::chat(
                json!({"noise_type": "meteor_strike", "applied_stage": "before", "params": {}})
                    .to_string(),
            ),
            // `none` is not allowed: the budget wants exactly two perturbations.
            3 => ScriptedReply::chat(
                json!({"noise_type": "none", "applied_stage": "none", "params": {}}).to_string(),
            ),
            _ => {
                // A listed type with parameters it does not list.
                let m = &slot["menu"][0];
                ScriptedReply::chat(
                    json!({"noise_type": m["noise_type"], "applied_stage": m["applied_stage"],
                           "params": {"object": "unicorn.n.01_1", "target": "moon.n.01_1"}})
                    .to_string(),
                )
            }
        }
    });
    let with_red = perturbed_run(Some(&server));
    let sampler = perturbed_run(None);
    assert_eq!(
        behaviour(&with_red),
        behaviour(&sampler),
        "falling back gives the sampler's run"
    );
    assert!(events(&with_red).iter().all(|e| e.chosen_by == "sampler"));
    let requests = server.requests().len() as u32;
    assert!(requests > 0);
    let (mut faults, mut unusable) = (0, 0);
    for r in &with_red {
        let c = r.red_agent.as_ref().expect("red agent counters");
        faults += c.faults;
        unusable += c.unusable;
    }
    assert_eq!(faults + unusable, requests, "every request is counted once");
    assert!(faults > 0 && unusable > 0);
    assert!(sampler.iter().all(|r| r.red_agent.is_none()));
}
