//! The heuristic oracle solves tasks with 3, 6 and 12 movables (fixtures in
//! `tests/fixtures/oracle_scale`, run in the bundled `house_a`) within a node budget that
//! breadth-first search runs out of; its plans replay through the real primitives to the
//! completed task and an accepted DONE, the same inputs give the same plan, and a budget that
//! is too small ends in an explicit "unsolved: budget".

use dynaplan_agents::oracle::{self, SearchLimits, SearchOptions, SearchOutcome};
use dynaplan_core::prelude::*;
use std::path::Path;

fn registry() -> PrimitiveRegistry {
    let mut reg = PrimitiveRegistry::default();
    dynaplan_skills::primitives::register_builtins(&mut reg);
    reg
}

fn fixture_lib() -> (Library, std::ops::Range<usize>) {
    let mut lib = dynaplan::load_library(&dynaplan::default_assets()).unwrap();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/oracle_scale");
    let combos = lib.add_tasks(&dir).expect("fixture tasks load");
    (lib, combos)
}

/// Replays `plan` symbolically; every step must work and the task be complete before DONE.
fn replays(reg: &PrimitiveRegistry, es: &EpisodeStatic, st: &SimState, plan: &[Action]) {
    let mut s = st.clone();
    let (last, body) = plan.split_last().expect("a plan");
    assert_eq!(last.primitive, "DONE");
    for a in body {
        let out = reg.run(
            &mut Exec {
                st: &mut s,
                es,
                mode: ExecMode::Symbolic,
            },
            a,
        );
        assert!(out.is_ok(), "{a} failed: {}", out.message);
    }
    assert!(
        oracle::complete(es, &s),
        "the plan does not complete the task"
    );
    let out = reg.run(
        &mut Exec {
            st: &mut s,
            es,
            mode: ExecMode::Symbolic,
        },
        last,
    );
    assert!(
        out.is_ok() && out.done,
        "DONE not accepted: {}",
        out.message
    );
}

const LIMITS: SearchLimits = SearchLimits {
    max_depth: 40,
    max_nodes: 8_000,
};

#[test]
fn heuristic_oracle_solves_three_six_and_twelve_movables() {
    let (lib, combos) = fixture_lib();
    let reg = registry();
    let mut seen = 0;
    for ci in combos {
        let task = &lib.tasks[lib.combos[ci].task];
        let s = dynaplan::runner::prepare_episode(&lib, &[ci], 0, 0).expect("grounds");
        let movables = s
            .data
            .objs
            .iter()
            .filter(|o| o.task_object && o.kind == ObjKind::Movable)
            .count();
        let r = oracle::plan_with_report(&reg, &s.data, &s.init, &SearchOptions::new(LIMITS));
        assert_eq!(r.outcome, SearchOutcome::Solved, "{}: {r:?}", task.name);
        let plan = r.plan.clone().unwrap();
        replays(&reg, &s.data, &s.init, &plan);
        // Deterministic: the same inputs give the same plan and the same search.
        let again = oracle::plan_with_report(&reg, &s.data, &s.init, &SearchOptions::new(LIMITS));
        assert_eq!(again.plan.as_ref(), Some(&plan));
        assert_eq!(again.nodes, r.nodes);
        // No longer than the hand-written reference by more than a few steps.
        assert!(
            plan.len() <= task.sidecar.reference_plan.len() + 4,
            "{}: {} steps vs reference {}",
            task.name,
            plan.len(),
            task.sidecar.reference_plan.len()
        );
        eprintln!(
            "{}: {movables} movables, plan {} (reference {}), {} nodes, pool {:?}",
            task.name,
            plan.len(),
            task.sidecar.reference_plan.len(),
            r.nodes,
            r.pool
        );
        seen += 1;
    }
    assert_eq!(seen, 3);
}

#[test]
fn breadth_first_runs_out_of_the_same_budget_on_six_movables() {
    let (lib, combos) = fixture_lib();
    let reg = registry();
    let ci = combos
        .clone()
        .find(|&c| lib.tasks[lib.combos[c].task].name == "tidy_kitchen_6")
        .unwrap();
    let s = dynaplan::runner::prepare_episode(&lib, &[ci], 0, 0).unwrap();
    let r = oracle::plan_with_report(&reg, &s.data, &s.init, &SearchOptions::bfs(LIMITS));
    assert_eq!(r.outcome, SearchOutcome::Budget);
    assert!(r.plan.is_none());
    assert_eq!(r.nodes, LIMITS.max_nodes);
}

#[test]
fn a_budget_too_small_is_reported_as_unsolved_budget() {
    let (lib, combos) = fixture_lib();
    let reg = registry();
    let ci = combos.start;
    let s = dynaplan::runner::prepare_episode(&lib, &[ci], 0, 0).unwrap();
    let tiny = SearchLimits {
        max_depth: 40,
        max_nodes: 50,
    };
    let r = oracle::plan_with_report(&reg, &s.data, &s.init, &SearchOptions::new(tiny));
    assert_eq!(r.outcome, SearchOutcome::Budget);
    assert!(r.plan.is_none());
    assert!(r.nodes <= 50);
    // Too shallow for any plan: the space within the depth is exhausted.
    let shallow = SearchLimits {
        max_depth: 2,
        max_nodes: 100_000,
    };
    let r = oracle::plan_with_report(&reg, &s.data, &s.init, &SearchOptions::new(shallow));
    assert_eq!(r.outcome, SearchOutcome::Exhausted);
}
