//! Episode-static world data: a task-scene combination plus a seed becomes the objects, rooms,
//! walls, free-space grid and initial state of one episode. The facts view BDDL evaluates is in
//! [`facts`], grounding (the entry points and their retries) in [`ground`], and the building of
//! one episode from one draw in [`instantiate`].

mod facts;
mod ground;
mod instantiate;

pub use facts::{SUPPORTED_PREDICATES, SimFacts, is_cloth};
pub use ground::{GROUND_DRAWS, ground, ground_in, ground_task, literal_text, verify_init};

use crate::assets::{SceneSpec, TaskDef};
use crate::geom::{Aabb, Vec3};
use crate::kb::Abilities;
use crate::nav::NavGrid;
use crate::robot::RobotModel;
use crate::state::ObjId;
use std::collections::BTreeMap;
use std::sync::Arc;

/// What an object is in the scene.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObjKind {
    /// Furniture or appliance: static collider.
    Fixture,
    /// Graspable: dynamic body.
    Movable,
    /// A room's floor.
    Floor,
}

/// Immutable description of one object of an episode.
#[derive(Clone, Debug)]
pub struct ObjStatic {
    pub name: String,
    pub synset: String,
    pub abilities: Arc<Abilities>,
    pub half: Vec3,
    pub kind: ObjKind,
    /// Wall thickness of the cavity if the object is a container.
    pub interior: Option<f32>,
    /// Cavity open at the top (bowls, pots, bins).
    pub open_top: bool,
    /// Room index (fixtures and floors).
    pub room: Option<usize>,
    /// Named in the task's BDDL.
    pub task_object: bool,
}

/// What a BDDL object instance denotes in the episode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Binding {
    Obj(ObjId),
    Substance(u8),
    Agent,
}

/// Everything about an episode that does not change while it runs.
#[derive(Clone, Debug)]
pub struct EpisodeStatic {
    pub task: Arc<TaskDef>,
    pub scene: Arc<SceneSpec>,
    pub objs: Vec<ObjStatic>,
    /// Substance synsets (bit i of the substance masks).
    pub substances: Vec<String>,
    /// BDDL instance name of each substance.
    pub substance_names: Vec<String>,
    /// Binding of each BDDL object (index = position in the problem's `:objects`).
    pub bindings: Vec<Binding>,
    pub walls: Vec<Aabb>,
    pub nav: Arc<NavGrid>,
    pub robot: Arc<RobotModel>,
    /// Objects the planner may name (task objects first, then other fixtures).
    pub by_name: BTreeMap<String, ObjId>,
    /// What cooking, melting and cutting bring into being (see [`crate::transition`]).
    pub transitions: crate::transition::Transitions,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("grounding {task} in {scene}: {message}")]
pub struct GroundError {
    pub task: String,
    pub scene: String,
    pub message: String,
}

pub const WALL_THICKNESS: f32 = 0.1;
pub const WALL_HEIGHT: f32 = 2.5;
/// Container wall thickness.
pub const CONTAINER_WALL: f32 = 0.04;

/// Walls along every room edge, with gaps at doors.
pub fn scene_walls(scene: &SceneSpec) -> Vec<Aabb> {
    let mut out = vec![];
    let t = WALL_THICKNESS / 2.0;
    for r in &scene.rooms {
        let (x0, y0) = r.min;
        let (x1, y1) = r.max;
        // (fixed coordinate, from, to, horizontal?)
        for (c, a, b, horiz) in [
            (y0, x0, x1, true),
            (y1, x0, x1, true),
            (x0, y0, y1, false),
            (x1, y0, y1, false),
        ] {
            let mut cuts: Vec<(f32, f32)> = scene
                .doors
                .iter()
                .filter_map(|d| {
                    let (along, across) = if horiz {
                        (d.at.0, d.at.1)
                    } else {
                        (d.at.1, d.at.0)
                    };
                    ((across - c).abs() < 0.2 && along >= a && along <= b)
                        .then(|| (along - d.width / 2.0, along + d.width / 2.0))
                })
                .collect();
            cuts.sort_by(|p, q| p.0.total_cmp(&q.0));
            let mut start = a;
            let mut segs = vec![];
            for (ca, cb) in cuts {
                if ca > start {
                    segs.push((start, ca));
                }
                start = start.max(cb);
            }
            if b > start {
                segs.push((start, b));
            }
            for (sa, sb) in segs {
                let aabb = if horiz {
                    Aabb {
                        min: Vec3::new(sa, c - t, 0.0),
                        max: Vec3::new(sb, c + t, WALL_HEIGHT),
                    }
                } else {
                    Aabb {
                        min: Vec3::new(c - t, sa, 0.0),
                        max: Vec3::new(c + t, sb, WALL_HEIGHT),
                    }
                };
                out.push(aabb);
            }
        }
    }
    out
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
