//! Environment-level perturbations are adverse (SPEC §4): a world change is kept only when the
//! privileged oracle's plan from the changed state is longer than from the state before (it
//! undoes progress or invalidates the next subgoal), never when it completes the task. Checked
//! on the selection itself against independent oracle calls, including that a harmless
//! candidate is refused.

#[path = "support/engine.rs"]
mod engine;

use dynaplan_agents::oracle;
use dynaplan_core::prelude::*;
use dynaplan_core::rng::{Rng, stream};
use dynaplan_perturb::builtin::{ObjectRelocation, OpenStateFlip, ToggleStateFlip};
use dynaplan_perturb::{Effect, PerturbCx, Perturbation, try_world};
use engine::*;

const TASKS: [&str; 10] = PLAN_TASKS;

const LIMITS: oracle::SearchLimits = oracle::SearchLimits {
    max_depth: 30,
    max_nodes: 60_000,
};

fn len(reg: &PrimitiveRegistry, es: &EpisodeStatic, st: &SimState) -> Option<u32> {
    oracle::plan(reg, es, st, LIMITS).map(|p| p.len() as u32)
}

#[test]
fn kept_world_changes_lengthen_the_plan_and_harmless_ones_are_refused() {
    let lib = lib();
    let reg = primitives();
    let rng = Rng::new(9, 0, stream::PERTURB);
    let (mut kept, mut refused) = (0, 0);
    for task in TASKS {
        let sp = episode(&lib, task, 0);
        let es = &*sp.data;
        let mut st = sp.init.clone();
        let plan = oracle_plan(&reg, es, &st);
        for a in &plan[..plan.len() - 1] {
            step_ok(&reg, es, &mut st, a);
            let cx = PerturbCx::new(es, &st, &reg, None, None);
            let Some(before) = len(&reg, es, &st) else {
                continue;
            };
            let types: [&dyn Perturbation; 3] =
                [&OpenStateFlip, &ToggleStateFlip, &ObjectRelocation];
            for t in types {
                for c in t.candidates(&cx) {
                    let cache = oracle::SearchCache::default();
                    let got = try_world(
                        t,
                        &cx,
                        std::slice::from_ref(&c),
                        &mut rng.clone(),
                        &cache,
                        LIMITS,
                        &reg,
                        es,
                    );
                    let Some((Effect::World(next), _)) = t.apply(&cx, &c, &mut rng.clone()) else {
                        assert!(got.is_none(), "{task}: kept a change that does not apply");
                        continue;
                    };
                    let after = len(&reg, es, &next);
                    let adverse = !oracle::complete(es, &next) && after.is_some_and(|n| n > before);
                    match got {
                        Some((_, kept_state, _, steps)) => {
                            assert!(
                                adverse,
                                "{task}: {} {c:?} kept, plan {before} -> {after:?}",
                                t.name()
                            );
                            assert_eq!(
                                kept_state, next,
                                "{task}: the kept state is the applied one"
                            );
                            assert_eq!(steps, [before, after.unwrap()], "{task}: recorded lengths");
                            kept += 1;
                        }
                        None => {
                            assert!(
                                !adverse,
                                "{task}: {} {c:?} refused though adverse",
                                t.name()
                            );
                            refused += 1;
                        }
                    }
                }
            }
        }
    }
    assert!(
        kept >= 10,
        "only {kept} adverse changes: the test proves little"
    );
    assert!(
        refused >= 5,
        "only {refused} harmless changes refused: the test proves little"
    );
}
