//! Injected failures are true to the world they leave. For every forced action failure and
//! navigation drift that the real perturbation types produce along the oracle's plans of ten
//! tasks, the world after the injected step (the base where the perturbation left it):
//! - shows what the message says: the object it names is out of the arm's reach and a planner's
//!   context does not list it among `nearby_task_objects`;
//! - calls for the same recovery as a genuine failure with that message: repeating the failed
//!   call fails again with the same reason and message (as it does after a genuine failure of
//!   a base standing too far), and navigating to the named object and then repeating the call
//!   succeeds.

#[path = "support/engine.rs"]
mod engine;

use dynaplan_core::prelude::*;
use dynaplan_core::rng::{Rng, stream};
use dynaplan_perturb::builtin::{ActionForcedFailure, NavigationFailure};
use dynaplan_perturb::{Effect, PerturbCx, Perturbation};
use engine::*;

const TASKS: [&str; 10] = PLAN_TASKS;

/// The world an injected failure leaves: the base moved, the held object still in the hand.
fn after_injection(es: &EpisodeStatic, st: &SimState, robot: RobotState) -> SimState {
    let mut s = st.clone();
    s.robot = RobotState {
        held: st.robot.held,
        ..robot
    };
    dynaplan_core::carry_held(es, &mut s);
    s
}

/// The object a message names first (messages start with it, or name it after "short of").
fn named<'a>(es: &'a EpisodeStatic, msg: &str) -> &'a str {
    es.objs
        .iter()
        .map(|o| o.name.as_str())
        .filter(|n| msg.contains(n))
        .max_by_key(|n| n.len())
        .unwrap_or_else(|| panic!("no object named in {msg:?}"))
}

#[test]
fn injected_failures_leave_the_world_their_message_describes() {
    let lib = lib();
    let reg = primitives();
    let mut rng = Rng::new(3, 0, stream::PERTURB);
    let (mut forced, mut drifts) = (0, 0);
    for task in TASKS {
        let sp = episode(&lib, task, 0);
        let es = &*sp.data;
        let mut st = sp.init.clone();
        let plan = oracle_plan(&reg, es, &st);
        for a in &plan[..plan.len() - 1] {
            let cx = PerturbCx::new(es, &st, &reg, Some(a), None);
            let types: [&dyn Perturbation; 2] = [&ActionForcedFailure, &NavigationFailure];
            for t in types {
                for p in t.candidates(&cx) {
                    let Some((
                        Effect::Inject {
                            reason,
                            message,
                            robot,
                        },
                        _,
                    )) = t.apply(&cx, &p, &mut rng)
                    else {
                        continue;
                    };
                    let robot = robot.expect("an injected failure moves the base");
                    let after = after_injection(es, &st, robot);
                    let o = named(es, &message);
                    let id = obj_id(es, o);
                    // What the message says is what the world shows.
                    assert!(
                        !es.robot.reaches(&after.robot, &after.aabb(es, id)),
                        "{task}: {a}: {message:?} but {o} is in reach"
                    );
                    let ctx = dynaplan_agents::context::build_context_from(
                        es,
                        &after,
                        None,
                        &[],
                        &Default::default(),
                    );
                    let nearby = ctx["nearby_task_objects"].to_string();
                    assert!(
                        !nearby.contains(&format!("\"{o}\"")),
                        "{task}: {a}: {o} still listed nearby after {message:?}"
                    );
                    if let Some(h) = st.robot.held {
                        assert_eq!(after.robot.held, Some(h), "the hand keeps its object");
                    }
                    // The same recovery as after a genuine failure with that message.
                    let mut retry = after.clone();
                    let again = step(&reg, es, &mut retry, a);
                    if a.primitive == "NAVIGATE_TO" {
                        // A drift: navigating again is the recovery, and it works.
                        assert_eq!(again.status, Status::Success, "{task}: {a} again");
                        drifts += 1;
                    } else {
                        assert_eq!(
                            (again.status, again.reason, again.message.as_str()),
                            (Status::Failure, Some(reason), message.as_str()),
                            "{task}: repeating {a} after {message:?}"
                        );
                        let mut rec = after.clone();
                        step_ok(&reg, es, &mut rec, &act(&format!("NAVIGATE_TO({o})")));
                        let out = step(&reg, es, &mut rec, a);
                        assert_ne!(
                            out.status,
                            Status::Failure,
                            "{task}: {a} after re-approaching {o}: {}",
                            out.message
                        );
                        forced += 1;
                    }
                }
            }
            step_ok(&reg, es, &mut st, a);
        }
    }
    assert!(forced >= 20, "only {forced} forced failures checked");
    assert!(drifts >= 10, "only {drifts} navigation drifts checked");
}
