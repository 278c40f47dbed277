//! The `belief` planner searches for a goal object it has not seen: with the object missing
//! from the scene graph (as an observed-only graph leaves out what is shut in a closed
//! container) it opens closed containers it has not looked into, finds it and carries on;
//! without any scene graph it still explores instead of replaying a plan it cannot know.

#[path = "support/belief_drive.rs"]
mod drive;
#[path = "support/engine.rs"]
mod engine;

use drive::{Drive, hide};
use dynaplan_agents::context::MemoryConfig;
use dynaplan_core::prelude::*;
use engine::*;

fn cook_chicken() -> Drive {
    let lib = lib();
    let s = episode(&lib, "cook_chicken", 11);
    Drive::new(primitives(), s.data, s.init)
}

#[test]
fn unseen_goal_object_is_searched_for_in_closed_containers() {
    let mut d = cook_chicken();
    d.hide_enclosed = true;
    let chicken = d.id("chicken.n.01_1");
    let fridge = d.id("electric_refrigerator.n.01_1");
    assert!(d.st.enclosed_by_closed(&d.es, chicken) == Some(fridge));
    let ctx = d.context();
    assert!(
        !ctx["scene_graph"].to_string().contains("chicken.n.01_1"),
        "the test context does not show the chicken"
    );
    // The first decision is a search step that names what it looks for.
    let p = d.propose(&ctx);
    let a = p.action.clone().unwrap();
    assert!(
        matches!(a.primitive.as_str(), "OPEN" | "NAVIGATE_TO"),
        "a search step, got {a}"
    );
    let target = d.id(&a.args[0]);
    assert!(d.es.objs[target as usize].abilities.openable, "{a}");
    assert!(p.rationale.contains("chicken.n.01_1"), "{}", p.rationale);
    assert!(p.rationale.contains("not seen"), "{}", p.rationale);
    d.execute(&p, None);
    // It keeps searching until it opens the fridge, sees the chicken and grasps it.
    let grasp = d
        .until(12, |a| {
            a.primitive == "GRASP" && a.args[0] == "chicken.n.01_1"
        })
        .unwrap_or_else(|| {
            panic!(
                "finds and grasps the chicken: {:#?}",
                d.log
                    .iter()
                    .map(|s| format!(
                        "{} -> {:?} {}: {}",
                        s.action, s.status, s.message, s.rationale
                    ))
                    .collect::<Vec<_>>()
            )
        });
    assert!(d.st.st(fridge).has(flags::OPEN), "it opened the fridge");
    let told = d
        .log
        .iter()
        .map(|s| s.rationale.as_str())
        .chain([grasp.rationale.as_str()])
        .any(|r| r.contains("I see chicken.n.01_1 inside electric_refrigerator.n.01_1"));
    assert!(
        told,
        "it tells when it sees the chicken: {}",
        grasp.rationale
    );
    assert!(
        !grasp.rationale.contains("step(s) left"),
        "{}",
        grasp.rationale
    );
}

#[test]
fn containers_it_opened_only_to_look_are_closed_when_safety_needs_it() {
    // store_milk: the goal wants the fridge closed at the end; hide the milk entirely (it is
    // never listed), so the planner opens the fridge to look, does not find it there, and
    // closes it again before going on.
    let lib = lib();
    let s = episode(&lib, "store_milk", 3);
    let mut d = Drive::new(primitives(), s.data, s.init);
    let fridge = d.id("electric_refrigerator.n.01_1");
    let mut opened = false;
    let mut closed_after = false;
    for _ in 0..10 {
        let mut ctx = d.context();
        hide(&mut ctx, "bottle__of__milk.n.01_1");
        let p = d.propose(&ctx);
        let a = p.action.clone().unwrap();
        if a.primitive == "OPEN" && a.args[0] == "electric_refrigerator.n.01_1" {
            opened = true;
        }
        if opened && a.primitive == "CLOSE" && a.args[0] == "electric_refrigerator.n.01_1" {
            assert!(p.rationale.contains("not inside"), "{}", p.rationale);
            closed_after = true;
            break;
        }
        d.execute(&p, None);
    }
    assert!(
        opened,
        "it looked into the fridge: {:?}",
        d.log.iter().map(|s| &s.action).collect::<Vec<_>>()
    );
    assert!(
        closed_after,
        "and closed it again: {:?}",
        d.log.iter().map(|s| &s.action).collect::<Vec<_>>()
    );
    let _ = fridge;
}

#[test]
fn without_a_scene_graph_it_explores_rather_than_knowing() {
    let mut d = cook_chicken();
    d.cfg = MemoryConfig {
        scene_graph: false,
        semantic_map: false,
        images: false,
        ..Default::default()
    };
    let ctx = d.context();
    assert!(ctx["scene_graph"].is_null());
    let p = d.propose(&ctx);
    let a = p.action.clone().unwrap();
    assert!(
        matches!(a.primitive.as_str(), "OPEN" | "NAVIGATE_TO" | "WAIT"),
        "{a}: {}",
        p.rationale
    );
    assert!(
        p.rationale.contains("chicken.n.01_1") || p.rationale.contains("frying_pan.n.01_1"),
        "it names what it has not located: {}",
        p.rationale
    );
}
