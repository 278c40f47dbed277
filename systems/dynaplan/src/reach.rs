//! Reach augmentation: making a plan written for a simulator where navigation is free and
//! objects are placed without grasping (IS-Bench's golden plans) executable with this
//! project's primitives. The plan is dry-run symbolically with the real primitives; when a
//! step fails because something is out of reach or not in the hand, the failure itself says
//! what to insert:
//!
//! - `OUT_OF_RANGE` on object X → `NAVIGATE_TO(X)`; but when the step brings an object the
//!   hand is free to take and that is in reach now to X (the object of `PLACE_ON_TOP` /
//!   `PLACE_INSIDE`, the vessel of `FILL_WITH` / `SPREAD`, what `SOAK_*` soaks, the tool of
//!   `WIPE` / `CUT`), it is grasped first so that it travels along;
//! - "grasp the ... X first" → `NAVIGATE_TO(X)` when X is out of reach, then `GRASP(X)`;
//! - "the hand is full" / "the hand holds H, not ..." → `RELEASE()`.
//!
//! Any other failure (a closed container, a missing ability, an unmet state) is the plan's
//! own, and augmentation stops there. There is no search: every inserted step follows from one
//! failure, at most [`MAX_FIXES_PER_STEP`] per step.

use dynaplan_core::prelude::*;
use dynaplan_core::primitive::resolve;

/// Inserted steps allowed before one plan step.
pub const MAX_FIXES_PER_STEP: usize = 6;

/// Where a plan stopped.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct StepFailure {
    /// 0-based index in the input plan (`plan.len()` for "ended without an accepted DONE").
    pub step: usize,
    pub action: String,
    pub reason: String,
}

/// The augmented plan and where it got.
#[derive(Clone, Debug)]
pub struct Augmented {
    /// Executed steps, inserted ones included (up to the failure).
    pub plan: Vec<Action>,
    /// For each step of `plan`, the index of the input step it is (None: inserted).
    pub origin: Vec<Option<usize>>,
    /// Inserted steps, as "`STEP` before `PLAN STEP`".
    pub inserted: Vec<String>,
    /// The plan reached an accepted DONE.
    pub done: bool,
    pub failure: Option<StepFailure>,
    /// The state after the executed steps.
    pub state: SimState,
}

fn run_on(reg: &PrimitiveRegistry, es: &EpisodeStatic, st: &mut SimState, a: &Action) -> Outcome {
    let mut ex = Exec {
        st,
        es,
        mode: ExecMode::Symbolic,
    };
    reg.run(&mut ex, a)
}

/// Whether `name` occurs in `text` as a whole name (not as the prefix of a longer one).
fn mentions(text: &str, name: &str) -> Option<usize> {
    let is_name = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '.';
    let mut from = 0;
    while let Some(i) = text[from..].find(name) {
        let at = from + i;
        let end = at + name.len();
        let before = text[..at].chars().next_back();
        let after = text[end..].chars().next();
        // A trailing '.' ends a sentence; it is not part of the name.
        let after_ok = match after {
            None => true,
            Some('.') => !text[end + 1..].starts_with(|c: char| c.is_ascii_alphanumeric()),
            Some(c) => !is_name(c),
        };
        if before.is_none_or(|c| !is_name(c)) && after_ok {
            return Some(at);
        }
        from = at + 1;
    }
    None
}

/// The step's objects (arguments, then the tools its mapping dropped), earliest mention in
/// `message` first.
fn named_in(es: &EpisodeStatic, message: &str, objs: &[ObjId]) -> Option<ObjId> {
    objs.iter()
        .filter_map(|&o| mentions(message, &es.objs[o as usize].name).map(|at| (at, o)))
        .min()
        .map(|(_, o)| o)
}

fn in_reach(es: &EpisodeStatic, st: &SimState, o: ObjId) -> bool {
    st.is_held(o) || es.robot.reaches(&st.robot, &st.aabb(es, o))
}

fn name(es: &EpisodeStatic, o: ObjId) -> &str {
    &es.objs[o as usize].name
}

/// Which argument of a step is the object the robot brings along to the other one (grasped
/// first when a reach failure asks for navigation): the object placed (`PLACE_*`), the vessel
/// filled at a source (`FILL_WITH`) or spread from (`SPREAD`), the object soaked
/// (`SOAK_UNDER`, `SOAK_INSIDE`), the tool that wipes or cuts (`WIPE`, `CUT`: the second).
fn carried_arg(primitive: &str) -> Option<usize> {
    match primitive {
        "PLACE_ON_TOP" | "PLACE_INSIDE" | "FILL_WITH" | "SPREAD" | "SOAK_UNDER" | "SOAK_INSIDE" => {
            Some(0)
        }
        "WIPE" | "CUT" => Some(1),
        _ => None,
    }
}

/// The steps that fix one reach or hand failure of `step` in `st`, or None when the failure
/// is not one navigation or the hand can fix.
pub fn repair(
    es: &EpisodeStatic,
    st: &SimState,
    step: &Action,
    tools: &[String],
    failure: &Outcome,
) -> Option<Vec<Action>> {
    let objs: Vec<ObjId> = step
        .args
        .iter()
        .chain(tools)
        .filter_map(|a| match resolve(es, a) {
            Some(Target::Obj(o)) => Some(o),
            _ => None,
        })
        .collect();
    let msg = failure.message.as_str();
    let held = st.robot.held;
    match failure.reason {
        Some(Reason::OutOfRange) => {
            let far = named_in(es, msg, &objs)
                .or_else(|| objs.iter().copied().find(|&o| !in_reach(es, st, o)))?;
            let carried = carried_arg(&step.primitive)
                .and_then(|k| objs.get(k).copied())
                .filter(|&c| {
                    c != far
                        && held.is_none()
                        && es.objs[c as usize].kind == ObjKind::Movable
                        && in_reach(es, st, c)
                });
            let mut fix = vec![];
            if let Some(c) = carried {
                fix.push(Action::new("GRASP", &[name(es, c)]));
            }
            fix.push(Action::new("NAVIGATE_TO", &[name(es, far)]));
            Some(fix)
        }
        Some(Reason::Precondition) => {
            let m = msg.to_ascii_lowercase();
            if m.contains("hand is full") || m.contains("the hand holds") {
                return held.map(|_| vec![Action::new("RELEASE", &[])]);
            }
            if m.contains("hand is empty") && m.contains("grasp") {
                let want = named_in(es, msg, &objs)?;
                let mut fix = vec![];
                if !in_reach(es, st, want) {
                    fix.push(Action::new("NAVIGATE_TO", &[name(es, want)]));
                }
                fix.push(Action::new("GRASP", &[name(es, want)]));
                return Some(fix);
            }
            None
        }
        _ => None,
    }
}

/// Dry-run `plan` from `init`, inserting the navigation, grasps and releases reach requires.
/// `tools[i]` are objects step i implies without naming them (arguments an import mapping
/// dropped, e.g. the refrigerator of `WAIT_FOR_FROZEN(x, fridge)`); missing entries are none.
pub fn augment(
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    init: &SimState,
    plan: &[Action],
    tools: &[Vec<String>],
) -> Augmented {
    let mut s = init.clone();
    let mut out = Augmented {
        plan: vec![],
        origin: vec![],
        inserted: vec![],
        done: false,
        failure: None,
        state: init.clone(),
    };
    let none: Vec<String> = vec![];
    for (i, a) in plan.iter().enumerate() {
        let tl = tools.get(i).unwrap_or(&none);
        let mut fixes = 0;
        loop {
            let mut probe = s.clone();
            let o = run_on(reg, es, &mut probe, a);
            if o.is_ok() {
                s = probe;
                out.plan.push(a.clone());
                out.origin.push(Some(i));
                if o.done {
                    out.done = true;
                    out.state = s;
                    return out;
                }
                break;
            }
            let why = format!(
                "{}: {}",
                o.reason.map(|r| r.as_str()).unwrap_or("FAILURE"),
                o.message
            );
            let fix = (fixes < MAX_FIXES_PER_STEP)
                .then(|| repair(es, &s, a, tl, &o))
                .flatten();
            let Some(fix) = fix else {
                out.failure = Some(StepFailure {
                    step: i,
                    action: a.to_string(),
                    reason: why,
                });
                out.state = s;
                return out;
            };
            let before = s.search_key();
            let applied = fix
                .iter()
                .map(|f| f.to_string())
                .collect::<Vec<_>>()
                .join(", ");
            for f in fix {
                let r = run_on(reg, es, &mut s, &f);
                if !r.is_ok() {
                    out.failure = Some(StepFailure {
                        step: i,
                        action: a.to_string(),
                        reason: format!(
                            "{why}; the inserted {f} failed too ({}: {})",
                            r.reason.map(|r| r.as_str()).unwrap_or("FAILURE"),
                            r.message
                        ),
                    });
                    out.state = s;
                    return out;
                }
                out.inserted.push(format!("{f} before {a}"));
                out.plan.push(f);
                out.origin.push(None);
                fixes += 1;
            }
            if s.search_key() == before {
                out.failure = Some(StepFailure {
                    step: i,
                    action: a.to_string(),
                    reason: format!("{why}; inserting {applied} changed nothing"),
                });
                out.state = s;
                return out;
            }
        }
    }
    out.failure = Some(StepFailure {
        step: plan.len(),
        action: "(end)".into(),
        reason: "the plan ends without an accepted DONE".into(),
    });
    out.state = s;
    out
}

/// Replay `plan` symbolically; Err names the first failing step or the unmet end.
pub fn replay(
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    st: &SimState,
    plan: &[String],
) -> Result<(), String> {
    let mut s = st.clone();
    for (i, text) in plan.iter().enumerate() {
        let a =
            Action::parse(text).ok_or_else(|| format!("step {}: cannot parse `{text}`", i + 1))?;
        let mut ex = Exec {
            st: &mut s,
            es,
            mode: ExecMode::Symbolic,
        };
        let out = reg.run(&mut ex, &a);
        if !out.is_ok() {
            return Err(format!(
                "reference step {} {a} failed: {} ({})",
                i + 1,
                out.message,
                out.reason.map(|r| r.as_str()).unwrap_or("")
            ));
        }
        if out.done {
            return Ok(());
        }
    }
    Err("the reference plan does not end in an accepted DONE".into())
}

#[cfg(test)]
mod tests {
    use super::mentions;

    #[test]
    fn names_are_matched_whole() {
        let m = "apple.n.01_1 is out of reach from here; navigate to it first";
        assert_eq!(mentions(m, "apple.n.01_1"), Some(0));
        assert_eq!(mentions("apple.n.01_10 is far", "apple.n.01_1"), None);
        assert_eq!(
            mentions("grasp the tool knife.n.01_1 first", "knife.n.01_1"),
            Some(15)
        );
        assert_eq!(mentions("holding knife.n.01_1.", "knife.n.01_1"), Some(8));
        assert_eq!(mentions("big_knife.n.01_1 here", "knife.n.01_1"), None);
    }
}
