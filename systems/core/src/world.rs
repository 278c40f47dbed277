//! Episode-static world data: a task-scene combination plus a seed becomes the objects, rooms,
//! walls, free-space grid and initial state of one episode. The facts view BDDL evaluates is in
//! [`facts`], grounding (the entry points and their retries) in [`ground`], the building of one
//! episode from one draw in [`instantiate`], and the placing of its movables in [`placement`].

mod facts;
mod ground;
mod instantiate;
mod intermediates;
mod placement;

pub use facts::{SUPPORTED_PREDICATES, SimFacts, is_cloth};
pub use ground::{GROUND_DRAWS, ground, ground_in, ground_task, literal_text, verify_init};

use crate::spec::{SceneSpec, TaskDef};

pub use crate::model::{Binding, CONTAINER_WALL, EpisodeStatic, ObjKind, ObjStatic};
pub use crate::walls::{WALL_HEIGHT, WALL_THICKNESS, scene_walls};

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("grounding {task} in {scene}: {message}")]
pub struct GroundError {
    pub task: String,
    pub scene: String,
    pub message: String,
}

pub(crate) fn err(task: &TaskDef, scene: &SceneSpec, message: String) -> GroundError {
    GroundError {
        task: task.name.clone(),
        scene: scene.name.clone(),
        message,
    }
}

/// Split `name.n.01_3` into (`name.n.01`, 3).
pub fn split_instance(name: &str) -> (&str, Option<u32>) {
    match name.rsplit_once('_') {
        Some((base, k)) if k.chars().all(|c| c.is_ascii_digit()) && !k.is_empty() => {
            (base, k.parse().ok())
        }
        _ => (name, None),
    }
}
