//! The search the `belief` planner runs on its belief (`SearchOptions::believed`) takes its
//! goal-relevant objects from the goal and the state it starts from, not from the BDDL `:init`:
//! from the same state, two tasks that differ only in their `:init` give the same search (same
//! plan, nodes and pools). The privileged oracle's search does read `:init`, and there the same
//! two tasks give different pools (so the check can tell). (In the bundled tasks what `:init`
//! says about a hidden object never changes the pool: its container is named by the goal or a
//! safety condition, or is a heat or cold source; so the difference here is in what `:init`
//! says the fan stands on.)

#[path = "support/engine.rs"]
mod engine;

use dynaplan_agents::oracle::{self, SearchLimits, SearchOptions, Strategy};
use dynaplan_core::prelude::*;
use engine::*;
use std::sync::Arc;

/// `es` under a task whose `:init` lacks the literals naming `name` (but `inroom`).
fn without_init_about(es: &EpisodeStatic, name: &str) -> EpisodeStatic {
    let text = std::fs::read_to_string(&es.task.bddl_path).expect("the task's BDDL");
    let (start, end) = (text.find("(:init").unwrap(), text.find("(:goal").unwrap());
    let init: Vec<&str> = text[start..end]
        .lines()
        .filter(|l| l.contains(":init") || l.contains("inroom") || !l.contains(name))
        .collect();
    let new = format!(
        "{}{}\n    {}",
        &text[..start],
        init.join("\n").trim_end(),
        &text[end..]
    );
    let problem = dynaplan_bddl::parse_problem(&new, "b.bddl").expect("parses");
    let compiled = dynaplan_bddl::Compiled::new(&problem, "b.bddl").expect("compiles");
    assert!(compiled.init_literals().len() < es.task.compiled.init_literals().len());
    let mut task = (*es.task).clone();
    task.problem = problem;
    task.compiled = Arc::new(compiled);
    EpisodeStatic {
        task: Arc::new(task),
        ..es.clone()
    }
}

#[test]
fn the_believed_search_does_not_depend_on_init() {
    let lib = lib();
    // The fan stands on the desk; `:init` says so in a, not in b (nothing else names the desk).
    let s = episode(&lib, "clean_electric_fan", 3);
    let (a, st) = (s.data.clone(), s.init.clone());
    let b = without_init_about(&a, "desk.n.01_1");
    let reg = primitives();
    // Focused: no breadth-first pass, so the goal-relevant pool is what the search uses.
    let limits = SearchLimits {
        max_depth: 30,
        max_nodes: 20_000,
    };
    let focused = SearchOptions {
        strategy: Strategy::Focused { weight_tenths: 20 },
        ..SearchOptions::new(limits)
    };
    for opts in [focused.believed(), SearchOptions::new(limits).believed()] {
        let ra = oracle::plan_with_report(&reg, &a, &st, &opts);
        let rb = oracle::plan_with_report(&reg, &b, &st, &opts);
        assert_eq!(ra.plan, rb.plan, "{opts:?}");
        assert!(ra.plan.is_some(), "{opts:?}: solved");
        assert_eq!(
            (ra.outcome, ra.nodes, ra.expanded, ra.pool),
            (rb.outcome, rb.nodes, rb.expanded, rb.pool),
            "{opts:?}"
        );
    }
    // The privileged search's pool follows `:init`: without the literal, not the desk.
    let pa = oracle::plan_with_report(&reg, &a, &st, &focused);
    let pb = oracle::plan_with_report(&reg, &b, &st, &focused);
    assert_ne!(pa.pool, pb.pool, "the oracle's relevance reads :init");
    // The believed pool holds what the state relates the goal's objects to: the desk the fan
    // stands on, in both.
    let desk = Target::Obj(a.by_name["desk.n.01_1"]);
    let model = oracle::heuristic::GoalModel::new(&a.task);
    for es in [&a, &b] {
        let pool = oracle::relevant_pool_for(es, &model, &st, oracle::Relevance::Believed);
        assert!(pool.contains(&desk));
    }
    assert!(!oracle::relevant_pool(&b, &model).contains(&desk));
}
