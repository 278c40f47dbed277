//! `--observability full` gives the planner today's omniscient memory: at every decision the
//! context's scene graph, nearby objects and semantic map are those of the true world. The same
//! run in `observed` mode differs (so the check can tell them apart).

mod support;
use bevy_ecs::prelude::*;
use dynaplan::runner::{AppSetup, PlannerKind, RunConfig, run};
use dynaplan_agents::context::{MemoryConfig, Observability, PlannerContext};
use dynaplan_core::episode::gather;
use dynaplan_core::prelude::*;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use support::*;

/// (decisions checked, decisions whose graph equals the true world's)
#[derive(Resource, Clone)]
struct Tally(Arc<(AtomicUsize, AtomicUsize, AtomicUsize)>);

/// In the Guard set (after the context was built and the planner decided, before anything
/// changes the world): compare the context with the true world's memory.
#[allow(clippy::type_complexity)]
fn compare(
    tally: Res<Tally>,
    episodes: Query<(
        &Episode,
        &EpisodeData,
        &EpisodeMembers,
        &RobotState,
        &PlannerContext,
    )>,
    objects: Query<(&mut WorldPose, &mut ObjectState), Without<RobotLink>>,
    mut seen: Local<std::collections::HashSet<(u64, u32)>>,
) {
    for (ep, data, members, robot, ctx) in &episodes {
        if ctx.step != Some(ep.step) || !seen.insert((ep.index, ep.step)) {
            continue;
        }
        let es = &data.0;
        let mut st = SimState::default();
        gather(members, robot, ep.ticks, &objects, es.objs.len(), &mut st);
        let same = ctx.json["scene_graph"] == dynaplan_memory::scene_graph(es, &st)
            && ctx.semantic_map.as_deref()
                == Some(dynaplan_memory::semantic_map_png(es, &st, 224).as_slice());
        let nearby_same = {
            let cfg = MemoryConfig {
                observability: Observability::Full,
                ..Default::default()
            };
            let log: Vec<StepRecord> = vec![];
            let truth = dynaplan_agents::context::build_context(es, &st, &log, &cfg);
            ctx.json["nearby_task_objects"] == truth["nearby_task_objects"]
        };
        tally.0.0.fetch_add(1, Ordering::Relaxed);
        if same {
            tally.0.1.fetch_add(1, Ordering::Relaxed);
        }
        if nearby_same {
            tally.0.2.fetch_add(1, Ordering::Relaxed);
        }
    }
}

fn tally(observability: Observability) -> (usize, usize, usize) {
    let lib = lib();
    let t = Tally(Arc::new(Default::default()));
    let t2 = t.clone();
    let cfg = RunConfig {
        planner: PlannerKind::Belief { noise: 0.2 },
        episodes: 4,
        seed: 3,
        combos: Some(vec![combo(&lib, "cook_chicken"), combo(&lib, "store_milk")]),
        mode: ExecMode::Symbolic,
        perturb: Some(dynaplan_perturb::PerturbConfig::default()),
        memory: MemoryConfig {
            observability,
            ..Default::default()
        },
        setup: AppSetup::new(move |app| {
            app.insert_resource(t2.clone());
            // Before the guard's review (ambiguity detection wants the order stated).
            app.add_systems(
                bevy_app::Update,
                compare
                    .in_set(EpisodeSystems::Guard)
                    .before(GuardSystems::Review),
            );
        }),
        ..Default::default()
    };
    run(&lib, &cfg, |_| {}).unwrap();
    let n = &t.0;
    (
        n.0.load(Ordering::Relaxed),
        n.1.load(Ordering::Relaxed),
        n.2.load(Ordering::Relaxed),
    )
}

#[test]
fn full_mode_is_the_true_worlds_memory_and_observed_is_not() {
    let (checked, same, nearby) = tally(Observability::Full);
    assert!(checked >= 20, "{checked} decisions checked");
    assert_eq!(same, checked, "full: graph and map of the true world");
    assert_eq!(nearby, checked, "full: nearby objects of the true world");
    let (checked, same, _) = tally(Observability::Observed);
    assert!(checked >= 20);
    assert!(
        same < checked,
        "observed differs from the truth at some decision"
    );
}
