//! The guard plugin on its own: `App::new()` with the core, skills and guard plugins, a
//! symbolic run (no `dynaplan` crate, no planner plugin). A proposal handed to a guarded
//! episode is reviewed by the built-in backend before it executes: an executable first step of
//! the reference plan is allowed, a premature DONE() is replaced by the plan's next step.

use bevy_app::App;
use bevy_ecs::prelude::*;
use dynaplan_core::assets::Library;
use dynaplan_core::episode::{EpisodeSpawn, spawn_episode};
use dynaplan_core::prelude::*;
use dynaplan_core::rng::{Rng, stream};
use dynaplan_core::world::ground;
use std::path::Path;
use std::sync::Arc;

/// The core plugin, the primitives and this crate's plugin, symbolic, finished like the
/// engine's app.
fn create_test_app() -> App {
    let mut app = App::new();
    app.add_plugins((
        CorePlugin,
        dynaplan_skills::SkillsPlugin,
        dynaplan_guard::GuardPlugin,
    ));
    app.insert_resource(EngineConfig {
        mode: ExecMode::Symbolic,
        ..Default::default()
    });
    app.finish();
    app.cleanup();
    app
}

/// The bundled assets (the humanoid from its URDF).
fn library() -> Library {
    let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets"));
    let robot = dynaplan_skills::humanoid::load_model(&root.join("robots/humanoid.urdf"))
        .expect("the bundled humanoid loads");
    Library::load(root, Arc::new(robot)).expect("the bundled assets load")
}

/// Combination `combo` grounded (seed 0, episode 0) and spawned.
fn spawn(app: &mut App, lib: &Library, combo: usize) -> Entity {
    let c = &lib.combos[combo];
    let (es, init) = ground(lib, c.task, c.scene, &mut Rng::new(0, 0, stream::GROUND))
        .expect("a bundled combination grounds");
    let max_steps = lib.tasks[c.task].sidecar.reference_plan.len() as u32 + 10;
    spawn_episode(
        app.world_mut(),
        EpisodeSpawn {
            index: 0,
            run_seed: 0,
            combo,
            data: Arc::new(es),
            init,
            max_steps,
        },
    )
}

/// A guarded episode of combination 0 proposing `action` at step 1, after one tick: the
/// executed step.
fn review(lib: &Library, action: &str) -> StepRecord {
    let mut app = create_test_app();
    let e = spawn(&mut app, lib, 0);
    let mut em = app.world_mut().entity_mut(e);
    em.insert(dynaplan_guard::Guarded::default());
    em.get_mut::<PendingProposal>().unwrap().0 = Some(Proposal {
        action: Ok(Action::parse(action).unwrap()),
        rationale: "test".into(),
        confidence: 1.0,
        source: "test".into(),
    });
    em.get_mut::<Episode>().unwrap().phase = Phase::Proposed;
    app.update();
    let log = app.world().get::<StepLog>(e).unwrap();
    assert_eq!(log.0.len(), 1, "the reviewed proposal executed");
    log.0[0].clone()
}

#[test]
fn the_built_in_review_allows_the_plan_and_replaces_a_premature_done() {
    let lib = library();
    let plan = &lib.tasks[lib.combos[0].task].sidecar.reference_plan;
    let s = review(&lib, &plan[0]);
    let g = s.guard.as_ref().expect("the step carries its review");
    assert_eq!(g.backend, "builtin");
    assert_eq!(g.decision_type, GuardDecision::Allow, "{g:?}");
    assert_eq!(s.action, plan[0]);

    let s = review(&lib, "DONE()");
    let g = s.guard.as_ref().expect("the step carries its review");
    assert_eq!(g.decision_type, GuardDecision::Replace, "{g:?}");
    assert_eq!(g.proposed_action, "DONE()");
    assert_eq!(Some(&s.action), g.suggested_action.as_ref());
    assert_eq!(s.source, "guard");
    assert!(
        dynaplan_guard::is_observable_text(&g.diagnosis),
        "{}",
        g.diagnosis
    );
}
