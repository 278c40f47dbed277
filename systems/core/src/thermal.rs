//! Time: heat and cold sources, ambient drift, cooking and burning.
//!
//! Every primitive takes ticks; during them objects on or in an active heat source warm toward
//! its temperature, objects in an active cold source cool, everything else drifts to ambient.
//! Cooked is reached at the synset's cook temperature and is permanent; Burnt follows well
//! above it. Frozen and Hot are read off the temperature.

use crate::geom::BodyGeom;
use crate::kb::ThermalSource;
use crate::state::{AMBIENT_C, ObjId, SimState, flags};
use crate::world::{EpisodeStatic, ObjKind};

/// Fraction of a source's heating rate applied per tick.
pub const SOURCE_DT: f32 = 0.25;
/// Ambient relaxation per tick.
pub const AMBIENT_RATE: f32 = 0.02;
/// Burnt at this many degrees above the cook temperature.
pub const BURN_MARGIN: f32 = 180.0;
/// Cook temperature used when the knowledge base gives none.
pub const DEFAULT_COOK_C: f32 = 70.0;

fn active(st: &SimState, src: ObjId, t: &ThermalSource) -> bool {
    let s = st.st(src);
    (!t.requires_toggled_on || s.has(flags::TOGGLED_ON))
        && (!t.requires_closed || !s.has(flags::OPEN))
}

/// Whether `o` is exposed to source `src` (inside it, or on it, or in/on a vessel on it).
pub fn exposed(st: &SimState, es: &EpisodeStatic, o: ObjId, src: ObjId, t: &ThermalSource) -> bool {
    exposed_with(st, es, o, src, t, &|x| st.geom(es, x))
}

/// [`exposed`] with each object's geometry from `geom` (the same values as [`SimState::geom`]).
fn exposed_with(
    st: &SimState,
    es: &EpisodeStatic,
    o: ObjId,
    src: ObjId,
    t: &ThermalSource,
    geom: &impl Fn(ObjId) -> BodyGeom,
) -> bool {
    // `SimState::inside` and `SimState::on_top`, on the geometries of `geom`.
    let inside = |a: ObjId, b: ObjId| {
        a != b && !st.is_held(a) && crate::geom::inside(&geom(a), &geom(b))
    };
    let on_top = |a: ObjId, b: ObjId| {
        a != b
            && !st.is_held(a)
            && !st.is_held(b)
            && crate::geom::on_top(&geom(a), &geom(b))
    };
    if t.requires_inside {
        return inside(o, src);
    }
    if on_top(o, src) || inside(o, src) {
        return true;
    }
    match st
        .container_with(es, o, geom)
        .or_else(|| st.support_with(o, geom))
    {
        Some(v) if v != src && es.objs[v as usize].kind == ObjKind::Movable => on_top(v, src),
        _ => false,
    }
}

/// The source driving `o`'s temperature now: (target temperature, rate per tick).
pub fn drive(st: &SimState, es: &EpisodeStatic, o: ObjId) -> (f32, f32) {
    drive_with(st, es, o, &|x| st.geom(es, x))
}

fn drive_with(
    st: &SimState,
    es: &EpisodeStatic,
    o: ObjId,
    geom: &impl Fn(ObjId) -> BodyGeom,
) -> (f32, f32) {
    for (src, s) in es.objs.iter().enumerate() {
        let src = src as ObjId;
        if src == o {
            continue;
        }
        for t in [
            s.abilities.heat_source.as_ref(),
            s.abilities.cold_source.as_ref(),
        ]
        .into_iter()
        .flatten()
        {
            if active(st, src, t) && exposed_with(st, es, o, src, t, geom) {
                return (t.temperature, t.heating_rate * SOURCE_DT);
            }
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
    // Nothing moves while time passes, so the exposures are computed once, on every
    // object's geometry computed once (none without an active source: all drift to ambient).
    let any_active = es.objs.iter().enumerate().any(|(src, s)| {
        [
            s.abilities.heat_source.as_ref(),
            s.abilities.cold_source.as_ref(),
        ]
        .into_iter()
        .flatten()
        .any(|t| active(st, src as ObjId, t))
    });
    let geoms = if any_active { st.geoms(es) } else { vec![] };
    let drives: Vec<(ObjId, f32, f32)> = (0..st.objs.len() as ObjId)
        .filter(|&o| es.objs[o as usize].kind == ObjKind::Movable)
        .map(|o| {
            let (t, r) = if any_active {
                drive_with(st, es, o, &|x| geoms[x as usize])
            } else {
                (AMBIENT_C, AMBIENT_RATE)
            };
            (o, t, r)
        })
        .collect();
    for (o, target, rate) in drives {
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
    if !es.transitions.is_empty() {
        crate::transition::after_heat(st, es);
    }
}
