//! `attached`: an attachable object hung on or mounted in an attachable partner (a poster on a
//! wall nail, a hanger in a wardrobe) rests on or inside it; placing it there attaches it,
//! picking it up detaches it, and an object that is not attachable is only on top.

mod synth_support;
use dynaplan_core::prelude::*;
use synth_support::*;

const HANG: &str = r#"
(define (problem hang-0)
    (:domain omnigibson)
    (:objects
        poster.n.01_1 - poster.n.01
        hanger.n.02_1 - hanger.n.02
        apple.n.01_1 - apple.n.01
        wall_nail.n.01_1 - wall_nail.n.01
        wardrobe.n.01_1 - wardrobe.n.01
        table.n.02_1 - table.n.02
        floor.n.01_1 - floor.n.01
        agent.n.01_1 - agent.n.01
    )
    (:init
        (ontop poster.n.01_1 table.n.02_1)
        (ontop apple.n.01_1 table.n.02_1)
        (attached hanger.n.02_1 wardrobe.n.01_1)
        (inroom wall_nail.n.01_1 living_room)
        (inroom wardrobe.n.01_1 living_room)
        (inroom table.n.02_1 living_room)
        (inroom floor.n.01_1 living_room)
        (ontop agent.n.01_1 floor.n.01_1)
    )
    (:goal (and (attached ?poster.n.01_1 ?wall_nail.n.01_1)))
)
"#;

#[test]
fn init_attachment_holds_after_grounding() {
    let (es, st) = grounded(HANG, 0);
    assert!(holds(
        &es,
        &st,
        "attached",
        &["hanger.n.02_1", "wardrobe.n.01_1"]
    ));
    assert!(!holds(
        &es,
        &st,
        "attached",
        &["poster.n.01_1", "wall_nail.n.01_1"]
    ));
}

#[test]
fn placing_attaches_and_grasping_detaches() {
    let (es, mut st) = grounded(HANG, 1);
    let reg = builtin_registry();
    ok(&reg, &es, &mut st, "NAVIGATE_TO(poster.n.01_1)");
    ok(&reg, &es, &mut st, "GRASP(poster.n.01_1)");
    ok(&reg, &es, &mut st, "NAVIGATE_TO(wall_nail.n.01_1)");
    ok(
        &reg,
        &es,
        &mut st,
        "PLACE_ON_TOP(poster.n.01_1, wall_nail.n.01_1)",
    );
    assert!(holds(
        &es,
        &st,
        "attached",
        &["poster.n.01_1", "wall_nail.n.01_1"]
    ));
    assert!(es.task.compiled.goal_holds(&SimFacts { st: &st, es: &es }));
    ok(&reg, &es, &mut st, "GRASP(poster.n.01_1)");
    assert!(!holds(
        &es,
        &st,
        "attached",
        &["poster.n.01_1", "wall_nail.n.01_1"]
    ));
}

#[test]
fn an_object_that_is_not_attachable_only_rests_on_the_nail() {
    let (es, mut st) = grounded(HANG, 2);
    let reg = builtin_registry();
    ok(&reg, &es, &mut st, "NAVIGATE_TO(apple.n.01_1)");
    ok(&reg, &es, &mut st, "GRASP(apple.n.01_1)");
    ok(&reg, &es, &mut st, "NAVIGATE_TO(wall_nail.n.01_1)");
    ok(
        &reg,
        &es,
        &mut st,
        "PLACE_ON_TOP(apple.n.01_1, wall_nail.n.01_1)",
    );
    assert!(holds(
        &es,
        &st,
        "ontop",
        &["apple.n.01_1", "wall_nail.n.01_1"]
    ));
    assert!(!holds(
        &es,
        &st,
        "attached",
        &["apple.n.01_1", "wall_nail.n.01_1"]
    ));
}

#[test]
fn the_oracle_hangs_the_poster() {
    let (es, st) = grounded(HANG, 3);
    let reg = builtin_registry();
    let plan = oracle_plan(&reg, &es, &st, 12, 20_000).expect("a plan");
    let text: Vec<String> = plan.iter().map(|a| a.to_string()).collect();
    assert!(
        text.contains(&"PLACE_ON_TOP(poster.n.01_1, wall_nail.n.01_1)".to_string()),
        "{text:?}"
    );
}
