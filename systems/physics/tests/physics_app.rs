//! The physics plugin on its own: `App::new()` with the core plugin and `PhysicsPlugin` (no
//! `dynaplan` crate). A spawned episode gets its rapier world on the first tick, and its
//! settled objects rest where the engine put them.

use bevy_app::App;
use bevy_ecs::prelude::*;
use dynaplan_core::prelude::*;

/// The core plugin and this crate's, in a physical run, finished like the engine's app.
fn create_test_app() -> App {
    let mut app = App::new();
    app.add_plugins((CorePlugin, dynaplan_physics::PhysicsPlugin));
    app.insert_resource(EngineConfig {
        mode: ExecMode::Physical,
        ..Default::default()
    });
    app.finish();
    app.cleanup();
    app
}

use dynaplan_skills::testing::{library, spawn};

#[test]
fn a_spawned_episode_gets_its_rapier_world_and_keeps_its_objects_at_rest() {
    let lib = library();
    let mut app = create_test_app();
    let e = spawn(&mut app, &lib, 0);
    assert!(
        app.world()
            .get::<dynaplan_physics::EpisodePhysics>(e)
            .is_none()
    );
    let before: Vec<Pose> = poses(&mut app);
    app.update();
    assert!(
        app.world()
            .get::<dynaplan_physics::EpisodePhysics>(e)
            .is_some(),
        "the first tick builds the episode's rapier world"
    );
    // No planner decided, so nothing was moved: the grounded placements stay at rest.
    for _ in 0..3 {
        app.update();
    }
    let after = poses(&mut app);
    assert_eq!(before.len(), after.len());
    let moved: Vec<f32> = before
        .iter()
        .zip(&after)
        .map(|(a, b)| (a.pos - b.pos).norm())
        // Contact resolution nudges a resting body by a millimetre or so (1.1 mm here); a
        // body that falls, sinks or is pushed out moves by centimetres.
        .filter(|d| *d > 0.01)
        .collect();
    assert!(
        moved.is_empty(),
        "objects drifted without any action: {moved:?} of {}",
        before.len()
    );
}

fn poses(app: &mut App) -> Vec<Pose> {
    let mut q = app
        .world_mut()
        .query_filtered::<(&ObjectInfo, &WorldPose), Without<RobotLink>>();
    let mut v: Vec<(String, Pose)> = q
        .iter(app.world())
        .map(|(i, p)| (i.name.clone(), p.0))
        .collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v.into_iter().map(|(_, p)| p).collect()
}
