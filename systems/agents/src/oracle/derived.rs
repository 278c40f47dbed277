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
fn cook_in(es: &EpisodeStatic, st: &SimState, v: ObjId, x: u8) -> Option<u32> {
    let (from, temp) = cooked_from(es, x)?;
    let fill = if holds(st, v, x) {
        0
    } else {
        fill_cost(es, st, v, from)
    };
    let heat = heat_cost(es, st, v, temp);
    (heat != u32::MAX).then(|| fill + heat)
}

/// Primitives that bring recipe `r` about in vessel `v`: every input substance poured or
/// filled in (3 each), every missing input object placed inside (4 each), and its trigger (a
/// mixing tool put in, the machine switched on, the heat).
fn recipe_in(es: &EpisodeStatic, st: &SimState, r: &EpRecipe, v: ObjId) -> Option<u32> {
    if !(r.vessels.is_empty() || r.vessels.contains(&v)) {
        return None;
    }
    let mut c = 0;
    for s in 0..16u8 {
        if r.subs_in & (1 << s) != 0 && !holds(st, v, s) {
            c += match cooked_from(es, s) {
                Some(_) => cook_in(es, st, v, s)?,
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
    let recipes = es
        .transitions
        .recipes
        .iter()
        .filter(|r| r.subs_out & (1 << x) != 0)
        .filter_map(|r| recipe_in(es, st, r, v));
    cook_in(es, st, v, x).into_iter().chain(recipes).min()
}

/// Primitives that bring future object `o` into being through a recipe, or None.
fn make_object(es: &EpisodeStatic, st: &SimState, o: ObjId) -> Option<u32> {
    es.transitions
        .recipes
        .iter()
        .filter(|r| r.objs_out.contains(&o))
        .flat_map(|r| vessels(es, st).filter_map(move |v| recipe_in(es, st, r, v)))
        .min()
}

/// Whether a transition of the episode makes substance `x`.
pub(super) fn made(es: &EpisodeStatic, x: u8) -> bool {
    cooked_from(es, x).is_some()
        || es
            .transitions
            .recipes
            .iter()
            .any(|r| r.subs_out & (1 << x) != 0)
}

/// Whether some object in the world holds or is covered with `x`.
fn anywhere(st: &SimState, x: u8) -> bool {
    st.objs.iter().any(|o| {
        let m = &o.state;
        !m.has(flags::FUTURE) && (m.contains | m.filled | m.covered) & (1 << x) != 0
    })
}

/// The cost of making an unmet `pred(args)` hold through a transition, when it asks for a
/// substance no object has yet (or an object still to come) and a transition of the episode
/// makes it; None otherwise (the caller's usual estimate applies). `args` are problem object
/// indices.
pub(super) fn literal(
    pred: &str,
    args: &[usize],
    es: &EpisodeStatic,
    st: &SimState,
) -> Option<u32> {
    let bind = |k: usize| args.get(k).and_then(|&i| es.bindings.get(i));
    let sub = |k: usize| match bind(k) {
        Some(Binding::Substance(s)) => Some(*s),
        _ => None,
    };
    match (pred, bind(0)) {
        ("real" | "cooked", Some(Binding::Obj(o))) if st.st(*o).has(flags::FUTURE) => {
            make_object(es, st, *o)
        }
        ("real", _) => {
            let x = sub(0)?;
            if !made(es, x) || anywhere(st, x) {
                return None;
            }
            vessels(es, st).filter_map(|v| make_in(es, st, v, x)).min()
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

/// Add to `rel` (problem object indices) what making something in `of` needs: for a substance
/// cooked from another, that raw substance; for a recipe's product, the recipe's input
/// substances and objects, its vessels and the mixing tools. Returns whether one of them
/// needs heat.
pub(super) fn making_needs(
    es: &EpisodeStatic,
    of: &[usize],
    rel: &mut std::collections::BTreeSet<usize>,
) -> bool {
    let index_of = |b: Binding| es.bindings.iter().position(|x| *x == b);
    let mut heat = false;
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
    heat
}
