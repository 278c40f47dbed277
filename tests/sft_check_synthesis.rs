//! `sft check` on a real stage-2 synthesis (noisy belief planner, no guard, default
//! DynaPerturb): its numbers equal an independent count from the folder's raw JSON lines
//! (trajectories.jsonl and sft/messages.jsonl read as plain JSON here, not through the
//! checker's types): totals, failed steps per kind and origin with their retries and the
//! targets that answer them, failed, noise and printout targets, and the contradiction groups.

use dynaplan::jobs;
use dynaplan::runner::{GuardKind, PlannerKind, RunConfig};
use dynaplan::sft_check::{self, canon};
use dynaplan_core::prelude::*;
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet, HashMap};

mod support;

fn config() -> RunConfig {
    let base = RunConfig {
        planner: PlannerKind::Belief { noise: 0.3 },
        episodes: 12,
        seed: 5,
        mode: ExecMode::Symbolic,
        perturb: Some(dynaplan_perturb::PerturbConfig::default()),
        ..Default::default()
    };
    // Without a guard the noisy planner's own mistakes fail for real (the built-in guard
    // prevents most), so the folder has genuine failures next to the injected ones.
    RunConfig {
        guard: None,
        ..jobs::synthesis_config(base, 2, GuardKind::Builtin)
    }
}

fn lines(p: &std::path::Path) -> Vec<Value> {
    std::fs::read_to_string(p)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// A parsed sample: (episode, step, user text, target JSON, reasoning).
type Parsed = (u64, u64, String, Value, String);

/// [failed, retried, retry succeeded, answered, repeat targets] per (injected, kind).
type Counts = BTreeMap<(bool, String), [usize; 5]>;

#[test]
fn the_report_matches_an_independent_count() {
    let lib = support::lib();
    let dir = tempfile::tempdir().unwrap();
    jobs::synthesize(&lib, &config(), dir.path(), |_| {}).unwrap();
    let r = sft_check::check(dir.path()).unwrap();

    let trajs = lines(&dir.path().join("trajectories.jsonl"));
    let samples = lines(&dir.path().join("sft/messages.jsonl"));
    let parsed: Vec<Parsed> = samples
        .iter()
        .map(|s| {
            let id = s["id"].as_str().unwrap();
            let (e, st) = id[2..].split_once("_s").unwrap();
            let text = |i: usize| {
                s["messages"][i]["content"][0]["text"]
                    .as_str()
                    .unwrap()
                    .to_string()
            };
            let target: Value = serde_json::from_str(&text(2)).unwrap();
            let why = target["rationale"].as_str().unwrap().to_string();
            (
                e.parse().unwrap(),
                st.parse().unwrap(),
                text(1),
                target,
                why,
            )
        })
        .collect();
    let step_of = |e: u64, st: u64| -> &Value {
        let t = trajs.iter().find(|t| t["episode"] == e).unwrap();
        t["steps"]
            .as_array()
            .unwrap()
            .iter()
            .find(|x| x["step"] == st)
            .unwrap()
    };

    // Totals.
    assert_eq!(r.totals.samples, samples.len());
    assert_eq!(r.totals.episodes, trajs.len());
    let all_steps: Vec<(u64, &Value)> = trajs
        .iter()
        .flat_map(|t| {
            let e = t["episode"].as_u64().unwrap();
            t["steps"].as_array().unwrap().iter().map(move |s| (e, s))
        })
        .collect();
    assert_eq!(r.totals.steps, all_steps.len());

    // Failures.
    let mut counts = Counts::new();
    for t in &trajs {
        let e = t["episode"].as_u64().unwrap();
        let steps = t["steps"].as_array().unwrap();
        for (i, s) in steps.iter().enumerate() {
            if s["status"] != "Failure" {
                continue;
            }
            let kind = format!(
                "{}/{}",
                s["reason"].as_str().unwrap_or("NONE"),
                s["primitive"]
                    .as_str()
                    .filter(|p| !p.is_empty())
                    .unwrap_or("-")
            );
            let c = counts
                .entry((s["injected"].as_bool().unwrap(), kind))
                .or_default();
            c[0] += 1;
            // The same call: primitive and arguments (without a primitive, the action text).
            let call = |x: &Value| (x["primitive"].clone(), x["args"].clone());
            let same = |x: &Value, action: &str| {
                if s["primitive"] == "" {
                    s["action"] != "" && s["action"] == action
                } else {
                    call(x) == call(s)
                }
            };
            if let Some(n) = steps.get(i + 1)
                && same(n, n["action"].as_str().unwrap())
            {
                c[1] += 1;
                c[2] += usize::from(n["status"] != "Failure");
            }
            let st = s["step"].as_u64().unwrap();
            let next_failure = steps
                .iter()
                .filter(|x| x["step"].as_u64().unwrap() > st && x["status"] == "Failure")
                .map(|x| x["step"].as_u64().unwrap())
                .next();
            if let Some(a) = parsed
                .iter()
                .filter(|p| p.0 == e && p.1 > st)
                .min_by_key(|p| p.1)
                .filter(|p| next_failure.is_none_or(|f| f >= p.1))
            {
                c[3] += 1;
                let args: Vec<&str> = a.3["args"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_str().unwrap())
                    .collect();
                let action = format!(
                    "{}({})",
                    a.3["primitive"].as_str().unwrap(),
                    args.join(", ")
                );
                c[4] += usize::from(same(&a.3, &action));
            }
        }
    }
    let genuine: usize = counts.iter().filter(|(k, _)| !k.0).map(|(_, c)| c[0]).sum();
    let injected: usize = counts.iter().filter(|(k, _)| k.0).map(|(_, c)| c[0]).sum();
    assert!(
        genuine > 0 && injected > 0,
        "the synthesis has no genuine or no injected failure: the test would prove little"
    );
    assert_eq!(r.totals.failed_steps_genuine, genuine);
    assert_eq!(r.totals.failed_steps_injected, injected);
    for ((inj, kind), c) in &counts {
        let table = if *inj {
            &r.failures.injected
        } else {
            &r.failures.genuine
        };
        let k = &table.by_kind[kind];
        assert_eq!(
            [
                k.failed,
                k.retried,
                k.retry_succeeded,
                k.answered,
                k.repeat_targets
            ],
            *c,
            "{kind} (injected {inj})"
        );
    }
    let kinds = r.failures.genuine.by_kind.len() + r.failures.injected.by_kind.len();
    assert_eq!(kinds, counts.len());

    // Failed, noise and printout targets.
    let flagged = |f: &dyn Fn(&Parsed) -> bool| parsed.iter().filter(|p| f(p)).count();
    assert_eq!(
        r.failed_targets.count,
        flagged(&|p| step_of(p.0, p.1)["status"] == "Failure")
    );
    assert_eq!(
        r.noise_targets.count,
        flagged(&|p| step_of(p.0, p.1)["source"] == "belief:noise" || p.4.contains("at random"))
    );
    assert_eq!(
        r.printout_rationales.count,
        flagged(&|p| p.4.contains("policy head:"))
    );

    // Contradictions: groups of canonical contexts and their targets' actions.
    let mut groups: HashMap<String, BTreeSet<String>> = HashMap::new();
    let mut sizes: HashMap<String, usize> = HashMap::new();
    for p in &parsed {
        let key = canon::canonical_context(&p.2);
        let args: Vec<String> = p.3["args"]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| a.as_str().unwrap().to_string())
            .collect();
        let action = canon::canonical_action(p.3["primitive"].as_str().unwrap(), &args);
        groups.entry(key.clone()).or_default().insert(action);
        *sizes.entry(key).or_default() += 1;
    }
    assert_eq!(r.contradictions.groups, groups.len());
    let bad: usize = groups
        .iter()
        .filter(|(_, a)| a.len() > 1)
        .map(|(k, _)| sizes[k])
        .sum();
    assert_eq!(r.contradictions.samples, bad);
    assert_eq!(
        r.contradictions.rate,
        bad as f64 / samples.len().max(1) as f64
    );

    // Every listed unseen object is in its rationale and not in its context.
    for ex in &r.unseen_objects.examples {
        let p = parsed
            .iter()
            .find(|p| format!("ep{:06}_s{:03}", p.0, p.1) == ex.id)
            .unwrap();
        for o in &ex.objects {
            assert!(
                p.4.contains(o.as_str()),
                "{}: {o} not in the rationale",
                ex.id
            );
            let in_context =
                p.2.split(|c: char| !(c.is_ascii_alphanumeric() || "_.-".contains(c)))
                    .any(|t| t.trim_end_matches('.') == o);
            assert!(!in_context, "{}: {o} is in the context", ex.id);
        }
    }
}
