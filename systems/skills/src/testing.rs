//! For the engine crates' own tests (`tests/<crate>_app.rs`, each with its local
//! `create_test_app()`): the bundled library and a grounded episode spawned into an app,
//! without the `dynaplan` crate.

use bevy_app::App;
use bevy_ecs::entity::Entity;
use dynaplan_core::assets::Library;
use dynaplan_core::episode::{EpisodeSpawn, spawn_episode};
use dynaplan_core::rng::{Rng, stream};
use dynaplan_core::world::ground;
use std::path::Path;
use std::sync::Arc;

/// The bundled assets (the humanoid from its URDF).
pub fn library() -> Library {
    let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets"));
    let robot = crate::humanoid::load_model(&root.join("robots/humanoid.urdf"))
        .expect("the bundled humanoid loads");
    Library::load(root, Arc::new(robot)).expect("the bundled assets load")
}

/// Combination `combo` grounded (seed 0, episode 0) and spawned, with its reference plan's
/// length plus 10 as the step budget.
pub fn spawn(app: &mut App, lib: &Library, combo: usize) -> Entity {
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
