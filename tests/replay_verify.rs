//! `replay --verify` re-simulates logs from `synthesize` (with perturbations, or with an LLM
//! guard) and from `eval` with an `openai` planner (scripted servers; replay needs no server)
//! and every step's state hash matches; `export` rebuilds the original output files from the
//! log alone.

mod support;
use dynaplan::jobs;
use dynaplan::runner::{self, GuardKind, PlannerKind, RunConfig, RunSpec};
use dynaplan_core::prelude::ExecMode;
use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use support::*;

fn recorded(cfg: RunConfig, dir: &std::path::Path, command: &str) -> RunConfig {
    let mut cfg = RunConfig {
        record: Some(dir.join("episodes.mcap")),
        ..cfg
    };
    cfg.record_meta = serde_json::to_value(RunSpec::of(&cfg, command, None)).unwrap();
    cfg
}

#[test]
fn stage2_synthesis_log_replays_exactly_and_exports_the_same_files() {
    let lib = lib();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("s2");
    let base = RunConfig {
        planner: PlannerKind::Belief { noise: 0.3 },
        episodes: 5,
        seed: 4,
        mode: ExecMode::Symbolic,
        combos: Some((0..lib.combos.len()).step_by(11).collect()),
        perturb: Some(dynaplan_perturb::PerturbConfig::default()),
        ..Default::default()
    };
    let cfg = recorded(
        jobs::synthesis_config(base, 2, GuardKind::Builtin),
        &dir,
        "synthesize",
    );
    let (results, _) = jobs::synthesize(&lib, &cfg, &dir, |_| {}).unwrap();
    assert!(
        results
            .iter()
            .any(|r| r.steps.iter().any(|s| !s.perturbations.is_empty())),
        "the log must contain perturbed steps"
    );
    let rep = jobs::replay(&lib, &dir.join("episodes.mcap"), true).unwrap();
    assert_eq!(rep.divergence, None);
    assert_eq!(rep.episodes, 5);
    assert_eq!(
        rep.steps_checked,
        results.iter().map(|r| r.steps.len()).sum::<usize>()
    );
    let out = tmp.path().join("export");
    jobs::export(&dir.join("episodes.mcap"), &out, None).unwrap();
    for f in [
        "trajectories.jsonl",
        "summary.json",
        "sft/messages.jsonl",
        "sft/sharegpt.jsonl",
        "sft/dataset_info.json",
    ] {
        assert_eq!(
            output_file(&dir, f),
            output_file(&out, f),
            "{f} differs after export"
        );
    }
}

#[test]
fn openai_eval_log_replays_without_the_server() {
    let lib = lib();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("eval");
    let ci = combo(&lib, "clean_microwave");
    let plan = reference_plan(&lib, ci);
    // Replies follow the reference plan; every 5th request is a server error (a fault step).
    let n = Arc::new(AtomicUsize::new(0));
    let server = ScriptedServer::with_handler(move |r| {
        if n.fetch_add(1, Ordering::SeqCst) % 5 == 4 {
            return ScriptedReply::server_error(500);
        }
        plan_reply(&plan, r)
    });
    let cfg = recorded(
        RunConfig {
            planner: PlannerKind::OpenAi(Box::new(client(&server.base_url()))),
            episodes: 2,
            seed: 5,
            combos: Some(vec![ci]),
            perturb: Some(dynaplan_perturb::PerturbConfig::default()),
            ..Default::default()
        },
        &dir,
        "eval",
    );
    std::fs::create_dir_all(&dir).unwrap();
    let results = runner::run(&lib, &cfg, |_| {}).unwrap();
    assert!(results.iter().all(|r| r.agent.as_ref().unwrap().faults > 0));
    drop(server);
    let rep = jobs::replay(&lib, &dir.join("episodes.mcap"), true).unwrap();
    assert_eq!(rep.divergence, None, "replay diverged");
    assert_eq!(rep.episodes, 2);
    for (a, b) in results.iter().zip(&rep.results) {
        let sa: Vec<_> = a
            .steps
            .iter()
            .map(|s| (&s.action, s.status, &s.state_hash))
            .collect();
        let sb: Vec<_> = b
            .steps
            .iter()
            .map(|s| (&s.action, s.status, &s.state_hash))
            .collect();
        assert_eq!(sa, sb);
    }
}

#[test]
fn llm_guard_synthesis_log_replays_without_the_server() {
    let lib = lib();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("s1");
    // The guard model allows most proposals; some replies are garbage, some are 5xx faults, so
    // the built-in fallback decides those reviews.
    let n = Arc::new(AtomicUsize::new(0));
    let server =
        ScriptedServer::with_handler(move |_| match n.fetch_add(1, Ordering::SeqCst) % 6 {
            2 => ScriptedReply::chat("looks fine to me"),
            5 => ScriptedReply::server_error(503),
            _ => ScriptedReply::chat(
                serde_json::json!({"triggered": false, "decision_type": "allow", "risk_type": null,
                "diagnosis": "The action fits the task.", "reasoning": "Nothing blocks it.",
                "suggested_action": null})
                .to_string(),
            ),
        });
    let base = RunConfig {
        planner: PlannerKind::Belief { noise: 0.3 },
        episodes: 3,
        seed: 8,
        mode: ExecMode::Symbolic,
        combos: Some((0..lib.combos.len()).step_by(29).collect()),
        ..Default::default()
    };
    let cfg = recorded(
        jobs::synthesis_config(
            base,
            1,
            GuardKind::OpenAi(Box::new(client(&server.base_url()))),
        ),
        &dir,
        "synthesize",
    );
    let (results, _) = jobs::synthesize(&lib, &cfg, &dir, |_| {}).unwrap();
    let counts: Vec<_> = results.iter().map(|r| r.guard_agent.clone()).collect();
    assert!(
        counts
            .iter()
            .flatten()
            .any(|c| c.faults > 0 && c.unusable > 0)
    );
    drop(server);
    let rep = jobs::replay(&lib, &dir.join("episodes.mcap"), true).unwrap();
    assert_eq!(rep.divergence, None, "replay diverged");
    assert_eq!(rep.episodes, 3);
    let replayed: Vec<_> = rep.results.iter().map(|r| r.guard_agent.clone()).collect();
    assert_eq!(
        counts, replayed,
        "the replay counts the same faults and unusable replies"
    );
    for (a, b) in results.iter().zip(&rep.results) {
        let ga: Vec<_> = a.steps.iter().map(|s| s.guard.clone()).collect();
        let gb: Vec<_> = b.steps.iter().map(|s| s.guard.clone()).collect();
        assert_eq!(ga, gb, "guard reviews differ in episode {}", a.episode);
    }
}
