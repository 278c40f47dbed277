//! The engine app: the default plugins (`DynaplanPlugins`) plus what a caller adds before it
//! is finished ([`AppSetup`], the plugins of a run).

use crate::DynaplanPlugins;
use bevy_app::{App, PluginGroup};
use dynaplan_core::prelude::*;
use std::sync::Arc;

/// The engine app with the default plugins, ready to be updated by hand.
pub fn build_app(mode: ExecMode) -> App {
    build_app_with(mode, |_| {})
}

/// Like [`build_app`], with `extra` adding plugins before the app is finished.
pub fn build_app_with(mode: ExecMode, extra: impl FnOnce(&mut App)) -> App {
    let mut app = App::new();
    // A symbolic run has no rigid bodies: the physics plugin is left out, not skipped.
    app.add_plugins(match mode {
        ExecMode::Physical => DynaplanPlugins.build(),
        ExecMode::Symbolic => DynaplanPlugins
            .build()
            .disable::<dynaplan_physics::PhysicsPlugin>(),
    });
    app.insert_resource(EngineConfig {
        mode,
        ..Default::default()
    });
    extra(&mut app);
    app.finish();
    app.cleanup();
    // The stages are a chain, so the multi-threaded executor has nothing to overlap, and in
    // the other schedules (First, PostUpdate, ...) it would only hand a few message and
    // bookkeeping systems to the task pool each tick; parallel work happens inside systems
    // (rayon), per episode.
    for (_, s) in app
        .world_mut()
        .resource_mut::<bevy_ecs::schedule::Schedules>()
        .iter_mut()
    {
        s.set_executor(bevy_ecs::schedule::SingleThreadedExecutor::new());
    }
    app
}

/// Extra app setup of a run (add plugins: primitives, perturbation types...), applied before the
/// app is finished.
#[derive(Clone, Default)]
pub struct AppSetup {
    pub(crate) add: Option<Arc<SetupFn>>,
    /// Catalogue names of the plugins (recorded in the run spec, so replay can add them).
    pub(crate) names: Vec<String>,
}

/// A function that adds plugins to the engine app.
pub type SetupFn = dyn Fn(&mut App) + Send + Sync;

impl AppSetup {
    /// A setup from code (its plugins have no catalogue names: a log it records replays only
    /// through a catalogue, with `jobs::replay_with`, if it is given names with
    /// [`AppSetup::named`]).
    pub fn new(f: impl Fn(&mut App) + Send + Sync + 'static) -> Self {
        Self {
            add: Some(Arc::new(f)),
            names: vec![],
        }
    }

    /// This setup, recorded under the catalogue names `names`.
    pub fn named(self, names: Vec<String>) -> Self {
        Self { names, ..self }
    }

    /// The catalogue names of the plugins.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Whether the setup adds nothing.
    pub fn is_empty(&self) -> bool {
        self.add.is_none()
    }

    /// Add the plugins to `app` (nothing for the default setup).
    pub fn apply(&self, app: &mut App) {
        if let Some(f) = &self.add {
            f(app);
        }
    }

    /// The engine app with these plugins added (see [`build_app`]).
    pub fn build_app(&self, mode: ExecMode) -> App {
        build_app_with(mode, |app| self.apply(app))
    }

    /// The primitive registry of the engine with these plugins: the built-in primitives, then
    /// the plugins' (what validate, import and bench search and replay with).
    pub fn registry(&self) -> PrimitiveRegistry {
        self.build_app(ExecMode::Symbolic)
            .world_mut()
            .remove_resource::<PrimitiveRegistry>()
            .expect("SkillsPlugin inserts the registry")
    }
}

impl std::fmt::Debug for AppSetup {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(if self.add.is_some() {
            "AppSetup(..)"
        } else {
            "AppSetup(none)"
        })
    }
}
