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
        unary(
            out,
            objs_where(ex, pool, |o| {
                ex.es.objs[o as usize].abilities.cookable && !ex.st.st(o).has(flags::COOKED)
            }),
        );
    }
    fn execute(&self, ex: &mut Exec<'_>, args: &[Target]) -> Outcome {
        run(|| {
            let o = ops::obj(ex, args[0])?;
            ops::ability(ex, o, ex.es.objs[o as usize].abilities.cookable, "cookable")?;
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
                Some(t) => Ok(Outcome::success(format!(
                    "{} is cooked after {t} ticks",
                    name(ex, o)
                ))
                .with_ticks(0)),
                None => Err(Outcome::fail(
                    Reason::PostconditionFailed,
                    format!("{} did not finish cooking", name(ex, o)),
                )
                .with_ticks(0)),
            }
        })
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
                return Err(Outcome::fail(
                    Reason::Precondition,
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
