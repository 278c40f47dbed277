//! The perturbation plugin on its own: `App::new()` with the core, skills and perturb plugins,
//! a symbolic run (no `dynaplan` crate). It registers the six built-in types, an episode's
//! budget slots are a function of (config, seed, episode), and a perturbed episode's steps run
//! and log what happened to them.

use bevy_app::App;
use dynaplan_core::prelude::*;
use dynaplan_perturb::{BUILTIN_TYPES, PerturbConfig, PerturbPlan, PerturbationRegistry};

/// The core plugin, the primitives and this crate's plugin, symbolic, finished like the
/// engine's app.
fn create_test_app() -> App {
    let mut app = App::new();
    app.add_plugins((
        CorePlugin,
        dynaplan_skills::SkillsPlugin,
        dynaplan_perturb::PerturbPlugin,
    ));
    app.insert_resource(EngineConfig {
        mode: ExecMode::Symbolic,
        ..Default::default()
    });
    app.finish();
    app.cleanup();
    app
}

use dynaplan_skills::testing::{library, spawn};

#[test]
fn the_plugin_registers_the_built_in_types() {
    let app = create_test_app();
    let names = app.world().resource::<PerturbationRegistry>().names();
    for t in BUILTIN_TYPES {
        assert!(names.contains(&t), "{t} missing from {names:?}");
    }
    assert_eq!(names.len(), BUILTIN_TYPES.len());
}

#[test]
fn budget_slots_are_a_function_of_config_seed_and_episode() {
    let app = create_test_app();
    let types = app.world().resource::<PerturbationRegistry>();
    let cfg = PerturbConfig::default();
    let slots = |seed, episode| {
        let p = PerturbPlan::new(&cfg, types, seed, episode, 12);
        (p.env_at, p.exec_at)
    };
    assert_eq!(slots(3, 7), slots(3, 7));
    let all: Vec<_> = (0..16).map(|e| slots(3, e)).collect();
    assert!(
        all.iter().any(|s| *s != all[0]),
        "16 episodes, one slot schedule: {all:?}"
    );
    for (env, exec) in all {
        for s in [env, exec].into_iter().flatten() {
            assert!((1..=12).contains(&s), "slot {s} outside the 12-step plan");
        }
    }
}

#[test]
fn a_perturbed_episode_runs_its_reference_plan_and_logs_each_step() {
    let lib = library();
    let mut app = create_test_app();
    let e = spawn(&mut app, &lib, 0);
    let plan = lib.tasks[lib.combos[0].task].sidecar.reference_plan.clone();
    let types = app.world().resource::<PerturbationRegistry>().clone();
    let pp = PerturbPlan::new(&PerturbConfig::default(), &types, 0, 0, plan.len());
    app.world_mut().entity_mut(e).insert(pp);
    let mut ticks = 0;
    while app.world().get::<StepLog>(e).unwrap().0.len() < 3 && ticks < 50 {
        let world = app.world_mut();
        let step = world.get::<Episode>(e).unwrap().step as usize;
        if world.get::<Episode>(e).unwrap().phase == Phase::NeedsDecision {
            let mut em = world.entity_mut(e);
            em.get_mut::<PendingProposal>().unwrap().0 = Some(Proposal {
                action: Ok(Action::parse(&plan[step]).unwrap()),
                rationale: "reference plan".into(),
                confidence: 1.0,
                source: "test".into(),
            });
            em.get_mut::<Episode>().unwrap().phase = Phase::Proposed;
        }
        app.update();
        ticks += 1;
    }
    let log = &app.world().get::<StepLog>(e).unwrap().0;
    assert!(log.len() >= 3, "three steps in {ticks} ticks");
    // What happened to a step is logged with it, by a registered type.
    for p in log.iter().flat_map(|s| &s.perturbations) {
        assert!(BUILTIN_TYPES.contains(&p.noise_type.as_str()), "{p:?}");
    }
    for s in log {
        assert_eq!(
            s.action,
            plan[s.step as usize - 1],
            "step {} ran as proposed or failed",
            s.step
        );
    }
}
