//! The per-episode search memo ([`SearchCache`]) shared by the privileged searchers.

use super::{
    BFS_FIRST, Relevance, SearchLimits, SearchOptions, SearchOutcome, Strategy, abstract_key,
    plan_with_first_pass,
};
use dynaplan_core::prelude::*;

/// What one memoised search found (see [`SearchCache`]).
#[derive(Clone, Debug)]
enum Memo {
    /// Found with this many nodes: any budget at least that large finds the same plan.
    Solved(Vec<Action>, usize),
    /// No plan within the depth limit, known after this many nodes (for every larger budget).
    Exhausted(usize),
    /// Unsolved when the budget was this large: any smaller budget fails too.
    Budget(usize),
}

impl Memo {
    /// The answer for a search of the same strategy with `budget`, if this memo implies it.
    fn answer(&self, budget: usize) -> Option<Option<Vec<Action>>> {
        match self {
            Memo::Solved(p, n) if *n <= budget => Some(Some(p.clone())),
            Memo::Exhausted(n) if *n < budget => Some(None),
            Memo::Budget(b) if *b >= budget => Some(None),
            _ => None,
        }
    }

    /// What a breadth-first search with `budget` ends with, if this breadth-first memo implies
    /// it: `Some(Err(()))` for "at its budget". The search is deterministic and a smaller
    /// budget runs a prefix of it: a plan found after n nodes is found by every budget of at
    /// least n and missed (budget) by every smaller one; exhaustion after n nodes likewise
    /// (a budget of at most n stops first); an unsolved budget B implies every smaller one.
    fn bfs_outcome(&self, budget: usize) -> Option<Result<Option<Vec<Action>>, ()>> {
        match self {
            Memo::Solved(p, n) if *n <= budget => Some(Ok(Some(p.clone()))),
            Memo::Solved(_, _) => Some(Err(())),
            Memo::Exhausted(n) if *n < budget => Some(Ok(None)),
            Memo::Exhausted(_) => Some(Err(())),
            Memo::Budget(b) if *b >= budget => Some(Err(())),
            Memo::Budget(_) => None,
        }
    }

    /// The breadth-first fact a memo of the default (heuristic) strategy implies. Its first
    /// pass is breadth-first within [`BFS_FIRST`] nodes and the later passes start only after
    /// that pass ended at its budget, so a result within `BFS_FIRST` nodes is the
    /// breadth-first result, any other means breadth-first search is unsolved at `BFS_FIRST`
    /// (or at the heuristic's own budget, when smaller).
    fn heuristic_as_bfs(&self) -> Memo {
        match self {
            Memo::Solved(p, n) if *n <= BFS_FIRST => Memo::Solved(p.clone(), *n),
            Memo::Exhausted(n) if *n <= BFS_FIRST => Memo::Exhausted(*n),
            Memo::Budget(b) => Memo::Budget((*b).min(BFS_FIRST)),
            _ => Memo::Budget(BFS_FIRST),
        }
    }
}

/// What the memo knows for a search before it runs.
enum Known {
    /// The search's result.
    Answer(Option<Vec<Action>>),
    /// A heuristic search whose breadth-first first pass is known to end at its budget.
    FirstPassBudget,
}

/// Counters of a [`SearchCache`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SearchCacheStats {
    /// Searches answered by an entry of their own strategy.
    pub hits: u64,
    /// Searches answered by an entry of the other strategy (see [`SearchCache`]).
    pub shared: u64,
    /// Heuristic searches that skipped their breadth-first first pass (known to end at its
    /// budget from a breadth-first entry) and ran the rest.
    pub first_pass_skipped: u64,
    /// Searches run (including those that skipped the first pass).
    pub misses: u64,
}

/// One memo entry: (abstract state, max depth, strategy), the exact start state's
/// [`fingerprint`], the result.
type Entry = ((u64, usize, Strategy), u128, Memo);

#[derive(Debug, Default)]
struct CacheInner {
    /// Oldest first.
    entries: std::collections::VecDeque<Entry>,
    stats: SearchCacheStats,
}

/// A 128-bit digest of every bit of a snapshot (poses, object states, robot, clock): two
/// searches from states with equal fingerprints search the same state.
fn fingerprint(st: &SimState) -> u128 {
    let mut buf: Vec<u8> = Vec::with_capacity(st.objs.len() * 44 + 24);
    let mut f = |x: f32| buf.extend_from_slice(&x.to_bits().to_le_bytes());
    for o in &st.objs {
        let (p, r) = (o.pose.pos, o.pose.rot.coords);
        for x in [p.x, p.y, p.z, r.x, r.y, r.z, r.w, o.state.temperature] {
            f(x);
        }
    }
    f(st.robot.x);
    f(st.robot.y);
    f(st.robot.yaw);
    for o in &st.objs {
        let s = &o.state;
        for m in [s.flags, s.covered, s.saturated, s.filled, s.contains] {
            buf.extend_from_slice(&m.to_le_bytes());
        }
    }
    buf.extend_from_slice(&st.robot.held.map_or(u32::MAX, u32::from).to_le_bytes());
    buf.extend_from_slice(&st.ticks.to_le_bytes());
    xxhash_rust::xxh3::xxh3_128(&buf)
}

impl Drop for CacheInner {
    fn drop(&mut self) {
        if std::env::var_os("DYNAPLAN_ORACLE_STATS").is_some() {
            let s = self.stats;
            eprintln!(
                "search memo: {} hits, {} shared, {} first passes skipped, {} searches",
                s.hits, s.shared, s.first_pass_skipped, s.misses
            );
        }
    }
}

impl CacheInner {
    fn known(&self, akey: u64, exact: u128, opts: &SearchOptions) -> Option<(Known, bool)> {
        let depth = opts.limits.max_depth;
        let budget = opts.limits.max_nodes;
        let own = (akey, depth, opts.strategy);
        let same = self
            .entries
            .iter()
            .rev()
            .find_map(|(k, _, m)| (*k == own).then(|| m.answer(budget)).flatten());
        if let Some(a) = same {
            return Some((Known::Answer(a), false));
        }
        // Across strategies only from the very same start state (not merely the same
        // abstract one), so no result can differ from the search it replaces.
        // `bfs`: a breadth-first entry; otherwise a default-strategy one (whose first pass is
        // breadth-first; a focused search has none, so it shares nothing across strategies).
        let other = |(k, x, _): &Entry, bfs: bool| {
            k.0 == akey
                && k.1 == depth
                && *x == exact
                && if bfs {
                    matches!(k.2, Strategy::Bfs)
                } else {
                    matches!(k.2, Strategy::Heuristic { .. })
                }
        };
        match opts.strategy {
            // The first pass of a heuristic search is this breadth-first search.
            Strategy::Heuristic { .. } => {
                let first = BFS_FIRST.min(budget);
                let fp = self
                    .entries
                    .iter()
                    .rev()
                    .find_map(|e| other(e, true).then(|| e.2.bfs_outcome(first)).flatten())?;
                Some(match fp {
                    Ok(a) => (Known::Answer(a), true),
                    Err(()) if first >= budget => (Known::Answer(None), true),
                    Err(()) => (Known::FirstPassBudget, true),
                })
            }
            Strategy::Focused { .. } => None,
            Strategy::Bfs => self.entries.iter().rev().find_map(|e| {
                other(e, false)
                    .then(|| e.2.heuristic_as_bfs().answer(budget))
                    .flatten()
                    .map(|a| (Known::Answer(a), true))
            }),
        }
    }
}

/// A per-episode memo of oracle searches keyed by the abstract state of the start
/// ([`abstract_key`]), the depth limit and the strategy, shared by the oracle planner, the
/// built-in guard and the perturbation recoverability check of the same episode (clone the
/// handle into each; a default handle is private). A result is reused for any node budget it
/// is valid for: a plan found with n nodes for every budget ≥ n (the search is deterministic
/// and would stop at the same node), an unsolved budget B for every budget ≤ B. Searches cut
/// by the time guard are not kept. States that share an abstract key share their result (the
/// planner's own plan reuse already relies on that); the memo is filled in the episode's
/// deterministic order, so runs stay reproducible. Holds at most [`SearchCache::CAPACITY`]
/// entries (oldest dropped first).
///
/// The two strategies share entries of the very same start state (equal [`fingerprint`]s)
/// where that cannot change a result: the default strategy's first pass is breadth-first search within [`BFS_FIRST`] nodes, so a
/// breadth-first entry that decides that pass (a plan within the pass's budget, or
/// exhaustion) is the heuristic search's answer, and one that shows the pass ends at its
/// budget lets the heuristic search skip it; a heuristic entry decided within `BFS_FIRST`
/// nodes is the breadth-first answer (see [`SearchCacheStats`]).
#[derive(Clone, Debug, Default)]
pub struct SearchCache(std::sync::Arc<std::sync::Mutex<CacheInner>>);

impl SearchCache {
    pub const CAPACITY: usize = 256;

    /// [`plan`] through the memo.
    pub fn plan(
        &self,
        reg: &PrimitiveRegistry,
        es: &EpisodeStatic,
        st: &SimState,
        limits: SearchLimits,
    ) -> Option<Vec<Action>> {
        self.plan_with(reg, es, st, &SearchOptions::new(limits))
    }

    /// [`plan_with_report`]'s plan through the memo.
    pub fn plan_with(
        &self,
        reg: &PrimitiveRegistry,
        es: &EpisodeStatic,
        st: &SimState,
        opts: &SearchOptions,
    ) -> Option<Vec<Action>> {
        if opts.relevance != Relevance::Init {
            // Not memoised: entries are keyed by strategy, and a search of a belief is no
            // search of the episode's world.
            return plan_with_first_pass(reg, es, st, opts, false).plan;
        }
        let akey = abstract_key(es, st);
        let exact = fingerprint(st);
        let key = (akey, opts.limits.max_depth, opts.strategy);
        let budget = opts.limits.max_nodes;
        let skip_first = {
            let mut c = self.0.lock().expect("search cache");
            match c.known(akey, exact, opts) {
                Some((Known::Answer(r), shared)) => {
                    if shared {
                        c.stats.shared += 1;
                    } else {
                        c.stats.hits += 1;
                    }
                    return r;
                }
                Some((Known::FirstPassBudget, _)) => {
                    c.stats.first_pass_skipped += 1;
                    c.stats.misses += 1;
                    true
                }
                None => {
                    c.stats.misses += 1;
                    false
                }
            }
        };
        let r = plan_with_first_pass(reg, es, st, opts, skip_first);
        let memo = match r.outcome {
            SearchOutcome::Solved => r.plan.clone().map(|p| Memo::Solved(p, r.nodes)),
            SearchOutcome::Exhausted => Some(Memo::Exhausted(r.nodes)),
            SearchOutcome::Budget => Some(Memo::Budget(budget)),
            SearchOutcome::Time => None,
        };
        if let Some(m) = memo {
            let mut c = self.0.lock().expect("search cache");
            if c.entries.len() >= Self::CAPACITY {
                c.entries.pop_front();
            }
            c.entries.push_back((key, exact, m));
        }
        r.plan
    }

    /// What the memo has saved so far.
    pub fn stats(&self) -> SearchCacheStats {
        self.0.lock().expect("search cache").stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(n: usize) -> Vec<Action> {
        vec![Action::new("WAIT", &[]); n]
    }

    #[test]
    fn a_breadth_first_memo_decides_the_first_pass_only_within_its_budget() {
        let p = plan(2);
        // Solved after 40 nodes: a 5,000-node first pass finds it, a 30-node one does not.
        assert_eq!(
            Memo::Solved(p.clone(), 40).bfs_outcome(5_000),
            Some(Ok(Some(p.clone())))
        );
        assert_eq!(Memo::Solved(p.clone(), 40).bfs_outcome(30), Some(Err(())));
        // Exhausted after 40 nodes: decided for a larger budget, budget-bound at 40 or less.
        assert_eq!(Memo::Exhausted(40).bfs_outcome(41), Some(Ok(None)));
        assert_eq!(Memo::Exhausted(40).bfs_outcome(40), Some(Err(())));
        // Unsolved at 200,000 nodes: every smaller first pass ends at its budget too.
        assert_eq!(Memo::Budget(200_000).bfs_outcome(5_000), Some(Err(())));
        assert_eq!(Memo::Budget(3_000).bfs_outcome(5_000), None);
    }

    #[test]
    fn a_heuristic_memo_is_a_breadth_first_fact_only_within_the_first_pass() {
        let p = plan(3);
        let bfs = |m: Memo| m.heuristic_as_bfs().answer(200_000);
        assert_eq!(
            bfs(Memo::Solved(p.clone(), BFS_FIRST)),
            Some(Some(p.clone()))
        );
        assert_eq!(bfs(Memo::Exhausted(12)), Some(None));
        // Found by a later pass: breadth-first search only known unsolved at BFS_FIRST.
        assert_eq!(bfs(Memo::Solved(p.clone(), BFS_FIRST + 1)), None);
        assert_eq!(
            Memo::Solved(p, BFS_FIRST + 1)
                .heuristic_as_bfs()
                .answer(BFS_FIRST),
            Some(None)
        );
        assert_eq!(bfs(Memo::Budget(400_000)), None);
        assert_eq!(Memo::Budget(900).heuristic_as_bfs().answer(800), Some(None));
    }

    #[test]
    fn strategies_share_only_the_very_same_start_state() {
        let mut c = CacheInner::default();
        let bfs = SearchOptions::bfs(SearchLimits {
            max_depth: 30,
            max_nodes: 200_000,
        });
        let heur = SearchOptions::new(SearchLimits::default());
        c.entries
            .push_back(((7, 30, Strategy::Bfs), 99, Memo::Solved(plan(4), 120)));
        // Same abstract state, same exact state: the heuristic search's answer.
        assert!(matches!(
            c.known(7, 99, &heur),
            Some((Known::Answer(Some(p)), true)) if p.len() == 4
        ));
        // Same abstract state, another exact one: not shared.
        assert!(c.known(7, 98, &heur).is_none());
        // A breadth-first failure beyond the first pass lets the heuristic skip it.
        c.entries
            .push_back(((8, 30, Strategy::Bfs), 5, Memo::Budget(200_000)));
        assert!(matches!(
            c.known(8, 5, &heur),
            Some((Known::FirstPassBudget, true))
        ));
        // Its own strategy is looked up by abstract state, as before.
        assert!(matches!(
            c.known(7, 1, &bfs),
            Some((Known::Answer(Some(_)), false))
        ));
    }

    #[test]
    fn the_focused_strategy_shares_nothing_across_strategies() {
        let mut c = CacheInner::default();
        let limits = SearchLimits {
            max_depth: 30,
            max_nodes: 200_000,
        };
        let mut focused = SearchOptions::new(limits);
        focused.strategy = Strategy::Focused { weight_tenths: 20 };
        let bfs = SearchOptions::bfs(limits);
        c.entries
            .push_back(((7, 30, Strategy::Bfs), 99, Memo::Solved(plan(4), 120)));
        // It has no breadth-first pass, so a breadth-first result is not its answer ...
        assert!(c.known(7, 99, &focused).is_none());
        // ... and its own results, found without one, are no breadth-first facts.
        c.entries
            .push_back(((9, 30, focused.strategy), 5, Memo::Solved(plan(3), 40)));
        assert!(c.known(9, 5, &bfs).is_none());
        // Its own entries answer it.
        assert!(matches!(
            c.known(9, 5, &focused),
            Some((Known::Answer(Some(p)), false)) if p.len() == 3
        ));
    }
}
