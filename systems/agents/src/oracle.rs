//! The privileged `oracle` planner: search over symbolic snapshots with the real primitive
//! implementations (symbolic mode), for a plan that reaches the goal plus the task's
//! termination-safety conditions without breaking a process-safety condition at its trigger.
//! States are merged by their relational abstraction ([`abstract_key`]: supports, containers,
//! hand, flags, thermal bands, robot cell).
//!
//! Two strategies share the successor function:
//! - [`Strategy::Heuristic`] (the default): weighted A* (f = g + w·h) with the goal-distance
//!   estimate of [`heuristic::GoalModel`], over the goal-relevant objects only
//!   ([`heuristic::GoalModel::relevant`]); when that restricted space is exhausted without a
//!   plan, the search runs again over every task object. A state reached again by a shorter
//!   path is reopened. Plans are valid (they are found by executing the real primitives) but
//!   need not be shortest.
//! - [`Strategy::Bfs`]: breadth-first search over every task object; shortest in primitive
//!   count (the first path to reach an abstract state is the one kept). Kept for tests and as
//!   the reference the heuristic plans are measured against.
//!
//! Both stop at a node budget ([`SearchLimits::max_nodes`], deterministic). Offline tools
//! (`validate`) may add a wall-clock guard ([`SearchOptions::with_time_guard`]); the searches
//! inside episodes (planners, guard, perturber) never do, since a guard that fires on a loaded
//! machine would make the same seed give a different trajectory. [`plan_with_report`] says how
//! a search ended ([`SearchOutcome`]). Also the distance-to-goal used by metrics.

mod cache;
mod derived;
mod expand;
mod focused;
pub mod heuristic;

pub use cache::{SearchCache, SearchCacheStats};
pub use derived::removable;
pub use expand::{Expander, abstract_key};
pub use heuristic::Relevance;

use dynaplan_core::assets::{TaskDef, When};
use dynaplan_core::geom::BodyGeom;
use dynaplan_core::prelude::*;
use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};
use std::ops::ControlFlow;
use std::time::{Duration, Instant};

/// Search limits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct SearchLimits {
    /// Longest plan considered (primitives before DONE).
    pub max_depth: usize,
    /// States generated before the search gives up ("unsolved: budget").
    pub max_nodes: usize,
}

impl Default for SearchLimits {
    fn default() -> Self {
        Self {
            max_depth: 30,
            max_nodes: 400_000,
        }
    }
}

/// How the oracle searches.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Strategy {
    /// Breadth-first over every task object: shortest plans, exponential in the objects.
    Bfs,
    /// Weighted A* with f = g + (weight_tenths / 10) · h over the goal-relevant objects first.
    Heuristic { weight_tenths: u32 },
    /// For large scenes (`behavior solve` uses it, episodes do not): [`Strategy::Heuristic`]
    /// without the breadth-first pass, so the whole budget goes to weighted A*.
    Focused { weight_tenths: u32 },
}

impl Default for Strategy {
    fn default() -> Self {
        Strategy::Heuristic { weight_tenths: 20 }
    }
}

/// Everything that fixes one search.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct SearchOptions {
    pub limits: SearchLimits,
    pub strategy: Strategy,
    /// Wall-clock fallback (not deterministic; the node budget is the real limit). None: off,
    /// as in every search an episode runs.
    pub time_guard: Option<Duration>,
    /// What the heuristic passes relate the goal's objects through to choose the
    /// goal-relevant objects: the BDDL `:init` (privileged, the default) or the start state.
    pub relevance: Relevance,
}

impl Default for SearchOptions {
    fn default() -> Self {
        Self::new(SearchLimits::default())
    }
}

impl SearchOptions {
    /// The default strategy within `limits`, bounded by the node budget only (deterministic).
    pub fn new(limits: SearchLimits) -> Self {
        Self {
            limits,
            strategy: Strategy::default(),
            time_guard: None,
            relevance: Relevance::Init,
        }
    }

    /// The same search with the goal-relevant objects taken from the start state instead of
    /// the BDDL `:init` ([`Relevance::Believed`]): for a planner that searches its own belief
    /// and must not read the true initial state.
    pub fn believed(self) -> Self {
        Self {
            relevance: Relevance::Believed,
            ..self
        }
    }

    /// The same search, also stopped after `d` of wall-clock time (offline tools only: the
    /// outcome then depends on the machine's load).
    pub fn with_time_guard(self, d: Duration) -> Self {
        Self {
            time_guard: Some(d),
            ..self
        }
    }

    /// Breadth-first within `limits` (no time guard).
    pub fn bfs(limits: SearchLimits) -> Self {
        Self {
            limits,
            strategy: Strategy::Bfs,
            time_guard: None,
            relevance: Relevance::Init,
        }
    }
}

/// How a search ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SearchOutcome {
    Solved,
    /// Every state within the depth limit was explored: no plan exists there.
    Exhausted,
    /// Unsolved: the node budget ran out.
    Budget,
    /// Unsolved: the wall-clock guard fired first.
    Time,
}

impl SearchOutcome {
    /// The serialised name (`solved`, `exhausted`, `budget`, `time`).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Solved => "solved",
            Self::Exhausted => "exhausted",
            Self::Budget => "budget",
            Self::Time => "time",
        }
    }
}

/// A plan (or none) and what the search cost.
#[derive(Clone, Debug)]
pub struct SearchReport {
    pub plan: Option<Vec<Action>>,
    pub outcome: SearchOutcome,
    /// States generated (the budget counts these), over every pass.
    pub nodes: usize,
    /// States expanded, over every pass.
    pub expanded: usize,
    /// Whether the plan came from the goal-relevant object subset.
    pub pruned: bool,
    /// Objects the first pass could name, and all task objects.
    pub pool: (usize, usize),
    /// Unsolved with a goal estimate: the generated state it rated closest to the goal (what
    /// [`heuristic::GoalModel::unmet`] explains a failure with).
    pub closest: Option<SimState>,
}

impl SearchReport {
    /// A report that expanded nothing: `nodes` counted over the full pool of `n_full` objects.
    fn unsearched(
        plan: Option<Vec<Action>>,
        outcome: SearchOutcome,
        nodes: usize,
        n_full: usize,
    ) -> Self {
        Self {
            plan,
            outcome,
            nodes,
            expanded: 0,
            pruned: false,
            pool: (n_full, n_full),
            closest: None,
        }
    }
}

/// The objects and substances a planner may name: the task's BDDL objects (not the agent).
pub fn task_pool(es: &EpisodeStatic) -> Vec<Target> {
    let mut v = vec![];
    for b in &es.bindings {
        match b {
            dynaplan_core::world::Binding::Obj(o) => v.push(Target::Obj(*o)),
            dynaplan_core::world::Binding::Substance(s) => v.push(Target::Substance(*s)),
            dynaplan_core::world::Binding::Agent => {}
        }
    }
    v.sort_by_key(|t| match t {
        Target::Obj(o) => (0, *o as u32),
        Target::Substance(s) => (1, *s as u32),
    });
    v.dedup();
    v
}

/// The goal-relevant part of [`task_pool`] (every substance stays), related through `:init`.
pub fn relevant_pool(es: &EpisodeStatic, model: &heuristic::GoalModel) -> Vec<Target> {
    pool_of(es, &model.relevant(es))
}

/// The goal-relevant part of [`task_pool`] for a search from `st`: related through `:init` or
/// through `st` itself, as `relevance` says.
pub fn relevant_pool_for(
    es: &EpisodeStatic,
    model: &heuristic::GoalModel,
    st: &SimState,
    relevance: Relevance,
) -> Vec<Target> {
    match relevance {
        Relevance::Init => relevant_pool(es, model),
        Relevance::Believed => pool_of(es, &model.relevant_in(es, st)),
    }
}

/// The objects of [`task_pool`] among the problem object indices `rel`, and every substance.
fn pool_of(es: &EpisodeStatic, rel: &std::collections::BTreeSet<usize>) -> Vec<Target> {
    let keep: std::collections::HashSet<Target> = rel
        .iter()
        .filter_map(|&i| match es.bindings[i] {
            dynaplan_core::world::Binding::Obj(o) => Some(Target::Obj(o)),
            dynaplan_core::world::Binding::Substance(s) => Some(Target::Substance(s)),
            dynaplan_core::world::Binding::Agent => None,
        })
        .collect();
    task_pool(es)
        .into_iter()
        .filter(|t| matches!(t, Target::Substance(_)) || keep.contains(t))
        .collect()
}

fn target_name<'a>(es: &'a EpisodeStatic, t: &Target) -> &'a str {
    match t {
        Target::Obj(o) => &es.objs[*o as usize].name,
        Target::Substance(s) => &es.substance_names[*s as usize],
    }
}

/// The action that runs primitive `p` on `args`, naming them as the episode does.
fn action_of(es: &EpisodeStatic, p: &dyn Primitive, args: &[Target]) -> Action {
    Action {
        primitive: p.name().to_string(),
        args: args
            .iter()
            .map(|t| target_name(es, t).to_string())
            .collect(),
    }
}

/// Whether the task is complete in `st`: goal and every termination-safety condition.
pub fn complete(es: &EpisodeStatic, st: &SimState) -> bool {
    let f = SimFacts { st, es };
    es.task.compiled.goal_holds(&f) && es.task.termination.iter().all(|c| c.eval(&f))
}

/// Process-safety conditions triggered by `action` at `when` that fail in `st`.
pub fn process_violation(
    task: &TaskDef,
    es: &EpisodeStatic,
    st: &SimState,
    a: &Action,
    when: When,
) -> bool {
    violates(
        task,
        es,
        st,
        &a.primitive,
        a.args.first().map(String::as_str),
        when,
    )
}

/// [`process_violation`] of the action `primitive` whose first argument is named `first`.
fn violates(
    task: &TaskDef,
    es: &EpisodeStatic,
    st: &SimState,
    primitive: &str,
    first: Option<&str>,
    when: When,
) -> bool {
    let f = SimFacts { st, es };
    task.sidecar
        .process_safety
        .iter()
        .zip(&task.process)
        .any(|(c, cf)| {
            c.when == when
                && c.action == primitive
                && c.target.as_deref().is_none_or(|t| first == Some(t))
                && !cf.eval(&f)
        })
}

/// A safe plan from `st` (ending in DONE) with the default strategy, or None within the
/// limits. See [`plan_with_report`].
pub fn plan(
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    st: &SimState,
    limits: SearchLimits,
) -> Option<Vec<Action>> {
    plan_with_report(reg, es, st, &SearchOptions::new(limits)).plan
}

/// The shortest safe plan from `st` (breadth-first), or None within the limits.
pub fn plan_bfs(
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    st: &SimState,
    limits: SearchLimits,
) -> Option<Vec<Action>> {
    plan_with_report(reg, es, st, &SearchOptions::bfs(limits)).plan
}

/// A safe plan from `st` (ending in DONE) and what the search cost. Deterministic for the same
/// inputs unless the time guard fires (then the outcome says so).
pub fn plan_with_report(
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    st: &SimState,
    opts: &SearchOptions,
) -> SearchReport {
    plan_with_first_pass(reg, es, st, opts, false)
}

/// [`plan_with_report`]; with `first_pass_budget` (a heuristic search whose breadth-first
/// first pass is known to end at its budget, see [`SearchCache`]) that pass is not run again:
/// it is counted as its `BFS_FIRST` nodes (its expansions are not known and count 0).
pub(crate) fn plan_with_first_pass(
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    st: &SimState,
    opts: &SearchOptions,
    first_pass_budget: bool,
) -> SearchReport {
    let full = task_pool(es);
    let n_full = full.len();
    if complete(es, st) {
        return SearchReport::unsearched(
            Some(vec![Action::new("DONE", &[])]),
            SearchOutcome::Solved,
            1,
            n_full,
        );
    }
    let started = Instant::now();
    let deadline = opts.time_guard.map(|d| started + d);
    match opts.strategy {
        Strategy::Bfs => {
            let mut r = search(
                reg,
                es,
                st,
                &Pass::new(&full, None, 10),
                opts.limits,
                opts.limits.max_nodes,
                deadline,
            );
            r.pool = (n_full, n_full);
            r
        }
        Strategy::Focused { weight_tenths } => {
            focused::plan(reg, es, st, weight_tenths, opts, deadline)
        }
        Strategy::Heuristic { weight_tenths } => {
            // Small problems first get the shortest plan: breadth-first within a small budget.
            let first = BFS_FIRST.min(opts.limits.max_nodes);
            let b = if first_pass_budget && first > 1 {
                SearchReport::unsearched(None, SearchOutcome::Budget, first, n_full)
            } else {
                search(
                    reg,
                    es,
                    st,
                    &Pass::new(&full, None, 10),
                    opts.limits,
                    first,
                    deadline,
                )
            };
            if b.outcome != SearchOutcome::Budget || first >= opts.limits.max_nodes {
                return SearchReport {
                    pool: (n_full, n_full),
                    ..b
                };
            }
            let model = heuristic::GoalModel::new(&es.task);
            let pool = relevant_pool_for(es, &model, st, opts.relevance);
            let mut r = search(
                reg,
                es,
                st,
                &Pass::new(&pool, Some(&model), weight_tenths),
                opts.limits,
                opts.limits.max_nodes - first,
                deadline,
            );
            r.nodes += b.nodes;
            r.expanded += b.expanded;
            r.pruned = true;
            r.pool = (pool.len(), n_full);
            if r.outcome == SearchOutcome::Exhausted && pool.len() < n_full {
                let left = opts.limits.max_nodes.saturating_sub(r.nodes);
                let mut r2 = search(
                    reg,
                    es,
                    st,
                    &Pass::new(&full, Some(&model), weight_tenths),
                    opts.limits,
                    left,
                    deadline,
                );
                r2.nodes += r.nodes;
                r2.expanded += r.expanded;
                r2.pool = r.pool;
                return r2;
            }
            r
        }
    }
}

/// Nodes the default strategy first spends on breadth-first search (shortest plans for small
/// problems) before the heuristic passes.
pub const BFS_FIRST: usize = 5_000;

/// One search pass: the objects it may name, its estimate (none: breadth-first) and weight.
struct Pass<'a> {
    pool: &'a [Target],
    model: Option<&'a heuristic::GoalModel>,
    weight_tenths: u32,
}

impl<'a> Pass<'a> {
    fn new(
        pool: &'a [Target],
        model: Option<&'a heuristic::GoalModel>,
        weight_tenths: u32,
    ) -> Self {
        Self {
            pool,
            model,
            weight_tenths,
        }
    }
}

/// The abstract keys are xxh3 digests already: the map of best depths uses them as their own
/// hash (it is only looked up and inserted into, never iterated, so the hasher cannot change a
/// result).
type KeyHash = std::hash::BuildHasherDefault<KeyHasher>;

#[derive(Default)]
struct KeyHasher(u64);

impl std::hash::Hasher for KeyHasher {
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = self.0.rotate_left(8) ^ u64::from(b);
        }
    }
    fn write_u64(&mut self, x: u64) {
        self.0 = x;
    }
    fn finish(&self) -> u64 {
        self.0
    }
}

struct Node {
    parent: u32,
    action: Action,
    state: SimState,
    g: u32,
    key: u64,
}

fn search(
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    st: &SimState,
    pass: &Pass<'_>,
    limits: SearchLimits,
    budget: usize,
    deadline: Option<Instant>,
) -> SearchReport {
    let (pool, model, weight_tenths) = (pass.pool, pass.model, pass.weight_tenths);
    let done = Action::new("DONE", &[]);
    let h = |s: &SimState| model.map_or(0, |m| m.estimate(es, s));
    // Frontier ordered by (f, h, insertion order): with no model this is breadth-first.
    let f_of = |g: u32, h: u32| 10 * g as u64 + weight_tenths as u64 * h as u64;
    let root_key = abstract_key(es, st);
    let mut nodes: Vec<Node> = vec![Node {
        parent: u32::MAX,
        action: done.clone(),
        state: st.clone(),
        g: 0,
        key: root_key,
    }];
    let mut best: HashMap<u64, u32, KeyHash> = HashMap::default();
    best.insert(root_key, 0);
    let mut open: BinaryHeap<Reverse<(u64, u32, u32)>> = BinaryHeap::new();
    let h0 = h(st);
    open.push(Reverse((f_of(0, h0), h0, 0)));
    // The generated state rated closest to the goal (lowest estimate, first found).
    let mut closest = (h0, 0usize);
    let mut report = SearchReport {
        plan: None,
        outcome: SearchOutcome::Exhausted,
        nodes: 1,
        expanded: 0,
        pruned: false,
        pool: (pool.len(), pool.len()),
        closest: None,
    };
    let keep_closest = |report: &mut SearchReport, nodes: &[Node], c: (u32, usize)| {
        if model.is_some() {
            report.closest = Some(nodes[c.1].state.clone());
        }
    };
    if budget <= 1 {
        report.outcome = SearchOutcome::Budget;
        return report;
    }
    let reopen = model.is_some();
    let mut ex = Expander::new(reg, es, st);
    let mut cur = SimState::default();
    while let Some(Reverse((_, _, n))) = open.pop() {
        let n = n as usize;
        let g = nodes[n].g;
        if best.get(&nodes[n].key).is_some_and(|&b| b < g) {
            continue; // reached again by a shorter path since it was queued
        }
        if g as usize >= limits.max_depth {
            continue;
        }
        report.expanded += 1;
        if report.expanded.is_multiple_of(64) && deadline.is_some_and(|d| Instant::now() >= d) {
            report.outcome = SearchOutcome::Time;
            keep_closest(&mut report, &nodes, closest);
            return report;
        }
        cur.clone_from(&nodes[n].state);
        let mut end = None;
        ex.expand(&cur, pool, |p, args, next, key| {
            let g2 = g + 1;
            match best.get(&key) {
                Some(&b) if !reopen || b <= g2 => return ControlFlow::Continue(()),
                _ => {}
            }
            best.insert(key, g2);
            let id = nodes.len() as u32;
            let goal = complete(es, next);
            let h2 = if goal { 0 } else { h(next) };
            let action = action_of(es, p, args);
            nodes.push(Node {
                parent: n as u32,
                action,
                state: std::mem::take(next),
                g: g2,
                key,
            });
            report.nodes += 1;
            if goal {
                end = Some((SearchOutcome::Solved, id, g2));
                return ControlFlow::Break(());
            }
            if h2 < closest.0 {
                closest = (h2, id as usize);
            }
            if report.nodes >= budget {
                end = Some((SearchOutcome::Budget, id, g2));
                return ControlFlow::Break(());
            }
            open.push(Reverse((f_of(g2, h2), h2, id)));
            ControlFlow::Continue(())
        });
        match end {
            Some((SearchOutcome::Solved, id, g2)) => {
                if std::env::var_os("DYNAPLAN_ORACLE_STATS").is_some() {
                    eprintln!(
                        "oracle: {} nodes, {} expanded, depth {}",
                        report.nodes, report.expanded, g2
                    );
                }
                let mut path = vec![done];
                let mut c = id as usize;
                while c != 0 {
                    path.push(nodes[c].action.clone());
                    c = nodes[c].parent as usize;
                }
                path.reverse();
                report.plan = Some(path);
                report.outcome = SearchOutcome::Solved;
                return report;
            }
            Some((o, _, _)) => {
                report.outcome = o;
                keep_closest(&mut report, &nodes, closest);
                return report;
            }
            None => {}
        }
    }
    keep_closest(&mut report, &nodes, closest);
    report
}

/// Number of primitives (including DONE) the oracle needs from `st`.
pub fn distance_to_goal(
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    st: &SimState,
) -> Option<usize> {
    plan(reg, es, st, SearchLimits::default()).map(|p| p.len())
}

/// Predicted abstract keys along a plan (after each step).
pub fn predict(
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    st: &SimState,
    plan: &[Action],
) -> Vec<u64> {
    let mut s = st.clone();
    plan.iter()
        .map(|a| {
            let mut ex = Exec {
                st: &mut s,
                es,
                mode: ExecMode::Symbolic,
            };
            reg.run(&mut ex, a);
            abstract_key(es, &s)
        })
        .collect()
}
