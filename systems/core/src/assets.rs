//! The loaded library: every scene template, task and knowledge-base file of an assets folder
//! (their formats are in [`crate::spec`], re-exported here), and the task-scene combinations.

use crate::kb::KnowledgeBase;
use crate::robot::RobotModel;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

pub use crate::spec::*;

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
impl Library {
    /// The free-space grid of scene template `scene_idx`, built once.
    pub fn template_nav(&self, scene_idx: usize) -> Arc<crate::nav::NavGrid> {
        self.nav_grid(scene_idx, || {
            crate::variant::scene_nav(&self.scenes[scene_idx], &self.robot)
        })
    }

    /// Variant `variant` of scene `scene_idx` and its grid (a jittered layout's grid is built,
    /// not cached).
    pub fn scene_variant(
        &self,
        scene_idx: usize,
        variation: &crate::variant::SceneVariation,
        variant: u32,
    ) -> (SceneSpec, Arc<crate::nav::NavGrid>) {
        crate::variant::vary(
            &self.scenes[scene_idx],
            &self.template_nav(scene_idx),
            variation,
            variant,
            &self.robot,
            &self.clutter,
        )
    }
}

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
