//! Tools: WIPE (a cleaning tool) and CUT (a slicer).

use super::{binary, objs_where, run, unary};
use super::{justify, meta};
use crate::ops::{self, bits, name};
use dynaplan_core::prelude::*;

/// Built-in primitive `Wipe`.
pub struct Wipe;
/// Built-in primitive `Cut`.
pub struct Cut;

/// Whether `tool` in its current state can remove substance `s`; Err names the unmet condition.
pub fn can_remove(ex: &Exec<'_>, tool: ObjId, s: u8) -> Result<(), String> {
    let sub = &ex.es.substances[s as usize];
    let Some(alts) = ex.es.objs[tool as usize]
        .abilities
        .particle_remover
        .get(sub)
    else {
        return Err(format!(
            "{} cannot remove {}",
            name(ex, tool),
            ex.es.substance_names[s as usize]
        ));
    };
    if alts.is_empty() {
        return Ok(());
    }
    for c in alts {
        if c.state == "saturated"
            && let Some(i) = ops::substance_index(ex, &c.arg)
            && ex.st.st(tool).saturated & (1 << i) != 0
        {
            return Ok(());
        }
        if c.state == "toggled_on" && ex.st.st(tool).has(flags::TOGGLED_ON) {
            return Ok(());
        }
    }
    let needs: Vec<String> = alts
        .iter()
        .take(3)
        .map(|c| {
            format!(
                "{} with {}",
                c.state,
                c.arg.split('.').next().unwrap_or(&c.arg)
            )
        })
        .collect();
    Err(format!(
        "{} must be {} to remove {}",
        name(ex, tool),
        needs.join(" or "),
        ex.es.substance_names[s as usize]
    ))
}

/// Whether `tool` takes up substance `s` when it meets it (spread on it, wiped off something
/// with it): `s` is a liquid and the tool can remove it now. It is then soaked with `s`.
pub fn absorbs(ex: &Exec<'_>, tool: ObjId, s: u8) -> bool {
    ex.es.transitions.liquids & (1 << s) != 0 && can_remove(ex, tool, s).is_ok()
}

impl Primitive for Wipe {
    meta!(
        "WIPE",
        2,
        "WIPE(target, tool)",
        "remove a covering substance from a dirty target with a held cleaning tool"
    );
    justify!(|x, y| format!("{x} is dirty and {y} is ready to clean it"));
    fn candidates(&self, ex: &Exec<'_>, pool: &[Target], out: &mut Vec<Vec<Target>>) {
        let targets = objs_where(ex, pool, |o| ex.st.st(o).covered != 0);
        let tools = objs_where(ex, pool, |o| {
            !ex.es.objs[o as usize].abilities.particle_remover.is_empty()
                && ex.st.robot.held.is_none_or(|h| h == o)
        });
        binary(out, &targets, &tools);
    }
    fn execute(&self, ex: &mut Exec<'_>, args: &[Target]) -> Outcome {
        run(|| {
            let target = ops::obj(ex, args[0])?;
            let tool = ops::obj(ex, args[1])?;
            ops::ability(
                ex,
                tool,
                !ex.es.objs[tool as usize]
                    .abilities
                    .particle_remover
                    .is_empty(),
                "a cleaning tool",
            )?;
            ops::holding(ex, tool, "cleaning tool")?;
            ops::touchable(ex, target)?;
            let covered = ex.st.st(target).covered;
            ops::precondition(covered != 0, || {
                format!("{} is not dirty", name(ex, target))
            })?;
            let mut removed = 0u16;
            let mut why = None;
            for s in bits(covered) {
                match can_remove(ex, tool, s) {
                    Ok(()) => removed |= 1 << s,
                    Err(m) => why = why.or(Some(m)),
                }
            }
            if removed == 0 {
                return Err(Outcome::unmet(Unmet::WrongState, why.unwrap_or_default()));
            }
            ex.st.st_mut(target).covered &= !removed;
            // What it wiped up of a liquid, the tool has soaked up.
            ex.st.st_mut(tool).saturated |= removed & ex.es.transitions.liquids;
            let left = ex.st.st(target).covered;
            Ok(if left == 0 {
                Outcome::success(format!("{} is clean", name(ex, target)))
            } else {
                Outcome::degraded(format!(
                    "{} is partly clean: {}",
                    name(ex, target),
                    why.unwrap_or_default()
                ))
            }
            .with_ticks(3))
        })
    }
}

impl Primitive for Cut {
    meta!("CUT", 1, "CUT(object)", "cut the object with a held slicer");
    justify!(|x, _y| format!("{x} has to be cut"));
    fn candidates(&self, ex: &Exec<'_>, pool: &[Target], out: &mut Vec<Vec<Target>>) {
        unary(
            out,
            objs_where(ex, pool, |o| {
                ex.es.objs[o as usize].abilities.sliceable
                    && (!ex.st.st(o).has(flags::SLICED)
                        || dynaplan_core::transition::dices_when_cut_again(ex.st, ex.es, o))
            }),
        );
    }
    fn execute(&self, ex: &mut Exec<'_>, args: &[Target]) -> Outcome {
        run(|| {
            let o = ops::obj(ex, args[0])?;
            ops::ability(
                ex,
                o,
                ex.es.objs[o as usize].abilities.sliceable,
                "sliceable",
            )?;
            let slicer = ex
                .st
                .robot
                .held
                .filter(|&h| ex.es.objs[h as usize].abilities.slicer);
            ops::unmet(slicer.is_some(), Unmet::NotHeld, || {
                "the hand does not hold a slicer (a knife); grasp one first".to_string()
            })?;
            ops::touchable(ex, o)?;
            let again = dynaplan_core::transition::dices_when_cut_again(ex.st, ex.es, o);
            ops::precondition(!ex.st.st(o).has(flags::SLICED) || again, || {
                format!("{} is already cut", name(ex, o))
            })?;
            ex.st.st_mut(o).set(flags::SLICED, true);
            let yielded = dynaplan_core::transition::after_cut(ex.st, ex.es, o, again);
            let msg = match yielded {
                Some(y) => format!("{} is cut; {y}", name(ex, o)),
                None => format!("{} is cut", name(ex, o)),
            };
            Ok(Outcome::success(msg).with_ticks(2))
        })
    }
}
