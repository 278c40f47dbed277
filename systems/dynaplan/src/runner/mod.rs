//! Batch runner: spawns episodes into one world (at most `batch` alive at once), ticks the
//! schedule until all end, and collects their trajectories in episode order.

use bevy_app::App;
use bevy_ecs::prelude::*;
use dynaplan_agents::context::ContextLog;
use dynaplan_core::assets::Library;
use dynaplan_core::episode::{EpisodeSpawn, spawn_episode};
use dynaplan_core::prelude::*;
use dynaplan_core::rng::{Rng, stream};
use dynaplan_core::variant::SceneVariation;
use dynaplan_core::world::{GroundError, ground, ground_in};
use std::sync::Arc;

mod batch;
mod external;
mod finish;
mod setup;
pub use crate::app::{AppSetup, SetupFn, build_app, build_app_with};
pub use crate::run_config::*;
use batch::Batch;
pub use external::*;
pub use finish::*;
pub(crate) use setup::*;

/// Episode `i` of a run: which combination and the grounded world (scene templates as
/// authored).
pub fn prepare_episode(
    lib: &Library,
    combos: &[usize],
    seed: u64,
    i: u64,
) -> Result<EpisodeSpawn, GroundError> {
    prepare_episode_with(lib, combos, seed, i, &SceneVariation::default())
}

/// Like [`prepare_episode`], in the episode's seeded scene variant
/// ([`dynaplan_core::variant`]). A variant the task cannot be grounded in falls back to the
/// template (the trajectory then has no `scene_variant`).
pub fn prepare_episode_with(
    lib: &Library,
    combos: &[usize],
    seed: u64,
    i: u64,
    variation: &SceneVariation,
) -> Result<EpisodeSpawn, GroundError> {
    let ci = combos[(i as usize) % combos.len()];
    let c = &lib.combos[ci];
    let grounded = if variation.is_none() {
        None
    } else {
        ground_variant(lib, ci, seed, i, variation).ok()
    };
    let (es, init) = match grounded {
        Some(g) => g,
        None => ground(lib, c.task, c.scene, &mut Rng::new(seed, i, stream::GROUND))?,
    };
    let max_steps = lib.tasks[c.task].sidecar.reference_plan.len() as u32 + 10;
    Ok(EpisodeSpawn {
        index: i,
        run_seed: seed,
        combo: ci,
        data: Arc::new(es),
        init,
        max_steps,
    })
}

/// Ground combination `ci` in the seeded scene variant of episode `i` (no fallback).
pub fn ground_variant(
    lib: &Library,
    ci: usize,
    seed: u64,
    i: u64,
    variation: &SceneVariation,
) -> Result<(EpisodeStatic, SimState), GroundError> {
    let c = &lib.combos[ci];
    let id = dynaplan_core::variant::variant_id(seed, i);
    let (scene, nav) = lib.scene_variant(c.scene, variation, id);
    let mut rng = Rng::new(seed, i, stream::GROUND);
    ground_in(lib, c.task, Arc::new(scene), nav, &mut rng)
}

/// One tick of the schedule, with parallel stages on `pool`.
pub fn tick(app: &mut App, pool: &rayon::ThreadPool) {
    let world = app.world_mut();
    pool.install(|| world.run_schedule(bevy_app::Main));
    world.clear_trackers();
}

/// Run a batch of episodes; `on_done` is called as each one ends.
pub fn run(
    lib: &Library,
    cfg: &RunConfig,
    mut on_done: impl FnMut(&EpisodeResult),
) -> Result<Vec<EpisodeResult>, RunError> {
    let combos: Vec<usize> = cfg
        .combos
        .clone()
        .unwrap_or_else(|| (0..lib.combos.len()).collect());
    if combos.is_empty() {
        return Err(RunError::NoCombos);
    }
    // A budget the schedule cannot honour is refused, also when the config is built in code.
    if let Some(p) = &cfg.perturb {
        p.check("perturbation config")?;
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(cfg.threads.max(1))
        .build()
        .expect("thread pool");
    let (mut app, hook) = run_app(lib, cfg)?;
    let mut batch = Batch::new(cfg);
    loop {
        batch.spawn(&mut app, lib, cfg, &combos, &pool, &mut on_done);
        if batch.live == 0 {
            break;
        }
        tick(&mut app, &pool);
        if let Some(h) = &hook {
            serve_external(app.world_mut(), h);
        }
        wait_for_agents(&mut app);
        for r in collect_done(app.world_mut()) {
            batch.finish(r, cfg, &mut on_done);
        }
    }
    if cfg.record.is_some() {
        dynaplan_record::finish(app.world_mut()).map_err(|e| RunError::Agent(e.to_string()))?;
    }
    report_agent_requests(app.world());
    check_agent_auth(app.world())?;
    Ok(batch.into_results())
}

#[cfg(test)]
mod tests {
    use super::*;
    use dynaplan_agents::OraclePlanner;

    #[test]
    fn symbolic_apps_leave_the_physics_plugin_out() {
        let lib = crate::load_library(&crate::default_assets()).expect("bundled assets");
        for (mode, physics) in [(ExecMode::Symbolic, false), (ExecMode::Physical, true)] {
            let mut app = build_app(mode);
            assert_eq!(
                app.is_plugin_added::<dynaplan_physics::PhysicsPlugin>(),
                physics,
                "{mode:?}"
            );
            let spawn = prepare_episode(&lib, &[0], 0, 0).expect("grounds");
            let e = spawn_episode(app.world_mut(), spawn);
            app.world_mut()
                .entity_mut(e)
                .insert(OraclePlanner::default());
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(1)
                .build()
                .unwrap();
            tick(&mut app, &pool);
            assert_eq!(
                app.world()
                    .get::<dynaplan_physics::EpisodePhysics>(e)
                    .is_some(),
                physics,
                "{mode:?}: a rapier world only with physics"
            );
        }
    }
}
