//! Articulation and switches: OPEN, CLOSE, TOGGLE_ON, TOGGLE_OFF.

use super::{justify, meta};
use super::{objs_where, run, unary};
use crate::ops::{self, name};
use dynaplan_core::prelude::*;

/// Built-in primitive `Open`.
pub struct Open;
/// Built-in primitive `Close`.
pub struct Close;
/// Built-in primitive `ToggleOn`.
pub struct ToggleOn;
/// Built-in primitive `ToggleOff`.
pub struct ToggleOff;

fn openable_args(ex: &Exec<'_>, pool: &[Target], out: &mut Vec<Vec<Target>>, want_open: bool) {
    unary(
        out,
        objs_where(ex, pool, |o| {
            ex.es.objs[o as usize].abilities.openable && ex.st.st(o).has(flags::OPEN) != want_open
        }),
    );
}

fn set_open(ex: &mut Exec<'_>, args: &[Target], open: bool) -> Outcome {
    run(|| {
        let o = ops::obj(ex, args[0])?;
        ops::ability(ex, o, ex.es.objs[o as usize].abilities.openable, "openable")?;
        ops::touchable(ex, o)?;
        let is_open = ex.st.st(o).has(flags::OPEN);
        ops::precondition(is_open != open, || {
            format!(
                "{} is already {}",
                name(ex, o),
                if open { "open" } else { "closed" }
            )
        })?;
        ex.st.st_mut(o).set(flags::OPEN, open);
        Ok(Outcome::success(format!(
            "{} is {}",
            name(ex, o),
            if open { "open" } else { "closed" }
        )))
    })
}

impl Primitive for Open {
    meta!("OPEN", 1, "OPEN(object)", "open an openable object");
    justify!(|x, _y| format!("{x} is closed and has to be opened first"));
    fn candidates(&self, ex: &Exec<'_>, pool: &[Target], out: &mut Vec<Vec<Target>>) {
        openable_args(ex, pool, out, true);
    }
    fn execute(&self, ex: &mut Exec<'_>, args: &[Target]) -> Outcome {
        set_open(ex, args, true)
    }
}

impl Primitive for Close {
    meta!("CLOSE", 1, "CLOSE(object)", "close an openable object");
    justify!(|x, _y| format!("{x} is open and should be closed"));
    fn candidates(&self, ex: &Exec<'_>, pool: &[Target], out: &mut Vec<Vec<Target>>) {
        openable_args(ex, pool, out, false);
    }
    fn execute(&self, ex: &mut Exec<'_>, args: &[Target]) -> Outcome {
        set_open(ex, args, false)
    }
}

fn set_toggle(ex: &mut Exec<'_>, args: &[Target], on: bool) -> Outcome {
    run(|| {
        let o = ops::obj(ex, args[0])?;
        let ab = ex.es.objs[o as usize].abilities.clone();
        ops::ability(ex, o, ab.toggleable, "toggleable")?;
        ops::touchable(ex, o)?;
        let is_on = ex.st.st(o).has(flags::TOGGLED_ON);
        ops::precondition(is_on != on, || {
            format!(
                "{} is already {}",
                name(ex, o),
                if on { "on" } else { "off" }
            )
        })?;
        if on && ab.toggle_requires_closed {
            ops::precondition(!ex.st.st(o).has(flags::OPEN), || {
                format!("{} is open; close it before turning it on", name(ex, o))
            })?;
        }
        ex.st.st_mut(o).set(flags::TOGGLED_ON, on);
        Ok(Outcome::success(format!(
            "{} is {}",
            name(ex, o),
            if on { "on" } else { "off" }
        )))
    })
}

impl Primitive for ToggleOn {
    meta!(
        "TOGGLE_ON",
        1,
        "TOGGLE_ON(object)",
        "turn on a toggleable object"
    );
    justify!(|x, _y| format!("{x} has to be running for the next step"));
    fn candidates(&self, ex: &Exec<'_>, pool: &[Target], out: &mut Vec<Vec<Target>>) {
        unary(
            out,
            objs_where(ex, pool, |o| {
                ex.es.objs[o as usize].abilities.toggleable && !ex.st.st(o).has(flags::TOGGLED_ON)
            }),
        );
    }
    fn execute(&self, ex: &mut Exec<'_>, args: &[Target]) -> Outcome {
        set_toggle(ex, args, true)
    }
}

impl Primitive for ToggleOff {
    meta!(
        "TOGGLE_OFF",
        1,
        "TOGGLE_OFF(object)",
        "turn off a toggleable object"
    );
    justify!(|x, _y| format!("{x} is still running and has to be switched off"));
    fn candidates(&self, ex: &Exec<'_>, pool: &[Target], out: &mut Vec<Vec<Target>>) {
        unary(
            out,
            objs_where(ex, pool, |o| {
                ex.es.objs[o as usize].abilities.toggleable && ex.st.st(o).has(flags::TOGGLED_ON)
            }),
        );
    }
    fn execute(&self, ex: &mut Exec<'_>, args: &[Target]) -> Outcome {
        set_toggle(ex, args, false)
    }
}
