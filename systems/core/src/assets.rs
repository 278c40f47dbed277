//! Asset formats: scene templates (RON), task sidecars (RON) next to their BDDL problems,
//! object sizes, and the loaded library.

use crate::kb::KnowledgeBase;
use crate::robot::RobotModel;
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

/// Everything loaded from an assets folder. Immutable and shared by all episodes.
#[derive(Clone, Debug)]
pub struct Library {
    pub root: PathBuf,
    pub kb: KnowledgeBase,
    pub geoms: ObjectGeomTable,
    pub robot: Arc<RobotModel>,
    pub scenes: Vec<Arc<SceneSpec>>,
    pub tasks: Vec<Arc<TaskDef>>,
    pub combos: Vec<Combo>,
    /// Task-scene pairs whose scene is not in the library (e.g. imported IS-Bench tasks that
    /// name OmniGibson scenes): listed so that `validate` reports them; nothing can ground
    /// them until a scene of that name exists.
    pub unplaced: Vec<Unplaced>,
    /// Distractor pools for scene variants (`kb/clutter.ron`; empty when absent).
    pub clutter: crate::variant::ClutterPools,
    /// Fixture sizes for synthesized scenes (`kb/fixture_sizes.ron`; a single default size
    /// when absent).
    pub fixture_sizes: crate::synth::FixtureSizes,
    /// Free-space grid per scene, built on first use (fixtures and walls do not move).
    nav: Vec<std::sync::OnceLock<Arc<crate::nav::NavGrid>>>,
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

fn sorted_files(dir: &Path, ext: &str) -> Result<Vec<PathBuf>, AssetError> {
    let rd = std::fs::read_dir(dir).map_err(|e| AssetError::File {
        file: dir.display().to_string(),
        message: e.to_string(),
    })?;
    let mut v: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == ext))
        .collect();
    v.sort();
    Ok(v)
}

impl Library {
    /// Load `kb/synsets.json`, `kb/objects.ron`, `robots/humanoid.ron` is built by the caller
    /// from the URDF (see `dynaplan_skills::humanoid`), `scenes/*.ron`, `tasks/*.bddl` + `.ron`.
    pub fn load(root: &Path, robot: Arc<RobotModel>) -> Result<Self, AssetError> {
        Self::load_with(root, robot, false).map(|(lib, _)| lib)
    }

    /// Like [`Library::load`], but a task that does not load (its BDDL, sidecar or safety
    /// formulas) is left out and returned instead of failing the whole folder.
    pub fn load_lenient(
        root: &Path,
        robot: Arc<RobotModel>,
    ) -> Result<(Self, Vec<TaskLoadError>), AssetError> {
        Self::load_with(root, robot, true)
    }

    fn load_with(
        root: &Path,
        robot: Arc<RobotModel>,
        lenient: bool,
    ) -> Result<(Self, Vec<TaskLoadError>), AssetError> {
        let kb =
            KnowledgeBase::load(&root.join("kb/synsets.json")).map_err(|e| AssetError::File {
                file: root.join("kb/synsets.json").display().to_string(),
                message: e.to_string(),
            })?;
        let geoms: ObjectGeomTable = parse_ron(&root.join("kb/objects.ron"))?;
        let clutter_path = root.join("kb/clutter.ron");
        let clutter: crate::variant::ClutterPools = if clutter_path.exists() {
            parse_ron(&clutter_path)?
        } else {
            Default::default()
        };
        {
            let file = clutter_path.display().to_string();
            let pools = clutter.rooms.values().chain([&clutter.default]);
            for s in pools.flatten().chain(&clutter.surfaces) {
                let ab = kb.get(s).map_err(|e| AssetError::File {
                    file: file.clone(),
                    message: e.to_string(),
                })?;
                if ab.substance {
                    return Err(AssetError::File {
                        file: file.clone(),
                        message: format!("{s} is a substance, not an object"),
                    });
                }
            }
        }
        let sizes_path = root.join("kb/fixture_sizes.ron");
        let fixture_sizes: crate::synth::FixtureSizes = if sizes_path.exists() {
            parse_ron(&sizes_path)?
        } else {
            Default::default()
        };
        let mut scenes = vec![];
        for p in sorted_files(&root.join("scenes"), "ron")? {
            let s = load_scene(&p)?;
            for c in &s.clutter {
                kb.get(&c.synset).map_err(|e| AssetError::File {
                    file: p.display().to_string(),
                    message: e.to_string(),
                })?;
                if c.on >= s.fixtures.len() {
                    return Err(AssetError::File {
                        file: p.display().to_string(),
                        message: format!(
                            "clutter {} stands on fixture {}, but the scene has {} fixtures",
                            c.synset,
                            c.on,
                            s.fixtures.len()
                        ),
                    });
                }
            }
            for f in &s.fixtures {
                kb.get(&f.synset).map_err(|e| AssetError::File {
                    file: p.display().to_string(),
                    message: e.to_string(),
                })?;
                if !s.rooms.iter().any(|r| r.name == f.room) {
                    return Err(AssetError::File {
                        file: p.display().to_string(),
                        message: format!("fixture {} names unknown room `{}`", f.synset, f.room),
                    });
                }
            }
            scenes.push(Arc::new(s));
        }
        let mut tasks = vec![];
        let mut skipped = vec![];
        for p in sorted_files(&root.join("tasks"), "bddl")? {
            match load_task(&p, &kb) {
                Ok(t) => tasks.push(Arc::new(t)),
                Err(e) if lenient => skipped.push(e),
                Err(e) => return Err(e.error),
            }
        }
        // A scene name no template carries (e.g. IS-Bench's `Rs_int`) is synthesized from the
        // `:init` of every task naming it (see `synth`), once, with seed 0.
        let mut wanted: BTreeMap<&str, Vec<&TaskDef>> = BTreeMap::new();
        for t in &tasks {
            for sn in &t.sidecar.scenes {
                if !scenes.iter().any(|s| &s.name == sn) {
                    wanted.entry(sn.as_str()).or_default().push(t);
                }
            }
        }
        for (name, ts) in wanted {
            let problems: Vec<&dynaplan_bddl::Compiled> =
                ts.iter().map(|t| t.compiled.as_ref()).collect();
            let assets = crate::synth::SynthAssets {
                kb: &kb,
                fixtures: &fixture_sizes,
                objects: &geoms,
                robot: &robot,
            };
            let s = match crate::synth::synthesize(name, &problems, assets, 0) {
                Ok(s) => s,
                // Lenient loads keep going: the pairs stay unplaced and `validate` lists them.
                Err(_) if lenient => continue,
                Err(e) => {
                    return Err(AssetError::File {
                        file: ts[0].bddl_path.with_extension("ron").display().to_string(),
                        message: format!(
                            "scene `{name}` is not in scenes/ and cannot be synthesized: {}",
                            e.message
                        ),
                    });
                }
            };
            scenes.push(Arc::new(s));
        }
        let (combos, unplaced) = combos_of(&tasks, &scenes, 0);
        let nav = scenes.iter().map(|_| std::sync::OnceLock::new()).collect();
        let lib = Self {
            root: root.to_path_buf(),
            kb,
            geoms,
            robot,
            scenes,
            tasks,
            combos,
            unplaced,
            clutter,
            fixture_sizes,
            nav,
        };
        Ok((lib, skipped))
    }

    /// What scene synthesis reads from this library.
    pub fn synth_assets(&self) -> crate::synth::SynthAssets<'_> {
        crate::synth::SynthAssets {
            kb: &self.kb,
            fixtures: &self.fixture_sizes,
            objects: &self.geoms,
            robot: &self.robot,
        }
    }

    /// The scene's free-space grid, built once.
    pub fn nav_grid(
        &self,
        scene: usize,
        build: impl FnOnce() -> crate::nav::NavGrid,
    ) -> Arc<crate::nav::NavGrid> {
        self.nav[scene].get_or_init(|| Arc::new(build())).clone()
    }
}

impl Library {
    /// Add the tasks of another folder (`NAME.bddl` + `NAME.ron` sidecars, as in an assets
    /// folder's `tasks/`) with their combinations over the loaded scenes, e.g. test or bench
    /// fixtures run in the bundled scenes. Returns the indices of the new combinations.
    pub fn add_tasks(&mut self, dir: &Path) -> Result<std::ops::Range<usize>, AssetError> {
        let first = self.tasks.len();
        let mut new = vec![];
        for p in sorted_files(dir, "bddl")? {
            new.push(Arc::new(load_task(&p, &self.kb).map_err(|e| e.error)?));
        }
        let (combos, unplaced) = combos_of(&new, &self.scenes, first);
        self.tasks.extend(new);
        let start = self.combos.len();
        self.combos.extend(combos);
        self.unplaced.extend(unplaced);
        Ok(start..self.combos.len())
    }
}

/// How far a task got before it failed to load.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LoadStage {
    /// Its BDDL problem did not read, parse or compile (or names a synset the KB lacks).
    Bddl,
    /// Its sidecar did not read or parse.
    Sidecar,
    /// A process or termination safety formula of the sidecar did not compile.
    Safety,
}

/// A task left out by [`Library::load_lenient`].
#[derive(Debug)]
pub struct TaskLoadError {
    pub task: String,
    pub stage: LoadStage,
    pub error: AssetError,
}

fn load_task(p: &Path, kb: &KnowledgeBase) -> Result<TaskDef, TaskLoadError> {
    let name = p.file_stem().unwrap().to_string_lossy().to_string();
    let fail = |stage: LoadStage| {
        let task = name.clone();
        move |error: AssetError| TaskLoadError { task, stage, error }
    };
    let file = p.display().to_string();
    let text = std::fs::read_to_string(p)
        .map_err(|e| AssetError::File {
            file: file.clone(),
            message: e.to_string(),
        })
        .map_err(fail(LoadStage::Bddl))?;
    let problem = dynaplan_bddl::parse_problem(&text, &file)
        .map_err(bddl_err)
        .map_err(fail(LoadStage::Bddl))?;
    let compiled = dynaplan_bddl::Compiled::new(&problem, &file)
        .map_err(bddl_err)
        .map_err(fail(LoadStage::Bddl))?;
    for o in &problem.objects {
        kb.get(&o.category)
            .map_err(|e| AssetError::Located {
                file: file.clone(),
                line: o.line,
                column: o.column,
                message: e.to_string(),
            })
            .map_err(fail(LoadStage::Bddl))?;
    }
    let side_path = p.with_extension("ron");
    let sidecar: TaskSidecar = parse_ron(&side_path).map_err(fail(LoadStage::Sidecar))?;
    let side_file = side_path.display().to_string();
    let compile = |conds: &mut dyn Iterator<Item = &String>| {
        conds
            .map(|b| compiled.compile_formula(b, &side_file))
            .collect::<Result<Vec<_>, _>>()
            .map_err(bddl_err)
            .map_err(fail(LoadStage::Safety))
    };
    let process = compile(&mut sidecar.process_safety.iter().map(|c| &c.bddl))?;
    let termination = compile(&mut sidecar.termination_safety.iter().map(|c| &c.bddl))?;
    Ok(TaskDef {
        name,
        bddl_path: p.to_path_buf(),
        problem,
        compiled: Arc::new(compiled),
        sidecar,
        process,
        termination,
    })
}

/// The task-scene combinations of `tasks` (task indices start at `first`), and the pairs whose
/// scene is not in `scenes` (unplaced).
fn combos_of(
    tasks: &[Arc<TaskDef>],
    scenes: &[Arc<SceneSpec>],
    first: usize,
) -> (Vec<Combo>, Vec<Unplaced>) {
    let mut combos = vec![];
    let mut unplaced = vec![];
    for (ti, t) in tasks.iter().enumerate() {
        for sn in &t.sidecar.scenes {
            match scenes.iter().position(|s| &s.name == sn) {
                Some(si) => combos.push(Combo {
                    task: first + ti,
                    scene: si,
                }),
                None => unplaced.push(Unplaced {
                    task: first + ti,
                    scene: sn.clone(),
                }),
            }
        }
    }
    (combos, unplaced)
}

fn bddl_err(e: dynaplan_bddl::BddlError) -> AssetError {
    AssetError::Located {
        file: e.file.clone(),
        line: e.line,
        column: e.column,
        message: e.message.clone(),
    }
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
