//! The oracle search's successor function (`oracle::Expander`) computes each successor with
//! less work than executing the primitive (geometry copied where a pose is unchanged, supports
//! and containers derived from the parent's, heat transfer on relations computed once), but it
//! must give exactly what executing gives: along the oracle's own plan of every fourth bundled
//! combination (seed 0, episode 0; plans that heat, cool, open, fill and carry), every successor
//! of every state on the plan is compared, bit for bit, with `PrimitiveRegistry::run` (the
//! primitive and `thermal::advance`) from the same state, and its key with `abstract_key`.

use dynaplan_agents::oracle::{self, Expander, SearchLimits};
use dynaplan_core::prelude::*;

/// Every bit of a snapshot that a search or a key can read.
fn bits(st: &SimState) -> Vec<u32> {
    let mut v = vec![];
    for o in &st.objs {
        let (p, r) = (o.pose.pos, o.pose.rot.coords);
        v.extend([p.x, p.y, p.z, r.x, r.y, r.z, r.w, o.state.temperature].map(f32::to_bits));
        let s = &o.state;
        v.extend([s.flags, s.covered, s.saturated, s.filled, s.contains].map(u32::from));
    }
    v.extend([st.robot.x, st.robot.y, st.robot.yaw].map(f32::to_bits));
    v.push(st.robot.held.map_or(u32::MAX, u32::from));
    v.push(st.ticks);
    v
}

#[test]
fn every_successor_is_what_executing_the_primitive_gives() {
    let lib = dynaplan::load_library(&dynaplan::default_assets()).unwrap();
    let mut reg = PrimitiveRegistry::default();
    dynaplan_skills::primitives::register_builtins(&mut reg);
    let (mut states, mut successors, mut heated) = (0usize, 0usize, 0usize);
    for ci in (0..lib.combos.len()).step_by(4) {
        let name = &lib.tasks[lib.combos[ci].task].name;
        let s = dynaplan::runner::prepare_episode(&lib, &[ci], 0, 0).expect("grounds");
        let (es, root) = (&s.data, &s.init);
        let plan = oracle::plan(&reg, es, root, SearchLimits::default())
            .unwrap_or_else(|| panic!("{name}: the oracle solves it"));
        let pool = oracle::task_pool(es);
        let mut ex = Expander::new(&reg, es, root);
        let mut cur = root.clone();
        for step in &plan {
            let succ = ex.successors(&cur, &pool);
            assert!(
                !succ.is_empty() || step.primitive == "DONE",
                "{name}: no successor"
            );
            for (a, next, key) in &succ {
                let mut want = cur.clone();
                let out = reg.run(
                    &mut Exec {
                        st: &mut want,
                        es,
                        mode: ExecMode::Symbolic,
                    },
                    a,
                );
                assert!(out.is_ok(), "{name}: {a} is a successor but fails when run");
                assert_eq!(bits(next), bits(&want), "{name}: {a} from step {states}");
                assert_eq!(*key, oracle::abstract_key(es, &want), "{name}: key of {a}");
                if want
                    .objs
                    .iter()
                    .zip(&cur.objs)
                    .any(|(w, c)| w.state.temperature != c.state.temperature)
                {
                    heated += 1;
                }
                successors += 1;
            }
            states += 1;
            if step.primitive == "DONE" {
                break;
            }
            let out = reg.run(
                &mut Exec {
                    st: &mut cur,
                    es,
                    mode: ExecMode::Symbolic,
                },
                step,
            );
            assert!(out.is_ok(), "{name}: plan step {step} fails");
        }
    }
    eprintln!("{states} states, {successors} successors compared, {heated} changed a temperature");
    assert!(successors > 1_000, "a real sample: {successors}");
    assert!(heated > 0, "some successors change a temperature");
}
