//! Execution faults: the one table of failure outcomes that both the genuine primitives and
//! DynaPerturb's execution-level perturbations produce.
//!
//! An injected failure must be true to the world: its message describes the state it leaves,
//! and that state calls for the same recovery as a genuine failure with the same message. A
//! forced manipulation failure reads as the genuine failure of a base standing too far from
//! the object ([`out_of_reach`]) and the perturbation moves the base back until that holds; a
//! navigation drift stops the base short of its target ([`stopped_short`]); a placement undone
//! after it executed reads as a placement that physics did not keep ([`did_not_stay`]) with the
//! object really on the floor. The primitives (`dynaplan_skills`) and the settle check
//! ([`crate::finalize_settled`]) build their messages with these functions, and the
//! perturbations call [`forced_failure`] and [`did_not_stay`]: one wording, one reason code,
//! one place.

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

/// EXECUTION_FAILED: the base drifted on its way to `target` and stopped where `target` is out
/// of the arm's reach (navigation drift; the route exists, so navigating again can work).
pub fn stopped_short(target: &str) -> Outcome {
    Outcome::fail(
        Reason::ExecutionFailed,
        format!(
            "the base drifted and stopped short of {target}; {target} is out of reach from where it stands"
        ),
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

/// The failure a forced failure of `a` shows: a navigation whose base drifted and stopped
/// short of its target ([`stopped_short`]), or a manipulation whose arm does not reach the
/// object it has to touch ([`out_of_reach`], the genuine failure of a base that stands too far).
/// The perturbation also moves the base so that this is true (see
/// `dynaplan_core::nav::NavGrid::retreat`). `held` is the object in the hand, if any (it is
/// always within reach, so it is never the one named). None for primitives without such a
/// failure (waiting, releasing, terminating) and for calls with missing arguments.
///
/// The object named is the first the primitive touches that is not in the hand: GRASP, OPEN,
/// CLOSE, TOGGLE_*, CUT their argument; WIPE its target; SOAK_* their source; FILL_WITH its
/// source, else its container; POUR_INTO, SPREAD and placements the receiving object.
pub fn forced_failure(a: &Action, held: Option<&str>) -> Option<Outcome> {
    let t = touched(a, held)?;
    Some(if a.primitive == "NAVIGATE_TO" {
        stopped_short(t)
    } else {
        out_of_reach(t)
    })
}

/// The object a forced failure of `a` names (and moves the base away from): the navigation
/// target, or the first object the manipulation touches that is not in the hand: GRASP, OPEN,
/// CLOSE, TOGGLE_*, CUT their argument; WIPE its target; SOAK_* their source; FILL_WITH its
/// source, else its container; POUR_INTO, SPREAD and placements the receiving object.
pub fn touched<'a>(a: &'a Action, held: Option<&str>) -> Option<&'a str> {
    let arg = |i: usize| a.args.get(i).map(String::as_str);
    let free = |order: &[usize]| {
        order
            .iter()
            .filter_map(|&i| arg(i))
            .find(|n| Some(*n) != held)
    };
    match a.primitive.as_str() {
        "NAVIGATE_TO" => arg(0),
        "GRASP" | "OPEN" | "CLOSE" | "TOGGLE_ON" | "TOGGLE_OFF" | "CUT" | "WIPE" => free(&[0]),
        "SOAK_UNDER" | "SOAK_INSIDE" | "POUR_INTO" | "SPREAD" | "PLACE_ON_TOP" | "PLACE_INSIDE" => {
            free(&[1])
        }
        "FILL_WITH" => free(&[1, 0]),
        _ => None,
    }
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
        assert_eq!(
            f("NAVIGATE_TO(sink)").unwrap().0,
            Some(Reason::ExecutionFailed)
        );
        assert_eq!(f("WAIT()"), None);
        assert_eq!(f("RELEASE()"), None);
    }
}
