//! WIPE and CUT, the primitives that use a held tool: WIPE removes the coverings the tool can
//! remove in its current state (Success, or DegradedSuccess when some remain) and CUT slices
//! with a held slicer; failures are AFFORDANCE (not a cleaning tool / not sliceable),
//! PRECONDITION (tool not held, not soaked, cannot remove, not dirty, no slicer, already cut,
//! shut in a closed container) and OUT_OF_RANGE.

mod primitives_support;

use primitives_support::*;
use std::sync::Arc;

const RAG: &str = "rag.n.01_1";
const TABLE: &str = "coffee_table.n.01_1";
const MICROWAVE: &str = "microwave.n.02_1";
const CHICKEN: &str = "chicken.n.01_1";
const PAN: &str = "frying_pan.n.01_1";

/// clean_coffee_table with the rag in the hand at the coffee table (covered with mud).
fn dry_rag_at_table() -> Sim {
    let mut s = Sim::task("clean_coffee_table");
    s.script(&[
        "NAVIGATE_TO(rag.n.01_1)",
        "GRASP(rag.n.01_1)",
        "NAVIGATE_TO(coffee_table.n.01_1)",
    ]);
    s
}

/// Replace the abilities of object `name` (the bundled tasks have no knife, for instance).
fn set_abilities(s: &mut Sim, name: &str, f: impl FnOnce(&mut dynaplan_core::kb::Abilities)) {
    let o = s.id(name) as usize;
    s.edit_static(|es| {
        let mut ab = (*es.objs[o].abilities).clone();
        f(&mut ab);
        es.objs[o].abilities = Arc::new(ab);
    });
}

/// cook_chicken with the frying pan standing in for a knife, held at the open fridge.
fn slicer_at_chicken() -> Sim {
    let mut s = Sim::task("cook_chicken");
    set_abilities(&mut s, PAN, |ab| ab.slicer = true);
    s.script(&[
        "NAVIGATE_TO(frying_pan.n.01_1)",
        "GRASP(frying_pan.n.01_1)",
        "NAVIGATE_TO(chicken.n.01_1)",
    ]);
    s
}

#[test]
fn wipe_with_a_held_tool_removes_the_covering() {
    // Dust comes off with a dry rag.
    let mut s = Sim::task("clean_microwave");
    s.script(&[
        "NAVIGATE_TO(rag.n.01_1)",
        "GRASP(rag.n.01_1)",
        "NAVIGATE_TO(microwave.n.02_1)",
    ]);
    assert_ne!(s.state(MICROWAVE).covered, 0);
    let t0 = s.st.ticks;
    let out = s.ok("WIPE(microwave.n.02_1, rag.n.01_1)");
    assert_says(&out, &[MICROWAVE, "clean"]);
    assert_eq!(s.state(MICROWAVE).covered, 0);
    assert_eq!(out.ticks, 3);
    assert_eq!(s.st.ticks, t0 + 3);
    assert_eq!(s.held(), Some(s.id(RAG)), "the tool stays in the hand");
}

#[test]
fn wipe_mud_needs_a_rag_soaked_with_water() {
    let mut s = dry_rag_at_table();
    let mud = s.bit("mud.n.03_1");
    let out = s.run("WIPE(coffee_table.n.01_1, rag.n.01_1)");
    assert_fail(
        &out,
        Reason::Precondition,
        &[RAG, "must be saturated with water", "mud.n.03_1"],
    );
    assert_eq!(s.state(TABLE).covered, mud);
    s.script(&[
        "NAVIGATE_TO(sink.n.01_1)",
        "TOGGLE_ON(sink.n.01_1)",
        "SOAK_UNDER(rag.n.01_1, sink.n.01_1)",
        "NAVIGATE_TO(coffee_table.n.01_1)",
    ]);
    let out = s.ok("WIPE(coffee_table.n.01_1, rag.n.01_1)");
    assert_says(&out, &[TABLE, "clean"]);
    assert_eq!(s.state(TABLE).covered, 0);
}

#[test]
fn wipe_that_removes_only_some_coverings_is_degraded_success() {
    let mut s = dry_rag_at_table();
    let (mud, water) = (s.bit("mud.n.03_1"), s.bit("water.n.06_1"));
    // Water comes off with a dry rag, the mud does not.
    s.state_mut(TABLE).covered |= water;
    let out = s.run("WIPE(coffee_table.n.01_1, rag.n.01_1)");
    assert_eq!(out.status, Status::DegradedSuccess, "{}", out.message);
    assert_eq!(out.reason, None);
    assert_says(&out, &[TABLE, "partly clean", "saturated with water"]);
    assert_eq!(s.state(TABLE).covered, mud);
}

#[test]
fn wipe_of_a_clean_target_is_a_precondition_failure() {
    let mut s = dry_rag_at_table();
    s.state_mut(TABLE).covered = 0;
    let out = s.run("WIPE(coffee_table.n.01_1, rag.n.01_1)");
    assert_fail(&out, Reason::Precondition, &[TABLE, "not dirty"]);
}

#[test]
fn wipe_needs_the_tool_in_the_hand() {
    let mut s = Sim::task("clean_coffee_table");
    s.ok("NAVIGATE_TO(rag.n.01_1)");
    let out = s.run("WIPE(countertop.n.01_1, rag.n.01_1)");
    assert_fail(
        &out,
        Reason::Precondition,
        &["hand is empty", "grasp the cleaning tool", RAG],
    );
    // The sofa is a particle remover in the knowledge base, but the hand holds the rag.
    let mut s = dry_rag_at_table();
    let out = s.run("WIPE(coffee_table.n.01_1, sofa.n.01_1)");
    assert_fail(
        &out,
        Reason::Precondition,
        &["hand holds", RAG, "not the cleaning tool", "sofa.n.01_1"],
    );
    assert_ne!(s.state(TABLE).covered, 0);
}

#[test]
fn wipe_with_a_non_tool_is_an_affordance_failure() {
    let mut s = dry_rag_at_table();
    let out = s.run("WIPE(coffee_table.n.01_1, countertop.n.01_1)");
    assert_fail(
        &out,
        Reason::Affordance,
        &["countertop.n.01_1", "not a cleaning tool"],
    );
}

#[test]
fn wipe_out_of_reach_names_the_target() {
    let mut s = Sim::task("clean_coffee_table");
    s.script(&["NAVIGATE_TO(rag.n.01_1)", "GRASP(rag.n.01_1)"]);
    assert!(!s.in_reach(TABLE));
    let out = s.run("WIPE(coffee_table.n.01_1, rag.n.01_1)");
    assert_fail(&out, Reason::OutOfRange, &[TABLE, "out of reach"]);
    assert_ne!(s.state(TABLE).covered, 0);
}

#[test]
fn wipe_with_a_tool_that_cannot_remove_the_substance_is_a_precondition_failure() {
    let mut s = dry_rag_at_table();
    // A rag whose knowledge-base entry does not list mud at all.
    set_abilities(&mut s, RAG, |ab| {
        ab.particle_remover.remove("mud.n.03");
    });
    let out = s.run("WIPE(coffee_table.n.01_1, rag.n.01_1)");
    assert_fail(
        &out,
        Reason::Precondition,
        &[RAG, "cannot remove", "mud.n.03_1"],
    );
    assert_ne!(s.state(TABLE).covered, 0);
}

#[test]
fn wipe_honours_a_never_condition_of_the_knowledge_base() {
    // In the bundled knowledge base sofa.n.01 maps dust.n.01 to None: it never removes dust.
    let sofa = library().kb.get("sofa.n.01").unwrap();
    let mut s = Sim::task("clean_microwave");
    s.script(&[
        "NAVIGATE_TO(rag.n.01_1)",
        "GRASP(rag.n.01_1)",
        "NAVIGATE_TO(microwave.n.02_1)",
    ]);
    // A hand-held tool with the sofa's remover annotations.
    set_abilities(&mut s, RAG, |ab| {
        ab.particle_remover = sofa.particle_remover.clone();
    });
    let out = s.run("WIPE(microwave.n.02_1, rag.n.01_1)");
    assert_eq!(out.reason, Some(Reason::Precondition), "{}", out.message);
    assert_ne!(s.state(MICROWAVE).covered, 0, "the dust must stay");
}

#[test]
fn cut_with_a_held_slicer_slices_the_object() {
    let mut s = slicer_at_chicken();
    s.ok("OPEN(electric_refrigerator.n.01_1)");
    assert!(!s.has(CHICKEN, flags::SLICED));
    let out = s.ok("CUT(chicken.n.01_1)");
    assert_says(&out, &[CHICKEN, "cut"]);
    assert_eq!(out.ticks, 2);
    assert!(s.has(CHICKEN, flags::SLICED));
    assert_eq!(s.held(), Some(s.id(PAN)), "the slicer stays in the hand");
    let out = s.run("CUT(chicken.n.01_1)");
    assert_fail(&out, Reason::Precondition, &[CHICKEN, "already cut"]);
}

#[test]
fn cut_without_a_slicer_in_the_hand_is_a_precondition_failure() {
    let mut s = Sim::task("cook_chicken");
    s.ok("NAVIGATE_TO(chicken.n.01_1)");
    s.ok("OPEN(electric_refrigerator.n.01_1)");
    let out = s.run("CUT(chicken.n.01_1)");
    assert_fail(
        &out,
        Reason::Precondition,
        &["does not hold a slicer", "grasp one"],
    );
    // Holding something that is not a slicer does not help.
    s.script(&[
        "NAVIGATE_TO(frying_pan.n.01_1)",
        "GRASP(frying_pan.n.01_1)",
        "NAVIGATE_TO(chicken.n.01_1)",
    ]);
    let out = s.run("CUT(chicken.n.01_1)");
    assert_fail(&out, Reason::Precondition, &["does not hold a slicer"]);
    assert!(!s.has(CHICKEN, flags::SLICED));
}

#[test]
fn cut_of_a_non_sliceable_is_an_affordance_failure() {
    let mut s = slicer_at_chicken();
    let out = s.run("CUT(electric_refrigerator.n.01_1)");
    assert_fail(
        &out,
        Reason::Affordance,
        &["electric_refrigerator.n.01_1", "not sliceable"],
    );
}

#[test]
fn cut_inside_a_closed_container_or_out_of_reach_fails() {
    let mut s = slicer_at_chicken();
    let out = s.run("CUT(chicken.n.01_1)");
    assert_fail(
        &out,
        Reason::Precondition,
        &[CHICKEN, "electric_refrigerator.n.01_1", "closed"],
    );
    s.ok("OPEN(electric_refrigerator.n.01_1)");
    s.ok("NAVIGATE_TO(sofa.n.01_1)");
    let out = s.run("CUT(chicken.n.01_1)");
    assert_fail(&out, Reason::OutOfRange, &[CHICKEN, "out of reach"]);
    assert!(!s.has(CHICKEN, flags::SLICED));
}
