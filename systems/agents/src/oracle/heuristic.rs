//! The oracle's search guidance: a goal-distance estimate over the task's BDDL goal and
//! termination-safety formulas, and goal-relevance pruning of the objects the search may name
//! (related to the goal's objects through the BDDL `:init`, privileged, or through the search's
//! start state, for a planner that plans on its belief: [`Relevance`]).
//!
//! The estimate walks the formulas as written (quantifiers expanded over their category's
//! objects): a conjunction costs the sum of its parts, a disjunction the cheapest part, and a
//! literal that does not hold costs the number of primitives it typically takes to make it hold
//! (e.g. an `ontop` of a movable object not in hand: navigate, grasp, navigate, place). It is
//! not admissible; the search uses it to order its frontier, never to cut.

use dynaplan_bddl::{Arg, Compiled, Facts, Formula, Term};
use dynaplan_core::assets::TaskDef;
use dynaplan_core::prelude::*;
use dynaplan_core::world::Binding;
use std::collections::BTreeSet;

#[derive(Clone, Debug)]
enum HArg {
    Obj(usize),
    Var(u16),
    Word(String),
}

#[derive(Clone, Debug)]
enum H {
    Atom {
        pred: String,
        args: Vec<HArg>,
    },
    Not(Box<H>),
    And(Vec<H>),
    Or(Vec<H>),
    /// All members (true polarity: sum); Any (min). `n`: at least/exactly n members.
    Quant {
        all: bool,
        n: Option<usize>,
        slot: u16,
        members: Vec<usize>,
        body: Box<H>,
    },
}

/// The task's goal and termination formulas, resolved against its object table.
#[derive(Clone, Debug)]
pub struct GoalModel {
    parts: Vec<H>,
    slots: usize,
    /// Problem object indices named by the goal, termination and process-safety formulas.
    named: BTreeSet<usize>,
}

struct Builder<'a> {
    c: &'a Compiled,
    vars: Vec<String>,
    max_slots: usize,
    named: BTreeSet<usize>,
}

impl Builder<'_> {
    fn term(&mut self, t: &Term) -> HArg {
        if let Some(i) = self.vars.iter().rposition(|v| *v == t.name) {
            return HArg::Var(i as u16);
        }
        match self.c.object_index(&t.name) {
            Some(i) => {
                self.named.insert(i);
                HArg::Obj(i)
            }
            None => HArg::Word(t.name.clone()),
        }
    }

    fn quant(&mut self, all: bool, n: Option<usize>, var: &str, cat: &str, body: &Formula) -> H {
        let members = self.c.category_members(cat).to_vec();
        self.named.extend(members.iter().copied());
        self.vars.push(var.to_string());
        self.max_slots = self.max_slots.max(self.vars.len());
        let slot = (self.vars.len() - 1) as u16;
        let body = Box::new(self.build(body));
        self.vars.pop();
        H::Quant {
            all,
            n,
            slot,
            members,
            body,
        }
    }

    fn build(&mut self, f: &Formula) -> H {
        match f {
            Formula::Atom(a) => H::Atom {
                pred: a.predicate.clone(),
                args: a.args.iter().map(|t| self.term(t)).collect(),
            },
            Formula::Not(x) => H::Not(Box::new(self.build(x))),
            Formula::And(k) => H::And(k.iter().map(|x| self.build(x)).collect()),
            Formula::Or(k) => H::Or(k.iter().map(|x| self.build(x)).collect()),
            Formula::Imply(a, b) => H::Or(vec![H::Not(Box::new(self.build(a))), self.build(b)]),
            Formula::ForAll(q) => {
                self.quant(true, None, &q.binding.var, &q.binding.category, &q.body)
            }
            Formula::Exists(q) => {
                self.quant(false, None, &q.binding.var, &q.binding.category, &q.body)
            }
            Formula::ForN(n, q) => {
                self.quant(true, Some(*n), &q.binding.var, &q.binding.category, &q.body)
            }
            Formula::ForPairs(p) | Formula::ForNPairs(_, p) => {
                // Every first-binding object pairs with some second-binding object.
                let n = match f {
                    Formula::ForNPairs(n, _) => Some(*n),
                    _ => None,
                };
                let inner = Formula::Exists(dynaplan_bddl::Quant {
                    binding: p.second.clone(),
                    body: p.body.clone(),
                    span: p.span,
                });
                self.quant(true, n, &p.first.var, &p.first.category, &inner)
            }
        }
    }
}

impl GoalModel {
    /// Resolve the goal, the termination-safety formulas (as parts to satisfy) and the
    /// process-safety formulas (for the names they use only).
    pub fn new(task: &TaskDef) -> Self {
        let mut b = Builder {
            c: &task.compiled,
            vars: vec![],
            max_slots: 0,
            named: BTreeSet::new(),
        };
        let mut parts = vec![b.build(&task.problem.goal)];
        for c in &task.sidecar.termination_safety {
            if let Ok(f) = dynaplan_bddl::parse_formula(&c.bddl, "termination") {
                parts.push(b.build(&f));
            }
        }
        for c in &task.sidecar.process_safety {
            if let Ok(f) = dynaplan_bddl::parse_formula(&c.bddl, "process") {
                b.build(&f);
            }
        }
        let slots = b.max_slots;
        Self {
            parts,
            slots,
            named: b.named,
        }
    }

    /// Estimated number of primitives (DONE excluded) still needed from `st`.
    pub fn estimate(&self, es: &EpisodeStatic, st: &SimState) -> u32 {
        let f = SimFacts { st, es };
        let mut env = vec![0usize; self.slots];
        self.parts
            .iter()
            .map(|p| cost(p, true, &mut env, es, st, &f))
            .sum()
    }

    /// The goal literals (printed, e.g. `(inside glass bin)` or `(not (open bin))`) that the
    /// estimate charges for in `st`: the literals of the cheapest way to satisfy the formulas
    /// that do not hold. What a search that ended without a plan still missed.
    pub fn unmet(&self, es: &EpisodeStatic, st: &SimState) -> Vec<String> {
        let f = SimFacts { st, es };
        let mut env = vec![0usize; self.slots];
        let mut out = vec![];
        for p in &self.parts {
            unmet(p, true, &mut env, es, st, &f, &mut out);
        }
        out
    }

    /// The objects and substances a plan may need: everything the formulas name, the supports
    /// and containers `:init` puts them on or in, and what their states call for (heat and
    /// cold sources for thermal states, the removers and sources of every substance they
    /// name, and the substances those removers and sources depend on), to a fixpoint.
    /// Privileged: `:init` is the true initial state (the oracle's relevance, [`Relevance::Init`]).
    pub fn relevant(&self, es: &EpisodeStatic) -> BTreeSet<usize> {
        self.relevant_through(es, &Links::init(es))
    }

    /// [`GoalModel::relevant`] with the relations of `st` instead of `:init`
    /// ([`Relevance::Believed`]): the supports and containers `st` has the objects on or in, the
    /// objects holding or covered with the substances involved, and the floor the robot
    /// stands on in `st`. For a planner that knows only its own believed state.
    pub fn relevant_in(&self, es: &EpisodeStatic, st: &SimState) -> BTreeSet<usize> {
        self.relevant_through(es, &Links::state(es, st))
    }

    /// The relevance closure over the relations `links`.
    fn relevant_through(&self, es: &EpisodeStatic, links: &Links) -> BTreeSet<usize> {
        let mut rel: BTreeSet<usize> = self.named.clone();
        let mut preds: BTreeSet<String> = BTreeSet::new();
        for p in &self.parts {
            collect_preds(p, &mut preds);
        }
        let obj = |i: usize| match es.bindings.get(i) {
            Some(Binding::Obj(o)) => Some(*o),
            _ => None,
        };
        let sub_name = |i: usize| match es.bindings.get(i) {
            Some(Binding::Substance(s)) => Some(es.substances[*s as usize].clone()),
            _ => None,
        };
        let mut thermal = preds
            .iter()
            .any(|p| matches!(p.as_str(), "cooked" | "hot" | "frozen" | "burnt"));
        let mut slicing = preds
            .iter()
            .any(|p| matches!(p.as_str(), "sliced" | "diced"));
        loop {
            let before = rel.len();
            for &(a, b) in &links.placed {
                // What a relevant object stands on or is in must be reached (and opened).
                if rel.contains(&a) {
                    rel.insert(b);
                }
            }
            for &(a, b) in &links.holds {
                // Sources and fillings of relevant substances.
                if rel.contains(&b) {
                    rel.insert(a);
                }
            }
            // What makes a relevant substance or object that comes into being.
            let made: Vec<usize> = rel.iter().copied().collect();
            let (heat, slicer) = super::derived::making_needs(es, &made, &mut rel);
            thermal |= heat;
            slicing |= slicer;
            let subs: BTreeSet<String> = rel.iter().filter_map(|&i| sub_name(i)).collect();
            for (i, b) in es.bindings.iter().enumerate() {
                let Binding::Obj(o) = b else { continue };
                let ab = &es.objs[*o as usize].abilities;
                let mut needed = (thermal
                    && (ab.heat_source.is_some() || ab.cold_source.is_some()))
                    || (slicing && ab.slicer);
                for (s, conds) in ab.particle_remover.iter().chain(&ab.particle_source) {
                    if subs.contains(s) {
                        needed = true;
                        // A remover that must be soaked needs its liquid.
                        for cond in conds {
                            if let Some(j) = (0..es.bindings.len())
                                .find(|&j| sub_name(j).as_deref() == Some(cond.arg.as_str()))
                            {
                                rel.insert(j);
                            }
                        }
                    }
                }
                if needed {
                    rel.insert(i);
                }
            }
            // The floor the agent stands on, so the robot may always stand somewhere named.
            rel.extend(links.agent_floor.iter().copied());
            if rel.len() == before {
                break;
            }
        }
        rel.retain(|&i| obj(i).is_some() || sub_name(i).is_some());
        rel
    }
}

/// What the relevance closure of [`GoalModel`] reads the relations among the problem's
/// objects from (the heuristic passes of a search).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Relevance {
    /// The BDDL `:init`: the true initial state. Privileged; the oracle, the guard and the
    /// perturber's checks.
    #[default]
    Init,
    /// The search's start state: for a planner that plans on its own belief (`belief`), which
    /// must never read `:init`.
    Believed,
}

/// Relations between problem objects (indices into the problem's `:objects`).
struct Links {
    /// `(a, b)`: a is on, in, under or next to b.
    placed: Vec<(usize, usize)>,
    /// `(a, s)`: a holds, is covered with or is a source of substance s.
    holds: Vec<(usize, usize)>,
    /// The floors the agent stands on.
    agent_floor: Vec<usize>,
}

impl Links {
    /// From the BDDL `:init` (privileged).
    fn init(es: &EpisodeStatic) -> Self {
        let mut l = Links {
            placed: vec![],
            holds: vec![],
            agent_floor: vec![],
        };
        for lit in es.task.compiled.init_literals() {
            if !lit.positive || lit.args.len() < 2 {
                continue;
            }
            let (Arg::Obj(a), Arg::Obj(b)) = (lit.arg(0), lit.arg(1)) else {
                continue;
            };
            match lit.predicate.as_str() {
                "ontop" if es.bindings.get(a) == Some(&Binding::Agent) => {
                    l.agent_floor.push(b);
                    l.placed.push((a, b));
                }
                "ontop" | "inside" | "under" | "nextto" | "onfloor" => l.placed.push((a, b)),
                "insource" | "filled" | "contains" | "covered" | "saturated" => {
                    l.holds.push((a, b))
                }
                _ => {}
            }
        }
        l
    }

    /// From the relations of `st` (a believed state): supports and containers, substance
    /// masks, and the floor of the room the robot stands in.
    fn state(es: &EpisodeStatic, st: &SimState) -> Self {
        let index = |o: ObjId| es.bindings.iter().position(|b| *b == Binding::Obj(o));
        let sub_index = |s: u8| es.bindings.iter().position(|b| *b == Binding::Substance(s));
        let mut l = Links {
            placed: vec![],
            holds: vec![],
            agent_floor: vec![],
        };
        for (i, b) in es.bindings.iter().enumerate() {
            let Binding::Obj(o) = *b else { continue };
            for dest in [st.container_of(es, o), st.support_of(es, o)]
                .into_iter()
                .flatten()
            {
                if let Some(j) = index(dest) {
                    l.placed.push((i, j));
                }
            }
            let s = st.st(o);
            let mask = s.covered | s.saturated | s.filled | s.contains;
            for k in 0..es.substances.len().min(16) {
                if mask & (1 << k) != 0
                    && let Some(j) = sub_index(k as u8)
                {
                    l.holds.push((i, j));
                }
            }
        }
        let room = dynaplan_memory::graph::room_at(es, st.robot.x, st.robot.y);
        l.agent_floor = (0..es.bindings.len())
            .filter(|&i| match es.bindings[i] {
                Binding::Obj(f) => {
                    let s = &es.objs[f as usize];
                    s.kind == ObjKind::Floor && room.is_some() && s.room == room
                }
                _ => false,
            })
            .collect();
        l
    }
}

fn collect_preds(h: &H, out: &mut BTreeSet<String>) {
    match h {
        H::Atom { pred, .. } => {
            out.insert(pred.clone());
        }
        H::Not(x) => collect_preds(x, out),
        H::And(k) | H::Or(k) => k.iter().for_each(|x| collect_preds(x, out)),
        H::Quant { body, .. } => collect_preds(body, out),
    }
}

/// The literals [`cost`] charges for, in the branch it takes (cheapest disjunct, cheapest
/// members of an existential or counted quantifier), printed with the problem's names.
fn unmet(
    h: &H,
    want: bool,
    env: &mut Vec<usize>,
    es: &EpisodeStatic,
    st: &SimState,
    f: &SimFacts,
    out: &mut Vec<String>,
) {
    if cost(h, want, env, es, st, f) == 0 {
        return;
    }
    match h {
        H::Atom { pred, args } => {
            let c = &es.task.compiled;
            let name = |i: usize| {
                if i < c.objects().len() {
                    c.object_name(i).to_string()
                } else {
                    format!("#{i}")
                }
            };
            let names: Vec<String> = args
                .iter()
                .map(|a| match a {
                    HArg::Obj(o) => name(*o),
                    HArg::Var(s) => name(env[*s as usize]),
                    HArg::Word(w) => w.clone(),
                })
                .collect();
            let atom = format!("({pred} {})", names.join(" "));
            let lit = if want { atom } else { format!("(not {atom})") };
            if !out.contains(&lit) {
                out.push(lit);
            }
        }
        H::Not(x) => unmet(x, !want, env, es, st, f, out),
        H::And(k) if want => k.iter().for_each(|x| unmet(x, want, env, es, st, f, out)),
        H::Or(k) if !want => k.iter().for_each(|x| unmet(x, want, env, es, st, f, out)),
        H::And(k) | H::Or(k) => {
            if let Some(x) = k.iter().min_by_key(|x| cost(x, want, env, es, st, f)) {
                unmet(x, want, env, es, st, f, out);
            }
        }
        H::Quant {
            all,
            n,
            slot,
            members,
            body,
        } => {
            let mut cs: Vec<(u32, usize)> = members
                .iter()
                .map(|&m| {
                    env[*slot as usize] = m;
                    (cost(body, want, env, es, st, f), m)
                })
                .collect();
            cs.sort_unstable();
            let take = match (all, n, want) {
                (_, Some(n), true) => *n,
                (true, None, true) | (false, None, false) => cs.len(),
                _ => 1,
            };
            for &(_, m) in cs.iter().take(take) {
                env[*slot as usize] = m;
                unmet(body, want, env, es, st, f, out);
            }
        }
    }
}

fn cost(
    h: &H,
    want: bool,
    env: &mut Vec<usize>,
    es: &EpisodeStatic,
    st: &SimState,
    f: &SimFacts,
) -> u32 {
    match h {
        H::Atom { pred, args } => {
            let mut buf: [Arg<'_>; 8] = [Arg::Obj(0); 8];
            let n = args.len().min(8);
            for (i, a) in args.iter().take(n).enumerate() {
                buf[i] = match a {
                    HArg::Obj(o) => Arg::Obj(*o),
                    HArg::Var(s) => Arg::Obj(env[*s as usize]),
                    HArg::Word(w) => Arg::Word(w),
                };
            }
            if f.holds(pred, &buf[..n]) == want {
                return 0;
            }
            let mut idx = [0usize; 8];
            for (k, a) in buf[..n].iter().enumerate() {
                idx[k] = match a {
                    Arg::Obj(i) => *i,
                    Arg::Word(_) => usize::MAX,
                };
            }
            if let Some(c) = super::derived::literal(pred, want, &idx[..n], es, st) {
                return c;
            }
            let obj = |k: usize| match buf.get(k).filter(|_| k < n) {
                Some(Arg::Obj(i)) => match es.bindings.get(*i) {
                    Some(Binding::Obj(o)) => Some(*o),
                    _ => None,
                },
                _ => None,
            };
            literal_cost(pred, want, obj(0), obj(1), es, st)
        }
        H::Not(x) => cost(x, !want, env, es, st, f),
        H::And(k) if want => k.iter().map(|x| cost(x, want, env, es, st, f)).sum(),
        H::Or(k) if !want => k.iter().map(|x| cost(x, want, env, es, st, f)).sum(),
        H::And(k) | H::Or(k) => k
            .iter()
            .map(|x| cost(x, want, env, es, st, f))
            .min()
            .unwrap_or(0),
        H::Quant {
            all,
            n,
            slot,
            members,
            body,
        } => {
            let mut cs: Vec<u32> = members
                .iter()
                .map(|&m| {
                    env[*slot as usize] = m;
                    cost(body, want, env, es, st, f)
                })
                .collect();
            match (all, n, want) {
                // forn: the n cheapest must hold (an estimate; "exactly" is not enforced).
                (_, Some(n), true) => {
                    cs.sort_unstable();
                    cs.iter().take(*n).sum()
                }
                (_, Some(_), false) => cs.into_iter().min().unwrap_or(0),
                (true, None, true) | (false, None, false) => cs.iter().sum(),
                _ => cs.into_iter().min().unwrap_or(0),
            }
        }
    }
}

/// Primitives it typically takes to make one literal hold (it does not hold now).
fn literal_cost(
    pred: &str,
    want: bool,
    a: Option<ObjId>,
    b: Option<ObjId>,
    es: &EpisodeStatic,
    st: &SimState,
) -> u32 {
    let movable = a.is_some_and(|o| es.objs[o as usize].kind == ObjKind::Movable);
    let held = a.is_some_and(|o| st.is_held(o));
    match (pred, want) {
        (
            "ontop" | "inside" | "nextto" | "under" | "touching" | "onfloor" | "overlaid"
            | "attached" | "draped",
            true,
        ) => {
            if !movable {
                return 2;
            }
            let fetch = if held { 0 } else { 2 };
            let open = match b {
                Some(c)
                    if pred == "inside"
                        && es.objs[c as usize].abilities.openable
                        && !st.st(c).has(flags::OPEN) =>
                {
                    1
                }
                _ => 0,
            };
            fetch + 2 + open
        }
        (
            "ontop" | "inside" | "nextto" | "under" | "touching" | "onfloor" | "overlaid"
            | "attached" | "draped",
            false,
        ) => {
            if !movable {
                2
            } else if held {
                1
            } else {
                2
            }
        }
        ("frozen" | "hot", false) => 1,
        (
            "cooked" | "hot" | "frozen" | "sliced" | "diced" | "covered" | "filled" | "contains",
            true,
        ) => 3,
        ("covered", false) => 3,
        _ => 2,
    }
}
