//! Every SFT line written by `synthesize` loads, and each target parses back into a valid
//! primitive call on the objects of that step's context; images named by a sample exist.

use dynaplan::jobs;
use dynaplan::runner::{GuardKind, PlannerKind, RunConfig};
use dynaplan_core::prelude::*;
use serde_json::Value;
use std::collections::BTreeSet;

mod support;

/// Argument counts of the 21 built-in primitives (SPEC §3).
fn arity(p: &str) -> Option<usize> {
    Some(match p {
        "RELEASE" | "WAIT" | "DONE" => 0,
        "GRASP" | "NAVIGATE_TO" | "OPEN" | "CLOSE" | "TOGGLE_ON" | "TOGGLE_OFF"
        | "WAIT_FOR_COOKED" | "WAIT_FOR_WASHED" | "WAIT_FOR_FROZEN" | "CUT" => 1,
        "PLACE_ON_TOP" | "PLACE_INSIDE" | "WIPE" | "SOAK_UNDER" | "SOAK_INSIDE" | "FILL_WITH"
        | "POUR_INTO" | "SPREAD" => 2,
        _ => return None,
    })
}

fn check_target(target: &str, ctx: &Value, where_: &str) {
    let t: Value = serde_json::from_str(target).unwrap_or_else(|e| panic!("{where_}: {e}"));
    let prim = t["primitive"].as_str().expect("primitive");
    let args: Vec<&str> = t["args"]
        .as_array()
        .expect("args")
        .iter()
        .map(|a| a.as_str().expect("string arg"))
        .collect();
    assert_eq!(
        arity(prim),
        Some(args.len()),
        "{where_}: {prim} with {} args",
        args.len()
    );
    let objects: BTreeSet<&str> = ctx["object_list"]
        .as_array()
        .expect("object_list")
        .iter()
        .map(|o| o.as_str().unwrap())
        .collect();
    for a in &args {
        assert!(objects.contains(a), "{where_}: `{a}` not in object_list");
    }
    assert!(
        t["rationale"].as_str().is_some_and(|r| !r.is_empty()),
        "{where_}: rationale"
    );
    assert!(t["confidence"].as_f64().is_some(), "{where_}: confidence");
    // And the engine's own parser reads it back.
    let text = format!("{prim}({})", args.join(", "));
    assert!(Action::parse(&text).is_some(), "{where_}: {text}");
}

fn context_from_user(text: &str) -> Value {
    let json = text
        .trim_end_matches("<image>")
        .split_once('\n')
        .expect("header")
        .1;
    serde_json::from_str(json).expect("context json")
}

#[test]
fn every_sft_target_parses_into_a_valid_primitive_for_its_step() {
    let lib = support::lib();
    let dir = tempfile::tempdir().unwrap();
    let base = RunConfig {
        planner: PlannerKind::Belief { noise: 0.3 },
        episodes: 10,
        seed: 3,
        mode: ExecMode::Symbolic,
        perturb: Some(dynaplan_perturb::PerturbConfig::default()),
        ..Default::default()
    };
    let cfg = jobs::synthesis_config(base, 2, GuardKind::Builtin);
    let (results, summary) = jobs::synthesize(&lib, &cfg, dir.path(), |_| {}).unwrap();
    let sft = dir.path().join("sft");
    let messages = std::fs::read_to_string(sft.join("messages.jsonl")).unwrap();
    let sharegpt = std::fs::read_to_string(sft.join("sharegpt.jsonl")).unwrap();
    // One sample per supervised step: detours the guard marked stay out of the SFT set.
    let kept_steps: usize = results
        .iter()
        .filter(|r| r.success)
        .map(|r| {
            r.steps
                .iter()
                .filter(|s| dynaplan::sft::is_target(s))
                .count()
        })
        .sum();
    assert!(kept_steps > 0);
    assert_eq!(messages.lines().count(), kept_steps);
    assert_eq!(sharegpt.lines().count(), kept_steps);
    assert_eq!(summary["sft_samples"], kept_steps);
    for (i, l) in messages.lines().enumerate() {
        let v: Value = serde_json::from_str(l).unwrap();
        let m = v["messages"].as_array().unwrap();
        assert_eq!(m[0]["role"], "system");
        assert_eq!(m[1]["role"], "user");
        assert_eq!(m[2]["role"], "assistant");
        let parts = m[1]["content"].as_array().unwrap();
        let ctx = context_from_user(parts[0]["text"].as_str().unwrap());
        for p in &parts[1..] {
            let url = p["image_url"]["url"].as_str().unwrap();
            let path = url.strip_prefix("file://").expect("a file:// URL");
            assert!(std::path::Path::new(path).is_file(), "missing image {url}");
        }
        assert_eq!(m[0]["content"][0]["type"], "text");
        check_target(
            m[2]["content"][0]["text"].as_str().unwrap(),
            &ctx,
            &format!("messages:{}", i + 1),
        );
    }
    for (i, l) in sharegpt.lines().enumerate() {
        let v: Value = serde_json::from_str(l).unwrap();
        let c = v["conversations"].as_array().unwrap();
        assert_eq!(c[1]["from"], "human");
        let human = c[1]["value"].as_str().unwrap();
        let images = v["images"].as_array().unwrap();
        assert_eq!(human.matches("<image>").count(), images.len());
        for im in images {
            assert!(sft.join(im.as_str().unwrap()).is_file());
        }
        check_target(
            c[2]["value"].as_str().unwrap(),
            &context_from_user(human),
            &format!("sharegpt:{}", i + 1),
        );
    }
    let info: Value =
        serde_json::from_str(&std::fs::read_to_string(sft.join("dataset_info.json")).unwrap())
            .unwrap();
    assert_eq!(info["dynaplan_stage2"]["file_name"], "sharegpt.jsonl");
    assert_eq!(info["dynaplan_stage2"]["formatting"], "sharegpt");
}
