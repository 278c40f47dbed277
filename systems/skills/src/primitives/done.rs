//! Termination: DONE.

use super::{justify, meta};
use dynaplan_core::prelude::*;

/// Built-in primitive `Done`.
pub struct Done;

impl Primitive for Done {
    meta!("DONE", 0, "DONE()", "propose task termination");
    justify!(|_x, _y| "everything the task asks for is in place".into());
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
