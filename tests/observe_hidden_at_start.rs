//! In `observed` mode the step-0 scene graph leaves out an object that starts inside a closed
//! container (the chicken in the fridge of `cook_chicken`); it appears, with the step it was
//! seen at, once the fridge is open and the robot stands at it. `full` lists it from the start.

mod support;
use dynaplan::runner::{PlannerKind, RunConfig, prepare_episode, run};
use dynaplan_agents::context::{MemoryConfig, Observability, SavedContext};
use dynaplan_core::prelude::*;
use serde_json::Value;
use std::sync::Arc;
use support::*;

/// Recorded replies following the task's reference plan, step by step.
fn plan_replies(plan: &[String]) -> Arc<dynaplan_agents::replay::Replies> {
    Arc::new(
        plan.iter()
            .enumerate()
            .map(|(i, a)| {
                let a = Action::parse(a).unwrap();
                let reply = serde_json::json!({
                    "primitive": a.primitive, "args": a.args,
                    "confidence": 0.9, "rationale": "reference plan",
                });
                ((0, i as u32 + 1), reply.to_string())
            })
            .collect(),
    )
}

fn contexts(ci: usize, observability: Observability) -> Vec<SavedContext> {
    let lib = lib();
    let cfg = RunConfig {
        planner: PlannerKind::Replay {
            model: "reference".into(),
            replies: plan_replies(&reference_plan(&lib, ci)),
        },
        combos: Some(vec![ci]),
        mode: ExecMode::Symbolic,
        memory: MemoryConfig {
            observability,
            ..Default::default()
        },
        save_contexts: true,
        ..Default::default()
    };
    run(&lib, &cfg, |_| {}).unwrap().remove(0).contexts
}

fn entry<'a>(ctx: &'a SavedContext, name: &str) -> Option<&'a Value> {
    ctx.json["scene_graph"]["objects"]
        .as_array()
        .unwrap()
        .iter()
        .find(|o| o["name"] == name)
}

#[test]
fn object_in_a_closed_fridge_is_absent_until_the_fridge_is_opened() {
    let lib = lib();
    let ci = combo(&lib, "cook_chicken");
    let (chicken, fridge) = ("chicken.n.01_1", "electric_refrigerator.n.01_1");
    // The grounded start really has the chicken shut in the fridge.
    let s = prepare_episode(&lib, &[ci], 0, 0).unwrap();
    let (c, f) = (s.data.by_name[chicken], s.data.by_name[fridge]);
    assert!(s.init.inside(&s.data, c, f));
    assert!(!s.init.st(f).has(flags::OPEN));

    let full = contexts(ci, Observability::Full);
    assert!(entry(&full[0], chicken).is_some(), "full: listed at step 0");
    assert!(
        entry(&full[0], chicken)
            .unwrap()
            .get("last_seen_step")
            .is_none()
    );

    let obs = contexts(ci, Observability::Observed);
    let first = &obs[0];
    assert_eq!(first.step, 1);
    assert!(
        entry(first, chicken).is_none(),
        "observed: hidden at step 0"
    );
    assert!(
        !first.json["scene_graph"]["relations"]
            .as_array()
            .unwrap()
            .iter()
            .any(|t| t[0] == chicken || t[2] == chicken),
        "no relation gives it away"
    );
    assert!(
        !first.json["nearby_task_objects"]
            .as_array()
            .unwrap()
            .iter()
            .any(|n| n == chicken)
    );
    // The fridge is on the prior map from the start.
    let fe = entry(first, fridge).expect("fixtures are on the prior map");
    assert!(fe.get("last_seen_step").is_some());
    // After NAVIGATE_TO and OPEN (steps 1-2), the context of step 3 shows it inside the fridge,
    // seen at step 2.
    assert_eq!(obs[2].step, 3);
    let ce = entry(&obs[2], chicken).expect("seen through the open door");
    assert_eq!(ce["last_seen_step"], 2);
    assert!(
        obs[2].json["scene_graph"]["relations"]
            .as_array()
            .unwrap()
            .iter()
            .any(|t| t[0] == chicken && t[1] == "inside" && t[2] == fridge)
    );
    assert_eq!(entry(&obs[2], fridge).unwrap()["states"]["open"], true);
}
