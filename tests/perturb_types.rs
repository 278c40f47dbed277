//! The six built-in DynaPerturb types on grounded episodes: candidates are task-relevant (flips
//! only of task objects; a held appliance only switches off), applying one changes exactly what its
//! parameters say, execution-level types only hit actions that would have succeeded (never
//! DONE) and read as genuine failures, and a placement regression leaves the object on a floor.

#[path = "support/engine.rs"]
mod engine;

use dynaplan_core::prelude::*;
use dynaplan_core::rng::{Rng, stream};
use dynaplan_perturb::builtin::{
    ActionForcedFailure, NavigationFailure, ObjectRelocation, OpenStateFlip, PlacementRegression,
    ToggleStateFlip,
};
use dynaplan_perturb::{Effect, Params, PerturbCx, Perturbation};
use engine::*;

fn cx<'a>(
    reg: &'a PrimitiveRegistry,
    es: &'a EpisodeStatic,
    st: &'a SimState,
    action: Option<&'a Action>,
    last: Option<&'a StepRecord>,
) -> PerturbCx<'a> {
    PerturbCx::new(es, st, reg, action, last)
}

fn rng() -> Rng {
    Rng::new(5, 0, stream::PERTURB)
}

fn world(e: Option<(Effect, String)>) -> (SimState, String) {
    match e {
        Some((Effect::World(st), s)) => (st, s),
        Some((Effect::Inject { .. }, _)) => panic!("expected a world change, got an injection"),
        None => panic!("the candidate did not apply"),
    }
}

fn inject(e: Option<(Effect, String)>) -> (Reason, String, String) {
    match e {
        Some((
            Effect::Inject {
                reason, message, ..
            },
            s,
        )) => (reason, message, s),
        Some((Effect::World(_), _)) => panic!("expected an injection, got a world change"),
        None => panic!("the candidate did not apply"),
    }
}

fn param<'a>(p: &'a Params, k: &str) -> &'a str {
    p.get(k).unwrap_or_else(|| panic!("no `{k}` in {p:?}"))
}

/// Every action the tests try on an episode: each primitive over the task objects.
fn probe_actions(es: &EpisodeStatic) -> Vec<Action> {
    let names: Vec<&str> = es
        .objs
        .iter()
        .filter(|o| o.task_object)
        .map(|o| o.name.as_str())
        .collect();
    let mut v = vec![act("DONE()"), act("WAIT()"), act("RELEASE()")];
    for x in &names {
        for p in [
            "NAVIGATE_TO",
            "GRASP",
            "OPEN",
            "CLOSE",
            "TOGGLE_ON",
            "TOGGLE_OFF",
        ] {
            v.push(act(&format!("{p}({x})")));
        }
        for y in &names {
            if x != y {
                for p in ["PLACE_ON_TOP", "PLACE_INSIDE", "WIPE"] {
                    v.push(act(&format!("{p}({x}, {y})")));
                }
            }
        }
    }
    v
}

/// States along the oracle's plan of `task` (initial state included).
fn states_along(
    task: &str,
) -> (
    std::sync::Arc<EpisodeStatic>,
    Vec<SimState>,
    PrimitiveRegistry,
) {
    let lib = lib();
    let reg = primitives();
    let sp = episode(&lib, task, 0);
    let es = sp.data.clone();
    let mut st = sp.init.clone();
    let plan = oracle_plan(&reg, &es, &st);
    let mut out = vec![st.clone()];
    for a in &plan[..plan.len() - 1] {
        step_ok(&reg, &es, &mut st, a);
        out.push(st.clone());
    }
    (es, out, reg)
}

#[test]
fn the_registry_has_the_six_types_with_their_levels_and_stages() {
    let reg = perturbations();
    let want = [
        (
            "object_relocation",
            PerturbLevel::Environment,
            PerturbStage::Before,
        ),
        (
            "pre_open_state_flip",
            PerturbLevel::Environment,
            PerturbStage::Before,
        ),
        (
            "pre_toggle_state_flip",
            PerturbLevel::Environment,
            PerturbStage::Before,
        ),
        (
            "navigation_failure",
            PerturbLevel::Execution,
            PerturbStage::During,
        ),
        (
            "action_forced_failure",
            PerturbLevel::Execution,
            PerturbStage::During,
        ),
        (
            "placement_regression",
            PerturbLevel::Execution,
            PerturbStage::After,
        ),
    ];
    assert_eq!(reg.names(), want.iter().map(|w| w.0).collect::<Vec<_>>());
    for (n, l, s) in want {
        let t = reg.get(n).unwrap();
        assert_eq!((t.level(), t.stage()), (l, s), "{n}");
    }
}

#[test]
fn relocation_candidates_move_free_task_objects_to_other_fixtures() {
    let mut seen = 0;
    for task in [
        "store_milk",
        "clean_microwave",
        "move_toaster",
        "pack_cooler",
    ] {
        let (es, states, reg) = states_along(task);
        for st in &states {
            for p in ObjectRelocation.candidates(&cx(&reg, &es, st, None, None)) {
                let o = obj_id(&es, param(&p, "object"));
                let d = obj_id(&es, param(&p, "to"));
                let os = &es.objs[o as usize];
                assert!(os.task_object, "{task}: relocates non-task {}", os.name);
                assert_eq!(os.kind, ObjKind::Movable, "{task}: {p:?}");
                assert!(!st.is_held(o), "{task}: relocates the held object: {p:?}");
                assert!(st.enclosed_by_closed(&es, o).is_none(), "{task}: {p:?}");
                assert_eq!(es.objs[d as usize].kind, ObjKind::Fixture, "{task}: {p:?}");
                match param(&p, "relation") {
                    "inside" => assert_ne!(st.container_of(&es, o), Some(d), "{p:?}"),
                    "ontop" => assert_ne!(st.support_of(&es, o), Some(d), "{p:?}"),
                    r => panic!("relation {r}"),
                }
                seen += 1;
            }
        }
    }
    assert!(seen > 20, "only {seen} relocation candidates");
}

#[test]
fn relocation_moves_exactly_the_named_object_to_the_named_place() {
    let mut applied = 0;
    for task in ["store_milk", "clean_microwave", "pack_cooler"] {
        let (es, states, reg) = states_along(task);
        let st = &states[0];
        let c = cx(&reg, &es, st, None, None);
        let mut r = rng();
        let cands = ObjectRelocation.candidates(&c);
        assert!(
            !cands.is_empty(),
            "{task}: nothing to relocate at the start"
        );
        for p in cands.iter().take(12) {
            let (next, summary) = world(ObjectRelocation.apply(&c, p, &mut r));
            let o = obj_id(&es, param(p, "object"));
            let d = obj_id(&es, param(p, "to"));
            assert_eq!(
                changed_objects(st, &next),
                vec![o as usize],
                "{task}: {p:?}"
            );
            assert_eq!(next.objs[o as usize].state, st.objs[o as usize].state);
            assert_eq!((next.robot, next.ticks), (st.robot, st.ticks));
            if param(p, "relation") == "inside" {
                assert_eq!(next.container_of(&es, o), Some(d), "{task}: {p:?}");
            } else {
                assert_eq!(next.support_of(&es, o), Some(d), "{task}: {p:?}");
            }
            assert!(summary.contains(param(p, "object")) && summary.contains(param(p, "to")));
            applied += 1;
        }
    }
    assert!(applied >= 6);
}

#[test]
fn open_flip_candidates_are_openable_task_objects_and_flip_only_open() {
    let mut seen = 0;
    for task in [
        "store_milk",
        "pack_cooler",
        "clean_electric_fan",
        "heat_soup_microwave",
    ] {
        let (es, states, reg) = states_along(task);
        for st in &states {
            let c = cx(&reg, &es, st, None, None);
            for p in OpenStateFlip.candidates(&c) {
                let o = obj_id(&es, param(&p, "object"));
                assert!(es.objs[o as usize].task_object && es.objs[o as usize].abilities.openable);
                assert!(!st.is_held(o));
                let was_open = st.st(o).has(flags::OPEN);
                assert_eq!(param(&p, "to"), if was_open { "closed" } else { "open" });
                let (next, _) = world(OpenStateFlip.apply(&c, &p, &mut rng()));
                assert_eq!(
                    changed_objects(st, &next),
                    vec![o as usize],
                    "{task}: {p:?}"
                );
                let (a, b) = (st.objs[o as usize], next.objs[o as usize]);
                assert_eq!(a.pose, b.pose);
                assert_eq!(a.state.flags ^ b.state.flags, flags::OPEN, "{task}: {p:?}");
                assert_eq!(next.robot, st.robot);
                seen += 1;
            }
        }
    }
    assert!(seen > 10, "{seen}");
}

#[test]
fn open_flip_of_the_closed_fridge_opens_it() {
    let (es, states, reg) = states_along("store_milk");
    let st = &states[0];
    let fridge = obj_id(&es, "electric_refrigerator.n.01_1");
    assert!(!st.st(fridge).has(flags::OPEN));
    let c = cx(&reg, &es, st, None, None);
    let cands = OpenStateFlip.candidates(&c);
    let p = cands
        .iter()
        .find(|p| param(p, "object") == "electric_refrigerator.n.01_1")
        .expect("the fridge can swing open");
    assert_eq!(param(p, "to"), "open");
    let (next, summary) = world(OpenStateFlip.apply(&c, p, &mut rng()));
    assert!(next.st(fridge).has(flags::OPEN));
    assert!(summary.contains("swung open"), "{summary}");
}

#[test]
fn toggle_flip_switches_the_running_microwave_off_and_nothing_else() {
    let (es, states, reg) = states_along("clean_microwave");
    let st = &states[0];
    let mw = obj_id(&es, "microwave.n.02_1");
    assert!(st.st(mw).has(flags::TOGGLED_ON));
    let c = cx(&reg, &es, st, None, None);
    let cands = ToggleStateFlip.candidates(&c);
    assert!(!cands.is_empty());
    for p in &cands {
        let o = obj_id(&es, param(p, "object"));
        assert!(es.objs[o as usize].task_object && es.objs[o as usize].abilities.toggleable);
    }
    let p = cands
        .iter()
        .find(|p| param(p, "object") == "microwave.n.02_1")
        .expect("microwave candidate");
    assert_eq!(param(p, "to"), "off");
    let (next, _) = world(ToggleStateFlip.apply(&c, p, &mut rng()));
    assert_eq!(changed_objects(st, &next), vec![mw as usize]);
    assert_eq!(
        st.st(mw).flags ^ next.st(mw).flags,
        flags::TOGGLED_ON,
        "only the on/off flag changes"
    );
    assert_eq!(st.objs[mw as usize].pose, next.objs[mw as usize].pose);
}

#[test]
fn an_open_appliance_that_only_runs_closed_is_not_switched_on() {
    let (es, states, reg) = states_along("heat_soup_microwave");
    let mw = obj_id(&es, "microwave.n.02_1");
    assert!(
        es.objs[mw as usize].abilities.toggle_requires_closed,
        "precondition: the microwave only runs closed"
    );
    let mut st = states[0].clone();
    st.st_mut(mw).set(flags::TOGGLED_ON, false);
    st.st_mut(mw).set(flags::OPEN, false);
    let on = |st: &SimState| {
        ToggleStateFlip
            .candidates(&cx(&reg, &es, st, None, None))
            .iter()
            .any(|p| param(p, "object") == "microwave.n.02_1")
    };
    assert!(on(&st), "closed and off: it may come on");
    st.st_mut(mw).set(flags::OPEN, true);
    assert!(!on(&st), "open and off: it cannot come on");
}

#[test]
fn navigation_failure_hits_only_navigations_that_would_succeed() {
    let mut hits = 0;
    for task in ["clean_microwave", "store_milk"] {
        let (es, states, reg) = states_along(task);
        for st in states.iter().take(3) {
            for a in probe_actions(&es) {
                let c = cx(&reg, &es, st, Some(&a), None);
                let cands = NavigationFailure.candidates(&c);
                // Only a navigation that would succeed, and only where a pose short of the
                // target exists (the drift must be true).
                let want = a.primitive == "NAVIGATE_TO" && c.would_succeed(&a);
                assert!(cands.is_empty() || want, "{task}: {a}");
                hits += cands.len();
                for p in &cands {
                    assert_eq!(param(p, "target"), a.args[0]);
                    let (reason, msg, _) = inject(NavigationFailure.apply(&c, p, &mut rng()));
                    assert_eq!(reason, Reason::ExecutionFailed);
                    assert_eq!(
                        msg,
                        format!(
                            "the base drifted and stopped short of {0}; {0} is out of reach from where it stands",
                            a.args[0]
                        )
                    );
                    assert!(dynaplan_guard::is_observable_text(&msg), "{msg}");
                }
            }
        }
        let c = cx(&reg, &es, &states[0], None, None);
        assert!(
            NavigationFailure.candidates(&c).is_empty(),
            "no action, no failure"
        );
    }
    assert!(hits >= 4, "only {hits} drifts: the test proves little");
}

#[test]
fn forced_failure_hits_only_manipulations_that_would_succeed() {
    let mut forced = 0;
    for task in ["clean_microwave", "store_milk", "move_toaster"] {
        let (es, states, reg) = states_along(task);
        for st in &states {
            for a in probe_actions(&es) {
                let c = cx(&reg, &es, st, Some(&a), None);
                let cands = ActionForcedFailure.candidates(&c);
                if cands.is_empty() {
                    continue;
                }
                assert!(c.would_succeed(&a), "{task}: forced failure of failing {a}");
                assert!(
                    !["DONE", "WAIT", "NAVIGATE_TO", "RELEASE"].contains(&a.primitive.as_str()),
                    "{task}: {a} is not a manipulation"
                );
                let (reason, msg, _) = inject(ActionForcedFailure.apply(&c, &cands[0], &mut rng()));
                // The genuine failure of a base that stopped short, nothing injection-only.
                let held = st.robot.held.map(|h| es.objs[h as usize].name.as_str());
                let genuine =
                    dynaplan_core::faults::forced_failure(&a, held).expect("a genuine failure");
                assert_eq!(
                    (Some(reason), &msg),
                    (genuine.reason, &genuine.message),
                    "{a}"
                );
                assert_eq!(reason, Reason::OutOfRange, "{a}");
                assert!(dynaplan_guard::is_observable_text(&msg), "{msg}");
                forced += 1;
            }
        }
    }
    assert!(forced >= 8, "{forced}");
}

#[test]
fn forced_failure_applies_to_the_oracle_grasp_once_in_reach() {
    let lib = lib();
    let reg = primitives();
    let sp = episode(&lib, "clean_microwave", 0);
    let es = &*sp.data;
    let mut st = sp.init.clone();
    let grasp = act("GRASP(rag.n.01_1)");
    assert!(
        ActionForcedFailure
            .candidates(&cx(&reg, es, &st, Some(&grasp), None))
            .is_empty()
    );
    step_ok(&reg, es, &mut st, &act("NAVIGATE_TO(rag.n.01_1)"));
    let c = cx(&reg, es, &st, Some(&grasp), None);
    let cands = ActionForcedFailure.candidates(&c);
    assert_eq!(cands.len(), 1);
    assert_eq!(param(&cands[0], "action"), "GRASP(rag.n.01_1)");
    let (reason, msg, _) = inject(ActionForcedFailure.apply(&c, &cands[0], &mut rng()));
    assert_eq!(reason, Reason::OutOfRange);
    assert_eq!(
        msg,
        "rag.n.01_1 is out of reach from here; navigate to it first"
    );
}

#[test]
fn no_execution_type_ever_targets_done() {
    let types: [&dyn Perturbation; 3] = [
        &NavigationFailure,
        &ActionForcedFailure,
        &PlacementRegression,
    ];
    for task in ["clean_microwave", "store_milk", "move_toaster"] {
        let (es, states, reg) = states_along(task);
        let done = act("DONE()");
        for st in &states {
            for t in types {
                assert!(
                    t.candidates(&cx(&reg, &es, st, Some(&done), None))
                        .is_empty(),
                    "{task}: {} on DONE",
                    t.name()
                );
            }
        }
    }
}

/// Follow the oracle to its first placement, execute it, and return (state before, the
/// placement, state after).
fn up_to_placement(task: &str) -> (std::sync::Arc<EpisodeStatic>, SimState, Action, SimState) {
    let lib = lib();
    let reg = primitives();
    let sp = episode(&lib, task, 0);
    let es = sp.data.clone();
    let mut st = sp.init.clone();
    let (_, place) = oracle_until(&reg, &es, &mut st, |a| a.primitive.starts_with("PLACE_"));
    let mut after = st.clone();
    step_ok(&reg, &es, &mut after, &place);
    (es, st, place, after)
}

#[test]
fn placement_regression_is_predicted_only_for_placements_that_would_succeed() {
    let reg = primitives();
    let (es, before, place, _) = up_to_placement("store_milk");
    let c = cx(&reg, &es, &before, Some(&place), None);
    let cands = PlacementRegression.candidates(&c);
    assert_eq!(cands.len(), 1, "{place}");
    assert_eq!(param(&cands[0], "object"), place.args[0]);
    assert_eq!(param(&cands[0], "from"), place.args[1]);
    assert!(c.would_succeed(&place));
    // The same placement from the initial state (far away, hand empty) would fail.
    let lib = lib();
    let init = episode(&lib, "store_milk", 0).init;
    assert!(!dry_ok(&reg, &es, &init, &place));
    let far = cx(&reg, &es, &init, Some(&place), None);
    assert!(PlacementRegression.candidates(&far).is_empty());
}

#[test]
fn placement_regression_skips_failed_placements() {
    let reg = primitives();
    let (es, before, place, _) = up_to_placement("move_toaster");
    let failed = record(
        4,
        &place,
        Status::Failure,
        Some(Reason::ExecutionFailed),
        "slipped",
    );
    let c = cx(&reg, &es, &before, Some(&place), Some(&failed));
    assert!(PlacementRegression.candidates(&c).is_empty());
}

#[test]
fn placement_regression_leaves_the_object_on_a_floor() {
    let reg = primitives();
    for task in ["move_toaster", "store_milk"] {
        let (es, _, place, after) = up_to_placement(task);
        let ok = record(5, &place, Status::Success, None, "placed");
        let c = cx(&reg, &es, &after, Some(&place), Some(&ok));
        let cands = PlacementRegression.candidates(&c);
        assert_eq!(cands.len(), 1, "{task}");
        let o = obj_id(&es, &place.args[0]);
        let d = obj_id(&es, &place.args[1]);
        let (next, summary) = world(PlacementRegression.apply(&c, &cands[0], &mut rng()));
        assert_eq!(changed_objects(&after, &next), vec![o as usize], "{task}");
        let sup = next.support_of(&es, o).expect("rests on something");
        assert_eq!(
            es.objs[sup as usize].kind,
            ObjKind::Floor,
            "{task}: on {}",
            es.objs[sup as usize].name
        );
        assert!(
            !next.on_top(&es, o, d) && !next.inside(&es, o, d),
            "{task}: still placed"
        );
        assert!(summary.contains("floor"), "{summary}");
        assert_eq!(next.robot, after.robot);
    }
}

#[test]
fn placement_regression_never_targets_a_floor_placement() {
    let reg = primitives();
    let (es, before, place, _) = up_to_placement("move_toaster");
    let floor = es
        .objs
        .iter()
        .find(|o| o.kind == ObjKind::Floor && o.task_object)
        .unwrap()
        .name
        .clone();
    let onto_floor = act(&format!("PLACE_ON_TOP({}, {floor})", place.args[0]));
    let c = cx(&reg, &es, &before, Some(&onto_floor), None);
    assert!(PlacementRegression.candidates(&c).is_empty());
}

#[test]
fn relocation_leaves_every_other_object_where_it_was() {
    // Library-wide: moving one object never changes what any other object rests on or is in.
    let lib = lib();
    let reg = primitives();
    let mut checked = 0;
    let mut bad = vec![];
    for t in 0..lib.tasks.len() {
        let Some(ci) = lib.combos.iter().position(|c| c.task == t) else {
            continue;
        };
        let sp = dynaplan::runner::prepare_episode(&lib, &[ci], 0, 0).unwrap();
        let (es, st) = (&*sp.data, &sp.init);
        let c = cx(&reg, es, st, None, None);
        let mut r = rng();
        for p in ObjectRelocation.candidates(&c) {
            let o = obj_id(es, param(&p, "object"));
            let (next, _) = world(ObjectRelocation.apply(&c, &p, &mut r));
            let name = |x: Option<ObjId>| x.map(|x| es.objs[x as usize].name.clone());
            for x in 0..st.objs.len() as ObjId {
                let was = (st.support_of(es, x), st.container_of(es, x));
                let now = (next.support_of(es, x), next.container_of(es, x));
                if x != o && was != now {
                    bad.push(format!(
                        "{}: {p:?} moved {} from {:?} to {:?}",
                        lib.tasks[t].name,
                        es.objs[x as usize].name,
                        (name(was.0), name(was.1)),
                        (name(now.0), name(now.1)),
                    ));
                }
            }
            checked += 1;
        }
    }
    assert!(checked > 100, "{checked}");
    assert!(
        bad.is_empty(),
        "{} of {checked} relocations:\n{}",
        bad.len(),
        bad.join("\n")
    );
}

#[test]
fn a_running_appliance_that_only_runs_closed_does_not_swing_open() {
    let (es, states, reg) = states_along("heat_soup_microwave");
    let mw = obj_id(&es, "microwave.n.02_1");
    let running: Vec<&SimState> = states
        .iter()
        .filter(|s| s.st(mw).has(flags::TOGGLED_ON) && !s.st(mw).has(flags::OPEN))
        .collect();
    assert!(!running.is_empty(), "the plan runs the microwave closed");
    for st in running {
        let cands = OpenStateFlip.candidates(&cx(&reg, &es, st, None, None));
        assert!(
            !cands
                .iter()
                .any(|p| param(p, "object") == "microwave.n.02_1"),
            "a running microwave would swing open: {cands:?}"
        );
    }
}

#[test]
fn a_held_appliance_is_not_switched_on() {
    let lib = lib();
    let reg = primitives();
    let sp = episode(&lib, "move_toaster", 0);
    let es = &*sp.data;
    let mut st = sp.init.clone();
    let toaster = obj_id(es, "toaster.n.02_1");
    step_ok(&reg, es, &mut st, &act("NAVIGATE_TO(toaster.n.02_1)"));
    step_ok(&reg, es, &mut st, &act("TOGGLE_OFF(toaster.n.02_1)"));
    step_ok(&reg, es, &mut st, &act("GRASP(toaster.n.02_1)"));
    assert!(st.is_held(toaster));
    let cands = ToggleStateFlip.candidates(&cx(&reg, es, &st, None, None));
    assert!(
        !cands.iter().any(|p| param(p, "object") == "toaster.n.02_1"),
        "{cands:?}"
    );
}

#[test]
fn a_held_running_appliance_can_lose_power_and_that_is_adverse() {
    let lib = lib();
    let reg = primitives();
    let sp = episode(&lib, "vacuum_sofa", 0);
    let es = &*sp.data;
    let mut st = sp.init.clone();
    let vacuum = obj_id(es, "vacuum.n.04_1");
    for a in [
        "NAVIGATE_TO(vacuum.n.04_1)",
        "GRASP(vacuum.n.04_1)",
        "TOGGLE_ON(vacuum.n.04_1)",
    ] {
        step_ok(&reg, es, &mut st, &act(a));
    }
    assert!(st.is_held(vacuum) && st.st(vacuum).has(flags::TOGGLED_ON));
    let c = cx(&reg, es, &st, None, None);
    let cands = ToggleStateFlip.candidates(&c);
    let p = cands
        .iter()
        .find(|p| param(p, "object") == "vacuum.n.04_1")
        .expect("the running vacuum in the hand can switch off");
    assert_eq!(param(p, "to"), "off");
    let limits = dynaplan_agents::oracle::SearchLimits {
        max_depth: 30,
        max_nodes: 60_000,
    };
    let kept = dynaplan_perturb::try_world(
        &ToggleStateFlip,
        &c,
        std::slice::from_ref(p),
        &mut rng(),
        &dynaplan_agents::oracle::SearchCache::default(),
        limits,
        &reg,
        es,
    )
    .expect("switching the vacuum off before the sofa is cleaned sets progress back");
    let [before, after] = kept.3;
    assert!(after > before, "{before} -> {after}");
    assert!(!kept.1.st(vacuum).has(flags::TOGGLED_ON));
    assert!(kept.1.is_held(vacuum), "it stays in the hand");
}
