//! OPEN, CLOSE, TOGGLE_ON and TOGGLE_OFF: they flip the Open / ToggledOn flags, and fail with
//! AFFORDANCE (not openable / toggleable), PRECONDITION (already open, closed, on or off; an
//! appliance that must be closed to run is open; the object is shut in a closed container) or
//! OUT_OF_RANGE, naming the condition.

mod primitives_support;

use primitives_support::*;

const FRIDGE: &str = "electric_refrigerator.n.01_1";
const MICROWAVE: &str = "microwave.n.02_1";
const STOVE: &str = "stove.n.01_1";
const COUNTER: &str = "countertop.n.01_1";

#[test]
fn open_and_close_flip_the_open_flag() {
    let mut s = Sim::task("store_milk");
    s.ok("NAVIGATE_TO(electric_refrigerator.n.01_1)");
    assert!(!s.has(FRIDGE, flags::OPEN));
    let out = s.ok("OPEN(electric_refrigerator.n.01_1)");
    assert_says(&out, &[FRIDGE, "open"]);
    assert!(s.has(FRIDGE, flags::OPEN));
    let out = s.ok("CLOSE(electric_refrigerator.n.01_1)");
    assert_says(&out, &[FRIDGE, "closed"]);
    assert!(!s.has(FRIDGE, flags::OPEN));
}

#[test]
fn opening_keeps_the_contents_inside_and_makes_them_reachable() {
    let mut s = Sim::task("cook_chicken");
    s.ok("NAVIGATE_TO(chicken.n.01_1)");
    assert!(
        s.st.enclosed_by_closed(&s.es, s.id("chicken.n.01_1"))
            .is_some()
    );
    s.ok("OPEN(electric_refrigerator.n.01_1)");
    assert!(s.inside("chicken.n.01_1", FRIDGE));
    assert_eq!(s.st.enclosed_by_closed(&s.es, s.id("chicken.n.01_1")), None);
    s.ok("CLOSE(electric_refrigerator.n.01_1)");
    assert!(s.inside("chicken.n.01_1", FRIDGE));
    assert_eq!(
        s.st.enclosed_by_closed(&s.es, s.id("chicken.n.01_1")),
        Some(s.id(FRIDGE))
    );
}

#[test]
fn open_when_open_and_close_when_closed_are_precondition_failures() {
    let mut s = Sim::task("store_milk");
    s.ok("NAVIGATE_TO(electric_refrigerator.n.01_1)");
    let out = s.run("CLOSE(electric_refrigerator.n.01_1)");
    assert_fail(&out, Reason::Precondition, &[FRIDGE, "already closed"]);
    s.ok("OPEN(electric_refrigerator.n.01_1)");
    let out = s.run("OPEN(electric_refrigerator.n.01_1)");
    assert_fail(&out, Reason::Precondition, &[FRIDGE, "already open"]);
    assert!(s.has(FRIDGE, flags::OPEN));
}

#[test]
fn open_and_close_of_a_non_openable_are_affordance_failures() {
    let mut s = Sim::task("store_milk");
    s.ok("NAVIGATE_TO(countertop.n.01_1)");
    let out = s.run("OPEN(countertop.n.01_1)");
    assert_fail(&out, Reason::Affordance, &[COUNTER, "not openable"]);
    let out = s.run("CLOSE(countertop.n.01_1)");
    assert_fail(&out, Reason::Affordance, &[COUNTER, "not openable"]);
    // A movable object without the ability is rejected the same way.
    let out = s.run("OPEN(bottle__of__milk.n.01_1)");
    assert_fail(
        &out,
        Reason::Affordance,
        &["bottle__of__milk.n.01_1", "not openable"],
    );
}

#[test]
fn open_and_close_out_of_reach_name_the_object() {
    // store_milk starts in the living room.
    let mut s = Sim::task("store_milk");
    assert!(!s.in_reach(FRIDGE));
    let out = s.run("OPEN(electric_refrigerator.n.01_1)");
    assert_fail(&out, Reason::OutOfRange, &[FRIDGE, "out of reach"]);
    s.set_flag(FRIDGE, flags::OPEN, true);
    let out = s.run("CLOSE(electric_refrigerator.n.01_1)");
    assert_fail(&out, Reason::OutOfRange, &[FRIDGE, "out of reach"]);
    assert!(s.has(FRIDGE, flags::OPEN));
}

#[test]
fn toggle_on_and_off_flip_the_toggled_on_flag() {
    let mut s = Sim::task("cook_chicken");
    s.ok("NAVIGATE_TO(stove.n.01_1)");
    let out = s.ok("TOGGLE_ON(stove.n.01_1)");
    assert_says(&out, &[STOVE, "on"]);
    assert!(s.has(STOVE, flags::TOGGLED_ON));
    let out = s.ok("TOGGLE_OFF(stove.n.01_1)");
    assert_says(&out, &[STOVE, "off"]);
    assert!(!s.has(STOVE, flags::TOGGLED_ON));
}

#[test]
fn toggle_when_already_in_that_state_is_a_precondition_failure() {
    // clean_microwave starts with the microwave running.
    let mut s = Sim::task("clean_microwave");
    s.ok("NAVIGATE_TO(microwave.n.02_1)");
    assert!(s.has(MICROWAVE, flags::TOGGLED_ON));
    let out = s.run("TOGGLE_ON(microwave.n.02_1)");
    assert_fail(&out, Reason::Precondition, &[MICROWAVE, "already on"]);
    s.ok("TOGGLE_OFF(microwave.n.02_1)");
    let out = s.run("TOGGLE_OFF(microwave.n.02_1)");
    assert_fail(&out, Reason::Precondition, &[MICROWAVE, "already off"]);
    assert!(!s.has(MICROWAVE, flags::TOGGLED_ON));
}

#[test]
fn an_appliance_that_runs_closed_must_be_closed_to_turn_on() {
    let mut s = Sim::task("cook_chicken");
    s.ok("NAVIGATE_TO(microwave.n.02_1)");
    s.ok("OPEN(microwave.n.02_1)");
    let out = s.run("TOGGLE_ON(microwave.n.02_1)");
    assert_fail(
        &out,
        Reason::Precondition,
        &[MICROWAVE, "is open", "close it"],
    );
    assert!(!s.has(MICROWAVE, flags::TOGGLED_ON));
    s.ok("CLOSE(microwave.n.02_1)");
    s.ok("TOGGLE_ON(microwave.n.02_1)");
    assert!(s.has(MICROWAVE, flags::TOGGLED_ON));
    // The stove has no such requirement.
    s.ok("NAVIGATE_TO(stove.n.01_1)");
    s.ok("TOGGLE_ON(stove.n.01_1)");
}

#[test]
fn toggle_of_a_non_toggleable_is_an_affordance_failure() {
    let mut s = Sim::task("cook_chicken");
    s.ok("NAVIGATE_TO(countertop.n.01_1)");
    let out = s.run("TOGGLE_ON(countertop.n.01_1)");
    assert_fail(&out, Reason::Affordance, &[COUNTER, "not toggleable"]);
    let out = s.run("TOGGLE_OFF(countertop.n.01_1)");
    assert_fail(&out, Reason::Affordance, &[COUNTER, "not toggleable"]);
    let out = s.run("TOGGLE_ON(electric_refrigerator.n.01_1)");
    assert_fail(&out, Reason::Affordance, &[FRIDGE, "not toggleable"]);
}

#[test]
fn toggle_out_of_reach_names_the_object() {
    let mut s = Sim::task("cook_chicken");
    s.ok("NAVIGATE_TO(sofa.n.01_1)");
    assert!(!s.in_reach(STOVE));
    let out = s.run("TOGGLE_ON(stove.n.01_1)");
    assert_fail(&out, Reason::OutOfRange, &[STOVE, "out of reach"]);
    s.set_flag(STOVE, flags::TOGGLED_ON, true);
    let out = s.run("TOGGLE_OFF(stove.n.01_1)");
    assert_fail(&out, Reason::OutOfRange, &[STOVE, "out of reach"]);
    assert!(s.has(STOVE, flags::TOGGLED_ON));
}

#[test]
fn state_control_inside_a_closed_container_needs_it_opened() {
    // Move the microwave's box into the (much larger) fridge: with the fridge shut it cannot
    // be worked through the fridge door.
    let mut s = Sim::task("cook_chicken");
    s.ok("NAVIGATE_TO(electric_refrigerator.n.01_1)");
    s.rest_in(MICROWAVE, FRIDGE);
    assert!(s.inside(MICROWAVE, FRIDGE));
    let out = s.run("OPEN(microwave.n.02_1)");
    assert_fail(&out, Reason::Precondition, &[MICROWAVE, FRIDGE, "closed"]);
    let out = s.run("TOGGLE_ON(microwave.n.02_1)");
    assert_fail(&out, Reason::Precondition, &[MICROWAVE, FRIDGE, "closed"]);
    s.ok("OPEN(electric_refrigerator.n.01_1)");
    s.ok("OPEN(microwave.n.02_1)");
}
