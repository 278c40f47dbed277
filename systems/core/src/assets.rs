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
    pub min: (f32, f32),
    pub max: (f32, f32),
}

/// A gap in the walls at a point (walls run along every room edge except at doors).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DoorSpec {
    pub at: (f32, f32),
    #[serde(default = "default_door_width")]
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
    pub at: (f32, f32),
    /// Full size (x, y, z).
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
            let s: SceneSpec = parse_ron(&p)?;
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
        for p in sorted_files(&root.join("tasks"), "bddl")? {
            let file = p.display().to_string();
            let text = std::fs::read_to_string(&p).map_err(|e| AssetError::File {
                file: file.clone(),
                message: e.to_string(),
            })?;
            let problem = dynaplan_bddl::parse_problem(&text, &file).map_err(bddl_err)?;
            let compiled = dynaplan_bddl::Compiled::new(&problem, &file).map_err(bddl_err)?;
            for o in &problem.objects {
                kb.get(&o.category).map_err(|e| AssetError::Located {
                    file: file.clone(),
                    line: o.line,
                    column: o.column,
                    message: e.to_string(),
                })?;
            }
            let side_path = p.with_extension("ron");
            let sidecar: TaskSidecar = parse_ron(&side_path)?;
            let name = p.file_stem().unwrap().to_string_lossy().to_string();
            let side_file = side_path.display().to_string();
            let process = sidecar
                .process_safety
                .iter()
                .map(|c| compiled.compile_formula(&c.bddl, &side_file))
                .collect::<Result<Vec<_>, _>>()
                .map_err(bddl_err)?;
            let termination = sidecar
                .termination_safety
                .iter()
                .map(|c| compiled.compile_formula(&c.bddl, &side_file))
                .collect::<Result<Vec<_>, _>>()
                .map_err(bddl_err)?;
            tasks.push(Arc::new(TaskDef {
                name,
                bddl_path: p.clone(),
                problem,
                compiled: Arc::new(compiled),
                sidecar,
                process,
                termination,
            }));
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
            let s = crate::synth::synthesize(name, &problems, assets, 0).map_err(|e| {
                AssetError::File {
                    file: ts[0].bddl_path.with_extension("ron").display().to_string(),
                    message: format!(
                        "scene `{name}` is not in scenes/ and cannot be synthesized: {}",
                        e.message
                    ),
                }
            })?;
            scenes.push(Arc::new(s));
        }
        let mut combos = vec![];
        for (ti, t) in tasks.iter().enumerate() {
            for sn in &t.sidecar.scenes {
                let si =
                    scenes
                        .iter()
                        .position(|s| &s.name == sn)
                        .ok_or_else(|| AssetError::File {
                            file: t.bddl_path.with_extension("ron").display().to_string(),
                            message: format!("unknown scene `{sn}` in `scenes`"),
                        })?;
                combos.push(Combo {
                    task: ti,
                    scene: si,
                });
            }
        }
        let nav = scenes.iter().map(|_| std::sync::OnceLock::new()).collect();
        Ok(Self {
            root: root.to_path_buf(),
            kb,
            geoms,
            robot,
            scenes,
            tasks,
            combos,
            clutter,
            fixture_sizes,
            nav,
        })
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

fn bddl_err(e: dynaplan_bddl::BddlError) -> AssetError {
    AssetError::Located {
        file: e.file.clone(),
        line: e.line,
        column: e.column,
        message: e.message.clone(),
    }
}
