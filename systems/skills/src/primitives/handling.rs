//! Hand and placement: GRASP, PLACE_ON_TOP, PLACE_INSIDE, RELEASE.

use super::{binary, is_movable, objs_where, run, unary};
use super::{justify, meta};
use crate::ops::{self, name};
use dynaplan_core::place::drop_pose;
use dynaplan_core::prelude::*;
use dynaplan_core::state::hand_point;

/// Built-in primitive `Grasp`.
pub struct Grasp;
/// Built-in primitive `PlaceOnTop`.
pub struct PlaceOnTop;
/// Built-in primitive `PlaceInside`.
pub struct PlaceInside;
/// Built-in primitive `Release`.
pub struct Release;

impl Primitive for Grasp {
    meta!(
        "GRASP",
        1,
        "GRASP(object)",
        "grasp the object with the hand"
    );
    justify!(|x, _y| format!("{x} is needed in hand for what comes next"));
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
                return Err(Outcome::unmet(
                    Unmet::HandFull,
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
            dynaplan_core::carry_held(ex.es, ex.st);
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
    justify!(|x, y| format!("{x} belongs on {y}"));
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
    justify!(|x, y| format!("{x} belongs in {y}"));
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

impl Primitive for Release {
    meta!(
        "RELEASE",
        0,
        "RELEASE()",
        "release the currently held object"
    );
    justify!(|_x, _y| "the hand has to be free for what comes next".into());
    fn candidates(&self, ex: &Exec<'_>, _pool: &[Target], out: &mut Vec<Vec<Target>>) {
        if ex.st.robot.held.is_some() {
            out.push(vec![]);
        }
    }
    fn execute(&self, ex: &mut Exec<'_>, _args: &[Target]) -> Outcome {
        let Some(h) = ex.st.robot.held else {
            return Outcome::unmet(Unmet::NotHeld, "the hand is empty; nothing to release");
        };
        let hand = hand_point(&ex.st.robot, &ex.es.robot);
        ex.st.robot.held = None;
        let pose = drop_pose(ex.st, ex.es, h, hand);
        ex.st.move_with_riders(ex.es, h, pose);
        Outcome::success(format!("released {}", name(ex, h))).with_settle(h, None)
    }
}
