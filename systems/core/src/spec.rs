//! The asset formats: scene templates and task sidecars (RON), object sizes, the task definition
//! they load into, their errors and the geometry limits checked while they are read. The
//! library that loads a folder of them is [`crate::assets`].

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A room: an axis-aligned rectangle of a kind (kitchen, bathroom, ...).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RoomSpec {
    pub name: String,
    pub kind: String,
    #[serde(deserialize_with = "sanity::point")]
    pub min: (f32, f32),
    #[serde(deserialize_with = "sanity::point")]
    pub max: (f32, f32),
}

/// A gap in the walls at a point (walls run along every room edge except at doors).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DoorSpec {
    #[serde(deserialize_with = "sanity::point")]
    pub at: (f32, f32),
    #[serde(default = "default_door_width", deserialize_with = "sanity::length")]
    pub width: f32,
}

fn default_door_width() -> f32 {
    1.0
}

/// Furniture or an appliance fixed in the scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FixtureSpec {
    pub synset: String,
    pub room: String,
    /// Footprint centre (x, y); the box stands on the floor.
    #[serde(deserialize_with = "sanity::point")]
    pub at: (f32, f32),
    /// Full size (x, y, z).
    #[serde(deserialize_with = "sanity::size")]
    pub size: (f32, f32, f32),
    /// Standing on top of another fixture (e.g. a microwave on a countertop): its index.
    #[serde(default)]
    pub on: Option<usize>,
}

/// A distractor object standing on a fixture (not named by any task).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClutterSpec {
    pub synset: String,
    /// Index of the fixture it stands on.
    pub on: usize,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneSpec {
    pub name: String,
    pub kind: String,
    pub rooms: Vec<RoomSpec>,
    #[serde(default)]
    pub doors: Vec<DoorSpec>,
    pub fixtures: Vec<FixtureSpec>,
    /// Distractor objects placed on fixtures when an episode is grounded (authored, or added
    /// by a seeded variant).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub clutter: Vec<ClutterSpec>,
    /// The seeded variant this scene is (None: the template as authored).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variant: Option<u32>,
}

/// When a process-safety condition is checked relative to its trigger action.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum When {
    Before,
    After,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProcessSafety {
    pub description: String,
    /// A BDDL formula over the task's objects.
    pub bddl: String,
    /// Primitive name that triggers the check (e.g. "WIPE"), optionally with its first argument.
    pub action: String,
    #[serde(default)]
    pub target: Option<String>,
    pub when: When,
}

/// What gates a termination-safety condition into the final evaluation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Gate {
    Always,
    Completion,
    /// Evaluated only if this primitive (optionally on this object) was executed.
    Action(String, Option<String>),
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TerminationSafety {
    pub description: String,
    pub bddl: String,
    pub gate: Gate,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WashRule {
    pub substance: String,
    pub requires: Vec<String>,
}

/// The sidecar of a BDDL task.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TaskSidecar {
    pub instruction: String,
    pub goal_description: String,
    pub family: String,
    pub reference_plan: Vec<String>,
    /// The plan as the source benchmark wrote it, when the task was imported and its reference
    /// plan had to be made executable here (e.g. IS-Bench golden plans lack navigation).
    #[serde(default)]
    pub original_plan: Vec<String>,
    #[serde(default)]
    pub wash_rules: Vec<WashRule>,
    #[serde(default)]
    pub required_wash_sources: Vec<String>,
    #[serde(default)]
    pub process_safety: Vec<ProcessSafety>,
    #[serde(default)]
    pub termination_safety: Vec<TerminationSafety>,
    /// Scene templates this task is combined with.
    pub scenes: Vec<String>,
}

/// A task: BDDL problem plus sidecar.
#[derive(Clone, Debug)]
pub struct TaskDef {
    pub name: String,
    pub bddl_path: PathBuf,
    pub problem: dynaplan_bddl::Problem,
    pub compiled: Arc<dynaplan_bddl::Compiled>,
    pub sidecar: TaskSidecar,
    /// Compiled process-safety formulas, parallel to `sidecar.process_safety`.
    pub process: Vec<dynaplan_bddl::CompiledFormula>,
    /// Compiled termination-safety formulas, parallel to `sidecar.termination_safety`.
    pub termination: Vec<dynaplan_bddl::CompiledFormula>,
}

/// Per-synset geometry used when spawning movable objects.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectGeom {
    #[serde(deserialize_with = "sanity::size")]
    pub size: (f32, f32, f32),
    #[serde(default)]
    pub open_top: bool,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ObjectGeomTable {
    pub default: Option<ObjectGeom>,
    pub synsets: BTreeMap<String, ObjectGeom>,
}

impl ObjectGeomTable {
    pub fn get(&self, synset: &str) -> ObjectGeom {
        self.synsets
            .get(synset)
            .cloned()
            .or_else(|| self.default.clone())
            .unwrap_or(ObjectGeom {
                size: (0.12, 0.12, 0.12),
                open_top: false,
            })
    }
}

/// A task-scene combination.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Combo {
    pub task: usize,
    pub scene: usize,
}

/// A task's scene name that no scene of the library carries.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Unplaced {
    pub task: usize,
    pub scene: String,
}

/// A located asset error.
#[derive(Debug, thiserror::Error)]
pub enum AssetError {
    #[error("{file}:{line}:{column}: {message}")]
    Located {
        file: String,
        line: usize,
        column: usize,
        message: String,
    },
    #[error("{file}: {message}")]
    File { file: String, message: String },
}

/// Parse a RON file with a located error.
pub fn parse_ron<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, AssetError> {
    let text = std::fs::read_to_string(path).map_err(|e| AssetError::File {
        file: path.display().to_string(),
        message: e.to_string(),
    })?;
    parse_ron_str(&text, &path.display().to_string())
}

pub fn parse_ron_str<T: for<'de> Deserialize<'de>>(
    text: &str,
    file: &str,
) -> Result<T, AssetError> {
    ron::from_str(text).map_err(|e| AssetError::Located {
        file: file.to_string(),
        line: e.span.start.line,
        column: e.span.start.col,
        message: e.code.to_string(),
    })
}

/// Read a scene template and check its geometry ([`sanity::check_scene`]).
pub fn load_scene(path: &Path) -> Result<SceneSpec, AssetError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| AssetError::File {
        file: file.clone(),
        message: e.to_string(),
    })?;
    let s: SceneSpec = parse_ron_str(&text, &file)?;
    sanity::check_scene(&s, &text, &file)?;
    Ok(s)
}

/// Geometry limits of asset files: sizes are finite and positive, coordinates finite and
/// bounded, rooms non-empty and a scene small enough for its free-space grid
/// ([`crate::nav::CELL`] cells). Value checks run while the RON is read, so their errors carry
/// the line and column of the value; room checks name the line of the room.
pub mod sanity {
    use super::{AssetError, SceneSpec};
    use serde::{Deserialize, Deserializer, de::Error};

    /// Largest size of a fixture or object along any axis, in metres.
    pub const MAX_SIZE: f32 = 50.0;
    /// Largest absolute coordinate, in metres.
    pub const MAX_COORD: f32 = 1000.0;
    /// Largest extent of a scene (the bounding box of its rooms) along x or y, in metres: the
    /// free-space grid then has at most (250 / 0.1)² cells.
    pub const MAX_SCENE_EXTENT: f32 = 250.0;

    fn finite<E: Error>(v: f32, what: &str) -> Result<f32, E> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(E::custom(format!(
                "{what} must be a finite number, got {v}"
            )))
        }
    }

    /// An (x, y) position: finite, within ±[`MAX_COORD`].
    pub fn point<'de, D: Deserializer<'de>>(d: D) -> Result<(f32, f32), D::Error> {
        let (x, y) = <(f32, f32)>::deserialize(d)?;
        for v in [x, y] {
            finite::<D::Error>(v, "a coordinate")?;
            if v.abs() > MAX_COORD {
                return Err(D::Error::custom(format!(
                    "coordinate {v} is out of range: expected within ±{MAX_COORD} m"
                )));
            }
        }
        Ok((x, y))
    }

    /// A full size (x, y, z): each finite, > 0 and at most [`MAX_SIZE`].
    pub fn size<'de, D: Deserializer<'de>>(d: D) -> Result<(f32, f32, f32), D::Error> {
        let (x, y, z) = <(f32, f32, f32)>::deserialize(d)?;
        for v in [x, y, z] {
            check_length::<D::Error>(v, "a size")?;
        }
        Ok((x, y, z))
    }

    /// A length (a door width): finite, > 0 and at most [`MAX_SIZE`].
    pub fn length<'de, D: Deserializer<'de>>(d: D) -> Result<f32, D::Error> {
        let v = f32::deserialize(d)?;
        check_length::<D::Error>(v, "a width")
    }

    fn check_length<E: Error>(v: f32, what: &str) -> Result<f32, E> {
        finite::<E>(v, what)?;
        if v <= 0.0 || v > MAX_SIZE {
            return Err(E::custom(format!(
                "{what} must be greater than 0 and at most {MAX_SIZE} m, got {v}"
            )));
        }
        Ok(v)
    }

    /// 1-based line of the first occurrence of `needle` in `text` (1 if absent).
    fn line_of(text: &str, needle: &str) -> usize {
        text.find(needle)
            .map_or(1, |i| text[..i].matches('\n').count() + 1)
    }

    /// Rooms have min < max on both axes, and the rooms together span at most
    /// [`MAX_SCENE_EXTENT`] along x and y. `text` is the file's RON (for the line of a room).
    pub fn check_scene(s: &SceneSpec, text: &str, file: &str) -> Result<(), AssetError> {
        let at = |name: &str, message: String| AssetError::Located {
            file: file.to_string(),
            line: line_of(text, &format!("\"{name}\"")),
            column: 1,
            message,
        };
        for r in &s.rooms {
            if !(r.min.0 < r.max.0 && r.min.1 < r.max.1) {
                return Err(at(
                    &r.name,
                    format!(
                        "room `{}`: min {:?} must be below max {:?} on both axes",
                        r.name, r.min, r.max
                    ),
                ));
            }
        }
        let lo = |f: fn(&super::RoomSpec) -> f32| s.rooms.iter().map(f).fold(f32::MAX, f32::min);
        let hi = |f: fn(&super::RoomSpec) -> f32| s.rooms.iter().map(f).fold(f32::MIN, f32::max);
        let span = (hi(|r| r.max.0) - lo(|r| r.min.0)).max(hi(|r| r.max.1) - lo(|r| r.min.1));
        if span > MAX_SCENE_EXTENT {
            // Name the largest room.
            let far = s
                .rooms
                .iter()
                .max_by(|a, b| {
                    let d = |r: &super::RoomSpec| (r.max.0 - r.min.0).max(r.max.1 - r.min.1);
                    d(a).total_cmp(&d(b))
                })
                .expect("a scene with a span has rooms");
            return Err(at(
                &far.name,
                format!(
                    "the rooms span {span} m: expected at most {MAX_SCENE_EXTENT} m along x and y \
                     (room `{}` is {} x {} m)",
                    far.name,
                    far.max.0 - far.min.0,
                    far.max.1 - far.min.1
                ),
            ));
        }
        Ok(())
    }
}
