//! In physical mode too a carried container keeps its contents: physics leaves the held pan
//! and the salmon in it alone while the hand carries them (before, the salmon's body stayed in
//! the world and fell out of the disabled pan), and after the pan is put down on the counter
//! the settled salmon is still in it. The plan comes from a scripted chat server on 127.0.0.1.

mod support;
use dynaplan::runner::{PlannerKind, RunConfig, run};
use dynaplan_agents::context::{MemoryConfig, Observability};
use dynaplan_core::prelude::*;
use support::*;

#[test]
fn a_carried_pan_keeps_the_salmon_under_physics() {
    let lib = lib();
    let plan: Vec<String> = [
        "NAVIGATE_TO(salmon.n.03_1)",
        "GRASP(salmon.n.03_1)",
        "NAVIGATE_TO(frying_pan.n.01_1)",
        "PLACE_ON_TOP(salmon.n.03_1, frying_pan.n.01_1)",
        "GRASP(frying_pan.n.01_1)",
        "NAVIGATE_TO(countertop.n.01_1)",
        "PLACE_ON_TOP(frying_pan.n.01_1, countertop.n.01_1)",
        "DONE()",
    ]
    .map(String::from)
    .to_vec();
    let server = plan_server(plan.clone());
    let cfg = RunConfig {
        planner: PlannerKind::OpenAi(Box::new(client(&server.base_url()))),
        episodes: 1,
        combos: Some(vec![combo(&lib, "fry_salmon")]),
        mode: ExecMode::Physical,
        save_contexts: true,
        memory: MemoryConfig {
            observability: Observability::Full,
            images: false,
            ..Default::default()
        },
        ..Default::default()
    };
    let r = run(&lib, &cfg, |_| {}).unwrap().remove(0);
    let done: Vec<&str> = r.traj.steps.iter().map(|s| s.action.as_str()).collect();
    // DONE is refused (the salmon is not cooked) and repeated until the step limit.
    assert_eq!(
        done[..8],
        plan.iter().map(String::as_str).collect::<Vec<_>>()
    );
    assert!(
        r.traj.steps[..7]
            .iter()
            .all(|s| s.status == Status::Success),
        "{:?}",
        r.traj.steps
    );
    // The last context (the refused DONEs change nothing): the state the pan was put down in.
    let relations = || -> Vec<[String; 3]> {
        let c = r.contexts.last().unwrap();
        serde_json::from_value(c.json["scene_graph"]["relations"].clone()).unwrap()
    };
    let holds = |rels: &[[String; 3]], a: &str, rel: &[&str], b: &str| {
        rels.iter()
            .any(|r| r[0] == a && rel.contains(&r[1].as_str()) && r[2] == b)
    };
    // After step 7 (the pan put down) and its settling, the salmon is in the pan on the counter.
    let after = relations();
    assert!(
        holds(
            &after,
            "salmon.n.03_1",
            &["ontop", "inside"],
            "frying_pan.n.01_1"
        ),
        "{after:?}"
    );
    assert!(
        holds(&after, "frying_pan.n.01_1", &["ontop"], "countertop.n.01_1"),
        "{after:?} {:?}",
        r.traj.steps[6]
    );
}
