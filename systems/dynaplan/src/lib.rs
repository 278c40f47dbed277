//! dynaplan as a library: the engine's plugin group ([`DynaplanPlugins`]), the prelude for
//! plugin authors ([`prelude`]), the plugin catalogue a binary fills ([`PluginCatalogue`]), and
//! the batch runner with its outputs (runs, evaluation, synthesis, SFT export, replay). The
//! `dynaplan` binary (the root package, `src/main.rs`) is a command line over this library.
//!
//! A plugin crate depends on this crate and imports one path:
//!
//! ```
//! use dynaplan::prelude::*;
//!
//! struct Nap;
//! impl Primitive for Nap {
//!     fn name(&self) -> &'static str { "NAP" }
//!     fn arity(&self) -> usize { 0 }
//!     fn signature(&self) -> &'static str { "NAP()" }
//!     fn description(&self) -> &'static str { "wait for a while" }
//!     fn execute(&self, _ex: &mut Exec<'_>, _args: &[Target]) -> Outcome {
//!         Outcome::success("napped").with_ticks(5)
//!     }
//! }
//!
//! #[derive(Default)]
//! struct NapPlugin;
//! impl Plugin for NapPlugin {
//!     fn build(&self, app: &mut App) {
//!         app.register_primitive(Nap);
//!     }
//! }
//!
//! let app = build_app_with(ExecMode::Symbolic, |app| {
//!     app.add_plugins(NapPlugin);
//! });
//! assert!(app.world().resource::<PrimitiveRegistry>().get("NAP").is_some());
//! ```

pub mod alloc;
pub mod app;
pub mod assembly;
pub mod behavior;
pub mod bench;
pub mod catalogue;
pub mod demo;
pub mod diagnose;
pub mod experiment;
pub mod gym;
pub mod isbench;
pub mod jobs;
pub mod kinds;
pub mod reach;
pub mod run_config;
pub mod runner;
pub mod sft;
pub mod sft_check;
pub mod splits;
pub mod validate;

pub use catalogue::{PluginCatalogue, PluginEntry};

/// Everything a plugin crate needs: the primitive API (with the skill helpers in [`ops`] and
/// the placement helpers in [`place`]), the perturbation API, bevy's `App`/`Plugin`, the plugin
/// catalogue types and the app builders to test a plugin with.
///
/// [`ops`]: dynaplan_skills::ops
/// [`place`]: dynaplan_core::place
pub mod prelude {
    pub use crate::catalogue::{PluginCatalogue, PluginEntry};
    pub use crate::runner::{AppSetup, PlannerKind, RunConfig, build_app, build_app_with, run};
    pub use crate::{DynaplanPlugins, default_assets, load_library};
    pub use bevy_app::{App, Plugin, PluginGroup};
    pub use dynaplan_core::prelude::*;
    pub use dynaplan_core::{place, rng::Rng};
    pub use dynaplan_perturb::prelude::*;
    pub use dynaplan_skills::ops;
}

use bevy_app::{PluginGroup, PluginGroupBuilder};
use dynaplan_core::assets::{AssetError, Library};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The engine as shipped: core schedule, physics, skills, agents, DynaPerturb, DynaGuard, and
/// the evaluator's diagnosis ([`diagnose`]).
/// Extension plugins are added after it (see [`runner::build_app_with`]).
pub struct DynaplanPlugins;

impl PluginGroup for DynaplanPlugins {
    fn build(self) -> PluginGroupBuilder {
        PluginGroupBuilder::start::<Self>()
            .add(dynaplan_core::CorePlugin)
            .add(dynaplan_skills::SkillsPlugin)
            .add(dynaplan_physics::PhysicsPlugin)
            .add(dynaplan_agents::AgentsPlugin)
            .add(dynaplan_perturb::PerturbPlugin)
            .add(dynaplan_guard::GuardPlugin)
            .add(diagnose::DiagnosePlugin)
    }
}

/// The bundled assets folder (`DYNAPLAN_ASSETS` overrides it).
pub fn default_assets() -> PathBuf {
    std::env::var_os("DYNAPLAN_ASSETS")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets")))
}

/// Load an assets folder: the humanoid URDF, knowledge base, scenes and tasks.
pub fn load_library(root: &Path) -> Result<Library, AssetError> {
    let urdf = root.join("robots/humanoid.urdf");
    let robot = dynaplan_skills::humanoid::load_model(&urdf).map_err(|e| AssetError::File {
        file: urdf.display().to_string(),
        message: e.to_string(),
    })?;
    Library::load(root, Arc::new(robot))
}

/// Load an assets folder, leaving out (and returning) the tasks that do not load.
pub fn load_library_lenient(
    root: &Path,
) -> Result<(Library, Vec<dynaplan_core::assets::TaskLoadError>), AssetError> {
    let urdf = root.join("robots/humanoid.urdf");
    let robot = dynaplan_skills::humanoid::load_model(&urdf).map_err(|e| AssetError::File {
        file: urdf.display().to_string(),
        message: e.to_string(),
    })?;
    Library::load_lenient(root, Arc::new(robot))
}
