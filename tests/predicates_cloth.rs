//! The cloth states of BEHAVIOR-1K: `folded` / `unfolded` (a stored state of cloth-like
//! objects, changed by the FOLD / UNFOLD extension primitives), `draped` (a cloth resting on a
//! support it hangs over) and `overlaid` (a cloth lying unfolded on a surface). Each is read
//! from the world state and reached by a real primitive sequence.

mod synth_support;
use dynaplan_core::prelude::*;
use synth_support::*;

/// The built-ins plus the extension primitives (FOLD, UNFOLD).
fn registry() -> PrimitiveRegistry {
    let mut reg = PrimitiveRegistry::default();
    dynaplan_skills::primitives::register_builtins(&mut reg);
    dynaplan_skills::extensions::register_extensions(&mut reg);
    reg
}

const LINEN: &str = r#"
(define (problem linen-0)
    (:domain omnigibson)
    (:objects
        tablecloth.n.01_1 - tablecloth.n.01
        bath_towel.n.01_1 - bath_towel.n.01
        apple.n.01_1 - apple.n.01
        breakfast_table.n.01_1 - breakfast_table.n.01
        towel_rack.n.01_1 - towel_rack.n.01
        countertop.n.01_1 - countertop.n.01
        floor.n.01_1 - floor.n.01
        agent.n.01_1 - agent.n.01
    )
    (:init
        (ontop tablecloth.n.01_1 countertop.n.01_1)
        (folded tablecloth.n.01_1)
        (ontop bath_towel.n.01_1 countertop.n.01_1)
        (ontop apple.n.01_1 countertop.n.01_1)
        (inroom breakfast_table.n.01_1 kitchen)
        (inroom towel_rack.n.01_1 kitchen)
        (inroom countertop.n.01_1 kitchen)
        (inroom floor.n.01_1 kitchen)
        (ontop agent.n.01_1 floor.n.01_1)
    )
    (:goal (and (overlaid ?tablecloth.n.01_1 ?breakfast_table.n.01_1)
                (draped ?bath_towel.n.01_1 ?towel_rack.n.01_1)
                (folded ?bath_towel.n.01_1)))
)
"#;

#[test]
fn init_folds_and_fold_unfold_change_the_state() {
    let (es, mut st) = grounded(LINEN, 0);
    let reg = registry();
    assert!(holds(&es, &st, "folded", &["tablecloth.n.01_1"]));
    assert!(!holds(&es, &st, "unfolded", &["tablecloth.n.01_1"]));
    assert!(holds(&es, &st, "unfolded", &["bath_towel.n.01_1"]));
    // An apple is not cloth: neither folded nor unfolded, and FOLD refuses it.
    assert!(!holds(&es, &st, "unfolded", &["apple.n.01_1"]));
    ok(&reg, &es, &mut st, "NAVIGATE_TO(apple.n.01_1)");
    let o = run(&reg, &es, &mut st, "FOLD(apple.n.01_1)");
    assert_eq!(o.reason, Some(Reason::Affordance), "{}", o.message);
    ok(&reg, &es, &mut st, "NAVIGATE_TO(tablecloth.n.01_1)");
    let o = run(&reg, &es, &mut st, "FOLD(tablecloth.n.01_1)");
    assert_eq!(o.reason, Some(Reason::Precondition), "{}", o.message);
    ok(&reg, &es, &mut st, "UNFOLD(tablecloth.n.01_1)");
    assert!(holds(&es, &st, "unfolded", &["tablecloth.n.01_1"]));
    ok(&reg, &es, &mut st, "NAVIGATE_TO(bath_towel.n.01_1)");
    ok(&reg, &es, &mut st, "GRASP(bath_towel.n.01_1)");
    ok(&reg, &es, &mut st, "FOLD(bath_towel.n.01_1)");
    assert!(holds(&es, &st, "folded", &["bath_towel.n.01_1"]));
}

#[test]
fn a_cloth_with_something_on_it_cannot_be_folded() {
    let (es, mut st) = grounded(LINEN, 1);
    let reg = registry();
    ok(&reg, &es, &mut st, "NAVIGATE_TO(apple.n.01_1)");
    ok(&reg, &es, &mut st, "GRASP(apple.n.01_1)");
    ok(&reg, &es, &mut st, "NAVIGATE_TO(bath_towel.n.01_1)");
    ok(
        &reg,
        &es,
        &mut st,
        "PLACE_ON_TOP(apple.n.01_1, bath_towel.n.01_1)",
    );
    let o = run(&reg, &es, &mut st, "FOLD(bath_towel.n.01_1)");
    assert_eq!(o.reason, Some(Reason::Precondition), "{}", o.message);
    assert!(o.message.contains("apple"), "{}", o.message);
    assert!(holds(&es, &st, "unfolded", &["bath_towel.n.01_1"]));
}

#[test]
fn overlaid_needs_the_cloth_unfolded_on_the_surface_and_draped_needs_it_on_the_support() {
    let (es, mut st) = grounded(LINEN, 2);
    let reg = registry();
    ok(&reg, &es, &mut st, "NAVIGATE_TO(tablecloth.n.01_1)");
    ok(&reg, &es, &mut st, "GRASP(tablecloth.n.01_1)");
    ok(&reg, &es, &mut st, "NAVIGATE_TO(breakfast_table.n.01_1)");
    ok(
        &reg,
        &es,
        &mut st,
        "PLACE_ON_TOP(tablecloth.n.01_1, breakfast_table.n.01_1)",
    );
    // On the table, but folded: not spread over it.
    assert!(holds(
        &es,
        &st,
        "ontop",
        &["tablecloth.n.01_1", "breakfast_table.n.01_1"]
    ));
    assert!(!holds(
        &es,
        &st,
        "overlaid",
        &["tablecloth.n.01_1", "breakfast_table.n.01_1"]
    ));
    ok(&reg, &es, &mut st, "UNFOLD(tablecloth.n.01_1)");
    assert!(holds(
        &es,
        &st,
        "overlaid",
        &["tablecloth.n.01_1", "breakfast_table.n.01_1"]
    ));
    // A towel in the hand is not draped over anything; on the rack it is.
    ok(&reg, &es, &mut st, "NAVIGATE_TO(bath_towel.n.01_1)");
    ok(&reg, &es, &mut st, "GRASP(bath_towel.n.01_1)");
    assert!(!holds(
        &es,
        &st,
        "draped",
        &["bath_towel.n.01_1", "towel_rack.n.01_1"]
    ));
    ok(&reg, &es, &mut st, "NAVIGATE_TO(towel_rack.n.01_1)");
    ok(
        &reg,
        &es,
        &mut st,
        "PLACE_ON_TOP(bath_towel.n.01_1, towel_rack.n.01_1)",
    );
    assert!(holds(
        &es,
        &st,
        "draped",
        &["bath_towel.n.01_1", "towel_rack.n.01_1"]
    ));
    // An apple on the rack is on it, not draped.
    ok(&reg, &es, &mut st, "NAVIGATE_TO(apple.n.01_1)");
    ok(&reg, &es, &mut st, "GRASP(apple.n.01_1)");
    ok(&reg, &es, &mut st, "NAVIGATE_TO(towel_rack.n.01_1)");
    ok(
        &reg,
        &es,
        &mut st,
        "PLACE_ON_TOP(apple.n.01_1, towel_rack.n.01_1)",
    );
    assert!(holds(
        &es,
        &st,
        "ontop",
        &["apple.n.01_1", "towel_rack.n.01_1"]
    ));
    assert!(!holds(
        &es,
        &st,
        "draped",
        &["apple.n.01_1", "towel_rack.n.01_1"]
    ));
}

#[test]
fn the_oracle_folds_drapes_and_spreads_with_the_extension_primitives() {
    let (es, st) = grounded(LINEN, 3);
    let reg = registry();
    let plan = oracle_plan(&reg, &es, &st, 20, 50_000).expect("a plan");
    let text: Vec<String> = plan.iter().map(|a| a.to_string()).collect();
    assert!(
        text.contains(&"UNFOLD(tablecloth.n.01_1)".to_string()),
        "{text:?}"
    );
    assert!(
        text.contains(&"FOLD(bath_towel.n.01_1)".to_string()),
        "{text:?}"
    );
    assert_replays_to_done(&reg, &es, &st, &plan);
    // Without the extensions the registry has no way to fold: no plan.
    let builtins = builtin_registry();
    assert!(oracle_plan(&builtins, &es, &st, 12, 5_000).is_none());
}
