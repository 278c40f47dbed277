//! A failed exploratory OPEN does not count as having looked inside: the `belief` planner,
//! searching for a goal object shut in a closed container, has its OPEN of that container fail
//! once (the outcome the engine's forced action failure gives: out of reach, world unchanged),
//! and later opens the same container again, finds the object and grasps it.

#[path = "support/belief_drive.rs"]
mod drive;
#[path = "support/engine.rs"]
mod engine;

use drive::Drive;
use dynaplan_core::prelude::*;
use engine::*;

#[test]
fn a_failed_open_to_look_is_tried_again() {
    let lib = lib();
    let s = episode(&lib, "cook_chicken", 11);
    let mut d = Drive::new(primitives(), s.data, s.init);
    d.hide_enclosed = true;
    let chicken = d.id("chicken.n.01_1");
    let fridge = d.id("electric_refrigerator.n.01_1");
    assert_eq!(d.st.enclosed_by_closed(&d.es, chicken), Some(fridge));
    let is_open_fridge =
        |a: &Action| a.primitive == "OPEN" && a.args[0] == "electric_refrigerator.n.01_1";
    let trace = |d: &Drive| {
        d.log
            .iter()
            .map(|s| {
                format!(
                    "{} -> {:?} {}: {}",
                    s.action, s.status, s.message, s.rationale
                )
            })
            .collect::<Vec<_>>()
    };
    // It searches until it opens the fridge to look inside.
    let p = d
        .until(20, is_open_fridge)
        .unwrap_or_else(|| panic!("it opens the fridge to look: {:#?}", trace(&d)));
    assert!(
        p.rationale.contains("opening it to look"),
        "{}",
        p.rationale
    );
    // That OPEN fails as the engine's forced failure makes it fail.
    let a = p.action.clone().unwrap();
    let forced = dynaplan_core::faults::forced_failure(&a, None).expect("OPEN can be forced");
    let out = d.execute(&p, Some((forced.reason.unwrap(), &forced.message)));
    assert!(!out.is_ok());
    assert!(!d.st.st(fridge).has(flags::OPEN), "the world is unchanged");
    let failed_at = d.log.len();
    // Later it opens the fridge again, after going to it (the failure said out of reach).
    let again = d
        .until(12, is_open_fridge)
        .unwrap_or_else(|| panic!("it opens the fridge again: {:#?}", trace(&d)));
    assert!(
        d.log[failed_at..]
            .iter()
            .any(|s| s.primitive == "NAVIGATE_TO" && s.args[0] == "electric_refrigerator.n.01_1"),
        "it went to the fridge before trying again: {:#?}",
        trace(&d)
    );
    assert!(
        !d.mem.looked_into.contains(&fridge),
        "the failed OPEN did not count as looking inside"
    );
    d.execute(&again, None);
    assert!(d.st.st(fridge).has(flags::OPEN), "this time it opened");
    let grasp = d.until(6, |a| {
        a.primitive == "GRASP" && a.args[0] == "chicken.n.01_1"
    });
    assert!(
        grasp.is_some(),
        "it sees the chicken and grasps it: {:#?}",
        trace(&d)
    );
    assert!(d.mem.looked_into.contains(&fridge));
}
