//! The focused oracle strategy (`Strategy::Focused`, what `behavior solve` uses: weighted A*
//! without the default's breadth-first pass) on the tasks with 3, 6 and 12 movables of
//! `tests/fixtures/oracle_scale`: it solves each with far fewer nodes than the default spends
//! (whose breadth-first pass alone takes 5,000), its plans replay through the real primitives
//! to the completed task and an accepted DONE, and a search that ends without a plan reports
//! the state it rated closest, whose unmet goal literals `GoalModel::unmet` lists.

use dynaplan_agents::oracle::{self, SearchLimits, SearchOptions, SearchOutcome, Strategy};
use dynaplan_core::prelude::*;
use std::path::Path;

fn registry() -> PrimitiveRegistry {
    let mut reg = PrimitiveRegistry::default();
    dynaplan_skills::primitives::register_builtins(&mut reg);
    reg
}

const LIMITS: SearchLimits = SearchLimits {
    max_depth: 40,
    max_nodes: 8_000,
};

fn focused(limits: SearchLimits) -> SearchOptions {
    SearchOptions {
        strategy: Strategy::Focused { weight_tenths: 20 },
        ..SearchOptions::new(limits)
    }
}

#[test]
fn focused_oracle_solves_the_scale_fixtures_with_valid_plans() {
    let mut lib = dynaplan::load_library(&dynaplan::default_assets()).unwrap();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/oracle_scale");
    let combos = lib.add_tasks(&dir).unwrap();
    let reg = registry();
    for ci in combos {
        let name = lib.tasks[lib.combos[ci].task].name.clone();
        let s = dynaplan::runner::prepare_episode(&lib, &[ci], 0, 0).unwrap();
        let r = oracle::plan_with_report(&reg, &s.data, &s.init, &focused(LIMITS));
        assert_eq!(r.outcome, SearchOutcome::Solved, "{name}: {r:?}");
        let d = oracle::plan_with_report(&reg, &s.data, &s.init, &SearchOptions::new(LIMITS));
        assert_eq!(d.outcome, SearchOutcome::Solved, "{name}");
        if d.nodes > oracle::BFS_FIRST {
            assert!(r.nodes < d.nodes, "{name}: {} vs {}", r.nodes, d.nodes);
        }
        let plan = r.plan.unwrap();
        let mut st = s.init.clone();
        for a in &plan {
            let out = reg.run(
                &mut Exec {
                    st: &mut st,
                    es: &s.data,
                    mode: ExecMode::Symbolic,
                },
                a,
            );
            assert!(out.is_ok(), "{name}: {a} failed: {}", out.message);
            if a.primitive == "DONE" {
                assert!(out.done, "{name}: DONE not accepted");
            }
        }
        assert!(oracle::complete(&s.data, &st), "{name}");
        eprintln!("{name}: focused {} nodes, default {}", r.nodes, d.nodes);
    }
}

#[test]
fn an_unsolved_focused_search_reports_what_its_closest_state_misses() {
    let mut lib = dynaplan::load_library(&dynaplan::default_assets()).unwrap();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/oracle_scale");
    let combos = lib.add_tasks(&dir).unwrap();
    let ci = combos
        .clone()
        .find(|&c| lib.tasks[lib.combos[c].task].name == "tidy_kitchen_6")
        .unwrap();
    let s = dynaplan::runner::prepare_episode(&lib, &[ci], 0, 0).unwrap();
    let tiny = SearchLimits {
        max_depth: 40,
        max_nodes: 30,
    };
    let r = oracle::plan_with_report(&registry(), &s.data, &s.init, &focused(tiny));
    assert_eq!(r.outcome, SearchOutcome::Budget);
    let closest = r.closest.expect("a closest state");
    let model = oracle::heuristic::GoalModel::new(&s.data.task);
    let unmet = model.unmet(&s.data, &closest);
    assert!(!unmet.is_empty());
    // Each listed literal is a goal literal that does not hold there, printed with BDDL names.
    assert!(
        unmet.iter().all(|l| l.starts_with('(') && l.ends_with(')')),
        "{unmet:?}"
    );
    assert!(model.estimate(&s.data, &closest) > 0);
    // The start state misses at least as much as the closest state.
    assert!(model.estimate(&s.data, &s.init) >= model.estimate(&s.data, &closest));
}
