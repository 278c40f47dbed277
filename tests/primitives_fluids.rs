//! FILL_WITH, POUR_INTO and SPREAD move a liquid between sources, containers and surfaces
//! (Filled / Contains / Covered masks); they fail with AFFORDANCE (not fillable),
//! PRECONDITION (source not producing, container empty, full or closed, source not in the
//! hand, no container of the substance in reach) and OUT_OF_RANGE.
//!
//! The bundled kitchen task with a movable pot (cook_chicken) has no water system, so each
//! test gives its episode one: water.n.06, named water.n.06_1.

mod primitives_support;

use primitives_support::*;

const PAN: &str = "frying_pan.n.01_1";
const SINK: &str = "sink.n.01_1";
const COUNTER: &str = "countertop.n.01_1";
const FRIDGE: &str = "electric_refrigerator.n.01_1";

/// cook_chicken with a water system; returns the sim and water's mask bit.
fn kitchen() -> (Sim, u16) {
    let mut s = Sim::task("cook_chicken");
    let w = s.add_substance("water.n.06", "water.n.06_1");
    (s, 1 << w)
}

/// The frying pan held at the kitchen sink.
fn pan_at_sink() -> (Sim, u16) {
    let (mut s, w) = kitchen();
    s.script(&[
        "NAVIGATE_TO(frying_pan.n.01_1)",
        "GRASP(frying_pan.n.01_1)",
        "NAVIGATE_TO(sink.n.01_1)",
    ]);
    (s, w)
}

/// The frying pan held full of water, at the sink (which is left off).
fn full_pan() -> (Sim, u16) {
    let (mut s, w) = pan_at_sink();
    s.script(&[
        "TOGGLE_ON(sink.n.01_1)",
        "FILL_WITH(frying_pan.n.01_1, sink.n.01_1)",
        "TOGGLE_OFF(sink.n.01_1)",
    ]);
    (s, w)
}

#[test]
fn fill_with_from_a_running_source_fills_the_container() {
    let (mut s, water) = pan_at_sink();
    s.ok("TOGGLE_ON(sink.n.01_1)");
    let out = s.ok("FILL_WITH(frying_pan.n.01_1, sink.n.01_1)");
    assert_says(&out, &[PAN, "filled", "water.n.06_1"]);
    assert_eq!(out.ticks, 2);
    assert_eq!(s.state(PAN).filled, water);
    assert_eq!(s.state(PAN).contains, water);
}

#[test]
fn fill_with_into_a_full_container_is_a_precondition_failure() {
    let (mut s, _) = full_pan();
    s.ok("TOGGLE_ON(sink.n.01_1)");
    let out = s.run("FILL_WITH(frying_pan.n.01_1, sink.n.01_1)");
    assert_fail(&out, Reason::Precondition, &[PAN, "already full"]);
}

#[test]
fn fill_with_from_a_source_that_is_off_is_a_precondition_failure() {
    let (mut s, _) = pan_at_sink();
    let out = s.run("FILL_WITH(frying_pan.n.01_1, sink.n.01_1)");
    assert_fail(
        &out,
        Reason::Precondition,
        &[SINK, "not producing", "turn it on"],
    );
    assert_eq!(s.state(PAN).filled, 0);
}

#[test]
fn fill_with_into_a_non_fillable_is_an_affordance_failure() {
    let (mut s, _) = pan_at_sink();
    s.ok("TOGGLE_ON(sink.n.01_1)");
    let out = s.run("FILL_WITH(chicken.n.01_1, sink.n.01_1)");
    assert_fail(
        &out,
        Reason::Affordance,
        &["chicken.n.01_1", "not fillable"],
    );
}

#[test]
fn fill_with_from_a_container_transfers_its_liquid() {
    let (mut s, water) = full_pan();
    let out = s.ok("FILL_WITH(sink.n.01_1, frying_pan.n.01_1)");
    assert_says(&out, &[SINK, "filled", "water.n.06_1"]);
    assert_eq!(s.state(SINK).filled, water);
    assert_eq!(s.state(PAN).filled, 0);
    assert_eq!(s.state(PAN).contains, 0);
}

#[test]
fn fill_with_from_an_empty_container_is_a_precondition_failure() {
    let (mut s, _) = pan_at_sink();
    let out = s.run("FILL_WITH(sink.n.01_1, frying_pan.n.01_1)");
    assert_fail(
        &out,
        Reason::Precondition,
        &[PAN, "holds nothing to fill from"],
    );
    assert_eq!(s.state(SINK).filled, 0);
}

#[test]
fn fill_with_out_of_reach_names_the_far_object() {
    let (mut s, _) = pan_at_sink();
    s.ok("TOGGLE_ON(sink.n.01_1)");
    let out = s.run("FILL_WITH(cabinet.n.01_1, sink.n.01_1)");
    assert_fail(
        &out,
        Reason::OutOfRange,
        &["cabinet.n.01_1", "out of reach"],
    );
    s.ok("NAVIGATE_TO(sofa.n.01_1)");
    let out = s.run("FILL_WITH(frying_pan.n.01_1, sink.n.01_1)");
    assert_fail(&out, Reason::OutOfRange, &[SINK, "out of reach"]);
    assert_eq!(s.state(PAN).filled, 0);
}

#[test]
fn fill_with_into_a_container_shut_in_the_fridge_needs_it_opened() {
    let (mut s, _) = kitchen();
    s.ok("NAVIGATE_TO(electric_refrigerator.n.01_1)");
    s.set_pose("chicken.n.01_1", Pose::at(100.0, 100.0, 0.05));
    s.rest_in(PAN, FRIDGE);
    let out = s.run("FILL_WITH(frying_pan.n.01_1, sink.n.01_1)");
    assert_fail(&out, Reason::Precondition, &[PAN, FRIDGE, "closed"]);
}

#[test]
fn pour_into_a_fillable_target_moves_the_liquid() {
    let (mut s, water) = full_pan();
    let out = s.ok("POUR_INTO(frying_pan.n.01_1, sink.n.01_1)");
    assert_says(&out, &["poured", "water.n.06_1", SINK]);
    assert_eq!(s.state(SINK).filled, water);
    assert_eq!(s.state(SINK).contains, water);
    assert_eq!(s.state(PAN).filled | s.state(PAN).contains, 0);
}

#[test]
fn pour_onto_a_non_fillable_target_covers_it() {
    let (mut s, water) = full_pan();
    s.ok("NAVIGATE_TO(countertop.n.01_1)");
    s.ok("POUR_INTO(frying_pan.n.01_1, countertop.n.01_1)");
    assert_eq!(s.state(COUNTER).covered, water);
    assert_eq!(s.state(COUNTER).filled, 0);
    assert_eq!(s.state(PAN).filled | s.state(PAN).contains, 0);
}

#[test]
fn pour_from_an_empty_source_is_a_precondition_failure() {
    let (mut s, _) = pan_at_sink();
    let out = s.run("POUR_INTO(frying_pan.n.01_1, sink.n.01_1)");
    assert_fail(
        &out,
        Reason::Precondition,
        &[PAN, "is empty", "nothing to pour"],
    );
    assert_eq!(s.state(SINK).filled, 0);
}

#[test]
fn pour_into_a_closed_container_needs_it_opened() {
    let (mut s, water) = full_pan();
    s.ok("NAVIGATE_TO(electric_refrigerator.n.01_1)");
    let out = s.run("POUR_INTO(frying_pan.n.01_1, electric_refrigerator.n.01_1)");
    assert_fail(
        &out,
        Reason::Precondition,
        &[FRIDGE, "closed", "open it before pouring"],
    );
    assert_eq!(s.state(PAN).filled, water, "nothing was poured");
    s.ok("OPEN(electric_refrigerator.n.01_1)");
    s.ok("POUR_INTO(frying_pan.n.01_1, electric_refrigerator.n.01_1)");
    assert_eq!(s.state(FRIDGE).filled, water);
}

#[test]
fn pour_needs_the_source_in_the_hand() {
    let (mut s, water) = kitchen();
    s.ok("NAVIGATE_TO(frying_pan.n.01_1)");
    s.state_mut(PAN).filled |= water;
    let out = s.run("POUR_INTO(frying_pan.n.01_1, stove.n.01_1)");
    assert_fail(
        &out,
        Reason::Precondition,
        &["hand is empty", "grasp the source container", PAN],
    );
    assert_eq!(s.state("stove.n.01_1").covered, 0);
    // Holding something else (the pan) while naming another source.
    let (mut s, water) = pan_at_sink();
    s.state_mut("chicken.n.01_1").contains |= water;
    let out = s.run("POUR_INTO(chicken.n.01_1, sink.n.01_1)");
    assert_fail(
        &out,
        Reason::Precondition,
        &[
            "hand holds",
            PAN,
            "not the source container",
            "chicken.n.01_1",
        ],
    );
    assert_eq!(s.state(SINK).filled, 0);
}

#[test]
fn pour_out_of_reach_names_the_target() {
    let (mut s, water) = full_pan();
    s.ok("NAVIGATE_TO(sofa.n.01_1)");
    let out = s.run("POUR_INTO(frying_pan.n.01_1, sink.n.01_1)");
    assert_fail(&out, Reason::OutOfRange, &[SINK, "out of reach"]);
    assert_eq!(s.state(PAN).filled, water);
}

#[test]
fn spread_a_substance_from_a_reachable_container_covers_the_surface() {
    let (mut s, water) = full_pan();
    s.ok("NAVIGATE_TO(countertop.n.01_1)");
    let out = s.ok("SPREAD(water.n.06_1, countertop.n.01_1)");
    assert_says(&out, &["spread", "water.n.06_1", COUNTER]);
    assert_eq!(s.state(COUNTER).covered, water);
}

#[test]
fn spread_naming_the_container_covers_the_surface() {
    let (mut s, water) = full_pan();
    s.ok("NAVIGATE_TO(countertop.n.01_1)");
    s.ok("SPREAD(frying_pan.n.01_1, countertop.n.01_1)");
    assert_eq!(s.state(COUNTER).covered, water);
}

#[test]
fn spread_from_an_empty_container_is_a_precondition_failure() {
    let (mut s, _) = pan_at_sink();
    let out = s.run("SPREAD(frying_pan.n.01_1, sink.n.01_1)");
    assert_fail(
        &out,
        Reason::Precondition,
        &[PAN, "holds nothing to spread"],
    );
    assert_eq!(s.state(SINK).covered, 0);
}

#[test]
fn spread_without_a_container_of_the_substance_in_reach_is_a_precondition_failure() {
    let (mut s, water) = kitchen();
    s.ok("NAVIGATE_TO(countertop.n.01_1)");
    let out = s.run("SPREAD(water.n.06_1, countertop.n.01_1)");
    assert_fail(
        &out,
        Reason::Precondition,
        &["no container of water.n.06_1", "within reach"],
    );
    // A pan of water on the stove does not count from the fridge.
    s.state_mut(PAN).filled |= water;
    s.ok("NAVIGATE_TO(electric_refrigerator.n.01_1)");
    assert!(!s.in_reach(PAN));
    let out = s.run("SPREAD(water.n.06_1, electric_refrigerator.n.01_1)");
    assert_fail(
        &out,
        Reason::Precondition,
        &["no container of water.n.06_1"],
    );
    assert_eq!(s.state(FRIDGE).covered, 0);
}

#[test]
fn spread_out_of_reach_names_the_far_object() {
    let (mut s, water) = full_pan();
    let out = s.run("SPREAD(water.n.06_1, coffee_table.n.01_1)");
    assert_fail(
        &out,
        Reason::OutOfRange,
        &["coffee_table.n.01_1", "out of reach"],
    );
    // Naming a container that is out of reach.
    let (mut s2, _) = kitchen();
    s2.state_mut(PAN).filled |= water;
    s2.ok("NAVIGATE_TO(electric_refrigerator.n.01_1)");
    let out = s2.run("SPREAD(frying_pan.n.01_1, electric_refrigerator.n.01_1)");
    assert_fail(&out, Reason::OutOfRange, &[PAN, "out of reach"]);
    assert_eq!(s.state("coffee_table.n.01_1").covered, 0);
    assert_eq!(s2.state(FRIDGE).covered, 0);
}
