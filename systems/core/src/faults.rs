//! Execution faults: the one table of failure outcomes that both the genuine primitives and
//! DynaPerturb's execution-level perturbations produce.
//!
//! A planner must not be able to tell an injected failure from a genuine one, so every injected
//! failure is one of the outcomes a primitive produces when it genuinely fails with the world
//! left as it was (the base stopped short of the object, the route is blocked), or, for a
//! placement undone after it executed, the outcome of a placement that physics did not keep.
//! The primitives (`dynaplan_skills`) and the settle check ([`crate::finalize_settled`]) build
//! their messages with these functions, and the perturbations call [`forced_failure`] and
//! [`did_not_stay`]: one wording, one reason code, one place.

use crate::primitive::{Action, Outcome, Reason};

/// OUT_OF_RANGE: the arm cannot reach `obj` from the current base pose.
pub fn out_of_reach(obj: &str) -> Outcome {
    Outcome::fail(
        Reason::OutOfRange,
        format!("{obj} is out of reach from here; navigate to it first"),
    )
}

/// NAV_FAILED: no standing pose near `target` can be reached from where the base is.
pub fn no_standing_pose(target: &str) -> Outcome {
    Outcome::fail(
        Reason::NavFailed,
        format!("no reachable standing pose near {target}"),
    )
}

/// OUT_OF_RANGE: the free spot the placement chose on or in `dest` is beyond the arm's reach.
pub fn placement_out_of_reach(dest: &str, inside: bool) -> Outcome {
    Outcome::fail(
        Reason::OutOfRange,
        format!(
            "the free space {} {dest} is out of reach; navigate closer",
            if inside { "inside" } else { "on" }
        ),
    )
}

/// EXECUTION_FAILED: after settling, `obj` is no longer `rel` ("on" / "inside") `dest`.
pub fn did_not_stay(obj: &str, rel: &str, dest: &str) -> Outcome {
    Outcome::fail(
        Reason::ExecutionFailed,
        format!("{obj} did not stay {rel} {dest} after settling"),
    )
}

/// The genuine failure a forced failure of `a` shows, with the world left unchanged: a
/// navigation that does not arrive, or a manipulation whose arm does not reach the object it
/// has to touch (the base stopped short). `held` is the object in the hand, if any (it is
/// always within reach, so it is never the one named). None for primitives without such a
/// failure (waiting, releasing, terminating) and for calls with missing arguments.
///
/// The object named is the first the primitive touches that is not in the hand: GRASP, OPEN,
/// CLOSE, TOGGLE_*, CUT their argument; WIPE its target; SOAK_* their source; FILL_WITH its
/// source, else its container; POUR_INTO, SPREAD and placements the receiving object.
pub fn forced_failure(a: &Action, held: Option<&str>) -> Option<Outcome> {
    let arg = |i: usize| a.args.get(i).map(String::as_str);
    let free = |order: &[usize]| {
        order
            .iter()
            .filter_map(|&i| arg(i))
            .find(|n| Some(*n) != held)
    };
    Some(match a.primitive.as_str() {
        "NAVIGATE_TO" => no_standing_pose(arg(0)?),
        "GRASP" | "OPEN" | "CLOSE" | "TOGGLE_ON" | "TOGGLE_OFF" | "CUT" | "WIPE" => {
            out_of_reach(free(&[0])?)
        }
        "SOAK_UNDER" | "SOAK_INSIDE" | "POUR_INTO" | "SPREAD" | "PLACE_ON_TOP" | "PLACE_INSIDE" => {
            out_of_reach(free(&[1])?)
        }
        "FILL_WITH" => out_of_reach(free(&[1, 0])?),
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn forced_failures_name_the_touched_object() {
        let f = |s: &str| {
            forced_failure(&Action::parse(s).unwrap(), Some("rag")).map(|o| (o.reason, o.message))
        };
        assert_eq!(
            f("GRASP(cup)"),
            Some((
                Some(Reason::OutOfRange),
                "cup is out of reach from here; navigate to it first".into()
            ))
        );
        assert_eq!(
            f("PLACE_INSIDE(cup, fridge)").unwrap().1,
            "fridge is out of reach from here; navigate to it first"
        );
        assert_eq!(
            f("FILL_WITH(cup, sink)").unwrap().1.split(' ').next(),
            Some("sink")
        );
        // The object in the hand is always in reach: never the one named.
        assert_eq!(
            f("FILL_WITH(cup, rag)").unwrap().1.split(' ').next(),
            Some("cup")
        );
        assert_eq!(f("GRASP(rag)"), None);
        assert_eq!(f("NAVIGATE_TO(sink)").unwrap().0, Some(Reason::NavFailed));
        assert_eq!(f("WAIT()"), None);
        assert_eq!(f("RELEASE()"), None);
    }
}
