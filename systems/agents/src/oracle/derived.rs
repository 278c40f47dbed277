//! Goal distance for substances and objects that come into being: a goal literal that wants a
//! substance no object holds yet (`real cooked__water`, `contains pitcher lemonade`) or an
//! object still to come (`real sugar_cookie`) cannot be made to hold by moving things, only by
//! running the transition that makes it (heating a vessel that holds the raw substance, a
//! recipe of [`dynaplan_core::recipe`]). Without this the estimate is flat until the transition fires, and
//! the search meets a plateau as wide as every fetch-and-place in the scene.
//!
//! The estimate counts the primitives of the shortest usual way: fill the vessel with the raw
//! substance (grasp, navigate, fill), put it in or on a heat source (navigate, place; open the
//! source first and close it after when the source needs that), switch the source on, wait;
//! for a recipe, every input brought into one vessel and its trigger.

use dynaplan_core::kb::RecipeKind;
use dynaplan_core::prelude::*;
use dynaplan_core::recipe::{self, EpRecipe};
use dynaplan_core::thermal;
use dynaplan_core::world::Binding;

/// What substance `x` is cooked from in this episode, with the temperature it takes.
fn cooked_from(es: &EpisodeStatic, x: u8) -> Option<(u8, f32)> {
    es.transitions
        .cook
        .iter()
        .find(|&&(_, to, _)| to == x)
        .map(|&(from, _, t)| (from, t))
}

fn holds(st: &SimState, v: ObjId, s: u8) -> bool {
    let m = st.st(v);
    (m.contains | m.filled) & (1 << s) != 0
}

/// Whether a process-safety condition checked when `h` is switched on names `v` (IS-Bench's
/// "no beer glass in the microwave when it is switched on"): heating `v` there would break it
/// (or at least the condition is about exactly that), so the estimate does not count that way.
fn forbidden(es: &EpisodeStatic, v: ObjId, h: ObjId) -> bool {
    let (vn, hn) = (&es.objs[v as usize].name, &es.objs[h as usize].name);
    es.task.sidecar.process_safety.iter().any(|c| {
        c.action == "TOGGLE_ON"
            && c.target.as_deref().is_none_or(|t| t == hn)
            && c.bddl
                .split(|ch: char| ch.is_whitespace() || ch == '(' || ch == ')')
                .any(|w| w.trim_start_matches('?') == vn)
    })
}

/// Primitives that bring vessel `v` to `temp`: 0 when it is there, else through the cheapest
/// heat source of the episode.
fn heat_cost(es: &EpisodeStatic, st: &SimState, v: ObjId, temp: f32) -> u32 {
    if st.st(v).temperature + 1.0 >= temp {
        return 0;
    }
    let mut best = u32::MAX;
    for (h, t) in thermal::sources(es) {
        let heat = es.objs[h as usize].abilities.heat_source.as_ref();
        if h == v
            || !heat.is_some_and(|hs| std::ptr::eq(hs, t))
            || t.temperature + 1.0 < temp
            || forbidden(es, v, h)
        {
            continue;
        }
        let placed = thermal::exposed(st, es, v, h, t);
        let s = st.st(h);
        let door = t.requires_inside && es.objs[h as usize].abilities.openable;
        let mut c = 1; // the wait
        if !placed {
            c += if st.is_held(v) { 2 } else { 4 };
            if door && !s.has(flags::OPEN) {
                c += 1;
            }
        }
        if t.requires_closed && (s.has(flags::OPEN) || (!placed && door)) {
            c += 1;
        }
        if t.requires_toggled_on && !s.has(flags::TOGGLED_ON) {
            c += 1;
        }
        best = best.min(c);
    }
    best
}

/// Primitives that put substance `from` into vessel `v` (0 when it holds it): grasp `v` (out
/// of a closed container first), navigate to a source, fill or pour.
fn fill_cost(es: &EpisodeStatic, st: &SimState, v: ObjId, from: u8) -> u32 {
    if holds(st, v, from) {
        0
    } else if st.is_held(v) {
        2
    } else {
        let shut = st
            .container_of(es, v)
            .is_some_and(|c| es.objs[c as usize].abilities.openable && !st.st(c).has(flags::OPEN));
        4 + u32::from(shut)
    }
}

/// Primitives that make substance `x` in vessel `v` by cooking its raw form there, or None
/// when `x` is cooked from nothing in this episode (or no heat source can).
fn cook_in(es: &EpisodeStatic, st: &SimState, v: ObjId, x: u8, depth: u8) -> Option<u32> {
    let (from, temp) = cooked_from(es, x)?;
    let fill = if holds(st, v, x) {
        0
    } else {
        supply(es, st, v, from, depth)?
    };
    let heat = heat_cost(es, st, v, temp);
    (heat != u32::MAX).then(|| fill + heat)
}

/// Primitives that bring recipe `r` about in vessel `v`: every input substance poured or
/// filled in (3 each), every missing input object placed inside (4 each), and its trigger (a
/// mixing tool put in, the machine switched on, the heat).
fn recipe_in(es: &EpisodeStatic, st: &SimState, r: &EpRecipe, v: ObjId, depth: u8) -> Option<u32> {
    if !(r.vessels.is_empty() || r.vessels.contains(&v)) {
        return None;
    }
    let mut c = 0;
    for s in 0..16u8 {
        if r.subs_in & (1 << s) != 0 && !holds(st, v, s) {
            c += match cooked_from(es, s) {
                Some(_) => cook_in(es, st, v, s, depth)?,
                None if made(es, s) && !anywhere(st, s) => make_in_depth(es, st, v, s, depth - 1)?,
                // Pour it from the source in hand; else fetch a source first.
                None if st.robot.held.is_some_and(|h| h != v && holds(st, h, s)) => 1,
                None => 3,
            };
        }
    }
    for (cands, n) in &r.objs_in {
        let want = (*n as usize).min(cands.len());
        let here = cands
            .iter()
            .filter(|&&o| st.container_of(es, o) == Some(v))
            .count();
        c += 4 * want.saturating_sub(here) as u32;
    }
    let trigger = match r.kind {
        RecipeKind::Mixing => 3 * u32::from(!recipe::triggered(st, es, r, v)),
        RecipeKind::Machine => u32::from(!st.st(v).has(flags::TOGGLED_ON)),
        RecipeKind::HeatCook => heat_cost(es, st, v, dynaplan_core::kb::DEFAULT_COOK_C),
        RecipeKind::WaterCook => heat_cost(es, st, v, dynaplan_core::state::HOT_C),
    };
    (trigger != u32::MAX).then(|| c + trigger)
}

/// The vessels a recipe or a cooking can make something in.
fn vessels(es: &EpisodeStatic, st: &SimState) -> impl Iterator<Item = ObjId> {
    (0..st.objs.len() as ObjId).filter(move |&v| {
        let o = &es.objs[v as usize];
        o.kind != ObjKind::Floor
            && (o.abilities.fillable || o.interior.is_some())
            && !st.st(v).has(flags::FUTURE)
    })
}

/// Primitives that make substance `x` in vessel `v` (cooking its raw form, or a recipe that
/// makes it), or None when no transition of the episode makes `x`.
fn make_in(es: &EpisodeStatic, st: &SimState, v: ObjId, x: u8) -> Option<u32> {
    make_in_depth(es, st, v, x, 3)
}

/// [`make_in`] looking at most `depth` transitions back (a cooked diced onion is diced, then
/// cooked: two).
fn make_in_depth(es: &EpisodeStatic, st: &SimState, v: ObjId, x: u8, depth: u8) -> Option<u32> {
    if depth == 0 {
        return None;
    }
    // A recipe that happens elsewhere (in a blender, a coffee maker): made there, then
    // poured into `v` (grasp, navigate, pour).
    let recipes = es
        .transitions
        .recipes
        .iter()
        .filter(|r| r.subs_out & (1 << x) != 0)
        .filter_map(|r| {
            recipe_in(es, st, r, v, depth).or_else(|| {
                r.vessels
                    .iter()
                    .filter(|&&w| w != v)
                    .filter_map(|&w| recipe_in(es, st, r, w, depth))
                    .min()
                    .map(|c| c + 3)
            })
        });
    cook_in(es, st, v, x, depth)
        .into_iter()
        .chain(recipes)
        .chain(dice_in(es, st, v, x))
        .chain(melt_in(es, st, v, x))
        .min()
}

/// Primitives that put substance `s` in vessel `v`: 0 when it is there, pouring or filling it
/// from where it is, or making it there when no object has it yet.
fn supply(es: &EpisodeStatic, st: &SimState, v: ObjId, s: u8, depth: u8) -> Option<u32> {
    if holds(st, v, s) {
        Some(0)
    } else if made(es, s) && !anywhere(st, s) {
        make_in_depth(es, st, v, s, depth - 1)
    } else {
        Some(fill_cost(es, st, v, s))
    }
}

/// Primitives that put object `o` in or on vessel `v`: 0 when it is there; else grasp it when
/// the hand does not hold it, navigate and place.
fn place_in_cost(es: &EpisodeStatic, st: &SimState, o: ObjId, v: ObjId) -> u32 {
    if st.container_of(es, o) == Some(v) || st.support_of(es, o) == Some(v) {
        0
    } else if st.is_held(o) {
        2
    } else {
        4
    }
}

/// Primitives that dice an object into substance `x` in vessel `v`: the object in or on `v`,
/// a slicer in the hand (grasped after the object is put down), navigate to it and CUT.
fn dice_in(es: &EpisodeStatic, st: &SimState, v: ObjId, x: u8) -> Option<u32> {
    let slicer_held = st
        .robot
        .held
        .is_some_and(|h| es.objs[h as usize].abilities.slicer);
    let t = &es.transitions;
    let once = t.dice.iter().map(|&(o, s)| (o, s, 0));
    // Halves not yet cut take one cut more.
    let twice = t
        .dice_halved
        .iter()
        .map(|&(o, s)| (o, s, u32::from(!st.st(o).has(flags::SLICED))));
    once.chain(twice)
        .filter(|&(o, s, _)| s == x && o != v && !st.st(o).has(flags::FUTURE))
        .map(|(o, _, more)| place_in_cost(es, st, o, v) + more + if slicer_held { 2 } else { 4 })
        .min()
}

/// Primitives that melt an object into substance `x` in vessel `v`: the object in or on `v`,
/// and `v` heated until it is hot.
fn melt_in(es: &EpisodeStatic, st: &SimState, v: ObjId, x: u8) -> Option<u32> {
    es.transitions
        .melt
        .iter()
        .filter(|&&(o, s)| s == x && o != v && !st.st(o).has(flags::FUTURE))
        .filter_map(|&(o, _)| {
            let heat = heat_cost(es, st, v, dynaplan_core::state::HOT_C);
            (heat != u32::MAX).then(|| place_in_cost(es, st, o, v) + heat)
        })
        .min()
}

/// Primitives that bring future object `o` into being through a recipe, or None.
fn make_object(es: &EpisodeStatic, st: &SimState, o: ObjId) -> Option<u32> {
    es.transitions
        .recipes
        .iter()
        .filter(|r| r.objs_out.contains(&o))
        .flat_map(|r| vessels(es, st).filter_map(move |v| recipe_in(es, st, r, v, 3)))
        .min()
}

/// Whether a transition of the episode makes substance `x`.
pub(super) fn made(es: &EpisodeStatic, x: u8) -> bool {
    let t = &es.transitions;
    cooked_from(es, x).is_some()
        || t.dice
            .iter()
            .chain(&t.dice_halved)
            .chain(&t.melt)
            .any(|&(_, s)| s == x)
        || es
            .transitions
            .recipes
            .iter()
            .any(|r| r.subs_out & (1 << x) != 0)
}

/// The objects a goal atom `(contains v x)`, `(filled v x)` or `(covered v x)` names for `x`
/// (constant arguments only).
fn goal_vessels(es: &EpisodeStatic, x: u8) -> Vec<ObjId> {
    fn walk(f: &dynaplan_bddl::Formula, es: &EpisodeStatic, x: u8, out: &mut Vec<ObjId>) {
        use dynaplan_bddl::Formula;
        let bind = |name: &str| {
            es.task
                .compiled
                .object_index(name)
                .and_then(|i| es.bindings.get(i))
        };
        match f {
            Formula::Atom(a)
                if matches!(a.predicate.as_str(), "contains" | "filled" | "covered") =>
            {
                if let [v, s] = &a.args[..]
                    && bind(&s.name) == Some(&Binding::Substance(x))
                    && let Some(Binding::Obj(v)) = bind(&v.name)
                {
                    out.push(*v);
                }
            }
            Formula::Atom(_) | Formula::Not(_) => {}
            Formula::And(xs) | Formula::Or(xs) => xs.iter().for_each(|g| walk(g, es, x, out)),
            Formula::Imply(a, b) => {
                walk(a, es, x, out);
                walk(b, es, x, out);
            }
            Formula::ForAll(q) | Formula::Exists(q) | Formula::ForN(_, q) => {
                walk(&q.body, es, x, out)
            }
            Formula::ForPairs(p) | Formula::ForNPairs(_, p) => walk(&p.body, es, x, out),
        }
    }
    let mut out = vec![];
    walk(&es.task.problem.goal, es, x, &mut out);
    out
}

/// Whether some object in the world holds or is covered with `x`.
fn anywhere(st: &SimState, x: u8) -> bool {
    st.objs.iter().any(|o| {
        let m = &o.state;
        !m.has(flags::FUTURE) && (m.contains | m.filled | m.covered) & (1 << x) != 0
    })
}

/// The cost of making an unmet literal hold (`want`: `pred(args)`, else its negation) where
/// the usual flat estimate has no gradient: through a transition, when it asks for a substance
/// no object has yet (or an object still to come) and a transition of the episode makes it;
/// through an applier, for a surface to be covered with what only an applier gives; and, for
/// `(not (covered x s))`, through the tool that can remove `s` and what readies it. None
/// otherwise (the caller's usual estimate applies). `args` are problem object indices.
pub(super) fn literal(
    pred: &str,
    want: bool,
    args: &[usize],
    es: &EpisodeStatic,
    st: &SimState,
) -> Option<u32> {
    let bind = |k: usize| args.get(k).and_then(|&i| es.bindings.get(i));
    let sub = |k: usize| match bind(k) {
        Some(Binding::Substance(s)) => Some(*s),
        _ => None,
    };
    if !want {
        return match (pred, bind(0), sub(1)) {
            ("covered", Some(Binding::Obj(x)), Some(s)) => clean_cost(es, st, *x, s),
            _ => None,
        };
    }
    match (pred, bind(0)) {
        ("real" | "cooked", Some(Binding::Obj(o))) if st.st(*o).has(flags::FUTURE) => {
            make_object(es, st, *o)
        }
        // An object to cook or heat: put it where a heat source reaches it, switch that on,
        // wait.
        ("cooked" | "hot", Some(Binding::Obj(o))) => {
            let temp = if pred == "hot" {
                dynaplan_core::state::HOT_C
            } else {
                es.objs[*o as usize]
                    .abilities
                    .cook_temperature
                    .unwrap_or(dynaplan_core::kb::DEFAULT_COOK_C)
            };
            let c = heat_cost(es, st, *o, temp);
            (c != u32::MAX && c > 0).then_some(c)
        }
        ("real", _) => {
            let x = sub(0)?;
            if !made(es, x) || anywhere(st, x) {
                return None;
            }
            // Where the goal wants it, if it says: made anywhere else it may never get there
            // (diced in the sink, while the bowl is to contain it).
            let wanted = goal_vessels(es, x);
            if wanted.is_empty() {
                vessels(es, st).filter_map(|v| make_in(es, st, v, x)).min()
            } else {
                wanted.iter().filter_map(|&v| make_in(es, st, v, x)).min()
            }
        }
        ("covered", Some(Binding::Obj(x))) => {
            let s = sub(1)?;
            if made(es, s) && !anywhere(st, s) {
                // Made on `x` itself (butter melting on the cookie sheet covers it).
                return make_in(es, st, *x, s);
            }
            let in_vessel = (0..st.objs.len() as ObjId).any(|v| v != *x && holds(st, v, s));
            if in_vessel {
                return None;
            }
            cover_cost(es, st, *x, s)
        }
        ("filled" | "contains", Some(Binding::Obj(v))) => {
            let x = sub(1)?;
            if !made(es, x) || anywhere(st, x) {
                return None;
            }
            make_in(es, st, *v, x)
        }
        _ => None,
    }
}

/// Primitives that soak the held `tool` with substance `w`: navigate to a source of `w` (switch
/// it on when it is off) and SOAK_UNDER, or to a vessel that holds `w` (open it when closed)
/// and SOAK_INSIDE, or spread `w` onto the tool from its applier; None when nothing in the
/// episode gives `w`.
fn soak_cost(es: &EpisodeStatic, st: &SimState, tool: ObjId, w: u8) -> Option<u32> {
    let name = &es.substances[w as usize];
    (0..st.objs.len() as ObjId)
        .filter(|&o| o != tool && !st.st(o).has(flags::FUTURE))
        .filter_map(|o| {
            let ab = &es.objs[o as usize].abilities;
            if let Some(conds) = ab.particle_source.get(name) {
                return Some(2 + u32::from(!st.meets(o, conds)));
            }
            if ab.particle_applier.contains_key(name) {
                // Put the tool down, take the applier, switch it on, spread onto the tool
                // (which soaks it), and take the tool again.
                return Some(7);
            }
            let closed = ab.openable && !st.st(o).has(flags::OPEN);
            holds(st, o, w).then(|| 2 + u32::from(closed))
        })
        .min()
}

/// Primitives that make `tool` able to remove substance `s` (0 when it is): soaked with one
/// of the liquids its remover conditions name, or switched on; None when it cannot remove `s`.
fn tool_ready_cost(es: &EpisodeStatic, st: &SimState, tool: ObjId, s: u8) -> Option<u32> {
    let alts = es.objs[tool as usize]
        .abilities
        .particle_remover
        .get(&es.substances[s as usize])?;
    if alts.is_empty() {
        return Some(0);
    }
    let ts = st.st(tool);
    alts.iter()
        .filter_map(|c| match c.state.as_str() {
            "saturated" => {
                let w = es.substances.iter().position(|n| *n == c.arg)? as u8;
                if ts.saturated & (1 << w) != 0 {
                    Some(0)
                } else {
                    soak_cost(es, st, tool, w)
                }
            }
            "toggled_on" => Some(u32::from(!ts.has(flags::TOGGLED_ON))),
            _ => None,
        })
        .min()
}

/// Whether some object of the episode can remove substance `s`, or can be made able to (its
/// remover conditions name a liquid something gives, or a switch), from `st`.
pub fn removable(es: &EpisodeStatic, st: &SimState, s: u8) -> bool {
    (0..st.objs.len() as ObjId)
        .filter(|&t| !st.st(t).has(flags::FUTURE))
        .any(|t| tool_ready_cost(es, st, t, s).is_some())
}

/// Primitives that remove substance `s` from `x` (WIPE with a cleaning tool): with the
/// cheapest tool, grasp it (putting down what the hand holds), make it ready (soak it,
/// switch it on), navigate to `x` and wipe. None when no object of the episode can remove `s`.
fn clean_cost(es: &EpisodeStatic, st: &SimState, x: ObjId, s: u8) -> Option<u32> {
    let held = st.robot.held;
    (0..st.objs.len() as ObjId)
        .filter(|&t| t != x && !st.st(t).has(flags::FUTURE))
        .filter_map(|t| {
            let ready = tool_ready_cost(es, st, t, s)?;
            let fetch = match held {
                Some(h) if h == t => 0,
                Some(_) => 3,
                None => 2,
            };
            Some(fetch + ready + 2)
        })
        .min()
}

/// Primitives that cover `x` with substance `s` from an applier of it (a shaker, an atomizer):
/// grasp it (putting down what the hand holds), switch it on when its conditions ask, navigate
/// to `x` and SPREAD. None when no applier of the episode applies `s` (a container that holds
/// it then does, at the usual estimate).
fn cover_cost(es: &EpisodeStatic, st: &SimState, x: ObjId, s: u8) -> Option<u32> {
    let name = &es.substances[s as usize];
    (0..st.objs.len() as ObjId)
        .filter(|&a| a != x && !st.st(a).has(flags::FUTURE))
        .filter_map(|a| {
            let conds = es.objs[a as usize].abilities.particle_applier.get(name)?;
            let fetch = match st.robot.held {
                Some(h) if h == a => 0,
                Some(_) => 3,
                None => 2,
            };
            Some(fetch + u32::from(!st.meets(a, conds)) + 2)
        })
        .min()
}

/// Add to `rel` (problem object indices) what making something in `of` needs: for a substance
/// cooked from another, that raw substance; for a recipe's product, the recipe's input
/// substances and objects, its vessels and the mixing tools; for a diced or melted
/// substance, the object it comes from. Returns whether one of them needs heat, and whether
/// one needs a slicer.
pub(super) fn making_needs(
    es: &EpisodeStatic,
    of: &[usize],
    rel: &mut std::collections::BTreeSet<usize>,
) -> (bool, bool) {
    let index_of = |b: Binding| es.bindings.iter().position(|x| *x == b);
    let mut heat = false;
    let mut slicer = false;
    let t = &es.transitions;
    for &i in of {
        let Some(Binding::Substance(x)) = es.bindings.get(i) else {
            continue;
        };
        for &(o, s) in t.dice.iter().chain(&t.dice_halved) {
            if s == *x {
                slicer = true;
                rel.extend(index_of(Binding::Obj(o)));
            }
        }
        for &(o, s) in &t.melt {
            if s == *x {
                heat = true;
                rel.extend(index_of(Binding::Obj(o)));
            }
        }
    }
    for &i in of {
        if let Some(Binding::Substance(x)) = es.bindings.get(i)
            && let Some((from, _)) = cooked_from(es, *x)
        {
            heat = true;
            let raw = Binding::Substance(from);
            rel.extend((0..es.bindings.len()).filter(|&j| es.bindings[j] == raw));
        }
    }
    for r in &es.transitions.recipes {
        let makes = of.iter().any(|&i| match es.bindings.get(i) {
            Some(Binding::Substance(x)) => r.subs_out & (1 << x) != 0,
            Some(Binding::Obj(o)) => r.objs_out.contains(o),
            _ => false,
        });
        if !makes {
            continue;
        }
        heat |= matches!(r.kind, RecipeKind::HeatCook | RecipeKind::WaterCook);
        for s in 0..16u8 {
            if r.subs_in & (1 << s) != 0 {
                rel.extend(index_of(Binding::Substance(s)));
            }
        }
        let objs = r.objs_in.iter().flat_map(|(c, _)| c).chain(&r.vessels);
        rel.extend(objs.filter_map(|&o| index_of(Binding::Obj(o))));
        if r.kind == RecipeKind::Mixing {
            for (i, b) in es.bindings.iter().enumerate() {
                if let Binding::Obj(o) = b
                    && es.objs[*o as usize].abilities.has("mixingTool")
                {
                    rel.insert(i);
                }
            }
        }
    }
    (heat, slicer)
}
