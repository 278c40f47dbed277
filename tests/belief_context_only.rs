//! The `belief` planner decides from its context JSON and its own memory only: the same context
//! over two different hidden worlds gives the same proposal, through the real decide system.

#[path = "support/engine.rs"]
mod engine;

use bevy_ecs::system::RunSystemOnce;
use dynaplan_agents::belief::{BeliefPlanner, decide_belief};
use dynaplan_agents::context::{MemoryConfig, PlannerContext, build_context};
use dynaplan_core::episode::spawn_episode;
use dynaplan_core::prelude::*;
use engine::*;

/// Two hidden worlds that share the static data but not the state: in `b` the chicken is out
/// of the fridge (on the counter-height stove pan), no longer frozen, the fridge is open and the
/// robot stands elsewhere.
fn two_worlds() -> (
    dynaplan_core::episode::EpisodeSpawn,
    dynaplan_core::episode::EpisodeSpawn,
) {
    let lib = lib();
    let a = episode(&lib, "cook_chicken", 11);
    let mut b = episode(&lib, "cook_chicken", 11);
    let es = b.data.clone();
    let chicken = es.by_name["chicken.n.01_1"];
    let fridge = es.by_name["electric_refrigerator.n.01_1"];
    let pan = es.by_name["frying_pan.n.01_1"];
    let st = &mut b.init;
    let spot = dynaplan_core::place::spot_on_top(st, &es, pan, chicken, None, None)
        .expect("room on the pan");
    st.objs[chicken as usize].pose = spot;
    st.st_mut(chicken).temperature = 23.0;
    st.st_mut(fridge).set(flags::OPEN, true);
    st.robot.x += 0.5;
    st.robot.yaw += 1.0;
    assert_ne!(a.init, b.init, "the hidden worlds differ");
    (a, b)
}

#[test]
fn same_context_over_two_hidden_worlds_gives_the_same_proposal() {
    let (a, b) = two_worlds();
    let es = a.data.clone();
    for cfg in [
        MemoryConfig::default(),
        MemoryConfig {
            scene_graph: false,
            semantic_map: false,
            images: false,
            ..Default::default()
        },
    ] {
        // The context the robot was sent in world a, handed to both worlds' planners.
        let ctx = build_context(&es, &a.init, &[], &cfg);
        let mut app = dynaplan::runner::build_app(ExecMode::Symbolic);
        let world = app.world_mut();
        let mut eps = vec![];
        for spawn in [
            dynaplan_core::episode::EpisodeSpawn { ..clone_spawn(&a) },
            clone_spawn(&b),
        ] {
            let e = spawn_episode(world, spawn);
            world.entity_mut(e).insert((
                BeliefPlanner::new(0.0),
                PlannerContext {
                    step: Some(0),
                    json: ctx.clone(),
                    semantic_map: None,
                    egocentric: None,
                    history: vec![],
                },
            ));
            eps.push(e);
        }
        world
            .run_system_once(decide_belief)
            .expect("decide system runs");
        let props: Vec<Proposal> = eps
            .iter()
            .map(|&e| {
                world
                    .get::<PendingProposal>(e)
                    .and_then(|p| p.0.clone())
                    .expect("a proposal")
            })
            .collect();
        assert_eq!(
            props[0].action, props[1].action,
            "scene graph {}",
            cfg.scene_graph
        );
        assert_eq!(props[0].rationale, props[1].rationale);
        assert_eq!(props[0].confidence, props[1].confidence);
        let memories: Vec<_> = eps
            .iter()
            .map(|&e| world.get::<BeliefPlanner>(e).unwrap().memory.clone())
            .collect();
        assert_eq!(
            memories[0], memories[1],
            "the same memory after the decision"
        );
    }
}

/// With the scene graph, the planner's first step follows from what it was told: a context in
/// which the fridge is listed open leads it to skip opening it, whatever the hidden world says.
#[test]
fn the_proposal_follows_the_context_not_the_world() {
    let (a, b) = two_worlds();
    let es = a.data.clone();
    let reg = primitives();
    let cfg = MemoryConfig::default();
    let ctx_a = build_context(&es, &a.init, &[], &cfg);
    let ctx_b = build_context(&es, &b.init, &[], &cfg);
    let mem = dynaplan_agents::belief::BeliefMemory::seeded(11, 0);
    let decide = |ctx| dynaplan_agents::belief::decide(&reg, &es, ctx, 0, 0.0, &mem);
    let (pa, _) = decide(&ctx_a);
    let (pa2, _) = decide(&ctx_a);
    let (pb, _) = decide(&ctx_b);
    assert_eq!(pa.action, pa2.action, "a pure function of its inputs");
    assert_eq!(pa.rationale, pa2.rationale);
    assert_ne!(
        (pa.action, pa.rationale),
        (pb.action, pb.rationale),
        "different observations, different decisions"
    );
}

fn clone_spawn(s: &dynaplan_core::episode::EpisodeSpawn) -> dynaplan_core::episode::EpisodeSpawn {
    dynaplan_core::episode::EpisodeSpawn {
        index: s.index,
        run_seed: s.run_seed,
        combo: s.combo,
        data: s.data.clone(),
        init: s.init.clone(),
        max_steps: s.max_steps,
    }
}
