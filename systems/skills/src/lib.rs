//! dynaplan skills: the humanoid (from URDF) and the 21 built-in primitives, plus the building
//! blocks ([`ops`]) that plugin primitives use.

pub mod extensions;
pub mod humanoid;
pub mod ops;
pub mod primitives;
pub mod testing;

use bevy_app::{App, Plugin};
use dynaplan_core::primitive::PrimitiveRegistry;

/// Registers the 21 built-in primitives.
#[derive(Default)]
pub struct SkillsPlugin;

impl Plugin for SkillsPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<PrimitiveRegistry>();
        primitives::register_builtins(&mut app.world_mut().resource_mut::<PrimitiveRegistry>());
    }
}
