//! Building blocks for primitives: argument checks, reach, access, carrying and placing.
//! Public so that plugin primitives are written with the same tools as the built-ins.

use dynaplan_core::faults;
use dynaplan_core::place;
use dynaplan_core::prelude::*;
use dynaplan_core::state::hand_point;

pub type Check<T> = Result<T, Outcome>;

/// Object name for messages.
pub fn name(ex: &Exec<'_>, o: ObjId) -> String {
    ex.es.objs[o as usize].name.clone()
}

/// The argument must be an object, not a substance.
pub fn obj(ex: &Exec<'_>, t: Target) -> Check<ObjId> {
    match t {
        Target::Obj(o) => Ok(o),
        Target::Substance(s) => Err(Outcome::fail(
            Reason::InvalidAction,
            format!(
                "{} is a substance, not an object: use the object that holds or produces it",
                ex.es.substance_names[s as usize]
            ),
        )),
    }
}

/// The object must be within the arm's reach from the current base pose.
pub fn reach(ex: &Exec<'_>, o: ObjId) -> Check<()> {
    if ex.st.is_held(o) {
        return Ok(());
    }
    let a = ex.st.aabb(ex.es, o);
    if ex.es.robot.reaches(&ex.st.robot, &a) {
        Ok(())
    } else {
        Err(faults::out_of_reach(&name(ex, o)))
    }
}

/// The object must not be shut inside a closed container.
pub fn accessible(ex: &Exec<'_>, o: ObjId) -> Check<()> {
    match ex.st.enclosed_by_closed(ex.es, o) {
        Some(c) => Err(Outcome::unmet(
            Unmet::Closed,
            format!(
                "{} is inside {}, which is closed; open it first",
                name(ex, o),
                name(ex, c)
            ),
        )),
        None => Ok(()),
    }
}

/// Reachable and accessible.
pub fn touchable(ex: &Exec<'_>, o: ObjId) -> Check<()> {
    accessible(ex, o)?;
    reach(ex, o)
}

pub fn movable(ex: &Exec<'_>, o: ObjId) -> Check<()> {
    if ex.es.objs[o as usize].kind == ObjKind::Movable {
        Ok(())
    } else {
        Err(Outcome::fail(
            Reason::Affordance,
            format!("{} is fixed in place and cannot be picked up", name(ex, o)),
        ))
    }
}

/// The hand must hold `o`.
pub fn holding(ex: &Exec<'_>, o: ObjId, role: &str) -> Check<()> {
    match ex.st.robot.held {
        Some(h) if h == o => Ok(()),
        Some(h) => Err(Outcome::unmet(
            Unmet::NotHeld,
            format!(
                "the hand holds {}, not the {role} {}",
                name(ex, h),
                name(ex, o)
            ),
        )),
        None => Err(Outcome::unmet(
            Unmet::NotHeld,
            format!("the hand is empty; grasp the {role} {} first", name(ex, o)),
        )),
    }
}

pub fn ability(ex: &Exec<'_>, o: ObjId, ok: bool, what: &str) -> Check<()> {
    if ok {
        Ok(())
    } else {
        Err(Outcome::fail(
            Reason::Affordance,
            format!("{} is not {what}", name(ex, o)),
        ))
    }
}

/// A state precondition (`wrong_state` when unmet; see [`unmet`] for the others).
pub fn precondition(ok: bool, message: impl FnOnce() -> String) -> Check<()> {
    unmet(ok, Unmet::WrongState, message)
}

/// A precondition whose failure has the structured code `kind`.
pub fn unmet(ok: bool, kind: Unmet, message: impl FnOnce() -> String) -> Check<()> {
    if ok {
        Ok(())
    } else {
        Err(Outcome::unmet(kind, message()))
    }
}

/// Whether a particle source currently produces `substance` (all its conditions hold).
pub fn producing(ex: &Exec<'_>, src: ObjId, substance: &str) -> bool {
    ex.es.objs[src as usize]
        .abilities
        .particle_source
        .get(substance)
        .is_some_and(|conds| ex.st.meets(src, conds))
}

/// Whether a particle applier (an atomizer, a shaker) currently applies `substance`: all its
/// conditions hold (`toggled_on`: it is switched on, i.e. spraying; `gravity`, a shaker held
/// over the target, holds whenever it is in the hand, which SPREAD requires).
pub fn applying(ex: &Exec<'_>, applier: ObjId, substance: &str) -> bool {
    ex.es.objs[applier as usize]
        .abilities
        .particle_applier
        .get(substance)
        .is_some_and(|conds| ex.st.meets(applier, conds))
}

/// Substance index by synset.
pub fn substance_index(ex: &Exec<'_>, synset: &str) -> Option<u8> {
    ex.es
        .substances
        .iter()
        .position(|s| s == synset)
        .map(|i| i as u8)
}

/// Bits of `mask` as substance indices.
pub fn bits(mask: u16) -> impl Iterator<Item = u8> {
    (0..16u8).filter(move |i| mask & (1 << i) != 0)
}

/// Put `o` on top of / inside `dest`. With an empty hand, `o` is picked and placed in one step
/// when both are in reach. Returns the outcome with the settle check.
pub fn place(ex: &mut Exec<'_>, o: ObjId, dest: ObjId, inside: bool) -> Outcome {
    match place_inner(ex, o, dest, inside) {
        Ok(out) => out,
        Err(out) => out,
    }
}

fn place_inner(ex: &mut Exec<'_>, o: ObjId, dest: ObjId, inside: bool) -> Check<Outcome> {
    movable(ex, o)?;
    if o == dest {
        return Err(Outcome::fail(
            Reason::InvalidAction,
            format!("cannot place {} on or in itself", name(ex, o)),
        ));
    }
    match ex.st.robot.held {
        Some(h) if h == o => {}
        Some(h) => {
            return Err(Outcome::unmet(
                Unmet::HandFull,
                format!(
                    "the hand is full: it holds {}; release or place it before moving {}",
                    name(ex, h),
                    name(ex, o)
                ),
            ));
        }
        None => touchable(ex, o)?,
    }
    if ex.st.is_held(dest) {
        return Err(Outcome::unmet(
            Unmet::HandFull,
            format!("{} is in the hand; put it down first", name(ex, dest)),
        ));
    }
    if inside {
        ability(
            ex,
            dest,
            ex.es.objs[dest as usize].interior.is_some(),
            "a container",
        )?;
        let d = &ex.es.objs[dest as usize];
        if d.abilities.openable && !ex.st.st(dest).has(flags::OPEN) {
            return Err(Outcome::unmet(
                Unmet::Closed,
                format!(
                    "{} is closed; open it before placing inside",
                    name(ex, dest)
                ),
            ));
        }
    }
    touchable(ex, dest)?;
    // The object is lifted out of the scene while the spot is chosen.
    let was = ex.st.robot.held;
    ex.st.robot.held = Some(o);
    let shoulder_side = hand_point(&ex.st.robot, &ex.es.robot);
    // Putting something on an open vessel puts it in the vessel.
    let spot = if inside || ex.es.objs[dest as usize].open_top {
        place::spot_inside(ex.st, ex.es, dest, o, Some(shoulder_side), None)
    } else {
        place::spot_on_top(ex.st, ex.es, dest, o, Some(shoulder_side), None)
    };
    let Some(pose) = spot else {
        ex.st.robot.held = was;
        return Err(Outcome::fail(
            Reason::SamplingFailed,
            format!(
                "no free space {} {} for {}",
                if inside { "inside" } else { "on" },
                name(ex, dest),
                name(ex, o)
            ),
        ));
    };
    let half = ex.es.objs[o as usize].half;
    let at = Aabb::from_pose(&pose, &half);
    if !ex.es.robot.reaches(&ex.st.robot, &at) {
        ex.st.robot.held = was;
        return Err(faults::placement_out_of_reach(&name(ex, dest), inside));
    }
    ex.st.move_with_riders(ex.es, o, pose);
    ex.st.robot.held = None;
    let rel = if inside {
        Relation::Inside(o, dest)
    } else {
        Relation::OnTop(o, dest)
    };
    Ok(Outcome::success(format!(
        "placed {} {} {}",
        name(ex, o),
        if inside { "inside" } else { "on" },
        name(ex, dest)
    ))
    .with_settle(o, Some(rel)))
}
