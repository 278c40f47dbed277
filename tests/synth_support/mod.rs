//! Shared helpers of the predicate tests that ground a BDDL problem in a scene synthesized from
//! its `:init`: the bundled library, the built-in registry, grounding, fact checks and steps.
#![allow(dead_code)]

use dynaplan_bddl::{Arg, Facts};
use dynaplan_core::prelude::*;
use dynaplan_core::rng::{Rng, stream};
use dynaplan_core::synth::{bare_task, synthesize};
use dynaplan_core::variant::scene_nav;
use dynaplan_core::world::ground_task;
use std::sync::{Arc, OnceLock};

pub fn library() -> &'static Library {
    static LIB: OnceLock<Library> = OnceLock::new();
    LIB.get_or_init(|| dynaplan::load_library(&dynaplan::default_assets()).expect("assets load"))
}

/// The 21 built-in primitives.
pub fn builtin_registry() -> PrimitiveRegistry {
    let mut reg = PrimitiveRegistry::default();
    dynaplan_skills::primitives::register_builtins(&mut reg);
    reg
}

/// Problem `text` grounded in a scene synthesized from its `:init` (seeded).
pub fn grounded(text: &str, seed: u64) -> (Arc<EpisodeStatic>, SimState) {
    let lib = library();
    let t = Arc::new(bare_task("fixture", std::path::Path::new("f.bddl"), text, &lib.kb).unwrap());
    let s =
        Arc::new(synthesize("fixture", &[t.compiled.as_ref()], lib.synth_assets(), seed).unwrap());
    let nav = Arc::new(scene_nav(&s, &lib.robot));
    let (es, st) = ground_task(lib, t, s, nav, &mut Rng::new(seed, 0, stream::GROUND)).unwrap();
    (Arc::new(es), st)
}

/// Whether BDDL predicate `pred` holds of the named objects.
pub fn holds(es: &EpisodeStatic, st: &SimState, pred: &str, objs: &[&str]) -> bool {
    let args: Vec<Arg<'_>> = objs
        .iter()
        .map(|n| Arg::Obj(es.task.compiled.object_index(n).unwrap()))
        .collect();
    SimFacts { st, es }.holds(pred, &args)
}

/// Execute one action symbolically.
pub fn run(reg: &PrimitiveRegistry, es: &EpisodeStatic, st: &mut SimState, step: &str) -> Outcome {
    let a = Action::parse(step).unwrap();
    let mut ex = Exec {
        st,
        es,
        mode: ExecMode::Symbolic,
    };
    reg.run(&mut ex, &a)
}

/// Execute one action symbolically; it must succeed.
pub fn ok(reg: &PrimitiveRegistry, es: &EpisodeStatic, st: &mut SimState, step: &str) {
    let o = run(reg, es, st, step);
    assert!(o.is_ok(), "{step}: {}", o.message);
}

/// The privileged oracle's plan within the given depth and node budget.
pub fn oracle_plan(
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    st: &SimState,
    max_depth: usize,
    max_nodes: usize,
) -> Option<Vec<Action>> {
    dynaplan_agents::oracle::plan(
        reg,
        es,
        st,
        dynaplan_agents::oracle::SearchLimits {
            max_depth,
            max_nodes,
        },
    )
}

/// `plan` replays from `st`, every step succeeding, to an accepted DONE.
pub fn assert_replays_to_done(
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    st: &SimState,
    plan: &[Action],
) {
    let mut s = st.clone();
    let mut done = false;
    for a in plan {
        let mut ex = Exec {
            st: &mut s,
            es,
            mode: ExecMode::Symbolic,
        };
        let o = reg.run(&mut ex, a);
        assert!(o.is_ok(), "{a}: {}", o.message);
        done = o.done;
    }
    assert!(done, "the plan does not end in an accepted DONE");
}
