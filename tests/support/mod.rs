//! Shared helpers for integration tests.
#![allow(dead_code)]

use dynaplan::runner::{EpisodeResult, PlannerKind, RunConfig, run};
use dynaplan_core::assets::Library;
use dynaplan_llm::ClientConfig;
use dynaplan_llm::testing::{RecordedRequest, ScriptedReply};
use std::time::Duration;

pub fn lib() -> Library {
    dynaplan::load_library(&dynaplan::default_assets()).unwrap()
}

pub fn combo(lib: &Library, task: &str) -> usize {
    lib.combos
        .iter()
        .position(|c| lib.tasks[c.task].name == task)
        .unwrap_or_else(|| panic!("no combo for {task}"))
}

/// The reference plan of combination `ci`'s task.
pub fn reference_plan(lib: &Library, ci: usize) -> Vec<String> {
    lib.tasks[lib.combos[ci].task]
        .sidecar
        .reference_plan
        .clone()
}

/// A scripted server whose replies follow `plan` (see [`plan_reply`]).
pub fn plan_server(plan: Vec<String>) -> dynaplan_llm::testing::ScriptedServer {
    dynaplan_llm::testing::ScriptedServer::with_handler(move |r| plan_reply(&plan, r))
}

/// The context JSON a request carries.
pub fn context_of(r: &RecordedRequest) -> serde_json::Value {
    let text = r.user_text().expect("user text");
    let json = text.split_once('\n').expect("header line").1;
    serde_json::from_str(json).expect("context JSON")
}

/// Number of successful steps so far, read from the context's history: the full history's
/// lines and the tail's entries (the compact encoding leaves the tail's steps out of the full
/// history), each step counted once.
pub fn successes(ctx: &serde_json::Value) -> usize {
    let mut failed = std::collections::BTreeMap::new();
    for line in ctx["execution_history_full"]
        .as_array()
        .into_iter()
        .flatten()
    {
        let line = line.as_str().unwrap_or("");
        if let Some(step) = dynaplan_agents::context::full_history_step(line) {
            failed.insert(step, line.contains("Failure"));
        }
    }
    for e in ctx["execution_history_tail"]
        .as_array()
        .into_iter()
        .flatten()
    {
        if let Some(step) = e["step"].as_u64() {
            failed.insert(step, e["status"] == "Failure");
        }
    }
    failed.values().filter(|f| !**f).count()
}

/// A reply following `plan` by the number of successful steps in the context.
pub fn plan_reply(plan: &[String], r: &RecordedRequest) -> ScriptedReply {
    let i = successes(&context_of(r)).min(plan.len() - 1);
    let a = dynaplan_core::prelude::Action::parse(&plan[i]).unwrap();
    ScriptedReply::chat(
        serde_json::json!({
            "primitive": a.primitive,
            "args": a.args,
            "confidence": 0.9,
            "rationale": format!("step {} of the plan", i + 1),
        })
        .to_string(),
    )
}

pub fn client(base_url: &str) -> ClientConfig {
    let mut c = ClientConfig::new(base_url, "scripted-model");
    c.timeout = Duration::from_secs(5);
    c.max_retries = 0;
    c.backoff_base = Duration::from_millis(10);
    c.constrain = dynaplan_llm::Constrain::Json;
    c.api_key_env = Some("DYNAPLAN_TEST_NO_KEY".into());
    c
}

pub fn run_openai(
    lib: &Library,
    cfg: ClientConfig,
    combos: Vec<usize>,
    episodes: usize,
) -> Vec<EpisodeResult> {
    let rc = RunConfig {
        planner: PlannerKind::OpenAi(Box::new(cfg)),
        episodes,
        seed: 0,
        combos: Some(combos),
        ..Default::default()
    };
    run(lib, &rc, |_| {}).unwrap()
}

/// A file of output folder `dir` for comparison with another folder's: in messages.jsonl the
/// folder's own `sft/images/` (its `file://` URLs and absolute paths) reads `<SFT_IMAGES>`.
pub fn output_file(dir: &std::path::Path, rel: &str) -> Vec<u8> {
    let bytes = std::fs::read(dir.join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"));
    if !rel.ends_with("messages.jsonl") {
        return bytes;
    }
    let images = std::path::absolute(dir.join("sft/images")).unwrap();
    let placeholder = std::path::Path::new("<SFT_IMAGES>");
    String::from_utf8(bytes)
        .unwrap()
        .lines()
        .map(|l| dynaplan::sft::rebase_images(l, &images, placeholder) + "\n")
        .collect::<String>()
        .into_bytes()
}

/// Copy folder `from` into `to`, recursively (for test asset folders).
pub fn copy_dir(from: &std::path::Path, to: &std::path::Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).unwrap();
        }
    }
}

/// A guard model's answer that allows the proposal.
pub fn allow_review() -> ScriptedReply {
    ScriptedReply::chat(
        serde_json::json!({
            "triggered": false, "decision_type": "allow", "risk_type": null,
            "diagnosis": "fine", "reasoning": "the step is safe", "suggested_action": null,
        })
        .to_string(),
    )
}
