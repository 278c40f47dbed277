//! Substances a task passes through without declaring them (BEHAVIOR-1K's `cook_onions`
//! declares the cooked diced onion and a whole onion, not the diced onion between them): the
//! episode's substance table gains the missing link, so halving, dicing and cooking run one
//! after the other, and the oracle plans the chain. A task that declares every link gains
//! nothing.

mod synth_support;
use dynaplan_core::prelude::*;
use synth_support::*;

const COOK: &str = r#"
(define (problem cook_fixture-0)
    (:domain omnigibson)
    (:objects
        frying_pan.n.01_1 - frying_pan.n.01
        stove.n.01_1 - stove.n.01
        carving_knife.n.01_1 - carving_knife.n.01
        vidalia_onion.n.01_1 - vidalia_onion.n.01
        countertop.n.01_1 - countertop.n.01
        cooked__diced__vidalia_onion.n.01_1 - cooked__diced__vidalia_onion.n.01
        floor.n.01_1 - floor.n.01
        agent.n.01_1 - agent.n.01
    )
    (:init
        (ontop frying_pan.n.01_1 stove.n.01_1)
        (ontop carving_knife.n.01_1 countertop.n.01_1)
        (inside vidalia_onion.n.01_1 frying_pan.n.01_1)
        (inroom stove.n.01_1 kitchen)
        (inroom countertop.n.01_1 kitchen)
        (inroom floor.n.01_1 kitchen)
        (future cooked__diced__vidalia_onion.n.01_1)
        (ontop agent.n.01_1 floor.n.01_1)
    )
    (:goal (and (real ?cooked__diced__vidalia_onion.n.01_1)
                (contains ?frying_pan.n.01_1 ?cooked__diced__vidalia_onion.n.01_1)))
)
"#;

#[test]
fn the_undeclared_diced_onion_links_the_whole_onion_to_the_cooked_one() {
    let (es, mut st) = grounded(COOK, 0);
    let reg = builtin_registry();
    let diced = es
        .substances
        .iter()
        .position(|s| s == "diced__vidalia_onion.n.01")
        .expect("the diced onion is in the substance table") as u8;
    assert_eq!(
        es.substance_names[diced as usize],
        "diced__vidalia_onion.n.01_1"
    );
    assert_eq!(es.transitions.dice_halved.len(), 1, "{:?}", es.transitions);
    assert!(
        es.transitions
            .cook
            .iter()
            .any(|&(from, _, _)| from == diced)
    );
    let pan = es.by_name["frying_pan.n.01_1"];
    ok(&reg, &es, &mut st, "NAVIGATE_TO(carving_knife.n.01_1)");
    ok(&reg, &es, &mut st, "GRASP(carving_knife.n.01_1)");
    ok(&reg, &es, &mut st, "NAVIGATE_TO(vidalia_onion.n.01_1)");
    ok(&reg, &es, &mut st, "CUT(vidalia_onion.n.01_1)");
    ok(&reg, &es, &mut st, "CUT(vidalia_onion.n.01_1)");
    assert!(st.st(pan).contains & (1 << diced) != 0);
    ok(&reg, &es, &mut st, "NAVIGATE_TO(stove.n.01_1)");
    ok(&reg, &es, &mut st, "TOGGLE_ON(stove.n.01_1)");
    let mut waits = 0;
    while !holds(&es, &st, "real", &["cooked__diced__vidalia_onion.n.01_1"]) {
        ok(&reg, &es, &mut st, "WAIT()");
        waits += 1;
        assert!(waits < 30, "the diced onion never cooked");
    }
    assert!(holds(
        &es,
        &st,
        "contains",
        &["frying_pan.n.01_1", "cooked__diced__vidalia_onion.n.01_1"]
    ));
    assert!(es.task.compiled.goal_holds(&SimFacts { st: &st, es: &es }));
}

#[test]
fn the_oracle_plans_the_chain() {
    let (es, st) = grounded(COOK, 1);
    let reg = builtin_registry();
    let plan = oracle_plan(&reg, &es, &st, 24, 50_000).expect("a plan");
    assert_replays_to_done(&reg, &es, &st, &plan);
}

#[test]
fn a_task_that_declares_every_link_gains_nothing() {
    let declared = COOK.replace(
        "        floor.n.01_1 - floor.n.01\n",
        "        diced__vidalia_onion.n.01_1 - diced__vidalia_onion.n.01\n        floor.n.01_1 - floor.n.01\n",
    );
    let (es, _) = grounded(&declared, 0);
    assert_eq!(
        es.substances,
        vec![
            "cooked__diced__vidalia_onion.n.01".to_string(),
            "diced__vidalia_onion.n.01".to_string()
        ]
    );
    assert_eq!(es.substances.len(), es.substance_names.len());
}
