//! Things that come into being (BDDL `future` / `real`), from the knowledge base's derivative
//! synsets: heating a vessel cooks the substances it holds (`water.n.06` ->
//! `cooked__water.n.01`), a hot object melts into a substance in its vessel (`butter.n.01` ->
//! `melted__butter.n.01`), and cutting an object either slices it into its halves (two future
//! `half__<x>` objects become real beside it) or dices it into a substance (`diced__<x>`) in
//! its vessel. A transition exists only when the task declares what it produces; the consumed
//! object leaves the world (parked below the floor, flagged [`flags::FUTURE`]).

use crate::geom::Pose;
use crate::model::EpisodeStatic;
use crate::state::{HOT_C, ObjId, SimState, flags};

pub use crate::model::Transitions;

/// Where a consumed object's substance goes: its container, else what it stands on.
fn vessel(st: &SimState, es: &EpisodeStatic, o: ObjId) -> Option<ObjId> {
    st.container_of(es, o).or_else(|| st.support_of(es, o))
}

/// Take `o` out of the world.
pub(crate) fn consume(st: &mut SimState, o: ObjId) {
    if st.robot.held == Some(o) {
        st.robot.held = None;
    }
    st.objs[o as usize].pose = Pose::at(0.0, 0.0, -10.0);
    st.st_mut(o).set(flags::FUTURE, true);
}

/// Add substance `s` to `v`: into it if it holds things, else onto it.
fn deposit(st: &mut SimState, es: &EpisodeStatic, v: ObjId, s: u8) {
    let vs = &es.objs[v as usize];
    let holds = vs.abilities.fillable || vs.interior.is_some();
    let m = st.st_mut(v);
    if holds {
        m.contains |= 1 << s;
    } else {
        m.covered |= 1 << s;
    }
}

/// Apply the heat-driven transitions after time passed (called by [`crate::thermal::advance`]).
pub fn after_heat(st: &mut SimState, es: &EpisodeStatic) {
    let t = &es.transitions;
    for &(from, to, temp) in &t.cook {
        for d in st.objs.iter_mut() {
            // Within a degree: a source at exactly the cook temperature (a microwave at 100 °C
            // boiling water) is approached, never passed.
            if d.state.temperature + 1.0 < temp || d.state.has(flags::FUTURE) {
                continue;
            }
            for m in [&mut d.state.contains, &mut d.state.filled] {
                if *m & (1 << from) != 0 {
                    *m = (*m & !(1 << from)) | (1 << to);
                }
            }
        }
    }
    for &(o, s) in &t.melt {
        if st.st(o).has(flags::FUTURE) || st.st(o).temperature < HOT_C {
            continue;
        }
        let v = vessel(st, es, o);
        consume(st, o);
        if let Some(v) = v {
            deposit(st, es, v, s);
        }
    }
}

/// Whether cutting `o` once more dices it: it is sliced already and its halves dice into a
/// substance of the task ([`Transitions::dice_halved`]).
pub fn dices_when_cut_again(st: &SimState, es: &EpisodeStatic, o: ObjId) -> bool {
    st.st(o).has(flags::SLICED) && es.transitions.dice_halved.iter().any(|(x, _)| *x == o)
}

/// Apply what cutting `o` yields (called by the CUT primitive after `o` is cut; `again`: it
/// was sliced before this cut). Returns what came into being, for the outcome message.
pub fn after_cut(st: &mut SimState, es: &EpisodeStatic, o: ObjId, again: bool) -> Option<String> {
    let t = &es.transitions;
    if let Some(&(_, s)) = t.dice_halved.iter().find(|(x, _)| *x == o) {
        if !again {
            return Some("it is in halves; cutting them again dices them".into());
        }
        let v = vessel(st, es, o);
        consume(st, o);
        if let Some(v) = v {
            deposit(st, es, v, s);
        }
        return Some(format!(
            "its halves are now {}",
            es.substance_names[s as usize]
        ));
    }
    if let Some((_, halves)) = t.slice.iter().find(|(x, _)| *x == o) {
        let at = st.objs[o as usize].pose;
        let base = at.pos.z - es.objs[o as usize].half.z;
        let v = vessel(st, es, o);
        consume(st, o);
        let mut names = vec![];
        for &h in halves {
            let half = es.objs[h as usize].half;
            st.st_mut(h).set(flags::FUTURE, false);
            // A free spot on the same support (or in the same container), nearest first;
            // else where the whole one was.
            let spot = v.and_then(|v| {
                let inside = st.inside(es, h, v) || es.objs[v as usize].interior.is_some();
                let mut spots = crate::place::free_spots(st, es, v, h, inside);
                spots.sort_by(|a, b| {
                    let da = (a.pos.x - at.pos.x).powi(2) + (a.pos.y - at.pos.y).powi(2);
                    let db = (b.pos.x - at.pos.x).powi(2) + (b.pos.y - at.pos.y).powi(2);
                    da.total_cmp(&db)
                });
                spots.into_iter().next()
            });
            st.objs[h as usize].pose =
                spot.unwrap_or_else(|| Pose::at(at.pos.x, at.pos.y, base + half.z + 0.001));
            names.push(es.objs[h as usize].name.clone());
        }
        return Some(format!("it came apart into {}", names.join(" and ")));
    }
    if let Some(&(_, s)) = t.dice.iter().find(|(x, _)| *x == o) {
        let v = vessel(st, es, o);
        consume(st, o);
        if let Some(v) = v {
            deposit(st, es, v, s);
        }
        return Some(format!("it is now {}", es.substance_names[s as usize]));
    }
    None
}
