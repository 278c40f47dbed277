//! The MCAP log of a real closed-loop run, read back by this crate's reader and independently
//! by the Python `mcap` package (schemas, topics, counts, JSON Schema validation, zstd chunks),
//! complete and cut after a finished episode, and with the red-agent and LLM-guard channels.
//!
//! Python: `DYNAPLAN_PYTHON`, else `.venv/bin/python` of the workspace, with `mcap`,
//! `jsonschema` and `zstandard` importable. Without one the Python half is skipped with a
//! reason, unless `CI=true`, where that is a failure.

mod support;
use dynaplan::runner::{PlannerKind, RunConfig, run, trajectories_jsonl};
use dynaplan_record::{LogContents, ReadOptions, read_log, read_log_partial, visit_messages};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;
use support::*;

const CHECKER: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/systems/record/tests/check_mcap.py"
);

/// A Python that can run the checker, or why there is none.
fn python() -> Result<PathBuf, String> {
    let candidates: Vec<PathBuf> = match std::env::var_os("DYNAPLAN_PYTHON") {
        Some(p) => vec![p.into()],
        None => vec![Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python")],
    };
    let mut why = vec![];
    for py in candidates {
        match Command::new(&py)
            .args(["-c", "import mcap, jsonschema, zstandard"])
            .output()
        {
            Ok(o) if o.status.success() => return Ok(py),
            Ok(o) => why.push(format!(
                "{}: {}",
                py.display(),
                String::from_utf8_lossy(&o.stderr)
                    .lines()
                    .last()
                    .unwrap_or("")
            )),
            Err(e) => why.push(format!("{}: {e}", py.display())),
        }
    }
    Err(why.join("; "))
}

/// Run the Python checker on `log` against the expectations `expect`; skip (or fail on CI)
/// without a suitable Python.
fn python_check(mode: &str, log: &Path, expect: &serde_json::Value) {
    let py = match python() {
        Ok(p) => p,
        Err(why) => {
            if std::env::var("CI").as_deref() == Ok("true") {
                panic!("CI=true and no Python with mcap + jsonschema + zstandard: {why}");
            }
            eprintln!("skipping the Python mcap check: {why} (pip install mcap jsonschema)");
            return;
        }
    };
    let expect_path = log.with_extension("expect.json");
    std::fs::write(&expect_path, serde_json::to_string_pretty(expect).unwrap()).unwrap();
    let out = Command::new(&py)
        .arg(CHECKER)
        .arg(mode)
        .arg(log)
        .arg(&expect_path)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    eprintln!("{stdout}{stderr}");
    assert!(out.status.success(), "Python check ({mode}) failed");
    assert!(stdout.contains(" 0 failed"), "{stdout}");
}

/// What the Python reader must find: this crate's reader's view of the same file.
fn expectations(log: &LogContents) -> serde_json::Value {
    let channels: serde_json::Map<String, serde_json::Value> = log
        .channels
        .iter()
        .map(|c| {
            (
                c.topic.clone(),
                json!({"schema": c.schema, "messages": c.messages}),
            )
        })
        .collect();
    json!({
        "messages": log.messages,
        "chunks": log.chunks,
        "episodes": log.episodes.iter().map(|e| e.trajectory.episode).collect::<Vec<_>>(),
        "channels": channels,
    })
}

fn belief(episodes: usize, record: Option<PathBuf>) -> RunConfig {
    RunConfig {
        planner: PlannerKind::Belief { noise: 0.0 },
        episodes,
        seed: 3,
        record,
        record_meta: json!({"command": "test", "planner": "belief", "episodes": episodes}),
        ..Default::default()
    }
}

#[test]
fn a_recorded_run_reads_back_here_and_in_python() {
    let lib = lib();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out/episodes.mcap");
    // Both runs keep the contexts, so the time difference is the recording alone.
    let mut cfg = belief(3, None);
    cfg.save_contexts = true;
    let t = Instant::now();
    let plain = run(&lib, &cfg, |_| {}).unwrap();
    let without = t.elapsed();
    cfg.record = Some(path.clone());
    let t = Instant::now();
    let results = run(&lib, &cfg, |_| {}).unwrap();
    let with = t.elapsed();

    // Recording observes; it changes nothing.
    assert_eq!(trajectories_jsonl(&plain), trajectories_jsonl(&results));

    let log = read_log(&path).unwrap();
    assert!(!log.truncated);
    assert_eq!(log.meta, cfg.record_meta);
    // trajectories.jsonl regenerates byte for byte from the log alone.
    assert_eq!(log.trajectories_jsonl(), trajectories_jsonl(&results));
    let steps: usize = results.iter().map(|r| r.steps.len()).sum();
    assert!(steps >= 3);
    for r in &results {
        let ep = r.episode;
        let p = format!("/ep/{ep:06}");
        let n = r.steps.len() as u64;
        assert_eq!(log.count(&format!("{p}/start")), 1);
        assert_eq!(log.count(&format!("{p}/step")), n);
        assert_eq!(
            log.count(&format!("{p}/tf")),
            n + 1,
            "initial poses + each step"
        );
        assert_eq!(log.count(&format!("{p}/scene")), n + 1);
        assert_eq!(log.count(&format!("{p}/log")), n + 2, "start, steps, end");
        // The belief planner is given a context (with both images) for every step.
        assert_eq!(r.contexts.len() as u64, n);
        assert_eq!(log.count(&format!("{p}/context")), n);
        assert_eq!(log.count(&format!("{p}/image/semantic_map")), n);
        assert_eq!(log.count(&format!("{p}/image/egocentric")), n);
        for c in &r.contexts {
            let l = &log.contexts[&(ep, c.step)];
            assert_eq!(l.json, c.json, "episode {ep} step {}", c.step);
            assert_eq!(l.semantic_map, c.semantic_map);
            assert_eq!(l.egocentric, c.egocentric);
        }
        // No guard, perturber or openai planner in this run: their channels are not created.
        for t in ["guard", "perturbation", "agent"] {
            assert!(log.channel(&format!("{p}/{t}")).is_none());
        }
        // State hashes: the initial state, then each step's.
        let hashes = &log.state_hashes[&ep];
        assert_eq!(hashes.len() as u64, n + 1);
        assert_eq!(hashes[0].0, 0);
        for (s, (k, h)) in r.steps.iter().zip(&hashes[1..]) {
            assert_eq!((s.step, &s.state_hash), (*k, h));
        }
        assert_eq!(log.steps[&ep], r.steps);
        let start = &log.starts[&ep];
        assert_eq!(
            (start.task.as_str(), start.combo, start.seed),
            (r.task.as_str(), r.combo, r.seed)
        );
    }
    assert_eq!(log.count("/episodes"), 3);
    // start, step, tf, scene, log, context and two image topics per episode, plus /episodes.
    assert_eq!(log.channels.len(), 3 * 8 + 1);

    let bytes = std::fs::metadata(&path).unwrap().len();
    eprintln!(
        "recording: {bytes} bytes for {steps} steps ({} bytes/step), {} messages, {} chunks; \
         run {:.2?} without recording, {:.2?} with ({:.2?} extra)",
        bytes / steps as u64,
        log.messages,
        log.chunks,
        without,
        with,
        with.saturating_sub(without),
    );
    python_check("full", &path, &expectations(&log));
}

#[test]
fn a_log_cut_after_a_finished_episode_keeps_it_for_both_readers() {
    let lib = lib();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("episodes.mcap");
    let mut cfg = belief(3, Some(path.clone()));
    // One episode at a time, so the bytes between two ends belong to one episode.
    cfg.batch = 1;
    let mut ends = vec![];
    let results = run(&lib, &cfg, |r| {
        ends.push((r.episode, std::fs::metadata(&path).unwrap().len()));
    })
    .unwrap();
    assert_eq!(ends.iter().map(|e| e.0).collect::<Vec<_>>(), vec![0, 1, 2]);
    let bytes = std::fs::read(&path).unwrap();
    let lines: Vec<String> = trajectories_jsonl(&results)
        .lines()
        .map(|l| format!("{l}\n"))
        .collect();

    // Cut in the middle of episode 2 (a run killed while it was going on), and right at the
    // end of episode 0's flush.
    let mid = (ends[1].1 + ends[2].1) / 2;
    for (cut, finished) in [(mid, 2usize), (ends[0].1, 1)] {
        let cut_path = dir.path().join(format!("cut-{cut}.mcap"));
        std::fs::write(&cut_path, &bytes[..cut as usize]).unwrap();
        assert!(read_log(&cut_path).is_err(), "a cut log is not complete");
        let log = read_log_partial(&cut_path).unwrap();
        assert!(log.truncated);
        assert_eq!(log.trajectories_jsonl(), lines[..finished].concat());
        assert_eq!(log.meta, cfg.record_meta);
        for r in &results[..finished] {
            assert_eq!(
                log.state_hashes[&r.episode].len(),
                r.steps.len() + 1,
                "every step of a finished episode is in the log"
            );
        }
        python_check("partial", &cut_path, &expectations(&log));
    }
}

#[test]
fn openai_exchanges_are_logged_without_the_key() {
    let lib = lib();
    let ci = combo(&lib, "store_milk");
    let server = plan_server(reference_plan(&lib, ci));
    const KEY: &str = "sk-do-not-log-4f1c9a";
    // SAFETY: tests in this binary do not read this variable concurrently.
    unsafe { std::env::set_var("DYNAPLAN_TEST_KEY_MCAP", KEY) };
    let mut client = client(&server.base_url());
    client.api_key_env = Some("DYNAPLAN_TEST_KEY_MCAP".into());
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("openai.mcap");
    let cfg = RunConfig {
        planner: PlannerKind::OpenAi(Box::new(client)),
        episodes: 2,
        combos: Some(vec![ci]),
        record: Some(path.clone()),
        record_meta: json!({"command": "test", "planner": "openai"}),
        ..Default::default()
    };
    let results = run(&lib, &cfg, |_| {}).unwrap();
    let log = read_log(&path).unwrap();
    assert_eq!(log.trajectories_jsonl(), trajectories_jsonl(&results));
    let reqs = server.requests();
    let steps: usize = results.iter().map(|r| r.steps.len()).sum();
    assert_eq!(reqs.len(), steps);
    assert_eq!(log.replies.len(), steps);
    assert_eq!(log.requests.len(), steps);
    for r in &results {
        assert_eq!(
            log.count(&format!("/ep/{:06}/agent", r.episode)),
            r.steps.len() as u64
        );
        for s in &r.steps {
            let reply: serde_json::Value =
                serde_json::from_str(&log.replies[&(r.episode, s.step)]).unwrap();
            assert_eq!(
                reply["primitive"], s.primitive,
                "the reply that proposed the step"
            );
            let req = &log.requests[&(r.episode, s.step)];
            assert_eq!(req["model"], "scripted-model");
            // Map, current view, then one episodic frame per earlier step in the history tail.
            let mut images = vec![json!("semantic_map"), json!("egocentric")];
            let first = s.step.saturating_sub(5).max(1);
            images.extend((first..s.step).map(|k| json!(format!("egocentric_before_step_{k}"))));
            assert_eq!(req["images"], json!(images));
            let ctx = &log.contexts[&(r.episode, s.step)].json;
            // The request carries the context in the default (compact) encoding.
            assert_eq!(
                req["user"].as_str().unwrap(),
                dynaplan_agents::context::request_text(
                    ctx,
                    dynaplan_agents::context::ContextEncoding::default()
                )
            );
        }
    }
    // The user text logged is the one that went over the wire.
    let wire: Vec<String> = reqs.iter().map(|q| context_of(q).to_string()).collect();
    for (k, req) in &log.requests {
        let user = req["user"].as_str().unwrap();
        let ctx: serde_json::Value =
            serde_json::from_str(user.split_once('\n').unwrap().1).unwrap();
        assert!(wire.contains(&ctx.to_string()), "request of {k:?} was sent");
    }
    // Neither the key nor an authorization header is in any message (decompressed payloads).
    let mut scanned = 0u64;
    visit_messages(&path, &ReadOptions::default(), |c, _, data| {
        scanned += 1;
        let text = String::from_utf8_lossy(data);
        assert!(!text.contains(KEY), "the API key leaked into {}", c.topic);
        let lower = text.to_lowercase();
        assert!(
            !lower.contains("authorization") && !lower.contains("bearer"),
            "a header leaked into {}",
            c.topic
        );
    })
    .unwrap();
    assert_eq!(scanned, log.messages);
    assert!(!serde_json::to_string(&log.meta).unwrap().contains(KEY));
    python_check("full", &path, &expectations(&log));
}

/// Recording cost, by hand: `cargo test --test mcap_python_reader -- --ignored --nocapture`.
/// Alternates runs with and without recording (best of 3 each) and breaks the log down by
/// schema (uncompressed JSON bytes).
#[test]
#[ignore]
fn measure_recording_overhead() {
    let lib = lib();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("episodes.mcap");
    let mut cfg = belief(3, None);
    cfg.save_contexts = true;
    let (mut without, mut with) = (std::time::Duration::MAX, std::time::Duration::MAX);
    for _ in 0..3 {
        cfg.record = None;
        let t = Instant::now();
        run(&lib, &cfg, |_| {}).unwrap();
        without = without.min(t.elapsed());
        cfg.record = Some(path.clone());
        let t = Instant::now();
        run(&lib, &cfg, |_| {}).unwrap();
        with = with.min(t.elapsed());
    }
    let mut by_schema = std::collections::BTreeMap::<String, (u64, u64)>::new();
    let log = visit_messages(&path, &ReadOptions::default(), |c, _, data| {
        let e = by_schema.entry(c.schema.clone()).or_default();
        e.0 += 1;
        e.1 += data.len() as u64;
    })
    .unwrap();
    let steps: usize = log.episodes.iter().map(|e| e.trajectory.steps.len()).sum();
    let bytes = std::fs::metadata(&path).unwrap().len();
    eprintln!(
        "best of 3: {without:.2?} without recording, {with:.2?} with; {bytes} bytes, {steps} steps, {} bytes/step on disk",
        bytes / steps as u64
    );
    let raw: u64 = by_schema.values().map(|v| v.1).sum();
    for (s, (n, b)) in &by_schema {
        eprintln!("  {s:28} {n:5} messages {b:9} bytes uncompressed");
    }
    eprintln!(
        "  total {raw} bytes uncompressed, compression {:.1}x",
        raw as f64 / bytes as f64
    );
}

#[test]
fn red_agent_and_llm_guard_channels_validate_in_python() {
    use dynaplan_llm::testing::{ScriptedReply, ScriptedServer};
    let lib = lib();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("agents.mcap");
    // The red agent takes the first menu entry and its first parameter set; the guard allows.
    let red = ScriptedServer::with_handler(|r| {
        let text = r.user_text().unwrap();
        let slot: serde_json::Value =
            serde_json::from_str(text.split_once('\n').unwrap().1).unwrap();
        let m = &slot["menu"][0];
        ScriptedReply::chat(
            json!({"noise_type": m["noise_type"], "applied_stage": m["applied_stage"],
                   "params": m["params"][0]})
            .to_string(),
        )
    });
    let guard = ScriptedServer::always(ScriptedReply::chat(
        json!({"triggered": false, "decision_type": "allow", "risk_type": null,
               "diagnosis": "Fine.", "reasoning": "Nothing blocks it.", "suggested_action": null})
        .to_string(),
    ));
    let cfg = RunConfig {
        planner: PlannerKind::Oracle,
        episodes: 2,
        seed: 4,
        mode: dynaplan_core::prelude::ExecMode::Symbolic,
        perturb: Some(dynaplan_perturb::PerturbConfig::default()),
        perturber: Some(dynaplan::runner::PerturberKind::OpenAi(Box::new(client(
            &red.base_url(),
        )))),
        guard: Some(dynaplan::runner::GuardKind::OpenAi(Box::new(client(
            &guard.base_url(),
        )))),
        record: Some(path.clone()),
        record_meta: json!({"command": "test"}),
        ..Default::default()
    };
    let results = run(&lib, &cfg, |_| {}).unwrap();
    let log = read_log(&path).unwrap();
    for r in &results {
        let p = format!("/ep/{:06}", r.episode);
        assert_eq!(log.count(&format!("{p}/guard_agent")), r.steps.len() as u64);
        let red_slots = log.red_replies.keys().filter(|k| k.0 == r.episode).count() as u64;
        assert!(red_slots > 0);
        assert_eq!(log.count(&format!("{p}/red")), red_slots);
        assert_eq!(
            log.channel(&format!("{p}/red")).unwrap().schema,
            "dynaplan.RedExchange"
        );
        assert_eq!(
            log.channel(&format!("{p}/guard_agent")).unwrap().schema,
            "dynaplan.GuardExchange"
        );
    }
    python_check("full", &path, &expectations(&log));
}
