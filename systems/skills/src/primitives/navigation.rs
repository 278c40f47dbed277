//! Moving the base: NAVIGATE_TO.

use super::{justify, meta};
use super::{objs_where, run, unary};
use crate::ops::{self, name};
use dynaplan_core::faults;
use dynaplan_core::prelude::*;

/// Built-in primitive `NavigateTo`.
pub struct NavigateTo;

impl Primitive for NavigateTo {
    meta!(
        "NAVIGATE_TO",
        1,
        "NAVIGATE_TO(target)",
        "move to a reachable pose near the target"
    );
    justify!(|x, _y| format!("{x} is not within reach from where the robot stands"));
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
            dynaplan_core::carry_held(ex.es, ex.st);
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
