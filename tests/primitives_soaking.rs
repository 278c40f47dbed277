//! SOAK_UNDER and SOAK_INSIDE saturate the held object with the liquid of a running source or
//! of a container; they fail with AFFORDANCE (not a liquid source), PRECONDITION (object not
//! in the hand, source not producing, container closed or empty) and OUT_OF_RANGE.

mod primitives_support;

use primitives_support::*;

const RAG: &str = "rag.n.01_1";
const SINK: &str = "sink.n.01_1";
const CABINET: &str = "cabinet.n.01_1";

/// clean_coffee_table with the dry rag in the hand at the kitchen sink.
fn rag_at_sink() -> Sim {
    let mut s = Sim::task("clean_coffee_table");
    s.script(&[
        "NAVIGATE_TO(rag.n.01_1)",
        "GRASP(rag.n.01_1)",
        "NAVIGATE_TO(sink.n.01_1)",
    ]);
    s
}

#[test]
fn soak_under_a_running_source_saturates_the_held_object() {
    let mut s = rag_at_sink();
    let water = s.bit("water.n.06_1");
    s.ok("TOGGLE_ON(sink.n.01_1)");
    let out = s.ok("SOAK_UNDER(rag.n.01_1, sink.n.01_1)");
    assert_says(&out, &[RAG, "soaked", "water.n.06_1"]);
    assert_eq!(s.state(RAG).saturated, water);
    assert_eq!(s.held(), Some(s.id(RAG)));
}

#[test]
fn soak_under_a_source_that_is_off_is_a_precondition_failure() {
    let mut s = rag_at_sink();
    assert!(!s.has(SINK, flags::TOGGLED_ON));
    let out = s.run("SOAK_UNDER(rag.n.01_1, sink.n.01_1)");
    assert_fail(
        &out,
        Reason::Precondition,
        &[SINK, "not producing", "turn it on"],
    );
    assert_eq!(s.state(RAG).saturated, 0);
}

#[test]
fn soak_under_a_non_source_is_an_affordance_failure() {
    let mut s = rag_at_sink();
    let out = s.run("SOAK_UNDER(rag.n.01_1, countertop.n.01_1)");
    assert_fail(
        &out,
        Reason::Affordance,
        &["countertop.n.01_1", "not a liquid source"],
    );
}

#[test]
fn soak_needs_the_object_in_the_hand() {
    let mut s = Sim::task("clean_coffee_table");
    s.ok("NAVIGATE_TO(sink.n.01_1)");
    s.ok("TOGGLE_ON(sink.n.01_1)");
    let out = s.run("SOAK_UNDER(rag.n.01_1, sink.n.01_1)");
    assert_fail(
        &out,
        Reason::Precondition,
        &["hand is empty", "grasp the object", RAG],
    );
    let mut s = rag_at_sink();
    s.ok("TOGGLE_ON(sink.n.01_1)");
    let out = s.run("SOAK_UNDER(coffee_table.n.01_1, sink.n.01_1)");
    assert_fail(
        &out,
        Reason::Precondition,
        &["hand holds", RAG, "coffee_table.n.01_1"],
    );
    s.state_mut(SINK).filled |= s.bit("water.n.06_1");
    let out = s.run("SOAK_INSIDE(coffee_table.n.01_1, sink.n.01_1)");
    assert_fail(
        &out,
        Reason::Precondition,
        &["hand holds", RAG, "coffee_table.n.01_1"],
    );
    assert_eq!(s.state("coffee_table.n.01_1").saturated, 0);
}

#[test]
fn soak_under_out_of_reach_names_the_source() {
    let mut s = rag_at_sink();
    s.ok("TOGGLE_ON(sink.n.01_1)");
    s.ok("NAVIGATE_TO(coffee_table.n.01_1)");
    let out = s.run("SOAK_UNDER(rag.n.01_1, sink.n.01_1)");
    assert_fail(&out, Reason::OutOfRange, &[SINK, "out of reach"]);
    assert_eq!(s.state(RAG).saturated, 0);
}

#[test]
fn soak_inside_a_container_of_liquid_saturates_the_held_object() {
    let mut s = rag_at_sink();
    let water = s.bit("water.n.06_1");
    // A basin of standing water.
    s.state_mut(SINK).filled |= water;
    let out = s.ok("SOAK_INSIDE(rag.n.01_1, sink.n.01_1)");
    assert_says(&out, &[RAG, "soaked", "water.n.06_1"]);
    assert_eq!(s.state(RAG).saturated, water);
}

#[test]
fn soak_inside_an_empty_container_is_a_precondition_failure() {
    let mut s = rag_at_sink();
    let out = s.run("SOAK_INSIDE(rag.n.01_1, sink.n.01_1)");
    assert_fail(&out, Reason::Precondition, &[SINK, "holds no liquid"]);
    assert_eq!(s.state(RAG).saturated, 0);
}

#[test]
fn soak_inside_a_closed_container_needs_it_opened() {
    let mut s = Sim::task("clean_coffee_table");
    let water = s.bit("water.n.06_1");
    s.script(&[
        "NAVIGATE_TO(rag.n.01_1)",
        "GRASP(rag.n.01_1)",
        "NAVIGATE_TO(cabinet.n.01_1)",
    ]);
    s.state_mut(CABINET).contains |= water;
    let out = s.run("SOAK_INSIDE(rag.n.01_1, cabinet.n.01_1)");
    assert_fail(&out, Reason::Precondition, &[CABINET, "closed", "open it"]);
    assert_eq!(s.state(RAG).saturated, 0);
    s.ok("OPEN(cabinet.n.01_1)");
    s.ok("SOAK_INSIDE(rag.n.01_1, cabinet.n.01_1)");
    assert_eq!(s.state(RAG).saturated, water);
}

#[test]
fn soak_inside_out_of_reach_or_with_an_empty_hand_fails() {
    let mut s = rag_at_sink();
    s.state_mut(SINK).filled |= s.bit("water.n.06_1");
    s.ok("NAVIGATE_TO(coffee_table.n.01_1)");
    let out = s.run("SOAK_INSIDE(rag.n.01_1, sink.n.01_1)");
    assert_fail(&out, Reason::OutOfRange, &[SINK, "out of reach"]);
    let mut s = Sim::task("clean_coffee_table");
    s.state_mut(SINK).filled |= s.bit("water.n.06_1");
    s.ok("NAVIGATE_TO(sink.n.01_1)");
    let out = s.run("SOAK_INSIDE(rag.n.01_1, sink.n.01_1)");
    assert_fail(&out, Reason::Precondition, &["hand is empty", RAG]);
    assert_eq!(s.state(RAG).saturated, 0);
}
