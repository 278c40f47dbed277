//! Over every bundled task-scene combination (seed 0, episode 0), the heuristic oracle finds a
//! plan wherever breadth-first search does, its plan replays through the real primitives to
//! the completed task, and it is never shorter than the breadth-first optimum (a check that
//! both searches count the same thing). Prints how many plans got longer and by how much.

use dynaplan_agents::oracle::{self, SearchLimits, SearchOptions};
use dynaplan_core::prelude::*;

#[test]
fn heuristic_plans_are_valid_and_compared_with_the_bfs_optimum() {
    let lib = dynaplan::load_library(&dynaplan::default_assets()).unwrap();
    let mut reg = PrimitiveRegistry::default();
    dynaplan_skills::primitives::register_builtins(&mut reg);
    let limits = SearchLimits::default();
    let (mut same, mut longer, mut extra, mut worst) = (0, 0, 0, 0);
    let (mut h_nodes, mut b_nodes) = (0usize, 0usize);
    for ci in 0..lib.combos.len() {
        let name = &lib.tasks[lib.combos[ci].task].name;
        let s = dynaplan::runner::prepare_episode(&lib, &[ci], 0, 0).expect("grounds");
        let (es, st) = (&s.data, &s.init);
        let b = oracle::plan_with_report(&reg, es, st, &SearchOptions::bfs(limits));
        let h = oracle::plan_with_report(&reg, es, st, &SearchOptions::new(limits));
        let bp = b.plan.expect("bfs solves every bundled combination");
        let hp = h
            .plan
            .unwrap_or_else(|| panic!("{name} (combo {ci}): heuristic unsolved: {:?}", h.outcome));
        // Valid: every step works, the task is complete before DONE.
        let mut x = st.clone();
        for a in &hp[..hp.len() - 1] {
            let out = reg.run(
                &mut Exec {
                    st: &mut x,
                    es,
                    mode: ExecMode::Symbolic,
                },
                a,
            );
            assert!(out.is_ok(), "{name}: {a} failed: {}", out.message);
        }
        assert!(
            oracle::complete(es, &x),
            "{name}: heuristic plan incomplete"
        );
        assert_eq!(hp.last().unwrap().primitive, "DONE");
        assert!(hp.len() >= bp.len(), "{name}: shorter than breadth-first");
        h_nodes += h.nodes;
        b_nodes += b.nodes;
        if hp.len() == bp.len() {
            same += 1;
        } else {
            longer += 1;
            extra += hp.len() - bp.len();
            worst = worst.max(hp.len() - bp.len());
            eprintln!("{name} (combo {ci}): {} vs optimum {}", hp.len(), bp.len());
        }
    }
    eprintln!(
        "{} combinations: {same} as short as breadth-first, {longer} longer by {extra} steps in \
         total (at most {worst}); nodes generated: heuristic {h_nodes}, breadth-first {b_nodes}",
        lib.combos.len()
    );
}
