//! Time: heat and cold sources, ambient drift, cooking and burning.
//!
//! Every primitive takes ticks; during them objects on or in an active heat source warm toward
//! its temperature, objects in an active cold source cool, everything else drifts to ambient.
//! Cooked is reached at the synset's cook temperature and is permanent; Burnt follows well
//! above it. Frozen and Hot are read off the temperature.

use crate::geom::BodyGeom;
use crate::kb::ThermalSource;
use crate::model::{EpisodeStatic, ObjKind};
use crate::state::{AMBIENT_C, ObjId, SimState, flags};

/// Fraction of a source's heating rate applied per tick.
pub const SOURCE_DT: f32 = 0.25;
/// Ambient relaxation per tick.
pub const AMBIENT_RATE: f32 = 0.02;
/// Burnt at this many degrees above the cook temperature.
pub const BURN_MARGIN: f32 = 180.0;
pub use crate::kb::DEFAULT_COOK_C;

fn active(st: &SimState, src: ObjId, t: &ThermalSource) -> bool {
    let s = st.st(src);
    (!t.requires_toggled_on || s.has(flags::TOGGLED_ON))
        && (!t.requires_closed || !s.has(flags::OPEN))
}

/// Whether `o` is exposed to source `src` (inside it, or on it, or in/on a vessel on it).
pub fn exposed(st: &SimState, es: &EpisodeStatic, o: ObjId, src: ObjId, t: &ThermalSource) -> bool {
    let geom = |x| st.geom(es, x);
    let vessel = std::cell::OnceCell::new();
    exposed_with(st, es, o, src, t, &geom, &vessel)
}

/// [`exposed`] with each object's geometry from `geom` (the same values as [`SimState::geom`])
/// and `o`'s vessel (its container, else its support: it does not depend on the source)
/// computed at most once in `vessel`.
fn exposed_with(
    st: &SimState,
    es: &EpisodeStatic,
    o: ObjId,
    src: ObjId,
    t: &ThermalSource,
    geom: &impl Fn(ObjId) -> BodyGeom,
    vessel: &std::cell::OnceCell<Option<ObjId>>,
) -> bool {
    let v = || {
        *vessel.get_or_init(|| {
            st.container_with(es, o, geom)
                .or_else(|| st.support_with(o, geom))
        })
    };
    exposed_by(st, es, o, src, t, geom, &v)
}

/// [`exposed`] with each object's geometry from `geom` and `o`'s vessel (its container, else
/// its support) from `vessel`, asked only when the answer depends on it.
fn exposed_by(
    st: &SimState,
    es: &EpisodeStatic,
    o: ObjId,
    src: ObjId,
    t: &ThermalSource,
    geom: &impl Fn(ObjId) -> BodyGeom,
    vessel: &impl Fn() -> Option<ObjId>,
) -> bool {
    // `SimState::inside` and `SimState::on_top`, on the geometries of `geom`.
    let inside =
        |a: ObjId, b: ObjId| a != b && !st.is_held(a) && crate::geom::inside(&geom(a), &geom(b));
    let on_top = |a: ObjId, b: ObjId| {
        a != b && !st.is_held(a) && !st.is_held(b) && crate::geom::on_top(&geom(a), &geom(b))
    };
    if t.requires_inside {
        return inside(o, src);
    }
    if on_top(o, src) || inside(o, src) {
        return true;
    }
    match vessel() {
        Some(v) if v != src && es.objs[v as usize].kind == ObjKind::Movable => on_top(v, src),
        _ => false,
    }
}

/// Every heat and cold source of the episode, active or not, in the order [`drive`] tries
/// them (objects in id order, a heat source before a cold one). It depends on the episode
/// only: compute it once for many [`advance_in`] calls.
pub fn sources(es: &EpisodeStatic) -> Vec<(ObjId, &ThermalSource)> {
    let mut out = vec![];
    for (src, s) in es.objs.iter().enumerate() {
        for t in [
            s.abilities.heat_source.as_ref(),
            s.abilities.cold_source.as_ref(),
        ]
        .into_iter()
        .flatten()
        {
            out.push((src as ObjId, t));
        }
    }
    out
}

/// The active heat and cold sources of `st`, in the order [`drive`] tries them (objects in id
/// order, a heat source before a cold one).
fn active_sources<'a>(st: &SimState, es: &'a EpisodeStatic) -> Vec<(ObjId, &'a ThermalSource)> {
    let mut out = sources(es);
    out.retain(|&(src, t)| active(st, src, t));
    out
}

/// The source driving `o`'s temperature now: (target temperature, rate per tick).
pub fn drive(st: &SimState, es: &EpisodeStatic, o: ObjId) -> (f32, f32) {
    drive_with(st, es, o, &active_sources(st, es), &|x| st.geom(es, x))
}

/// [`drive`] over the sources of [`active_sources`] (inactive ones never drive).
fn drive_with(
    st: &SimState,
    es: &EpisodeStatic,
    o: ObjId,
    sources: &[(ObjId, &ThermalSource)],
    geom: &impl Fn(ObjId) -> BodyGeom,
) -> (f32, f32) {
    let vessel = std::cell::OnceCell::new();
    for &(src, t) in sources {
        if src != o && exposed_with(st, es, o, src, t, geom, &vessel) {
            return (t.temperature, t.heating_rate * SOURCE_DT);
        }
    }
    (AMBIENT_C, AMBIENT_RATE)
}

/// Advance the episode clock by `ticks`.
pub fn advance(st: &mut SimState, es: &EpisodeStatic, ticks: u32) {
    if ticks == 0 {
        return;
    }
    st.ticks += ticks;
    // Nothing moves while time passes, so the exposures are computed once, each object's
    // geometry at most once and only when a test needs it (none without an active source).
    let sources = active_sources(st, es);
    let n = if sources.is_empty() { 0 } else { st.objs.len() };
    let geoms: Vec<std::cell::OnceCell<BodyGeom>> = (0..n).map(|_| Default::default()).collect();
    let geom = |x: ObjId| *geoms[x as usize].get_or_init(|| st.geom(es, x));
    let drives: Vec<(ObjId, f32, f32)> = (0..st.objs.len() as ObjId)
        .filter(|&o| es.objs[o as usize].kind == ObjKind::Movable)
        .map(|o| {
            let (t, r) = drive_with(st, es, o, &sources, &geom);
            (o, t, r)
        })
        .collect();
    for (o, target, rate) in drives {
        tick(st, es, o, target, rate, ticks);
    }
    if !es.transitions.is_empty() {
        crate::transition::after_heat(st, es);
    }
}

/// `ticks` ticks of `o`'s temperature toward `target` at `rate`, with cooking and burning.
fn tick(st: &mut SimState, es: &EpisodeStatic, o: ObjId, target: f32, rate: f32, ticks: u32) {
    let ab = &es.objs[o as usize].abilities;
    let cook = ab.cook_temperature.unwrap_or(DEFAULT_COOK_C);
    let s = st.st_mut(o);
    for _ in 0..ticks {
        s.temperature += (target - s.temperature) * rate;
        if ab.cookable && s.temperature >= cook {
            s.set(flags::COOKED, true);
        }
        if ab.cookable && s.temperature >= cook + BURN_MARGIN {
            s.set(flags::BURNT, true);
        }
    }
}

/// [`advance`] for a state whose geometry is already known: `geoms` holds every object's
/// [`SimState::geom`] and `vessel(o)` each movable's container, else its support
/// ([`SimState::container_in`], else [`SimState::support_in`] on `geoms`); `all_sources` is
/// [`sources`] of the episode. The same result as [`advance`], bit for bit, without its
/// allocations and geometry (for searches that compute both for every state anyway).
pub fn advance_in(
    st: &mut SimState,
    es: &EpisodeStatic,
    ticks: u32,
    all_sources: &[(ObjId, &ThermalSource)],
    geoms: &[BodyGeom],
    vessel: impl Fn(ObjId) -> Option<ObjId>,
) {
    if ticks == 0 {
        return;
    }
    st.ticks += ticks;
    let geom = |x: ObjId| geoms[x as usize];
    for o in 0..st.objs.len() as ObjId {
        if es.objs[o as usize].kind != ObjKind::Movable {
            continue;
        }
        // `drive_with` over the active sources. Each movable's drive is found and applied in
        // turn rather than all found first (as `advance` does): the same drives, since a drive
        // reads poses, the held object and the sources' open and on flags, and time passing
        // writes only temperatures and the cooked and burnt flags.
        let mut d = (AMBIENT_C, AMBIENT_RATE);
        for &(src, t) in all_sources {
            if src != o && active(st, src, t) && exposed_by(st, es, o, src, t, &geom, &|| vessel(o))
            {
                d = (t.temperature, t.heating_rate * SOURCE_DT);
                break;
            }
        }
        tick(st, es, o, d.0, d.1, ticks);
    }
    if !es.transitions.is_empty() {
        crate::transition::after_heat(st, es);
    }
}
