//! Helpers for the DynaGuard / DynaPerturb integration tests: grounded episodes, the engine's
//! registries, symbolic stepping and hand-made step records. Included with `#[path]`.
#![allow(dead_code)]

use dynaplan::runner::{build_app, prepare_episode};
use dynaplan_agents::oracle;
use dynaplan_core::assets::Library;
use dynaplan_core::episode::EpisodeSpawn;
use dynaplan_core::prelude::*;
use dynaplan_perturb::PerturbationRegistry;

/// Tasks whose reference plans cover navigation, grasping, placing on and in, opening,
/// closing, switching, wiping, soaking, filling and cutting.
pub const PLAN_TASKS: [&str; 10] = [
    "store_milk",
    "clean_microwave",
    "move_toaster",
    "pack_cooler",
    "heat_soup_microwave",
    "clean_electric_fan",
    "clean_boots",
    "freeze_fish",
    "fry_salmon",
    "put_away_plates",
];

pub fn lib() -> Library {
    dynaplan::load_library(&dynaplan::default_assets()).expect("bundled assets load")
}

/// Index of the first combination of `task`.
pub fn combo(lib: &Library, task: &str) -> usize {
    lib.combos
        .iter()
        .position(|c| lib.tasks[c.task].name == task)
        .unwrap_or_else(|| panic!("no combo for {task}"))
}

/// Episode 0 of `task` grounded with `seed`.
pub fn episode(lib: &Library, task: &str, seed: u64) -> EpisodeSpawn {
    prepare_episode(lib, &[combo(lib, task)], seed, 0).expect("grounds")
}

/// The engine's primitive registry (built-ins).
pub fn primitives() -> PrimitiveRegistry {
    build_app(ExecMode::Symbolic)
        .world()
        .resource::<PrimitiveRegistry>()
        .clone()
}

/// The engine's perturbation registry (built-ins).
pub fn perturbations() -> PerturbationRegistry {
    build_app(ExecMode::Symbolic)
        .world()
        .resource::<PerturbationRegistry>()
        .clone()
}

pub fn act(text: &str) -> Action {
    Action::parse(text).unwrap_or_else(|| panic!("bad action text {text}"))
}

/// Run `a` symbolically on `st` (as the engine would), returning the outcome.
pub fn step(reg: &PrimitiveRegistry, es: &EpisodeStatic, st: &mut SimState, a: &Action) -> Outcome {
    let mut ex = Exec {
        st,
        es,
        mode: ExecMode::Symbolic,
    };
    reg.run(&mut ex, a)
}

/// Run `a` and insist that it works.
pub fn step_ok(reg: &PrimitiveRegistry, es: &EpisodeStatic, st: &mut SimState, a: &Action) {
    let out = step(reg, es, st, a);
    assert!(out.is_ok(), "{a} failed: {out:?}");
}

/// Whether `a` would work from `st` (dry run on a copy).
pub fn dry_ok(reg: &PrimitiveRegistry, es: &EpisodeStatic, st: &SimState, a: &Action) -> bool {
    step(reg, es, &mut st.clone(), a).is_ok()
}

/// The shortest plan from `st` (breadth-first within the guard's limits, as the guard searches).
pub fn oracle_plan(reg: &PrimitiveRegistry, es: &EpisodeStatic, st: &SimState) -> Vec<Action> {
    oracle::plan_bfs(reg, es, st, dynaplan_guard::builtin::LIMITS).expect("the oracle solves it")
}

/// Follow the oracle from `st` until (not including) the first action `stop` accepts; returns
/// the executed actions. Panics if the plan has no such action.
pub fn oracle_until(
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    st: &mut SimState,
    stop: impl Fn(&Action) -> bool,
) -> (Vec<Action>, Action) {
    let mut done = vec![];
    for _ in 0..40 {
        let next = oracle_plan(reg, es, st).remove(0);
        if stop(&next) {
            return (done, next);
        }
        assert_ne!(
            next.primitive, "DONE",
            "plan ended before the wanted action"
        );
        step_ok(reg, es, st, &next);
        done.push(next);
    }
    panic!("wanted action never came");
}

/// A step record as the engine would write it.
pub fn record(n: u32, a: &Action, status: Status, reason: Option<Reason>, msg: &str) -> StepRecord {
    StepRecord {
        step: n,
        action: a.to_string(),
        primitive: a.primitive.clone(),
        args: a.args.clone(),
        status,
        reason,
        message: msg.to_string(),
        unmet: None,
        injected: false,
        rationale: String::new(),
        confidence: 1.0,
        source: "test".into(),
        goal_satisfied: false,
        progress: 0.0,
        ticks: 1,
        state_hash: String::new(),
        perturbations: vec![],
        guard: None,
    }
}

/// Records of steps that all went well.
pub fn history_of(actions: &[Action]) -> Vec<StepRecord> {
    actions
        .iter()
        .enumerate()
        .map(|(i, a)| record(i as u32 + 1, a, Status::Success, None, "ok"))
        .collect()
}

pub fn proposal(a: Action) -> Proposal {
    Proposal {
        action: Ok(a),
        rationale: "test proposal".into(),
        confidence: 0.9,
        source: "test".into(),
    }
}

pub fn obj_id(es: &EpisodeStatic, name: &str) -> ObjId {
    *es.by_name
        .get(name)
        .unwrap_or_else(|| panic!("no object {name}"))
}

/// Indices of the objects whose pose or symbolic state differ between two snapshots.
pub fn changed_objects(a: &SimState, b: &SimState) -> Vec<usize> {
    (0..a.objs.len())
        .filter(|&i| a.objs[i] != b.objs[i])
        .collect()
}
