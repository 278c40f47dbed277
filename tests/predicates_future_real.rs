//! `future` / `real`: objects and substances that come into being. A `future` object is not in
//! the world when the episode starts; a substance is real once something holds, is covered
//! with or soaked in it. Heating a vessel turns its `water.n.06` into `cooked__water.n.01`
//! (and `<x>` into `melted__<x>`) when the task names both, which is how BEHAVIOR's
//! `boil_water` reaches `(real ?cooked__water.n.01_1)`.

mod synth_support;
use dynaplan_core::prelude::*;
use synth_support::*;

const BOIL: &str = r#"
(define (problem boil_fixture-0)
    (:domain omnigibson)
    (:objects
        stove.n.01_1 - stove.n.01
        kettle.n.01_1 - kettle.n.01
        cabinet.n.01_1 - cabinet.n.01
        sink.n.01_1 - sink.n.01
        water.n.06_1 - water.n.06
        cooked__water.n.01_1 - cooked__water.n.01
        apple.n.01_1 - apple.n.01
        floor.n.01_1 - floor.n.01
        agent.n.01_1 - agent.n.01
    )
    (:init
        (inside kettle.n.01_1 cabinet.n.01_1)
        (filled kettle.n.01_1 water.n.06_1)
        (insource sink.n.01_1 water.n.06_1)
        (ontop apple.n.01_1 cabinet.n.01_1)
        (inroom stove.n.01_1 kitchen)
        (inroom cabinet.n.01_1 kitchen)
        (inroom sink.n.01_1 kitchen)
        (inroom floor.n.01_1 kitchen)
        (ontop agent.n.01_1 floor.n.01_1)
        (future cooked__water.n.01_1)
    )
    (:goal (and (real ?cooked__water.n.01_1) (filled ?kettle.n.01_1 ?cooked__water.n.01_1)))
)
"#;

#[test]
fn a_future_substance_is_not_real_until_heat_makes_it() {
    let (es, mut st) = grounded(BOIL, 0);
    let reg = builtin_registry();
    assert!(holds(&es, &st, "future", &["cooked__water.n.01_1"]));
    assert!(!holds(&es, &st, "real", &["cooked__water.n.01_1"]));
    assert!(holds(&es, &st, "real", &["water.n.06_1"]));
    assert!(holds(&es, &st, "real", &["kettle.n.01_1"]));
    assert_eq!(es.transitions.cook.len(), 1);
    for step in [
        "NAVIGATE_TO(cabinet.n.01_1)",
        "OPEN(cabinet.n.01_1)",
        "GRASP(kettle.n.01_1)",
        "NAVIGATE_TO(stove.n.01_1)",
        "PLACE_ON_TOP(kettle.n.01_1, stove.n.01_1)",
        "TOGGLE_ON(stove.n.01_1)",
    ] {
        let o = run(&reg, &es, &mut st, step);
        assert!(o.is_ok(), "{step}: {}", o.message);
    }
    // Lukewarm water stays water.
    assert!(!holds(&es, &st, "real", &["cooked__water.n.01_1"]));
    let mut waits = 0;
    while !holds(&es, &st, "real", &["cooked__water.n.01_1"]) {
        assert!(run(&reg, &es, &mut st, "WAIT()").is_ok());
        waits += 1;
        assert!(waits < 20, "the water never boiled");
    }
    assert!(holds(
        &es,
        &st,
        "filled",
        &["kettle.n.01_1", "cooked__water.n.01_1"]
    ));
    assert!(holds(
        &es,
        &st,
        "contains",
        &["kettle.n.01_1", "cooked__water.n.01_1"]
    ));
    // The water turned into cooked water: it is no longer in the kettle.
    assert!(!holds(
        &es,
        &st,
        "filled",
        &["kettle.n.01_1", "water.n.06_1"]
    ));
    assert!(holds(&es, &st, "real", &["cooked__water.n.01_1"]));
    assert!(!holds(&es, &st, "future", &["cooked__water.n.01_1"]));
    assert!(es.task.compiled.goal_holds(&SimFacts { st: &st, es: &es }));
}

#[test]
fn without_heat_the_water_stays_water() {
    let (es, mut st) = grounded(BOIL, 1);
    let reg = builtin_registry();
    for _ in 0..10 {
        assert!(run(&reg, &es, &mut st, "WAIT()").is_ok());
    }
    assert!(!holds(&es, &st, "real", &["cooked__water.n.01_1"]));
    assert!(holds(
        &es,
        &st,
        "filled",
        &["kettle.n.01_1", "water.n.06_1"]
    ));
}

#[test]
fn the_oracle_boils_water_in_a_synthesized_kitchen() {
    let (es, st) = grounded(BOIL, 2);
    let reg = builtin_registry();
    let plan = oracle_plan(&reg, &es, &st, 16, 50_000).expect("a plan");
    let text: Vec<String> = plan.iter().map(|a| a.to_string()).collect();
    assert!(
        text.iter().any(|a| a.starts_with("TOGGLE_ON(stove")),
        "{text:?}"
    );
    assert_replays_to_done(&reg, &es, &st, &plan);
}

#[test]
fn a_future_object_is_parked_out_of_the_world() {
    let text = r#"
(define (problem future_obj-0)
    (:domain omnigibson)
    (:objects
        countertop.n.01_1 - countertop.n.01
        apple.n.01_1 - apple.n.01
        half__apple.n.01_1 - half__apple.n.01
        floor.n.01_1 - floor.n.01
        agent.n.01_1 - agent.n.01
    )
    (:init
        (ontop apple.n.01_1 countertop.n.01_1)
        (inroom countertop.n.01_1 kitchen)
        (inroom floor.n.01_1 kitchen)
        (ontop agent.n.01_1 floor.n.01_1)
        (future half__apple.n.01_1)
    )
    (:goal (and (real ?half__apple.n.01_1)))
)"#;
    let (es, st) = grounded(text, 0);
    assert!(holds(&es, &st, "future", &["half__apple.n.01_1"]));
    assert!(!holds(&es, &st, "real", &["half__apple.n.01_1"]));
    assert!(holds(&es, &st, "real", &["apple.n.01_1"]));
    let h = es.by_name["half__apple.n.01_1"];
    assert!(st.st(h).has(flags::FUTURE));
    assert!(
        st.aabb(&es, h).max.z < 0.0,
        "a future object is below the floor"
    );
    assert!(!holds(
        &es,
        &st,
        "ontop",
        &["half__apple.n.01_1", "countertop.n.01_1"]
    ));
}
