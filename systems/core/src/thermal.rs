//! Time: heat and cold sources, ambient drift, cooking and burning.
//!
//! Every primitive takes ticks; during them objects on or in an active heat source warm toward
//! its temperature, objects in an active cold source cool, everything else drifts to ambient.
//! Cooked is reached at the synset's cook temperature and is permanent; Burnt follows well
//! above it. Frozen and Hot are read off the temperature.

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
    if t.requires_inside {
        return st.inside(es, o, src);
    }
    if st.on_top(es, o, src) || st.inside(es, o, src) {
        return true;
    }
    match st.container_of(es, o).or_else(|| st.support_of(es, o)) {
        Some(v) if v != src && es.objs[v as usize].kind == ObjKind::Movable => {
            st.on_top(es, v, src)
        }
        _ => false,
    }
}

/// The source driving `o`'s temperature now: (target temperature, rate per tick).
pub fn drive(st: &SimState, es: &EpisodeStatic, o: ObjId) -> (f32, f32) {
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
            if active(st, src, t) && exposed(st, es, o, src, t) {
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
    // Nothing moves while time passes, so the exposures are computed once.
    let drives: Vec<(ObjId, f32, f32)> = (0..st.objs.len() as ObjId)
        .filter(|&o| es.objs[o as usize].kind == ObjKind::Movable)
        .map(|o| {
            let (t, r) = drive(st, es, o);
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
