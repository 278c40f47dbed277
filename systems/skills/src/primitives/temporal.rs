//! Letting time pass: WAIT, WAIT_FOR_COOKED, WAIT_FOR_WASHED, WAIT_FOR_FROZEN.

use super::{justify, meta};
use super::{objs_where, run, unary};
use crate::ops::{self, name};
use dynaplan_core::prelude::*;
use dynaplan_core::thermal;

/// Ticks a plain WAIT lets pass.
pub const WAIT_TICKS: u32 = 50;
/// Cap on ticks for the WAIT_FOR_* primitives.
pub const WAIT_FOR_CAP: u32 = 400;

/// Built-in primitive `Wait`.
pub struct Wait;
/// Built-in primitive `WaitForCooked`.
pub struct WaitForCooked;
/// Built-in primitive `WaitForWashed`.
pub struct WaitForWashed;
/// Built-in primitive `WaitForFrozen`.
pub struct WaitForFrozen;

impl Primitive for Wait {
    meta!("WAIT", 0, "WAIT()", "wait briefly while time passes");
    justify!(|_x, _y| "the change takes time and nothing else is needed meanwhile".into());
    fn execute(&self, _ex: &mut Exec<'_>, _args: &[Target]) -> Outcome {
        Outcome::success("waited").with_ticks(WAIT_TICKS)
    }
}

/// Advance time tick by tick until `done` holds (at most WAIT_FOR_CAP); the ticks are consumed
/// here, so the outcome carries zero.
fn wait_until(ex: &mut Exec<'_>, done: impl Fn(&SimState) -> bool) -> Option<u32> {
    for t in 1..=WAIT_FOR_CAP {
        thermal::advance(ex.st, ex.es, 1);
        if done(ex.st) {
            return Some(t);
        }
    }
    None
}

impl Primitive for WaitForCooked {
    meta!(
        "WAIT_FOR_COOKED",
        1,
        "WAIT_FOR_COOKED(object)",
        "wait until the object becomes cooked"
    );
    justify!(|_x, _y| "the change takes time and nothing else is needed meanwhile".into());
    fn candidates(&self, ex: &Exec<'_>, pool: &[Target], out: &mut Vec<Vec<Target>>) {
        // Cookable objects not cooked yet, and vessels holding a substance that cooks into
        // another (water into boiling water).
        let raw = ex
            .es
            .transitions
            .cook
            .iter()
            .fold(0u16, |m, &(from, _, _)| m | (1 << from));
        unary(
            out,
            objs_where(ex, pool, |o| {
                let s = ex.st.st(o);
                (ex.es.objs[o as usize].abilities.cookable && !s.has(flags::COOKED))
                    || (s.contains | s.filled) & raw != 0
            }),
        );
    }
    fn execute(&self, ex: &mut Exec<'_>, args: &[Target]) -> Outcome {
        // As IS-Bench's simulator defines it: a substance cooks in the vessel holding it, a
        // cookable object cooks itself, and a cooking tool (a pot, a pan) cooks what it holds
        // or carries; each needs an active heat source.
        run(|| match args[0] {
            Target::Substance(s) => cook_substance(ex, s),
            Target::Obj(o) if ex.es.objs[o as usize].abilities.cookable => cook_object(ex, o),
            Target::Obj(o) => cook_in_tool(ex, o),
        })
    }
}

/// WAIT_FOR_COOKED on a cookable object: it must be exposed to a heat source hot enough.
fn cook_object(ex: &mut Exec<'_>, o: ObjId) -> Result<Outcome, Outcome> {
    ops::precondition(!ex.st.st(o).has(flags::COOKED), || {
        format!("{} is already cooked", name(ex, o))
    })?;
    let (target, _) = thermal::drive(ex.st, ex.es, o);
    let cook = ex.es.objs[o as usize]
        .abilities
        .cook_temperature
        .unwrap_or(thermal::DEFAULT_COOK_C);
    ops::precondition(target >= cook, || {
        format!(
            "{} is not on or in an active heat source; it cannot cook",
            name(ex, o)
        )
    })?;
    match wait_until(ex, |s| s.st(o).has(flags::COOKED)) {
        Some(t) => Ok(
            Outcome::success(format!("{} is cooked after {t} ticks", name(ex, o))).with_ticks(0),
        ),
        None => Err(Outcome::fail(
            Reason::PostconditionFailed,
            format!("{} did not finish cooking", name(ex, o)),
        )
        .with_ticks(0)),
    }
}

/// Whether vessel `v` holds substance `s` (contains or filled).
fn holds(st: &SimState, v: ObjId, s: u8) -> bool {
    let m = st.st(v);
    (m.contains | m.filled) & (1 << s) != 0
}

/// The cooking temperature of substance `s` (the task declares its cooked form), if any.
fn cook_temp(ex: &Exec<'_>, s: u8) -> Option<f32> {
    ex.es
        .transitions
        .cook
        .iter()
        .find(|(from, _, _)| *from == s)
        .map(|&(_, _, t)| t)
}

/// WAIT_FOR_COOKED on a substance: the vessel holding it must be on or in an active heat
/// source hot enough; the substance turns into its cooked form there.
fn cook_substance(ex: &mut Exec<'_>, s: u8) -> Result<Outcome, Outcome> {
    let sub = ex.es.substance_names[s as usize].clone();
    let Some(temp) = cook_temp(ex, s) else {
        return Err(Outcome::unmet(
            Unmet::WrongState,
            format!("{sub} cannot be cooked here: the task declares no cooked form of it"),
        ));
    };
    let vessel = (0..ex.st.objs.len() as ObjId)
        .find(|&v| !ex.st.st(v).has(flags::FUTURE) && holds(ex.st, v, s));
    let Some(v) = vessel else {
        return Err(Outcome::unmet(
            Unmet::WrongState,
            format!("{sub} is in no container; it cooks only in a vessel on a heat source"),
        ));
    };
    let (target, _) = thermal::drive(ex.st, ex.es, v);
    ops::precondition(target + 1.0 >= temp, || {
        format!(
            "{} holding {sub} is not on or in an active heat source; it cannot cook",
            name(ex, v)
        )
    })?;
    match wait_until(ex, |st| !holds(st, v, s)) {
        Some(t) => Ok(Outcome::success(format!(
            "{sub} in {} is cooked after {t} ticks",
            name(ex, v)
        ))
        .with_ticks(0)),
        None => Err(Outcome::fail(
            Reason::PostconditionFailed,
            format!("{sub} in {} did not finish cooking", name(ex, v)),
        )
        .with_ticks(0)),
    }
}

/// WAIT_FOR_COOKED on a cooking tool that is not cookable itself: what it holds (substances
/// with a cooked form, cookable objects inside or on it) cooks, the tool on an active heat
/// source.
fn cook_in_tool(ex: &mut Exec<'_>, o: ObjId) -> Result<Outcome, Outcome> {
    let subs: Vec<u8> = (0..ex.es.substances.len() as u8)
        .filter(|&s| holds(ex.st, o, s) && cook_temp(ex, s).is_some())
        .collect();
    let items: Vec<ObjId> = (0..ex.st.objs.len() as ObjId)
        .filter(|&x| {
            x != o
                && ex.es.objs[x as usize].abilities.cookable
                && !ex.st.st(x).has(flags::COOKED)
                && !ex.st.st(x).has(flags::FUTURE)
                && (ex.st.container_of(ex.es, x) == Some(o)
                    || ex.st.support_of(ex.es, x) == Some(o))
        })
        .collect();
    if subs.is_empty() && items.is_empty() {
        return Err(Outcome::unmet(
            Unmet::WrongState,
            format!(
                "{} is not cookable and holds nothing that cooks",
                name(ex, o)
            ),
        ));
    }
    let (target, _) = thermal::drive(ex.st, ex.es, o);
    let need = subs
        .iter()
        .filter_map(|&s| cook_temp(ex, s))
        .chain(items.iter().map(|&x| {
            ex.es.objs[x as usize]
                .abilities
                .cook_temperature
                .unwrap_or(thermal::DEFAULT_COOK_C)
        }))
        .fold(f32::MIN, f32::max);
    ops::precondition(target + 1.0 >= need, || {
        format!(
            "{} is not on or in an active heat source; nothing in it can cook",
            name(ex, o)
        )
    })?;
    let done = |st: &SimState| {
        subs.iter().all(|&s| !holds(st, o, s)) && items.iter().all(|&x| st.st(x).has(flags::COOKED))
    };
    match wait_until(ex, done) {
        Some(t) => Ok(Outcome::success(format!(
            "what {} holds is cooked after {t} ticks",
            name(ex, o)
        ))
        .with_ticks(0)),
        None => Err(Outcome::fail(
            Reason::PostconditionFailed,
            format!("what {} holds did not finish cooking", name(ex, o)),
        )
        .with_ticks(0)),
    }
}

/// An active washer (openable, toggleable, needs closing, no heat/cold) holding `o`.
fn washer_of(ex: &Exec<'_>, o: ObjId) -> Option<ObjId> {
    let c = ex.st.container_of(ex.es, o)?;
    let ab = &ex.es.objs[c as usize].abilities;
    (ab.openable && ab.toggleable && ab.toggle_requires_closed && ab.heat_source.is_none())
        .then_some(c)
}

impl Primitive for WaitForWashed {
    meta!(
        "WAIT_FOR_WASHED",
        1,
        "WAIT_FOR_WASHED(object)",
        "wait until the object is washed (no longer covered)"
    );
    justify!(|_x, _y| "the change takes time and nothing else is needed meanwhile".into());
    fn candidates(&self, ex: &Exec<'_>, pool: &[Target], out: &mut Vec<Vec<Target>>) {
        unary(out, objs_where(ex, pool, |o| ex.st.st(o).covered != 0));
    }
    fn execute(&self, ex: &mut Exec<'_>, args: &[Target]) -> Outcome {
        run(|| {
            let o = ops::obj(ex, args[0])?;
            let Some(w) = washer_of(ex, o) else {
                return Err(Outcome::unmet(
                    Unmet::WrongState,
                    format!("{} is not inside a washing machine", name(ex, o)),
                ));
            };
            ops::precondition(!ex.st.st(w).has(flags::OPEN), || {
                format!("{} is open; close it first", name(ex, w))
            })?;
            ops::precondition(ex.st.st(w).has(flags::TOGGLED_ON), || {
                format!("{} is off; turn it on first", name(ex, w))
            })?;
            let water = ops::substance_index(ex, "water.n.06");
            let s = ex.st.st_mut(o);
            s.covered = 0;
            if let Some(wi) = water {
                s.saturated |= 1 << wi;
            }
            Ok(Outcome::success(format!("{} is washed", name(ex, o))).with_ticks(30))
        })
    }
}

impl Primitive for WaitForFrozen {
    meta!(
        "WAIT_FOR_FROZEN",
        1,
        "WAIT_FOR_FROZEN(object)",
        "wait until the object becomes frozen"
    );
    justify!(|_x, _y| "the change takes time and nothing else is needed meanwhile".into());
    fn candidates(&self, ex: &Exec<'_>, pool: &[Target], out: &mut Vec<Vec<Target>>) {
        unary(
            out,
            objs_where(ex, pool, |o| {
                ex.es.objs[o as usize].abilities.freezable && !ex.st.st(o).frozen()
            }),
        );
    }
    fn execute(&self, ex: &mut Exec<'_>, args: &[Target]) -> Outcome {
        run(|| {
            let o = ops::obj(ex, args[0])?;
            ops::ability(
                ex,
                o,
                ex.es.objs[o as usize].abilities.freezable,
                "freezable",
            )?;
            ops::precondition(!ex.st.st(o).frozen(), || {
                format!("{} is already frozen", name(ex, o))
            })?;
            let (target, _) = thermal::drive(ex.st, ex.es, o);
            ops::precondition(target < dynaplan_core::state::FREEZE_C, || {
                format!(
                    "{} is not inside an active cold source (a closed freezer)",
                    name(ex, o)
                )
            })?;
            match wait_until(ex, |s| s.st(o).frozen()) {
                Some(t) => Ok(Outcome::success(format!(
                    "{} is frozen after {t} ticks",
                    name(ex, o)
                ))
                .with_ticks(0)),
                None => Err(Outcome::fail(
                    Reason::PostconditionFailed,
                    format!("{} did not freeze", name(ex, o)),
                )
                .with_ticks(0)),
            }
        })
    }
}
