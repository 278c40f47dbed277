//! [`Strategy::Focused`](super::Strategy::Focused): the oracle for large scenes (BEHAVIOR-1K
//! activities in synthesized scenes, a dozen or more objects). Episodes keep the default
//! strategy; `behavior solve` asks for this one.
//!
//! It is the default strategy without its breadth-first pass: breadth-first search over a
//! dozen objects exhausts its 5,000 nodes without a plan, so the whole budget goes to the
//! weighted A* passes (the goal-relevant objects first, every task object when that space is
//! exhausted). Measured on the every-4th BEHAVIOR-1K sample (docs/results.md §7), the options
//! tried beside it did worse and were dropped: a state-aware literal cost (reach, hand),
//! deferred evaluation with preferred actions, and states merged by what the robot reaches
//! instead of its grid cell. Plans are found by executing the real primitives, so they are
//! valid.

use super::heuristic::GoalModel;
use super::{
    Pass, SearchOptions, SearchOutcome, SearchReport, relevant_pool_for, search, task_pool,
};
use dynaplan_core::prelude::*;
use std::time::Instant;

/// The focused search from `st` (not yet complete: the caller checks).
pub(super) fn plan(
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    st: &SimState,
    weight_tenths: u32,
    opts: &SearchOptions,
    deadline: Option<Instant>,
) -> SearchReport {
    let limits = opts.limits;
    let full = task_pool(es);
    let model = GoalModel::new(&es.task);
    let pool = relevant_pool_for(es, &model, st, opts.relevance);
    let pass = |pool| Pass::new(pool, Some(&model), weight_tenths);
    let mut r = search(
        reg,
        es,
        st,
        &pass(&pool),
        limits,
        limits.max_nodes,
        deadline,
    );
    r.pruned = true;
    r.pool = (pool.len(), full.len());
    if r.outcome == SearchOutcome::Exhausted && pool.len() < full.len() {
        let left = limits.max_nodes.saturating_sub(r.nodes);
        let mut r2 = search(reg, es, st, &pass(&full), limits, left, deadline);
        r2.nodes += r.nodes;
        r2.expanded += r.expanded;
        r2.pool = r.pool;
        r2.pruned = false;
        return r2;
    }
    r
}
