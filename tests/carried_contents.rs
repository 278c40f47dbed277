//! A carried container takes its contents along: the salmon put in the frying pan stays in the
//! pan while the robot holds the pan, walks to the counter and puts the pan down (before, only
//! the held object moved, and its contents were left floating where it had been).

#[path = "support/engine.rs"]
mod engine;
use dynaplan_core::prelude::*;
use engine::*;

#[test]
fn what_is_in_a_carried_container_moves_with_it() {
    let lib = lib();
    let spawn = episode(&lib, "fry_salmon", 0);
    let (es, mut st) = (&*spawn.data, spawn.init.clone());
    let reg = primitives();
    let (salmon, pan) = (obj_id(es, "salmon.n.03_1"), obj_id(es, "frying_pan.n.01_1"));
    for a in [
        "NAVIGATE_TO(salmon.n.03_1)",
        "GRASP(salmon.n.03_1)",
        "NAVIGATE_TO(frying_pan.n.01_1)",
        "PLACE_ON_TOP(salmon.n.03_1, frying_pan.n.01_1)",
    ] {
        step_ok(&reg, es, &mut st, &act(a));
    }
    let in_pan = |st: &SimState| st.inside(es, salmon, pan) || st.on_top(es, salmon, pan);
    assert!(in_pan(&st), "the salmon is in the pan");
    let offset = |st: &SimState| st.objs[salmon as usize].pose.pos - st.objs[pan as usize].pose.pos;
    let before = offset(&st);
    let start = st.objs[salmon as usize].pose.pos;
    step_ok(&reg, es, &mut st, &act("GRASP(frying_pan.n.01_1)"));
    assert!(
        (offset(&st) - before).norm() < 1e-4,
        "lifting the pan lifts the salmon with it"
    );
    step_ok(&reg, es, &mut st, &act("NAVIGATE_TO(countertop.n.01_1)"));
    assert!((offset(&st) - before).norm() < 1e-4, "and carries it");
    step_ok(
        &reg,
        es,
        &mut st,
        &act("PLACE_ON_TOP(frying_pan.n.01_1, countertop.n.01_1)"),
    );
    assert!(
        in_pan(&st),
        "the salmon is still in the pan where the pan was put down"
    );
    assert!(st.on_top(es, pan, obj_id(es, "countertop.n.01_1")));
    assert!(
        (st.objs[salmon as usize].pose.pos - start).norm() > 0.05,
        "the salmon went along"
    );
}
