//! Injected manipulation failures look like real ones: for every primitive that a forced action
//! failure hits, the set of (status, reason, message template) the injection produces is a
//! subset of the set that genuine failures of that primitive produce. (Navigation drift has a
//! message of its own, "stopped short", which no genuine navigation produces; that it is true is
//! `tests/perturb_failures_true.rs`.) Genuine failures come from
//! running the real primitives from states where they fail (the base elsewhere, the target out
//! of every room); injections from the real perturbation types on the oracle's states.

#[path = "support/engine.rs"]
mod engine;

use dynaplan_core::prelude::*;
use dynaplan_core::rng::{Rng, stream};
use dynaplan_perturb::builtin::{ActionForcedFailure, PlacementRegression};
use dynaplan_perturb::{Effect, PerturbCx, Perturbation};
use engine::*;
use std::collections::{BTreeMap, BTreeSet};

/// (status, reason, message with every object and substance name replaced by `{}`).
type Shape = (String, String, String);

const TASKS: [&str; 10] = PLAN_TASKS;

fn template(es: &EpisodeStatic, message: &str) -> String {
    let mut names: Vec<&str> = es
        .objs
        .iter()
        .map(|o| o.name.as_str())
        .chain(es.substance_names.iter().map(String::as_str))
        .collect();
    names.sort_by_key(|n| std::cmp::Reverse(n.len()));
    let mut t = message.to_string();
    for n in names {
        t = t.replace(n, "{}");
    }
    t
}

fn shape(es: &EpisodeStatic, status: Status, reason: Option<Reason>, message: &str) -> Shape {
    (
        format!("{status:?}"),
        reason.map_or("none".into(), |r| r.as_str().to_string()),
        template(es, message),
    )
}

#[derive(Default)]
struct Sets {
    genuine: BTreeMap<String, BTreeSet<Shape>>,
    injected: BTreeMap<String, BTreeSet<Shape>>,
}

/// Genuine failures of `a` from `st`: the primitive run with the base at every other pose the
/// reference plan stands at, and (navigation) with its target moved out of every room.
fn genuine(
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    st: &SimState,
    a: &Action,
    poses: &[RobotState],
    out: &mut BTreeSet<Shape>,
) {
    let mut record = |s: &mut SimState| {
        let o = step(reg, es, s, a);
        if o.status == Status::Failure {
            out.insert(shape(es, o.status, o.reason, &o.message));
        }
    };
    for p in poses {
        let mut s = st.clone();
        s.robot = RobotState {
            held: st.robot.held,
            ..*p
        };
        record(&mut s);
    }
    if a.primitive == "NAVIGATE_TO"
        && let Some(&t) = es.by_name.get(&a.args[0])
    {
        let mut s = st.clone();
        s.objs[t as usize].pose = Pose::at(50.0, 50.0, 0.5);
        record(&mut s);
    }
}

fn collect() -> Sets {
    let lib = lib();
    let reg = primitives();
    let mut sets = Sets::default();
    let mut rng = Rng::new(1, 0, stream::PERTURB);
    for task in TASKS {
        let sp = episode(&lib, task, 0);
        let es = &*sp.data;
        let mut st = sp.init.clone();
        let plan = oracle_plan(&reg, es, &st);
        // The poses the reference plan stands at (initial pose included).
        let mut states = vec![st.clone()];
        for a in &plan[..plan.len() - 1] {
            step_ok(&reg, es, &mut st, a);
            states.push(st.clone());
        }
        let poses: Vec<RobotState> = states.iter().map(|s| s.robot).collect();
        for (st, a) in states.iter().zip(&plan) {
            let cx = PerturbCx {
                es,
                st,
                registry: &reg,
                action: Some(a),
                last: None,
            };
            let during: [&dyn Perturbation; 1] = [&ActionForcedFailure];
            for t in during {
                for p in t.candidates(&cx) {
                    if let Some((
                        Effect::Inject {
                            reason, message, ..
                        },
                        _,
                    )) = t.apply(&cx, &p, &mut rng)
                    {
                        sets.injected
                            .entry(a.primitive.clone())
                            .or_default()
                            .insert(shape(es, Status::Failure, Some(reason), &message));
                    }
                }
            }
            genuine(
                &reg,
                es,
                st,
                a,
                &poses,
                sets.genuine.entry(a.primitive.clone()).or_default(),
            );
        }
    }
    sets
}

#[test]
fn every_injected_failure_is_a_genuine_failure_of_its_primitive() {
    let sets = collect();
    let hit: BTreeSet<&str> = sets.injected.keys().map(String::as_str).collect();
    for p in ["GRASP", "PLACE_ON_TOP", "PLACE_INSIDE", "OPEN", "CLOSE"] {
        assert!(
            hit.contains(p),
            "no injection on {p}: the test would prove nothing"
        );
    }
    assert!(hit.len() >= 8, "injections on only {hit:?}");
    for (prim, inj) in &sets.injected {
        let real = sets.genuine.get(prim).cloned().unwrap_or_default();
        let extra: Vec<&Shape> = inj.difference(&real).collect();
        assert!(
            extra.is_empty(),
            "{prim}: injected failures no genuine {prim} failure produces: {extra:?}\ngenuine: {real:?}"
        );
    }
}

#[test]
fn a_regressed_placement_reads_as_a_placement_physics_did_not_keep() {
    // The outcome the engine writes on a regressed placement step, and the one its settle check
    // writes when physics lets a placed object fall: one reason code and one wording.
    let a = act("PLACE_INSIDE(bottle__of__milk.n.01_1, electric_refrigerator.n.01_1)");
    let out = PlacementRegression
        .after_outcome(&a)
        .expect("placements regress");
    assert_eq!(out.status, Status::Failure);
    assert_eq!(out.reason, Some(Reason::ExecutionFailed));
    assert_eq!(
        out,
        dynaplan_core::faults::did_not_stay(
            "bottle__of__milk.n.01_1",
            "inside",
            "electric_refrigerator.n.01_1"
        )
    );
    assert!(
        PlacementRegression
            .after_outcome(&act("GRASP(x)"))
            .is_none()
    );
}
