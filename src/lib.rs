//! dynaplan: the default plugin group, the batch runner and its outputs. The `dynaplan` binary
//! (src/main.rs) is a thin command line over this library.

pub mod alloc;
pub mod behavior;
pub mod bench;
pub mod demo;
pub mod experiment;
pub mod isbench;
pub mod jobs;
pub mod reach;
pub mod runner;
pub mod sft;
pub mod splits;
pub mod validate;

use bevy_app::{PluginGroup, PluginGroupBuilder};
use dynaplan_core::assets::{AssetError, Library};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The engine as shipped: core schedule, physics, skills, agents, DynaPerturb, DynaGuard.
pub struct DefaultPlugins;

impl PluginGroup for DefaultPlugins {
    fn build(self) -> PluginGroupBuilder {
        PluginGroupBuilder::start::<Self>()
            .add(dynaplan_core::CorePlugin)
            .add(dynaplan_skills::SkillsPlugin)
            .add(dynaplan_physics::PhysicsPlugin)
            .add(dynaplan_agents::AgentsPlugin)
            .add(dynaplan_perturb::PerturbPlugin)
            .add(dynaplan_guard::GuardPlugin)
    }
}

/// The bundled assets folder (`DYNAPLAN_ASSETS` overrides it).
pub fn default_assets() -> PathBuf {
    std::env::var_os("DYNAPLAN_ASSETS")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/assets")))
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
