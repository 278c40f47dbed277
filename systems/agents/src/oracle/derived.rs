//! Goal distance for substances that come into being: a goal literal that wants a substance
//! no object holds yet (`real cooked__water`, `filled mug cooked__water`) cannot be made to
//! hold by moving things, only by running the transition that makes it (heating a vessel that
//! holds the raw substance). Without this the estimate is flat until the transition fires, and
//! the search meets a plateau as wide as every fetch-and-place in the scene.
//!
//! The estimate counts the primitives of the shortest usual way: fill the vessel with the raw
//! substance (grasp, navigate, fill), put it in or on a heat source (navigate, place; open the
//! source first and close it after when the source needs that), switch the source on, wait.

use dynaplan_core::prelude::*;
use dynaplan_core::thermal;
use dynaplan_core::world::Binding;

/// What substance `x` is cooked from in this episode, with the temperature it takes.
pub(super) fn cooked_from(es: &EpisodeStatic, x: u8) -> Option<(u8, f32)> {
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

/// Primitives that make substance `x` in vessel `v`, or None when no transition of the episode
/// makes `x` (or no heat source can).
fn make_in(es: &EpisodeStatic, st: &SimState, v: ObjId, x: u8) -> Option<u32> {
    let (from, temp) = cooked_from(es, x)?;
    let fill = if holds(st, v, x) || holds(st, v, from) {
        0
    } else if st.is_held(v) {
        2
    } else {
        // Grasp it (out of a closed container first), then navigate to a source and fill.
        let shut = st
            .container_of(es, v)
            .is_some_and(|c| es.objs[c as usize].abilities.openable && !st.st(c).has(flags::OPEN));
        4 + u32::from(shut)
    };
    let heat = heat_cost(es, st, v, temp);
    (heat != u32::MAX).then(|| fill + heat)
}

/// Whether some object in the world holds or is covered with `x`.
fn anywhere(st: &SimState, x: u8) -> bool {
    st.objs.iter().any(|o| {
        let m = &o.state;
        !m.has(flags::FUTURE) && (m.contains | m.filled | m.covered) & (1 << x) != 0
    })
}

/// The cost of making an unmet `pred(args)` hold through a transition, when it asks for a
/// substance no object has yet and a transition of the episode makes it; None otherwise (the
/// caller's usual estimate applies). `args` are problem object indices.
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
    match pred {
        "real" => {
            let x = sub(0)?;
            cooked_from(es, x)?;
            if anywhere(st, x) {
                return None;
            }
            (0..st.objs.len() as ObjId)
                .filter(|&v| {
                    let o = &es.objs[v as usize];
                    o.kind == ObjKind::Movable
                        && o.abilities.fillable
                        && !st.st(v).has(flags::FUTURE)
                })
                .filter_map(|v| make_in(es, st, v, x))
                .min()
        }
        "filled" | "contains" => {
            let Some(Binding::Obj(v)) = bind(0) else {
                return None;
            };
            let x = sub(1)?;
            if anywhere(st, x) {
                return None;
            }
            make_in(es, st, *v, x)
        }
        _ => None,
    }
}
