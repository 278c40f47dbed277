//! Dicing through halves the task does not declare: BEHAVIOR's onion is sliceable into
//! `half__vidalia_onion.n.01`, and only the half is diceable (into `diced__vidalia_onion.n.01`).
//! When the task declares the diced substance but no half objects (`chop_an_onion`), the onion
//! stays one object: the first CUT halves it (it is `sliced`), the second dices the halves into
//! the vessel it lies in.

mod synth_support;
use synth_support::*;

const CHOP: &str = r#"
(define (problem chop_fixture-0)
    (:domain omnigibson)
    (:objects
        bowl.n.01_1 - bowl.n.01
        parer.n.02_1 - parer.n.02
        vidalia_onion.n.01_1 - vidalia_onion.n.01
        countertop.n.01_1 - countertop.n.01
        diced__vidalia_onion.n.01_1 - diced__vidalia_onion.n.01
        floor.n.01_1 - floor.n.01
        agent.n.01_1 - agent.n.01
    )
    (:init
        (ontop bowl.n.01_1 countertop.n.01_1)
        (ontop parer.n.02_1 countertop.n.01_1)
        (inside vidalia_onion.n.01_1 bowl.n.01_1)
        (inroom countertop.n.01_1 kitchen)
        (inroom floor.n.01_1 kitchen)
        (future diced__vidalia_onion.n.01_1)
        (ontop agent.n.01_1 floor.n.01_1)
    )
    (:goal (and (real ?diced__vidalia_onion.n.01_1)
                (contains ?bowl.n.01_1 ?diced__vidalia_onion.n.01_1)))
)
"#;

#[test]
fn the_second_cut_dices_the_halves_into_their_bowl() {
    let (es, mut st) = grounded(CHOP, 0);
    let reg = builtin_registry();
    assert_eq!(es.transitions.dice_halved.len(), 1, "{:?}", es.transitions);
    assert!(es.transitions.dice.is_empty());
    ok(&reg, &es, &mut st, "NAVIGATE_TO(parer.n.02_1)");
    ok(&reg, &es, &mut st, "GRASP(parer.n.02_1)");
    ok(&reg, &es, &mut st, "NAVIGATE_TO(vidalia_onion.n.01_1)");
    let first = run(&reg, &es, &mut st, "CUT(vidalia_onion.n.01_1)");
    assert!(first.is_ok(), "{}", first.message);
    assert!(first.message.contains("halves"), "{}", first.message);
    assert!(holds(&es, &st, "sliced", &["vidalia_onion.n.01_1"]));
    assert!(!holds(&es, &st, "real", &["diced__vidalia_onion.n.01_1"]));
    let second = run(&reg, &es, &mut st, "CUT(vidalia_onion.n.01_1)");
    assert!(second.is_ok(), "{}", second.message);
    assert!(second.message.contains("diced"), "{}", second.message);
    assert!(holds(&es, &st, "real", &["diced__vidalia_onion.n.01_1"]));
    assert!(holds(
        &es,
        &st,
        "contains",
        &["bowl.n.01_1", "diced__vidalia_onion.n.01_1"]
    ));
    // The onion is used up: it is out of the world and cannot be cut a third time.
    assert!(!holds(&es, &st, "real", &["vidalia_onion.n.01_1"]));
    assert!(!run(&reg, &es, &mut st, "CUT(vidalia_onion.n.01_1)").is_ok());
    assert!(
        es.task
            .compiled
            .goal_holds(&dynaplan_core::prelude::SimFacts { st: &st, es: &es })
    );
}

#[test]
fn the_oracle_plans_both_cuts() {
    let (es, st) = grounded(CHOP, 1);
    let reg = builtin_registry();
    let plan = oracle_plan(&reg, &es, &st, 12, 20_000).expect("a plan");
    let cuts = plan
        .iter()
        .filter(|a| a.to_string().starts_with("CUT("))
        .count();
    assert_eq!(cuts, 2, "{plan:?}");
    assert_replays_to_done(&reg, &es, &st, &plan);
}
