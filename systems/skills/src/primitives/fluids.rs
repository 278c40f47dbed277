//! Substances: SOAK_UNDER, SOAK_INSIDE, FILL_WITH, POUR_INTO, SPREAD.

use super::{binary, objs_where, run};
use super::{justify, meta};
use crate::ops::{self, Check, bits, name};
use dynaplan_core::prelude::*;

/// Built-in primitive `SoakUnder`.
pub struct SoakUnder;
/// Built-in primitive `SoakInside`.
pub struct SoakInside;
/// Built-in primitive `FillWith`.
pub struct FillWith;
/// Built-in primitive `PourInto`.
pub struct PourInto;
/// Built-in primitive `Spread`.
pub struct Spread;

/// First substance a source produces now.
fn produced(ex: &Exec<'_>, src: ObjId) -> Option<u8> {
    ex.es.objs[src as usize]
        .abilities
        .particle_source
        .keys()
        .filter(|s| ops::producing(ex, src, s))
        .find_map(|s| ops::substance_index(ex, s))
}

fn liquid_in(ex: &Exec<'_>, c: ObjId) -> Option<u8> {
    let s = ex.st.st(c);
    bits(s.filled | s.contains).next()
}

impl Primitive for SoakUnder {
    meta!(
        "SOAK_UNDER",
        2,
        "SOAK_UNDER(object, liquid_source)",
        "saturate a held object under a running liquid source"
    );
    justify!(|x, _y| format!("{x} has to be wet before it can clean"));
    fn candidates(&self, ex: &Exec<'_>, pool: &[Target], out: &mut Vec<Vec<Target>>) {
        let xs: Vec<ObjId> = ex.st.robot.held.into_iter().collect();
        let ys = objs_where(ex, pool, |o| {
            !ex.es.objs[o as usize].abilities.particle_source.is_empty()
        });
        binary(out, &xs, &ys);
    }
    fn execute(&self, ex: &mut Exec<'_>, args: &[Target]) -> Outcome {
        run(|| {
            let o = ops::obj(ex, args[0])?;
            let src = ops::obj(ex, args[1])?;
            ops::ability(
                ex,
                src,
                !ex.es.objs[src as usize]
                    .abilities
                    .particle_source
                    .is_empty(),
                "a liquid source",
            )?;
            ops::holding(ex, o, "object")?;
            ops::touchable(ex, src)?;
            let Some(s) = produced(ex, src) else {
                return Err(Outcome::unmet(
                    Unmet::WrongState,
                    format!(
                        "{} is not producing liquid; turn it on first",
                        name(ex, src)
                    ),
                ));
            };
            ex.st.st_mut(o).saturated |= 1 << s;
            Ok(Outcome::success(format!(
                "{} is soaked with {}",
                name(ex, o),
                ex.es.substance_names[s as usize]
            )))
        })
    }
}

impl Primitive for SoakInside {
    meta!(
        "SOAK_INSIDE",
        2,
        "SOAK_INSIDE(object, container)",
        "saturate a held object in a container holding a liquid"
    );
    justify!(|x, _y| format!("{x} has to be wet before it can clean"));
    fn candidates(&self, ex: &Exec<'_>, pool: &[Target], out: &mut Vec<Vec<Target>>) {
        let xs: Vec<ObjId> = ex.st.robot.held.into_iter().collect();
        let ys = objs_where(ex, pool, |o| liquid_in(ex, o).is_some());
        binary(out, &xs, &ys);
    }
    fn execute(&self, ex: &mut Exec<'_>, args: &[Target]) -> Outcome {
        run(|| {
            let o = ops::obj(ex, args[0])?;
            let c = ops::obj(ex, args[1])?;
            ops::holding(ex, o, "object")?;
            ops::touchable(ex, c)?;
            if ex.es.objs[c as usize].abilities.openable {
                ops::unmet(ex.st.st(c).has(flags::OPEN), Unmet::Closed, || {
                    format!("{} is closed; open it first", name(ex, c))
                })?;
            }
            let Some(s) = liquid_in(ex, c) else {
                return Err(Outcome::unmet(
                    Unmet::WrongState,
                    format!("{} holds no liquid to soak in", name(ex, c)),
                ));
            };
            ex.st.st_mut(o).saturated |= 1 << s;
            Ok(Outcome::success(format!(
                "{} is soaked with {}",
                name(ex, o),
                ex.es.substance_names[s as usize]
            )))
        })
    }
}

impl Primitive for FillWith {
    meta!(
        "FILL_WITH",
        2,
        "FILL_WITH(container, source)",
        "fill a container from a source"
    );
    justify!(|x, y| format!("{x} has to be filled from {y}"));
    fn candidates(&self, ex: &Exec<'_>, pool: &[Target], out: &mut Vec<Vec<Target>>) {
        let xs = objs_where(ex, pool, |o| {
            ex.es.objs[o as usize].abilities.fillable && ex.st.st(o).filled == 0
        });
        let ys = objs_where(ex, pool, |o| {
            !ex.es.objs[o as usize].abilities.particle_source.is_empty()
                || liquid_in(ex, o).is_some()
        });
        binary(out, &xs, &ys);
    }
    fn execute(&self, ex: &mut Exec<'_>, args: &[Target]) -> Outcome {
        run(|| {
            let c = ops::obj(ex, args[0])?;
            let src = ops::obj(ex, args[1])?;
            ops::ability(ex, c, ex.es.objs[c as usize].abilities.fillable, "fillable")?;
            ops::touchable(ex, c)?;
            ops::touchable(ex, src)?;
            ops::precondition(ex.st.st(c).filled == 0, || {
                format!("{} is already full", name(ex, c))
            })?;
            let s = if ex.es.objs[src as usize]
                .abilities
                .particle_source
                .is_empty()
            {
                let Some(s) = liquid_in(ex, src) else {
                    return Err(Outcome::unmet(
                        Unmet::WrongState,
                        format!("{} holds nothing to fill from", name(ex, src)),
                    ));
                };
                let st = ex.st.st_mut(src);
                st.filled &= !(1 << s);
                st.contains &= !(1 << s);
                s
            } else {
                match produced(ex, src) {
                    Some(s) => s,
                    None => {
                        return Err(Outcome::unmet(
                            Unmet::WrongState,
                            format!(
                                "{} is not producing anything; turn it on first",
                                name(ex, src)
                            ),
                        ));
                    }
                }
            };
            let st = ex.st.st_mut(c);
            st.filled |= 1 << s;
            st.contains |= 1 << s;
            Ok(Outcome::success(format!(
                "{} is filled with {}",
                name(ex, c),
                ex.es.substance_names[s as usize]
            ))
            .with_ticks(2))
        })
    }
}

impl Primitive for PourInto {
    meta!(
        "POUR_INTO",
        2,
        "POUR_INTO(source, target)",
        "pour the held source's contents into a target"
    );
    justify!(|x, y| format!("{y} needs what {x} holds"));
    fn candidates(&self, ex: &Exec<'_>, pool: &[Target], out: &mut Vec<Vec<Target>>) {
        let xs: Vec<ObjId> = ex
            .st
            .robot
            .held
            .filter(|&h| liquid_in(ex, h).is_some())
            .into_iter()
            .collect();
        let ys = objs_where(ex, pool, |o| !ex.st.is_held(o));
        binary(out, &xs, &ys);
    }
    fn execute(&self, ex: &mut Exec<'_>, args: &[Target]) -> Outcome {
        run(|| {
            let src = ops::obj(ex, args[0])?;
            let t = ops::obj(ex, args[1])?;
            ops::holding(ex, src, "source container")?;
            ops::touchable(ex, t)?;
            let Some(s) = liquid_in(ex, src) else {
                return Err(Outcome::unmet(
                    Unmet::WrongState,
                    format!("{} is empty; nothing to pour", name(ex, src)),
                ));
            };
            if ex.es.objs[t as usize].abilities.openable {
                ops::unmet(ex.st.st(t).has(flags::OPEN), Unmet::Closed, || {
                    format!("{} is closed; open it before pouring", name(ex, t))
                })?;
            }
            let from = ex.st.st_mut(src);
            from.filled &= !(1 << s);
            from.contains &= !(1 << s);
            let fillable = ex.es.objs[t as usize].abilities.fillable;
            let to = ex.st.st_mut(t);
            if fillable {
                to.contains |= 1 << s;
                to.filled |= 1 << s;
            } else {
                to.covered |= 1 << s;
            }
            Ok(Outcome::success(format!(
                "poured {} into {}",
                ex.es.substance_names[s as usize],
                name(ex, t)
            )))
        })
    }
}

impl Primitive for Spread {
    meta!(
        "SPREAD",
        2,
        "SPREAD(substance, surface)",
        "spread a substance from its container onto a surface"
    );
    justify!(|x, y| format!("{y} needs {x}"));
    fn candidates(&self, ex: &Exec<'_>, pool: &[Target], out: &mut Vec<Vec<Target>>) {
        let subs: Vec<Target> = pool
            .iter()
            .copied()
            .filter(|t| matches!(t, Target::Substance(_)))
            .collect();
        let surfaces = objs_where(ex, pool, |o| !ex.st.is_held(o));
        for s in subs {
            for &o in &surfaces {
                out.push(vec![s, Target::Obj(o)]);
            }
        }
    }
    fn execute(&self, ex: &mut Exec<'_>, args: &[Target]) -> Outcome {
        run(|| {
            let surface = ops::obj(ex, args[1])?;
            // The first argument names the substance (resolved to a reachable container that
            // holds it, else an applier in the hand that applies it) or the container or
            // applier itself.
            let held_applier = |s: u8| {
                ex.st.robot.held.filter(|&h| {
                    ex.es.objs[h as usize]
                        .abilities
                        .particle_applier
                        .contains_key(&ex.es.substances[s as usize])
                })
            };
            let (container, s) = match args[0] {
                Target::Obj(c) => match liquid_in(ex, c) {
                    Some(s) => (c, s),
                    None => match applied_by(ex, c) {
                        Some(s) => return apply(ex, c, s, surface),
                        None => {
                            return Err(Outcome::unmet(
                                Unmet::WrongState,
                                format!("{} holds nothing to spread", name(ex, c)),
                            ));
                        }
                    },
                },
                Target::Substance(s) => {
                    let mut found = None;
                    for c in 0..ex.st.objs.len() as ObjId {
                        let st = ex.st.st(c);
                        if (st.filled | st.contains) & (1 << s) != 0
                            && ops::touchable(ex, c).is_ok()
                        {
                            found = Some(c);
                            break;
                        }
                    }
                    match (found, held_applier(s)) {
                        (Some(c), _) => (c, s),
                        (None, Some(a)) => return apply(ex, a, s, surface),
                        (None, None) => {
                            let sub = &ex.es.substances[s as usize];
                            let applier = (0..ex.st.objs.len() as ObjId).find(|&o| {
                                ex.es.objs[o as usize]
                                    .abilities
                                    .particle_applier
                                    .contains_key(sub)
                            });
                            return Err(Outcome::unmet(
                                Unmet::NotHeld,
                                match applier {
                                    Some(a) => format!(
                                        "no container of {} within reach, and its applier {} is not in the hand",
                                        ex.es.substance_names[s as usize],
                                        name(ex, a)
                                    ),
                                    None => format!(
                                        "no container of {} within reach",
                                        ex.es.substance_names[s as usize]
                                    ),
                                },
                            ));
                        }
                    }
                }
            };
            ops::touchable(ex, container)?;
            ops::touchable(ex, surface)?;
            let soaks = super::tools::absorbs(ex, surface, s);
            ex.st.st_mut(surface).covered |= 1 << s;
            if soaks {
                ex.st.st_mut(surface).saturated |= 1 << s;
            }
            Ok(Outcome::success(format!(
                "spread {} on {}{}",
                ex.es.substance_names[s as usize],
                name(ex, surface),
                if soaks { "; it is soaked with it" } else { "" }
            )))
        })
    }
}

/// The first substance applier `a` holds (whether or not it is applying now).
fn applied_by(ex: &Exec<'_>, a: ObjId) -> Option<u8> {
    ex.es.objs[a as usize]
        .abilities
        .particle_applier
        .keys()
        .find_map(|s| ops::substance_index(ex, s))
}

/// SPREAD from a particle applier (an atomizer sprays, a shaker sprinkles): the applier must be
/// in the hand and applying (switched on); the substance lands in the target if it is a vessel
/// (fillable), else on it.
fn apply(ex: &mut Exec<'_>, applier: ObjId, s: u8, surface: ObjId) -> Check<Outcome> {
    ops::holding(ex, applier, "applier")?;
    let sub = &ex.es.substances[s as usize];
    ops::precondition(ops::applying(ex, applier, sub), || {
        format!(
            "{} is not applying {}; turn it on first",
            name(ex, applier),
            ex.es.substance_names[s as usize]
        )
    })?;
    ops::touchable(ex, surface)?;
    ops::precondition(surface != applier, || {
        format!("{} cannot be applied to itself", name(ex, applier))
    })?;
    let into = ex.es.objs[surface as usize].abilities.fillable;
    let soaks = !into && super::tools::absorbs(ex, surface, s);
    let t = ex.st.st_mut(surface);
    if into {
        t.contains |= 1 << s;
    } else {
        // What takes the liquid up (a rag, a pot plant) is soaked with it as well as covered.
        t.covered |= 1 << s;
        if soaks {
            t.saturated |= 1 << s;
        }
    }
    Ok(Outcome::success(format!(
        "applied {} {} {} with {}{}",
        ex.es.substance_names[s as usize],
        if into { "into" } else { "onto" },
        name(ex, surface),
        name(ex, applier),
        if soaks { "; it is soaked with it" } else { "" }
    )))
}
