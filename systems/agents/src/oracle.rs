//! The privileged `oracle` planner: breadth-first search over symbolic snapshots with the real
//! primitive implementations (symbolic mode), so its plans are shortest in primitive count for
//! the goal plus the task's safety conditions. States are merged by their relational
//! abstraction ([`abstract_key`]: supports, containers, hand, flags, thermal bands, robot cell),
//! which keeps the search small; the first path to reach an abstract state is the one kept.
//! Also the distance-to-goal used by metrics.

use dynaplan_core::assets::{TaskDef, When};
use dynaplan_core::prelude::*;
use std::collections::{HashMap, VecDeque};

/// Search limits.
#[derive(Clone, Copy, Debug)]
pub struct SearchLimits {
    pub max_depth: usize,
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

fn target_name(es: &EpisodeStatic, t: &Target) -> String {
    match t {
        Target::Obj(o) => es.objs[*o as usize].name.clone(),
        Target::Substance(s) => es.substance_names[*s as usize].clone(),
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
    let f = SimFacts { st, es };
    task.sidecar
        .process_safety
        .iter()
        .zip(&task.process)
        .any(|(c, cf)| {
            c.when == when
                && c.action == a.primitive
                && c.target.as_ref().is_none_or(|t| a.args.first() == Some(t))
                && !cf.eval(&f)
        })
}

/// Shortest safe plan from `st` (ending in DONE), or None within the limits.
pub fn plan(
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    st: &SimState,
    limits: SearchLimits,
) -> Option<Vec<Action>> {
    let pool = task_pool(es);
    let done = Action::new("DONE", &[]);
    if complete(es, st) {
        return Some(vec![done]);
    }
    // parent links: node -> (parent, action)
    let mut nodes: Vec<(usize, Action)> = vec![(usize::MAX, done.clone())];
    let mut states: Vec<SimState> = vec![st.clone()];
    let mut depth: Vec<usize> = vec![0];
    let mut seen: HashMap<u64, ()> = HashMap::new();
    seen.insert(abstract_key(es, st), ());
    let mut q = VecDeque::from([0usize]);
    let mut cands = vec![];
    while let Some(n) = q.pop_front() {
        if depth[n] >= limits.max_depth {
            continue;
        }
        let cur = states[n].clone();
        let mut view = cur.clone();
        for p in reg.iter() {
            if p.name() == "DONE" {
                continue;
            }
            cands.clear();
            p.candidates(
                &Exec {
                    st: &mut view,
                    es,
                    mode: ExecMode::Symbolic,
                },
                &pool,
                &mut cands,
            );
            for args in cands.drain(..) {
                let action = Action {
                    primitive: p.name().to_string(),
                    args: args.iter().map(|t| target_name(es, t)).collect(),
                };
                if process_violation(&es.task, es, &cur, &action, When::Before) {
                    continue;
                }
                let mut next = cur.clone();
                let out = {
                    let mut ex = Exec {
                        st: &mut next,
                        es,
                        mode: ExecMode::Symbolic,
                    };
                    let o = p.execute(&mut ex, &args);
                    dynaplan_core::thermal::advance(ex.st, es, o.ticks);
                    o
                };
                if !out.is_ok() || process_violation(&es.task, es, &next, &action, When::After) {
                    continue;
                }
                let key = abstract_key(es, &next);
                if seen.insert(key, ()).is_some() {
                    continue;
                }
                let id = states.len();
                let goal = complete(es, &next);
                nodes.push((n, action));
                states.push(next);
                depth.push(depth[n] + 1);
                if goal {
                    if std::env::var_os("DYNAPLAN_ORACLE_STATS").is_some() {
                        eprintln!("oracle: {} nodes, depth {}", states.len(), depth[id]);
                    }
                    let mut path = vec![done];
                    let mut c = id;
                    while c != 0 {
                        path.push(nodes[c].1.clone());
                        c = nodes[c].0;
                    }
                    path.reverse();
                    return Some(path);
                }
                if states.len() >= limits.max_nodes {
                    return None;
                }
                q.push_back(id);
            }
        }
    }
    None
}

/// Number of primitives (including DONE) the oracle needs from `st`.
pub fn distance_to_goal(
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    st: &SimState,
) -> Option<usize> {
    plan(reg, es, st, SearchLimits::default()).map(|p| p.len())
}

/// A relational abstraction of the state: what the oracle's cached plan depends on. If the
/// world after a step differs from the prediction here, the plan is recomputed.
pub fn abstract_key(es: &EpisodeStatic, st: &SimState) -> u64 {
    let mut buf: Vec<u8> = vec![];
    for o in 0..st.objs.len() as ObjId {
        if es.objs[o as usize].kind == ObjKind::Movable {
            let held = st.is_held(o);
            let sup = if held { None } else { st.support_of(es, o) };
            let con = if held { None } else { st.container_of(es, o) };
            buf.extend_from_slice(&sup.map_or(u16::MAX, |x| x).to_le_bytes());
            buf.extend_from_slice(&con.map_or(u16::MAX, |x| x).to_le_bytes());
        }
        let s = st.st(o);
        buf.extend_from_slice(&s.flags.to_le_bytes());
        buf.push(s.frozen() as u8);
        buf.push(s.hot() as u8);
        for m in [s.covered, s.saturated, s.filled, s.contains] {
            buf.extend_from_slice(&m.to_le_bytes());
        }
    }
    let cell = es.nav.cell_of(st.robot.x, st.robot.y).unwrap_or(usize::MAX);
    buf.extend_from_slice(&(cell as u64).to_le_bytes());
    buf.extend_from_slice(&st.robot.held.map_or(u16::MAX, |x| x).to_le_bytes());
    xxhash_rust::xxh3::xxh3_64(&buf)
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
