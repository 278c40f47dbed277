//! Particle appliers (BEHAVIOR's `particleApplier`: atomizers spray, shakers sprinkle) are
//! sources of their substance for `insource`, and SPREAD applies it from one held in the hand
//! and switched on: onto a surface (`covered`), into a vessel (`contains`). A remover's
//! default conditions (`default_visual_conditions`, ...) apply to substances its list does
//! not name: a hand towel wipes lint off.

mod synth_support;
use dynaplan_core::prelude::*;
use synth_support::*;

const SPRAY: &str = r#"
(define (problem spray-0)
    (:domain omnigibson)
    (:objects
        water__atomizer.n.01_1 - water__atomizer.n.01
        salt__shaker.n.01_1 - salt__shaker.n.01
        saucepan.n.01_1 - saucepan.n.01
        apple.n.01_1 - apple.n.01
        hand_towel.n.01_1 - hand_towel.n.01
        water.n.06_1 - water.n.06
        salt.n.02_1 - salt.n.02
        lint.n.01_1 - lint.n.01
        countertop.n.01_1 - countertop.n.01
        table.n.02_1 - table.n.02
        floor.n.01_1 - floor.n.01
        agent.n.01_1 - agent.n.01
    )
    (:init
        (ontop water__atomizer.n.01_1 countertop.n.01_1)
        (insource water__atomizer.n.01_1 water.n.06_1)
        (ontop salt__shaker.n.01_1 countertop.n.01_1)
        (insource salt__shaker.n.01_1 salt.n.02_1)
        (ontop saucepan.n.01_1 countertop.n.01_1)
        (ontop apple.n.01_1 countertop.n.01_1)
        (ontop hand_towel.n.01_1 countertop.n.01_1)
        (covered table.n.02_1 lint.n.01_1)
        (inroom countertop.n.01_1 kitchen)
        (inroom table.n.02_1 kitchen)
        (inroom floor.n.01_1 kitchen)
        (ontop agent.n.01_1 floor.n.01_1)
    )
    (:goal (and (covered ?apple.n.01_1 ?water.n.06_1) (contains ?saucepan.n.01_1 ?salt.n.02_1)
                (not (covered ?table.n.02_1 ?lint.n.01_1))))
)
"#;

fn with_sub(es: &EpisodeStatic, st: &SimState, pred: &str, o: &str, s: &str) -> bool {
    holds(es, st, pred, &[o, s])
}

#[test]
fn an_applier_is_the_source_of_its_substance() {
    let (es, st) = grounded(SPRAY, 0);
    assert!(with_sub(
        &es,
        &st,
        "insource",
        "water__atomizer.n.01_1",
        "water.n.06_1"
    ));
    assert!(with_sub(
        &es,
        &st,
        "insource",
        "salt__shaker.n.01_1",
        "salt.n.02_1"
    ));
    assert!(!with_sub(
        &es,
        &st,
        "insource",
        "salt__shaker.n.01_1",
        "water.n.06_1"
    ));
}

#[test]
fn spraying_needs_the_applier_in_the_hand_and_switched_on() {
    let (es, mut st) = grounded(SPRAY, 1);
    let reg = builtin_registry();
    ok(&reg, &es, &mut st, "NAVIGATE_TO(water__atomizer.n.01_1)");
    // Not in the hand: nothing applies water.
    let o = run(&reg, &es, &mut st, "SPREAD(water.n.06_1, apple.n.01_1)");
    assert_eq!(o.reason, Some(Reason::Precondition), "{}", o.message);
    ok(&reg, &es, &mut st, "GRASP(water__atomizer.n.01_1)");
    // In the hand but off.
    let o = run(&reg, &es, &mut st, "SPREAD(water.n.06_1, apple.n.01_1)");
    assert_eq!(o.reason, Some(Reason::Precondition), "{}", o.message);
    assert!(o.message.contains("turn it on"), "{}", o.message);
    assert!(!with_sub(
        &es,
        &st,
        "covered",
        "apple.n.01_1",
        "water.n.06_1"
    ));
    ok(&reg, &es, &mut st, "TOGGLE_ON(water__atomizer.n.01_1)");
    ok(&reg, &es, &mut st, "NAVIGATE_TO(apple.n.01_1)");
    ok(&reg, &es, &mut st, "SPREAD(water.n.06_1, apple.n.01_1)");
    assert!(with_sub(
        &es,
        &st,
        "covered",
        "apple.n.01_1",
        "water.n.06_1"
    ));
}

#[test]
fn a_shaker_sprinkles_into_a_vessel() {
    let (es, mut st) = grounded(SPRAY, 2);
    let reg = builtin_registry();
    ok(&reg, &es, &mut st, "NAVIGATE_TO(salt__shaker.n.01_1)");
    ok(&reg, &es, &mut st, "GRASP(salt__shaker.n.01_1)");
    ok(&reg, &es, &mut st, "TOGGLE_ON(salt__shaker.n.01_1)");
    ok(&reg, &es, &mut st, "NAVIGATE_TO(saucepan.n.01_1)");
    ok(
        &reg,
        &es,
        &mut st,
        "SPREAD(salt__shaker.n.01_1, saucepan.n.01_1)",
    );
    assert!(with_sub(
        &es,
        &st,
        "contains",
        "saucepan.n.01_1",
        "salt.n.02_1"
    ));
    assert!(!with_sub(
        &es,
        &st,
        "covered",
        "saucepan.n.01_1",
        "salt.n.02_1"
    ));
}

#[test]
fn a_remover_default_removes_what_its_list_does_not_name() {
    let (es, mut st) = grounded(SPRAY, 3);
    let reg = builtin_registry();
    // lint.n.01 is not in the hand towel's list; its default for visual substances is [].
    let towel = es.by_name["hand_towel.n.01_1"];
    assert!(
        es.objs[towel as usize]
            .abilities
            .particle_remover
            .contains_key("lint.n.01")
    );
    let kb_towel = library().kb.get("hand_towel.n.01").unwrap();
    assert!(!kb_towel.particle_remover.contains_key("lint.n.01"));
    ok(&reg, &es, &mut st, "NAVIGATE_TO(hand_towel.n.01_1)");
    ok(&reg, &es, &mut st, "GRASP(hand_towel.n.01_1)");
    ok(&reg, &es, &mut st, "NAVIGATE_TO(table.n.02_1)");
    ok(&reg, &es, &mut st, "WIPE(table.n.02_1, hand_towel.n.01_1)");
    assert!(!with_sub(
        &es,
        &st,
        "covered",
        "table.n.02_1",
        "lint.n.01_1"
    ));
}

#[test]
fn the_oracle_sprays_sprinkles_and_wipes() {
    let (es, st) = grounded(SPRAY, 4);
    let reg = builtin_registry();
    let plan = oracle_plan(&reg, &es, &st, 24, 50_000).expect("a plan");
    assert_replays_to_done(&reg, &es, &st, &plan);
}
