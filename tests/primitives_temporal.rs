//! WAIT, WAIT_FOR_COOKED, WAIT_FOR_FROZEN and WAIT_FOR_WASHED let time pass: objects thaw,
//! cool, cook and freeze by their exposure to heat and cold sources, and a running washer
//! cleans what is inside it. The WAIT_FOR_* primitives fail with AFFORDANCE (not cookable /
//! freezable), PRECONDITION (already done, not on an active heat source, not inside an
//! active cold source, not in a washer, washer open or off) and POSTCONDITION_FAILED when the
//! state is not reached within the cap.

mod primitives_support;

use dynaplan_core::state::{AMBIENT_C, FREEZE_C, HOT_C};
use dynaplan_skills::primitives::{WAIT_FOR_CAP, WAIT_TICKS};
use primitives_support::*;

const CHICKEN: &str = "chicken.n.01_1";
const PAN: &str = "frying_pan.n.01_1";
const STOVE: &str = "stove.n.01_1";
const FRIDGE: &str = "electric_refrigerator.n.01_1";
const MICROWAVE: &str = "microwave.n.02_1";
const BOTTLE: &str = "water_bottle.n.01_1";
const RAG: &str = "rag.n.01_1";
const WASHER: &str = "washer.n.03_1";

fn temp(s: &Sim, name: &str) -> f32 {
    s.state(name).temperature
}

/// cook_chicken with the (frozen) chicken taken out and the fridge closed again.
fn chicken_in_hand() -> Sim {
    let mut s = Sim::task("cook_chicken");
    s.script(&[
        "NAVIGATE_TO(chicken.n.01_1)",
        "OPEN(electric_refrigerator.n.01_1)",
        "GRASP(chicken.n.01_1)",
        "CLOSE(electric_refrigerator.n.01_1)",
    ]);
    s
}

/// The chicken in the frying pan on the stove (stove still off).
fn chicken_in_pan() -> Sim {
    let mut s = chicken_in_hand();
    s.script(&[
        "NAVIGATE_TO(frying_pan.n.01_1)",
        "PLACE_ON_TOP(chicken.n.01_1, frying_pan.n.01_1)",
    ]);
    assert!(s.on_top(CHICKEN, PAN) && s.on_top(PAN, STOVE));
    s
}

/// The chicken shut inside the running microwave.
fn chicken_in_microwave() -> Sim {
    let mut s = chicken_in_hand();
    s.script(&[
        "NAVIGATE_TO(microwave.n.02_1)",
        "OPEN(microwave.n.02_1)",
        "PLACE_INSIDE(chicken.n.01_1, microwave.n.02_1)",
        "CLOSE(microwave.n.02_1)",
        "TOGGLE_ON(microwave.n.02_1)",
    ]);
    s
}

/// freeze_water_bottle with the bottle inside the fridge, door still open.
fn bottle_in_open_fridge() -> Sim {
    let mut s = Sim::task("freeze_water_bottle");
    s.script(&[
        "NAVIGATE_TO(water_bottle.n.01_1)",
        "GRASP(water_bottle.n.01_1)",
        "NAVIGATE_TO(electric_refrigerator.n.01_1)",
        "OPEN(electric_refrigerator.n.01_1)",
        "PLACE_INSIDE(water_bottle.n.01_1, electric_refrigerator.n.01_1)",
    ]);
    s
}

/// clean_coffee_table with a muddy rag inside the open washer.
fn muddy_rag_in_washer() -> Sim {
    let mut s = Sim::task("clean_coffee_table");
    let mud = s.bit("mud.n.03_1");
    s.state_mut(RAG).covered |= mud;
    s.script(&[
        "NAVIGATE_TO(rag.n.01_1)",
        "GRASP(rag.n.01_1)",
        "NAVIGATE_TO(washer.n.03_1)",
        "OPEN(washer.n.03_1)",
        "PLACE_INSIDE(rag.n.01_1, washer.n.03_1)",
    ]);
    assert!(s.inside(RAG, WASHER));
    s
}

#[test]
fn wait_lets_time_pass_and_thaws_what_left_the_cold() {
    let mut s = chicken_in_hand();
    assert!(s.state(CHICKEN).frozen());
    let (t0, c0) = (s.st.ticks, temp(&s, CHICKEN));
    let out = s.ok("WAIT()");
    assert_says(&out, &["waited"]);
    assert_eq!(out.ticks, WAIT_TICKS);
    assert_eq!(s.st.ticks, t0 + WAIT_TICKS);
    let c1 = temp(&s, CHICKEN);
    assert!(
        c1 > c0 && c1 < AMBIENT_C,
        "thawing toward ambient: {c0} -> {c1}"
    );
    assert!(!s.state(CHICKEN).frozen());
}

#[test]
fn wait_keeps_what_is_in_a_closed_fridge_frozen() {
    let mut s = Sim::task("cook_chicken");
    s.ok("WAIT()");
    assert!(s.state(CHICKEN).frozen());
    // And cools what is put in there.
    let mut s = bottle_in_open_fridge();
    s.ok("CLOSE(electric_refrigerator.n.01_1)");
    let b0 = temp(&s, BOTTLE);
    s.ok("WAIT()");
    assert!(temp(&s, BOTTLE) < b0);
}

#[test]
fn wait_cools_a_hot_object_toward_ambient() {
    let mut s = Sim::task("clean_coffee_table");
    s.state_mut(RAG).temperature = 80.0;
    assert!(s.state(RAG).hot());
    s.ok("WAIT()");
    let t = temp(&s, RAG);
    assert!(t > AMBIENT_C && t < HOT_C, "cooled to {t}");
    assert!(!s.state(RAG).hot());
}

#[test]
fn wait_on_an_active_heat_source_keeps_cooking() {
    let mut s = chicken_in_pan();
    s.ok("TOGGLE_ON(stove.n.01_1)");
    s.ok("WAIT()");
    assert!(s.has(CHICKEN, flags::COOKED));
    // A full WAIT on a 1980 °C burner is long enough to burn it.
    assert!(s.has(CHICKEN, flags::BURNT));
    // The pan warms with it, the fixtures do not change.
    assert!(temp(&s, PAN) > AMBIENT_C);
    assert_eq!(temp(&s, STOVE), AMBIENT_C);
}

#[test]
fn wait_for_cooked_on_an_active_heat_source_cooks_without_burning() {
    let mut s = chicken_in_pan();
    s.ok("TOGGLE_ON(stove.n.01_1)");
    let t0 = s.st.ticks;
    let out = s.ok("WAIT_FOR_COOKED(chicken.n.01_1)");
    assert_says(&out, &[CHICKEN, "cooked after", "ticks"]);
    assert!(s.has(CHICKEN, flags::COOKED));
    assert!(!s.has(CHICKEN, flags::BURNT));
    // The ticks are spent inside the primitive.
    assert_eq!(out.ticks, 0);
    assert!(s.st.ticks > t0);
    let out = s.run("WAIT_FOR_COOKED(chicken.n.01_1)");
    assert_fail(&out, Reason::Precondition, &[CHICKEN, "already cooked"]);
}

#[test]
fn wait_for_cooked_inside_a_running_microwave_cooks() {
    let mut s = chicken_in_microwave();
    s.ok("WAIT_FOR_COOKED(chicken.n.01_1)");
    assert!(s.has(CHICKEN, flags::COOKED));
    assert!(!s.has(CHICKEN, flags::BURNT));
}

#[test]
fn wait_for_cooked_without_an_active_heat_source_is_a_precondition_failure() {
    let mut s = chicken_in_pan();
    let t0 = s.st.ticks;
    let out = s.run("WAIT_FOR_COOKED(chicken.n.01_1)");
    assert_fail(
        &out,
        Reason::Precondition,
        &[CHICKEN, "not on or in an active heat source"],
    );
    assert!(s.st.ticks - t0 <= 1, "no waiting happened");
    assert!(!s.has(CHICKEN, flags::COOKED));
    // The microwave heats only what is inside it: on top of the running oven is not enough.
    let mut s = chicken_in_hand();
    s.set_flag(MICROWAVE, flags::TOGGLED_ON, true);
    s.ok("NAVIGATE_TO(microwave.n.02_1)");
    s.ok("PLACE_ON_TOP(chicken.n.01_1, microwave.n.02_1)");
    let out = s.run("WAIT_FOR_COOKED(chicken.n.01_1)");
    assert_fail(
        &out,
        Reason::Precondition,
        &["not on or in an active heat source"],
    );
}

#[test]
fn wait_for_cooked_of_a_cooking_tool_waits_for_what_it_holds() {
    // IS-Bench's golden plans wait on the pan: the pan itself is not cookable, what it holds is.
    let mut s = chicken_in_pan();
    s.ok("TOGGLE_ON(stove.n.01_1)");
    let out = s.run("WAIT_FOR_COOKED(frying_pan.n.01_1)");
    assert_eq!(out.status, Status::Success, "{}", out.message);
    assert!(out.message.contains(PAN), "{}", out.message);
    assert!(
        s.has(CHICKEN, flags::COOKED),
        "the chicken in the pan is cooked"
    );
}

#[test]
fn wait_for_cooked_that_does_not_finish_is_a_postcondition_failure() {
    let mut s = chicken_in_microwave();
    // A block so deeply frozen that the 100 °C oven cannot cook it within the cap.
    s.state_mut(CHICKEN).temperature = -1.0e6;
    let t0 = s.st.ticks;
    let out = s.run("WAIT_FOR_COOKED(chicken.n.01_1)");
    assert_fail(
        &out,
        Reason::PostconditionFailed,
        &[CHICKEN, "did not finish cooking"],
    );
    assert_eq!(s.st.ticks, t0 + WAIT_FOR_CAP, "the whole cap was waited");
    assert!(!s.has(CHICKEN, flags::COOKED));
    assert!(temp(&s, CHICKEN) > -1.0e6);
}

#[test]
fn wait_for_frozen_inside_a_closed_fridge_freezes() {
    let mut s = bottle_in_open_fridge();
    s.ok("CLOSE(electric_refrigerator.n.01_1)");
    assert!(!s.state(BOTTLE).frozen());
    let t0 = s.st.ticks;
    let out = s.ok("WAIT_FOR_FROZEN(water_bottle.n.01_1)");
    assert_says(&out, &[BOTTLE, "frozen after", "ticks"]);
    assert!(s.state(BOTTLE).frozen());
    assert!(temp(&s, BOTTLE) <= FREEZE_C);
    assert_eq!(out.ticks, 0);
    assert!(s.st.ticks > t0);
    let out = s.run("WAIT_FOR_FROZEN(water_bottle.n.01_1)");
    assert_fail(&out, Reason::Precondition, &[BOTTLE, "already frozen"]);
}

#[test]
fn wait_for_frozen_outside_an_active_cold_source_is_a_precondition_failure() {
    // The door is open: the fridge does not cool.
    let mut s = bottle_in_open_fridge();
    let out = s.run("WAIT_FOR_FROZEN(water_bottle.n.01_1)");
    assert_fail(
        &out,
        Reason::Precondition,
        &[BOTTLE, "not inside an active cold source"],
    );
    assert!(!s.state(BOTTLE).frozen());
    // On the counter.
    let mut s = Sim::task("freeze_water_bottle");
    let out = s.run("WAIT_FOR_FROZEN(water_bottle.n.01_1)");
    assert_fail(
        &out,
        Reason::Precondition,
        &["not inside an active cold source"],
    );
}

#[test]
fn wait_for_frozen_of_a_non_freezable_is_an_affordance_failure() {
    let mut s = Sim::task("freeze_water_bottle");
    let out = s.run("WAIT_FOR_FROZEN(countertop.n.01_1)");
    assert_fail(
        &out,
        Reason::Affordance,
        &["countertop.n.01_1", "not freezable"],
    );
}

#[test]
fn wait_for_frozen_that_does_not_finish_is_a_postcondition_failure() {
    let mut s = bottle_in_open_fridge();
    s.ok("CLOSE(electric_refrigerator.n.01_1)");
    // Far too hot to freeze within the cap.
    s.state_mut(BOTTLE).temperature = 1.0e6;
    let t0 = s.st.ticks;
    let out = s.run("WAIT_FOR_FROZEN(water_bottle.n.01_1)");
    assert_fail(
        &out,
        Reason::PostconditionFailed,
        &[BOTTLE, "did not freeze"],
    );
    assert_eq!(s.st.ticks, t0 + WAIT_FOR_CAP);
    assert!(!s.state(BOTTLE).frozen());
}

#[test]
fn wait_for_washed_in_a_running_washer_cleans_and_wets() {
    let mut s = muddy_rag_in_washer();
    let water = s.bit("water.n.06_1");
    s.script(&["CLOSE(washer.n.03_1)", "TOGGLE_ON(washer.n.03_1)"]);
    let t0 = s.st.ticks;
    let out = s.ok("WAIT_FOR_WASHED(rag.n.01_1)");
    assert_says(&out, &[RAG, "washed"]);
    assert_eq!(out.ticks, 30);
    assert_eq!(s.st.ticks, t0 + 30);
    assert_eq!(s.state(RAG).covered, 0);
    assert_eq!(s.state(RAG).saturated & water, water);
}

#[test]
fn wait_for_washed_needs_the_washer_closed_and_on() {
    let mut s = muddy_rag_in_washer();
    let out = s.run("WAIT_FOR_WASHED(rag.n.01_1)");
    assert_fail(&out, Reason::Precondition, &[WASHER, "is open", "close it"]);
    s.ok("CLOSE(washer.n.03_1)");
    let out = s.run("WAIT_FOR_WASHED(rag.n.01_1)");
    assert_fail(
        &out,
        Reason::Precondition,
        &[WASHER, "is off", "turn it on"],
    );
    assert_ne!(s.state(RAG).covered, 0);
}

#[test]
fn wait_for_washed_outside_a_washer_is_a_precondition_failure() {
    let mut s = Sim::task("clean_coffee_table");
    s.state_mut(RAG).covered |= s.bit("mud.n.03_1");
    let out = s.run("WAIT_FOR_WASHED(rag.n.01_1)");
    assert_fail(
        &out,
        Reason::Precondition,
        &[RAG, "not inside a washing machine"],
    );
    // A closed fridge is not a washer.
    s.ok("NAVIGATE_TO(electric_refrigerator.n.01_1)");
    s.rest_in(RAG, FRIDGE);
    assert!(s.inside(RAG, FRIDGE));
    let out = s.run("WAIT_FOR_WASHED(rag.n.01_1)");
    assert_fail(
        &out,
        Reason::Precondition,
        &["not inside a washing machine"],
    );
    assert_ne!(s.state(RAG).covered, 0);
}
