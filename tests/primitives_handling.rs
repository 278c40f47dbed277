//! GRASP, RELEASE, PLACE_ON_TOP and PLACE_INSIDE: their effects on the hand and the derived
//! relations, and every failure each can return (AFFORDANCE, PRECONDITION, OUT_OF_RANGE,
//! SAMPLING_FAILED, INVALID_ACTION) with a message naming the violated condition.

mod primitives_support;

use primitives_support::*;

const RAG: &str = "rag.n.01_1";
const COUNTER: &str = "countertop.n.01_1";
const CHICKEN: &str = "chicken.n.01_1";
const PAN: &str = "frying_pan.n.01_1";
const FRIDGE: &str = "electric_refrigerator.n.01_1";
const MICROWAVE: &str = "microwave.n.02_1";
const MILK: &str = "bottle__of__milk.n.01_1";

/// Poses of every object and the hand: what a failed manipulation must leave untouched.
fn layout(s: &Sim) -> (Vec<Pose>, Option<ObjId>) {
    (s.st.objs.iter().map(|o| o.pose).collect(), s.held())
}

/// cook_chicken with the chicken taken out of the fridge (fridge left open) and held at the
/// microwave.
fn chicken_at_microwave() -> Sim {
    let mut s = Sim::task("cook_chicken");
    s.script(&[
        "NAVIGATE_TO(chicken.n.01_1)",
        "OPEN(electric_refrigerator.n.01_1)",
        "GRASP(chicken.n.01_1)",
        "NAVIGATE_TO(microwave.n.02_1)",
    ]);
    s
}

#[test]
fn grasp_takes_the_object_into_the_hand() {
    let mut s = Sim::task("clean_coffee_table");
    assert!(s.on_top(RAG, COUNTER));
    s.ok("NAVIGATE_TO(rag.n.01_1)");
    let out = s.ok("GRASP(rag.n.01_1)");
    assert_says(&out, &["holding", RAG]);
    assert_eq!(s.held(), Some(s.id(RAG)));
    // Held objects ride at the hand and take part in no support relation.
    let hand = hand_point(&s.st.robot, &s.es.robot);
    let pos = s.st.objs[s.id(RAG) as usize].pose.pos;
    assert!(
        (pos - hand).norm() < 1e-4,
        "held rag at {pos:?}, hand at {hand:?}"
    );
    assert!(!s.on_top(RAG, COUNTER));
}

#[test]
fn grasp_of_a_fixture_is_an_affordance_failure() {
    let mut s = Sim::task("clean_coffee_table");
    s.ok("NAVIGATE_TO(countertop.n.01_1)");
    let out = s.run("GRASP(countertop.n.01_1)");
    assert_fail(&out, Reason::Affordance, &[COUNTER, "fixed in place"]);
    let out = s.run("GRASP(floor.n.01_1)");
    assert_fail(
        &out,
        Reason::Affordance,
        &["floor.n.01_1", "cannot be picked up"],
    );
    assert_eq!(s.held(), None);
}

#[test]
fn grasp_with_a_full_hand_is_a_precondition_failure() {
    let mut s = Sim::task("cook_chicken");
    s.script(&["NAVIGATE_TO(frying_pan.n.01_1)", "GRASP(frying_pan.n.01_1)"]);
    let out = s.run("GRASP(frying_pan.n.01_1)");
    assert_fail(&out, Reason::Precondition, &["already holding", PAN]);
    let out = s.run("GRASP(chicken.n.01_1)");
    assert_fail(&out, Reason::Precondition, &["hand is full", PAN]);
    assert_eq!(s.held(), Some(s.id(PAN)));
}

#[test]
fn grasp_inside_a_closed_container_needs_it_opened() {
    let mut s = Sim::task("cook_chicken");
    s.ok("NAVIGATE_TO(chicken.n.01_1)");
    assert!(s.inside(CHICKEN, FRIDGE));
    let out = s.run("GRASP(chicken.n.01_1)");
    assert_fail(
        &out,
        Reason::Precondition,
        &[CHICKEN, FRIDGE, "closed", "open it"],
    );
    assert_eq!(s.held(), None);
    s.ok("OPEN(electric_refrigerator.n.01_1)");
    s.ok("GRASP(chicken.n.01_1)");
    assert_eq!(s.held(), Some(s.id(CHICKEN)));
    assert!(!s.inside(CHICKEN, FRIDGE));
}

#[test]
fn grasp_out_of_reach_names_the_object() {
    // store_milk starts the humanoid in the living room, the milk is on the kitchen counter.
    let mut s = Sim::task("store_milk");
    assert!(!s.in_reach(MILK));
    let out = s.run("GRASP(bottle__of__milk.n.01_1)");
    assert_fail(
        &out,
        Reason::OutOfRange,
        &[MILK, "out of reach", "navigate"],
    );
    assert_eq!(s.held(), None);
}

#[test]
fn release_drops_the_object_onto_the_surface_below_the_hand() {
    let mut s = Sim::task("clean_coffee_table");
    s.script(&[
        "NAVIGATE_TO(rag.n.01_1)",
        "GRASP(rag.n.01_1)",
        "NAVIGATE_TO(coffee_table.n.01_1)",
    ]);
    // Stand so that the hand (0.75 m up) is over the low coffee table (0.45 m).
    let table = s.aabb("coffee_table.n.01_1");
    let (yaw, h) = (std::f32::consts::FRAC_PI_2, s.es.robot.hand_hold);
    let want = Vec3::new(table.center().x, table.min.y + 0.15, 0.0);
    let (sn, cs) = yaw.sin_cos();
    s.st.robot.x = want.x - (cs * h.x - sn * h.y);
    s.st.robot.y = want.y - (sn * h.x + cs * h.y);
    s.st.robot.yaw = yaw;
    let hand = hand_point(&s.st.robot, &s.es.robot);
    assert!(table.contains_xy(&hand) && hand.z > table.max.z);
    let out = s.ok("RELEASE()");
    assert_says(&out, &["released", RAG]);
    assert_eq!(s.held(), None);
    assert!(s.on_top(RAG, "coffee_table.n.01_1"));
    // Physics settles the released object, with no relation to keep.
    assert_eq!(out.settle, vec![(s.id(RAG), None)]);
}

#[test]
fn release_with_an_empty_hand_is_a_precondition_failure() {
    let mut s = Sim::task("clean_coffee_table");
    let out = s.run("RELEASE()");
    assert_fail(
        &out,
        Reason::Precondition,
        &["hand is empty", "nothing to release"],
    );
}

#[test]
fn release_in_front_of_a_counter_does_not_bury_the_object_in_it() {
    let mut s = Sim::task("clean_coffee_table");
    s.script(&["NAVIGATE_TO(rag.n.01_1)", "GRASP(rag.n.01_1)", "RELEASE()"]);
    let rag = s.aabb(RAG).shrink(0.003);
    for (i, o) in s.es.objs.iter().enumerate() {
        if o.kind != ObjKind::Fixture {
            continue;
        }
        let g = s.st.geom(&s.es, i as ObjId);
        let in_cavity = g.interior.is_some_and(|c| c.contains_point(&rag.center()));
        assert!(
            in_cavity || !g.aabb.overlaps(&rag),
            "released rag {rag:?} lies inside the solid {}",
            o.name
        );
    }
}

#[test]
fn place_on_top_puts_the_held_object_on_the_support() {
    let mut s = Sim::task("clean_coffee_table");
    s.script(&[
        "NAVIGATE_TO(rag.n.01_1)",
        "GRASP(rag.n.01_1)",
        "NAVIGATE_TO(sink.n.01_1)",
    ]);
    let out = s.ok("PLACE_ON_TOP(rag.n.01_1, sink.n.01_1)");
    assert_says(&out, &["placed", RAG, "on", "sink.n.01_1"]);
    assert_eq!(s.held(), None);
    assert!(s.on_top(RAG, "sink.n.01_1"));
    assert!(!s.on_top(RAG, COUNTER));
    let (rag, sink) = (s.id(RAG), s.id("sink.n.01_1"));
    assert_eq!(out.settle, vec![(rag, Some(Relation::OnTop(rag, sink)))]);
}

#[test]
fn place_on_top_with_an_empty_hand_picks_and_places() {
    let mut s = Sim::task("cook_chicken");
    s.ok("NAVIGATE_TO(frying_pan.n.01_1)");
    assert!(s.in_reach(PAN) && s.in_reach("stove.n.01_1"));
    assert!(s.on_top(PAN, "stove.n.01_1"));
    let before = s.aabb(PAN);
    s.ok("PLACE_ON_TOP(frying_pan.n.01_1, sink.n.01_1)");
    assert_eq!(s.held(), None);
    assert!(s.on_top(PAN, "sink.n.01_1"));
    assert!(!s.on_top(PAN, "stove.n.01_1"));
    assert_ne!(before, s.aabb(PAN));
}

#[test]
fn place_of_a_fixture_or_onto_itself_is_rejected() {
    let mut s = Sim::task("clean_coffee_table");
    s.ok("NAVIGATE_TO(rag.n.01_1)");
    let out = s.run("PLACE_ON_TOP(countertop.n.01_1, sink.n.01_1)");
    assert_fail(&out, Reason::Affordance, &[COUNTER, "fixed in place"]);
    let out = s.run("PLACE_INSIDE(sink.n.01_1, cabinet.n.01_1)");
    assert_fail(&out, Reason::Affordance, &["sink.n.01_1", "fixed in place"]);
    s.ok("GRASP(rag.n.01_1)");
    let out = s.run("PLACE_ON_TOP(rag.n.01_1, rag.n.01_1)");
    assert_fail(&out, Reason::InvalidAction, &[RAG, "itself"]);
    let out = s.run("PLACE_INSIDE(rag.n.01_1, rag.n.01_1)");
    assert_fail(&out, Reason::InvalidAction, &[RAG, "itself"]);
    assert_eq!(s.held(), Some(s.id(RAG)));
}

#[test]
fn place_with_the_hand_holding_something_else_is_a_precondition_failure() {
    let mut s = Sim::task("cook_chicken");
    s.script(&[
        "NAVIGATE_TO(frying_pan.n.01_1)",
        "GRASP(frying_pan.n.01_1)",
        "NAVIGATE_TO(chicken.n.01_1)",
        "OPEN(electric_refrigerator.n.01_1)",
    ]);
    let before = layout(&s);
    let out = s.run("PLACE_ON_TOP(chicken.n.01_1, countertop.n.01_1)");
    assert_fail(&out, Reason::Precondition, &["hand is full", PAN, CHICKEN]);
    let out = s.run("PLACE_INSIDE(chicken.n.01_1, electric_refrigerator.n.01_1)");
    assert_fail(&out, Reason::Precondition, &["hand is full", PAN, CHICKEN]);
    assert_eq!(layout(&s), before);
}

#[test]
fn place_from_a_closed_container_needs_it_opened() {
    let mut s = Sim::task("cook_chicken");
    s.ok("NAVIGATE_TO(chicken.n.01_1)");
    let out = s.run("PLACE_ON_TOP(chicken.n.01_1, countertop.n.01_1)");
    assert_fail(&out, Reason::Precondition, &[CHICKEN, FRIDGE, "closed"]);
    assert!(s.inside(CHICKEN, FRIDGE));
}

#[test]
fn place_on_top_out_of_reach_names_what_is_too_far() {
    // Empty hand: the object itself must be in reach.
    let mut s = Sim::task("store_milk");
    let out = s.run("PLACE_ON_TOP(bottle__of__milk.n.01_1, coffee_table.n.01_1)");
    assert_fail(&out, Reason::OutOfRange, &[MILK, "out of reach"]);
    // Holding it: the destination must be in reach.
    s.script(&[
        "NAVIGATE_TO(bottle__of__milk.n.01_1)",
        "GRASP(bottle__of__milk.n.01_1)",
    ]);
    let before = layout(&s);
    let out = s.run("PLACE_ON_TOP(bottle__of__milk.n.01_1, coffee_table.n.01_1)");
    assert_fail(
        &out,
        Reason::OutOfRange,
        &["coffee_table.n.01_1", "out of reach"],
    );
    assert_eq!(layout(&s), before);
}

#[test]
fn place_on_top_out_of_reach_when_only_the_support_edge_is_reachable() {
    let mut s = Sim::task("clean_coffee_table");
    s.script(&["NAVIGATE_TO(rag.n.01_1)", "GRASP(rag.n.01_1)"]);
    // Face the counter from the front and back off until its edge is at the limit of reach:
    // the counter is touchable, but every free spot on it lies a few centimetres further in.
    let counter = s.aabb(COUNTER);
    let held = s.held();
    let at = |y: f32| RobotState {
        x: 1.6,
        y,
        yaw: -std::f32::consts::FRAC_PI_2,
        held,
    };
    let mut y = counter.max.y;
    while s.es.robot.reaches(&at(y + 0.001), &counter) {
        y += 0.001;
    }
    s.st.robot = at(y);
    assert!(s.in_reach(COUNTER));
    let before = layout(&s);
    let out = s.run("PLACE_ON_TOP(rag.n.01_1, countertop.n.01_1)");
    assert_fail(
        &out,
        Reason::OutOfRange,
        &["free space", COUNTER, "out of reach"],
    );
    assert_eq!(layout(&s), before, "the rag stays in the hand");
}

#[test]
fn place_on_top_of_a_full_surface_is_a_sampling_failure() {
    let mut s = chicken_at_microwave();
    // The pan covers the microwave's top: no footprint for the chicken is left free.
    s.rest_on(PAN, MICROWAVE);
    assert!(s.on_top(PAN, MICROWAVE));
    let before = layout(&s);
    let out = s.run("PLACE_ON_TOP(chicken.n.01_1, microwave.n.02_1)");
    assert_fail(
        &out,
        Reason::SamplingFailed,
        &["no free space", MICROWAVE, CHICKEN],
    );
    assert_eq!(layout(&s), before, "the chicken stays in the hand");
    // With the top cleared the same call succeeds.
    s.rest_on(PAN, "stove.n.01_1");
    s.ok("PLACE_ON_TOP(chicken.n.01_1, microwave.n.02_1)");
    assert!(s.on_top(CHICKEN, MICROWAVE));
}

#[test]
fn place_inside_a_closed_container_is_a_precondition_failure() {
    let mut s = Sim::task("store_milk");
    s.script(&[
        "NAVIGATE_TO(bottle__of__milk.n.01_1)",
        "GRASP(bottle__of__milk.n.01_1)",
        "NAVIGATE_TO(electric_refrigerator.n.01_1)",
    ]);
    let before = layout(&s);
    let out = s.run("PLACE_INSIDE(bottle__of__milk.n.01_1, electric_refrigerator.n.01_1)");
    assert_fail(&out, Reason::Precondition, &[FRIDGE, "closed", "open it"]);
    assert_eq!(layout(&s), before);
    s.ok("OPEN(electric_refrigerator.n.01_1)");
    let out = s.ok("PLACE_INSIDE(bottle__of__milk.n.01_1, electric_refrigerator.n.01_1)");
    assert_says(&out, &["placed", MILK, "inside", FRIDGE]);
    assert_eq!(s.held(), None);
    assert!(s.inside(MILK, FRIDGE));
    let (m, f) = (s.id(MILK), s.id(FRIDGE));
    assert_eq!(out.settle, vec![(m, Some(Relation::Inside(m, f)))]);
}

#[test]
fn place_inside_a_non_container_is_an_affordance_failure() {
    let mut s = Sim::task("store_milk");
    s.script(&[
        "NAVIGATE_TO(bottle__of__milk.n.01_1)",
        "GRASP(bottle__of__milk.n.01_1)",
    ]);
    let out = s.run("PLACE_INSIDE(bottle__of__milk.n.01_1, countertop.n.01_1)");
    assert_fail(&out, Reason::Affordance, &[COUNTER, "not a container"]);
    assert_eq!(s.held(), Some(s.id(MILK)));
}

#[test]
fn place_inside_out_of_reach_names_the_container() {
    let mut s = Sim::task("store_milk");
    s.script(&[
        "NAVIGATE_TO(bottle__of__milk.n.01_1)",
        "GRASP(bottle__of__milk.n.01_1)",
    ]);
    s.set_flag(FRIDGE, flags::OPEN, true);
    s.ok("NAVIGATE_TO(sofa.n.01_1)");
    let out = s.run("PLACE_INSIDE(bottle__of__milk.n.01_1, electric_refrigerator.n.01_1)");
    assert_fail(&out, Reason::OutOfRange, &[FRIDGE, "out of reach"]);
    assert_eq!(s.held(), Some(s.id(MILK)));
    // Empty hand: the object must be in reach too.
    let mut s = Sim::task("store_milk");
    s.set_flag(FRIDGE, flags::OPEN, true);
    let out = s.run("PLACE_INSIDE(bottle__of__milk.n.01_1, electric_refrigerator.n.01_1)");
    assert_fail(&out, Reason::OutOfRange, &[MILK, "out of reach"]);
}

#[test]
fn place_inside_a_full_cavity_is_a_sampling_failure() {
    let mut s = chicken_at_microwave();
    s.set_flag(MICROWAVE, flags::OPEN, true);
    // The pan fills the microwave's cavity floor.
    s.rest_in(PAN, MICROWAVE);
    assert!(s.inside(PAN, MICROWAVE));
    let before = layout(&s);
    let out = s.run("PLACE_INSIDE(chicken.n.01_1, microwave.n.02_1)");
    assert_fail(
        &out,
        Reason::SamplingFailed,
        &["no free space inside", MICROWAVE, CHICKEN],
    );
    assert_eq!(layout(&s), before, "the chicken stays in the hand");
    s.rest_on(PAN, "stove.n.01_1");
    s.ok("PLACE_INSIDE(chicken.n.01_1, microwave.n.02_1)");
    assert!(s.inside(CHICKEN, MICROWAVE));
}
