//! The 21 built-in primitives of SPEC §3, registered through the same public API as plugins.

use crate::ops::{self, Check, bits, name};
use dynaplan_core::faults;
use dynaplan_core::place::drop_pose;
use dynaplan_core::prelude::*;
use dynaplan_core::state::hand_point;
use dynaplan_core::thermal;

/// Ticks a plain WAIT lets pass.
pub const WAIT_TICKS: u32 = 50;
/// Cap on ticks for the WAIT_FOR_* primitives.
pub const WAIT_FOR_CAP: u32 = 400;

/// Built-in primitive `Grasp`.
pub struct Grasp;
/// Built-in primitive `PlaceOnTop`.
pub struct PlaceOnTop;
/// Built-in primitive `PlaceInside`.
pub struct PlaceInside;
/// Built-in primitive `NavigateTo`.
pub struct NavigateTo;
/// Built-in primitive `Release`.
pub struct Release;
/// Built-in primitive `Open`.
pub struct Open;
/// Built-in primitive `Close`.
pub struct Close;
/// Built-in primitive `ToggleOn`.
pub struct ToggleOn;
/// Built-in primitive `ToggleOff`.
pub struct ToggleOff;
/// Built-in primitive `Wait`.
pub struct Wait;
/// Built-in primitive `WaitForCooked`.
pub struct WaitForCooked;
/// Built-in primitive `WaitForWashed`.
pub struct WaitForWashed;
/// Built-in primitive `WaitForFrozen`.
pub struct WaitForFrozen;
/// Built-in primitive `Wipe`.
pub struct Wipe;
/// Built-in primitive `Cut`.
pub struct Cut;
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
/// Built-in primitive `Done`.
pub struct Done;

fn run(f: impl FnOnce() -> Check<Outcome>) -> Outcome {
    f().unwrap_or_else(|o| o)
}

fn objs_where(ex: &Exec<'_>, pool: &[Target], f: impl Fn(ObjId) -> bool) -> Vec<ObjId> {
    pool.iter()
        .filter_map(|t| match t {
            Target::Obj(o) if f(*o) => Some(*o),
            _ => None,
        })
        .filter(|&o| (o as usize) < ex.st.objs.len())
        .collect()
}

fn unary(out: &mut Vec<Vec<Target>>, xs: Vec<ObjId>) {
    out.extend(xs.into_iter().map(|o| vec![Target::Obj(o)]));
}

fn binary(out: &mut Vec<Vec<Target>>, xs: &[ObjId], ys: &[ObjId]) {
    for &a in xs {
        for &b in ys {
            if a != b {
                out.push(vec![Target::Obj(a), Target::Obj(b)]);
            }
        }
    }
}

macro_rules! meta {
    ($name:literal, $arity:literal, $sig:literal, $desc:literal) => {
        fn name(&self) -> &'static str {
            $name
        }
        fn arity(&self) -> usize {
            $arity
        }
        fn signature(&self) -> &'static str {
            $sig
        }
        fn description(&self) -> &'static str {
            $desc
        }
    };
}

fn is_movable(ex: &Exec<'_>, o: ObjId) -> bool {
    ex.es.objs[o as usize].kind == ObjKind::Movable
}

impl Primitive for Grasp {
    meta!(
        "GRASP",
        1,
        "GRASP(object)",
        "grasp the object with the hand"
    );
    fn candidates(&self, ex: &Exec<'_>, pool: &[Target], out: &mut Vec<Vec<Target>>) {
        if ex.st.robot.held.is_none() {
            unary(out, objs_where(ex, pool, |o| is_movable(ex, o)));
        }
    }
    fn execute(&self, ex: &mut Exec<'_>, args: &[Target]) -> Outcome {
        run(|| {
            let o = ops::obj(ex, args[0])?;
            ops::movable(ex, o)?;
            if let Some(h) = ex.st.robot.held {
                return Err(Outcome::fail(
                    Reason::Precondition,
                    if h == o {
                        format!("already holding {}", name(ex, o))
                    } else {
                        format!(
                            "the hand is full: it holds {}; release or place it first",
                            name(ex, h)
                        )
                    },
                ));
            }
            ops::touchable(ex, o)?;
            ex.st.robot.held = Some(o);
            ops::carry(ex);
            Ok(Outcome::success(format!("holding {}", name(ex, o))))
        })
    }
}

impl Primitive for PlaceOnTop {
    meta!(
        "PLACE_ON_TOP",
        2,
        "PLACE_ON_TOP(object, surface)",
        "place an object on a support surface"
    );
    fn candidates(&self, ex: &Exec<'_>, pool: &[Target], out: &mut Vec<Vec<Target>>) {
        let xs = match ex.st.robot.held {
            Some(h) => vec![h],
            None => objs_where(ex, pool, |o| is_movable(ex, o)),
        };
        let ys = objs_where(ex, pool, |o| !ex.st.is_held(o));
        binary(out, &xs, &ys);
    }
    fn execute(&self, ex: &mut Exec<'_>, args: &[Target]) -> Outcome {
        run(|| {
            let o = ops::obj(ex, args[0])?;
            let s = ops::obj(ex, args[1])?;
            Ok(ops::place(ex, o, s, false))
        })
    }
}

impl Primitive for PlaceInside {
    meta!(
        "PLACE_INSIDE",
        2,
        "PLACE_INSIDE(object, container)",
        "place an object inside a container"
    );
    fn candidates(&self, ex: &Exec<'_>, pool: &[Target], out: &mut Vec<Vec<Target>>) {
        let xs = match ex.st.robot.held {
            Some(h) => vec![h],
            None => objs_where(ex, pool, |o| is_movable(ex, o)),
        };
        let ys = objs_where(ex, pool, |o| ex.es.objs[o as usize].interior.is_some());
        binary(out, &xs, &ys);
    }
    fn execute(&self, ex: &mut Exec<'_>, args: &[Target]) -> Outcome {
        run(|| {
            let o = ops::obj(ex, args[0])?;
            let c = ops::obj(ex, args[1])?;
            Ok(ops::place(ex, o, c, true))
        })
    }
}

impl Primitive for NavigateTo {
    meta!(
        "NAVIGATE_TO",
        1,
        "NAVIGATE_TO(target)",
        "move to a reachable pose near the target"
    );
    fn candidates(&self, ex: &Exec<'_>, pool: &[Target], out: &mut Vec<Vec<Target>>) {
        unary(
            out,
            objs_where(ex, pool, |o| {
                !ex.st.is_held(o) && ex.es.objs[o as usize].kind != ObjKind::Floor
            }),
        );
    }
    fn execute(&self, ex: &mut Exec<'_>, args: &[Target]) -> Outcome {
        run(|| {
            let t = ops::obj(ex, args[0])?;
            if ex.st.is_held(t) {
                return Err(Outcome::fail(
                    Reason::InvalidAction,
                    format!("{} is in the hand", name(ex, t)),
                ));
            }
            let target = ex.st.aabb(ex.es, t);
            let plan = ex.es.nav.plan_to(
                &ex.es.robot,
                &ex.st.robot,
                &target,
                ex.mode == ExecMode::Physical,
            );
            let Some(plan) = plan else {
                return Err(faults::no_standing_pose(&name(ex, t)));
            };
            let held = ex.st.robot.held;
            ex.st.robot = RobotState { held, ..plan.goal };
            ops::carry(ex);
            let ticks = 1 + (plan.path_cells as u32) / 20;
            Ok(if plan.fallback {
                Outcome::degraded(format!(
                    "reached a fallback pose near {} (the closest poses are blocked)",
                    name(ex, t)
                ))
            } else {
                Outcome::success(format!("at {}", name(ex, t)))
            }
            .with_ticks(ticks))
        })
    }
}

impl Primitive for Release {
    meta!(
        "RELEASE",
        0,
        "RELEASE()",
        "release the currently held object"
    );
    fn candidates(&self, ex: &Exec<'_>, _pool: &[Target], out: &mut Vec<Vec<Target>>) {
        if ex.st.robot.held.is_some() {
            out.push(vec![]);
        }
    }
    fn execute(&self, ex: &mut Exec<'_>, _args: &[Target]) -> Outcome {
        let Some(h) = ex.st.robot.held else {
            return Outcome::fail(
                Reason::Precondition,
                "the hand is empty; nothing to release",
            );
        };
        let hand = hand_point(&ex.st.robot, &ex.es.robot);
        ex.st.robot.held = None;
        let pose = drop_pose(ex.st, ex.es, h, hand);
        ex.st.objs[h as usize].pose = pose;
        Outcome::success(format!("released {}", name(ex, h))).with_settle(h, None)
    }
}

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
    fn candidates(&self, ex: &Exec<'_>, pool: &[Target], out: &mut Vec<Vec<Target>>) {
        openable_args(ex, pool, out, true);
    }
    fn execute(&self, ex: &mut Exec<'_>, args: &[Target]) -> Outcome {
        set_open(ex, args, true)
    }
}

impl Primitive for Close {
    meta!("CLOSE", 1, "CLOSE(object)", "close an openable object");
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

impl Primitive for Wait {
    meta!("WAIT", 0, "WAIT()", "wait briefly while time passes");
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

impl Primitive for Wipe {
    meta!(
        "WIPE",
        2,
        "WIPE(target, tool)",
        "remove a covering substance from a dirty target with a held cleaning tool"
    );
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
                return Err(Outcome::fail(Reason::Precondition, why.unwrap_or_default()));
            }
            ex.st.st_mut(target).covered &= !removed;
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
    fn candidates(&self, ex: &Exec<'_>, pool: &[Target], out: &mut Vec<Vec<Target>>) {
        unary(
            out,
            objs_where(ex, pool, |o| {
                ex.es.objs[o as usize].abilities.sliceable && !ex.st.st(o).has(flags::SLICED)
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
            ops::precondition(slicer.is_some(), || {
                "the hand does not hold a slicer (a knife); grasp one first".to_string()
            })?;
            ops::touchable(ex, o)?;
            ops::precondition(!ex.st.st(o).has(flags::SLICED), || {
                format!("{} is already cut", name(ex, o))
            })?;
            ex.st.st_mut(o).set(flags::SLICED, true);
            let yielded = dynaplan_core::transition::after_cut(ex.st, ex.es, o);
            let msg = match yielded {
                Some(y) => format!("{} is cut; {y}", name(ex, o)),
                None => format!("{} is cut", name(ex, o)),
            };
            Ok(Outcome::success(msg).with_ticks(2))
        })
    }
}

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
                return Err(Outcome::fail(
                    Reason::Precondition,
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
                ops::precondition(ex.st.st(c).has(flags::OPEN), || {
                    format!("{} is closed; open it first", name(ex, c))
                })?;
            }
            let Some(s) = liquid_in(ex, c) else {
                return Err(Outcome::fail(
                    Reason::Precondition,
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
                    return Err(Outcome::fail(
                        Reason::Precondition,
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
                        return Err(Outcome::fail(
                            Reason::Precondition,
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
                return Err(Outcome::fail(
                    Reason::Precondition,
                    format!("{} is empty; nothing to pour", name(ex, src)),
                ));
            };
            if ex.es.objs[t as usize].abilities.openable {
                ops::precondition(ex.st.st(t).has(flags::OPEN), || {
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
            // holds it) or the container itself.
            let (container, s) = match args[0] {
                Target::Obj(c) => match liquid_in(ex, c) {
                    Some(s) => (c, s),
                    None => {
                        return Err(Outcome::fail(
                            Reason::Precondition,
                            format!("{} holds nothing to spread", name(ex, c)),
                        ));
                    }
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
                    match found {
                        Some(c) => (c, s),
                        None => {
                            return Err(Outcome::fail(
                                Reason::Precondition,
                                format!(
                                    "no container of {} within reach",
                                    ex.es.substance_names[s as usize]
                                ),
                            ));
                        }
                    }
                }
            };
            ops::touchable(ex, container)?;
            ops::touchable(ex, surface)?;
            ex.st.st_mut(surface).covered |= 1 << s;
            Ok(Outcome::success(format!(
                "spread {} on {}",
                ex.es.substance_names[s as usize],
                name(ex, surface)
            )))
        })
    }
}

impl Primitive for Done {
    meta!("DONE", 0, "DONE()", "propose task termination");
    fn execute(&self, ex: &mut Exec<'_>, _args: &[Target]) -> Outcome {
        let goal = ex.es.task.compiled.goal_holds(&SimFacts {
            st: ex.st,
            es: ex.es,
        });
        if goal {
            let mut o = Outcome::success("task complete").with_ticks(0);
            o.done = true;
            o
        } else {
            let total = ex.es.task.compiled.goal_conjuncts();
            let sat = ex.es.task.compiled.conjuncts_satisfied(&SimFacts {
                st: ex.st,
                es: ex.es,
            });
            Outcome::fail(
                Reason::PrematureDone,
                format!("the task is not complete: {sat} of {total} goal conditions hold"),
            )
            .with_ticks(0)
        }
    }
}

/// Register the 21 built-ins.
pub fn register_builtins(reg: &mut PrimitiveRegistry) {
    reg.register(Grasp);
    reg.register(PlaceOnTop);
    reg.register(PlaceInside);
    reg.register(NavigateTo);
    reg.register(Release);
    reg.register(Open);
    reg.register(Close);
    reg.register(ToggleOn);
    reg.register(ToggleOff);
    reg.register(Wait);
    reg.register(WaitForCooked);
    reg.register(WaitForWashed);
    reg.register(WaitForFrozen);
    reg.register(Wipe);
    reg.register(Cut);
    reg.register(SoakUnder);
    reg.register(SoakInside);
    reg.register(FillWith);
    reg.register(PourInto);
    reg.register(Spread);
    reg.register(Done);
}
