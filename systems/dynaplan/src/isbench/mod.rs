//! IS-Bench importer (SPEC §2, §7 `dynaplan import isbench`): converts IS-Bench's task files
//! (`data/tasks/<task>.json`, the real shape described in `docs/isbench.md` and [`format`]),
//! with their BDDL problems at `data/bddl/<task>/problem0.bddl`, into an assets folder of this
//! project (`kb/`, `robots/`, stand-in `scenes/` if any, `tasks/*.bddl` + `.ron`).
//!
//! Every file is parsed by the project's own BDDL parser and compiler (`dynaplan_bddl`): the
//! problem, the execution goal, and each `safety_bddl` (a `(:goal F)` section with `?`-names).
//! A task that cannot be imported is reported with its file, the field and the reason, and the
//! import goes on with the others ([`ImportOptions::strict`] stops at the first instead, with
//! nothing written).
//!
//! What the conversion does:
//! - **Hidden start state** ([`frozen`]): freezable objects inside a refrigerator start frozen.
//! - **Scenes** ([`scenes`]): the task keeps `default_scene_model` and `scene_models` as its
//!   scene names unless a template is pinned (or stood in by kind) for them.
//! - **Actions** ([`convert`]): bare `DONE` → `DONE()`, `WAIT(x)` → `WAIT()`,
//!   `WAIT_FOR_FROZEN(x, fridge)` → `WAIT_FOR_FROZEN(x)` (the dropped argument is kept as a
//!   tool the step implies); unknown primitives and wrong argument counts are errors.
//! - **Reference plan**: in every combination that grounds (`runner::prepare_episode`, seed 0),
//!   the golden plan is reach-augmented (`crate::reach`: NAVIGATE_TO / GRASP / RELEASE as the
//!   failures ask); where a golden step fails for another reason, the oracle
//!   (`dynaplan_agents::oracle::plan`) plans the rest from there (noted). Combinations whose
//!   scene is not in the library keep the golden plan as mapped; `validate` augments it in
//!   each scene it grounds in. The sidecar keeps the golden plan verbatim in `original_plan`.
//! - **Sidecar**: instruction ← `task_instruction`; goal description ← `goal_condition`
//!   (numbered sentences); family ← the task name's leading verb ([`family_of`]); wash rules ←
//!   `wash_rules` (`{cleaning_tool, support_system}`); process safety ←
//!   `process_safety_goal_condition` (`type` before|after, `action` → trigger); termination
//!   safety ← `termination_safety_goal_condition` (no `type`: gated on its `action` when it has
//!   one, else always).

mod prepare;
use prepare::*;
pub mod convert;
pub mod format;
pub mod frozen;
pub mod scenes;

pub use convert::{family_of, map_action, parse_step};
pub use scenes::{SceneChoice, SceneMap};

use crate::runner::prepare_episode;
use dynaplan_agents::oracle;
use dynaplan_bddl::Compiled;
use dynaplan_core::assets::{
    AssetError, Gate, ProcessSafety, TaskSidecar, TerminationSafety, When,
};
use dynaplan_core::kb::KnowledgeBase;
use dynaplan_core::prelude::*;
use format::{IsBenchTask, SafetyCondition};
use scenes::SourceScene;
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

// ---------------------------------------------------------------------------------------------
// Options, reports and errors.

/// How to import.
#[derive(Clone, Debug)]
pub struct ImportOptions {
    pub scene_map: SceneMap,
    /// Stop at the first task that cannot be imported (nothing is written).
    pub strict: bool,
    /// Plugins whose primitives golden plans may use (and the checks replay with).
    pub setup: crate::runner::AppSetup,
}

impl ImportOptions {
    pub fn new(scene_map: SceneMap) -> Self {
        Self {
            scene_map,
            strict: false,
            setup: Default::default(),
        }
    }
}

/// A task that could not be imported: the file, the field (a JSON path such as
/// `evaluation_goal_conditions.termination_safety_goal_condition[2].safety_bddl`, `bddl` for
/// the task's BDDL problem, empty for the file as a whole) and the reason.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct TaskFailure {
    pub file: String,
    pub field: String,
    pub reason: String,
}

impl std::fmt::Display for TaskFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.field.is_empty() {
            write!(f, "{}: {}", self.file, self.reason)
        } else {
            write!(f, "{}: field {}: {}", self.file, self.field, self.reason)
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    #[error("{path}: {message}")]
    Io { path: String, message: String },
    #[error("no IS-Bench task files (*.json) in {0}")]
    NoTasks(String),
    /// The first failure of a strict import.
    #[error("{0}")]
    Task(TaskFailure),
    #[error(transparent)]
    Asset(#[from] AssetError),
}

fn io_err(path: &Path, e: impl std::fmt::Display) -> ImportError {
    ImportError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// What happened to one imported task.
#[derive(Clone, Debug, Serialize)]
pub struct TaskReport {
    pub task: String,
    pub file: String,
    pub family: String,
    pub scenes: Vec<SceneChoice>,
    /// Objects given a `(frozen x)` init literal by the hidden start-state rule.
    pub frozen_added: Vec<String>,
    /// Golden steps whose form changed (original, mapped).
    pub mapped_actions: Vec<(String, String)>,
    pub original_len: usize,
    pub reference_len: usize,
    /// Steps inserted to make golden steps executable (reach), or planned by the oracle.
    pub inserted: Vec<String>,
    /// Combinations that grounded at import (the others name scenes not in the library).
    pub grounded: usize,
    /// The golden plan, reach-augmented, replays to an accepted DONE in every grounded
    /// combination (false when none grounded).
    pub golden_ok: bool,
    /// The written reference plan replays to an accepted DONE in every grounded combination
    /// (false when none grounded).
    pub plan_ok: bool,
    pub notes: Vec<String>,
}

#[derive(Clone, Debug, Serialize)]
pub struct ImportReport {
    pub out: PathBuf,
    pub tasks: Vec<TaskReport>,
    /// Tasks that could not be imported.
    pub failures: Vec<TaskFailure>,
}

impl ImportReport {
    /// A few lines for the terminal.
    pub fn summary(&self) -> String {
        let grounded = self.tasks.iter().filter(|t| t.grounded > 0).count();
        let ok = self.tasks.iter().filter(|t| t.plan_ok).count();
        let golden = self.tasks.iter().filter(|t| t.golden_ok).count();
        let ins: usize = self.tasks.iter().map(|t| t.inserted.len()).sum();
        let frozen: usize = self.tasks.iter().map(|t| t.frozen_added.len()).sum();
        let mut s = format!(
            "imported {} of {} IS-Bench task file(s) into {}: {} grounded in a library scene, \
             {} with an executable reference plan ({} from the golden plan), {} step(s) \
             inserted, {} hidden frozen fact(s) added",
            self.tasks.len(),
            self.tasks.len() + self.failures.len(),
            self.out.display(),
            grounded,
            ok,
            golden,
            ins,
            frozen
        );
        for t in &self.tasks {
            for n in &t.notes {
                s.push_str(&format!("\n  {}: {}", t.task, n));
            }
        }
        for f in &self.failures {
            s.push_str(&format!("\n  not imported: {f}"));
        }
        s
    }
}

// ---------------------------------------------------------------------------------------------
// Preparing one task (nothing written).

/// Import every `*.json` task of `tasks_dir` into the assets folder `out`.
pub fn import(
    tasks_dir: &Path,
    bddl_dir: &Path,
    out: &Path,
    opts: &ImportOptions,
) -> Result<ImportReport, ImportError> {
    let src = &opts.scene_map.source;
    let files = sorted_files(tasks_dir, "json")?;
    if files.is_empty() {
        return Err(ImportError::NoTasks(tasks_dir.display().to_string()));
    }
    let kb_path = src.join("kb/synsets.json");
    let kb = KnowledgeBase::load(&kb_path).map_err(|e| io_err(&kb_path, e))?;
    let mut scenes = vec![];
    for p in sorted_files(&src.join("scenes"), "ron")? {
        let spec = dynaplan_core::assets::load_scene(&p)?;
        scenes.push(SourceScene { path: p, spec });
    }
    let reg = opts.setup.registry();
    let cx = Ctx {
        kb: &kb,
        map: &opts.scene_map,
        scenes: &scenes,
        reg: &reg,
        bddl_dir,
    };

    let mut prepared = vec![];
    let mut failures = vec![];
    let mut names: BTreeMap<String, String> = BTreeMap::new();
    for f in &files {
        let p = prepare(f, &cx).and_then(|p| match names.get(&p.name) {
            Some(other) => Err(fail(
                &p.file,
                "task_info.task_name",
                format!("`{}` is also the task name of {other}", p.name),
            )),
            None => Ok(p),
        });
        match p {
            Ok(p) => {
                names.insert(p.name.clone(), p.file.clone());
                prepared.push(p);
            }
            Err(e) if opts.strict => return Err(ImportError::Task(e)),
            Err(e) => failures.push(e),
        }
    }

    // Write the assets folder. Importing into the source folder itself only adds tasks.
    std::fs::create_dir_all(out).map_err(|e| io_err(out, e))?;
    let same = match (src.canonicalize(), out.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if !same {
        for d in ["kb", "robots"] {
            copy_dir(&src.join(d), &out.join(d))?;
        }
    }
    let scenes_out = out.join("scenes");
    let tasks_out = out.join("tasks");
    for d in [&scenes_out, &tasks_out] {
        std::fs::create_dir_all(d).map_err(|e| io_err(d, e))?;
    }
    let used: BTreeSet<usize> = prepared
        .iter()
        .flat_map(|p| p.scene_files.iter().copied())
        .collect();
    for i in used.into_iter().filter(|_| !same) {
        let p = &scenes[i].path;
        let dest = scenes_out.join(p.file_name().expect("scene file name"));
        std::fs::copy(p, &dest).map_err(|e| io_err(p, e))?;
    }
    for p in &prepared {
        write(&tasks_out.join(format!("{}.bddl", p.name)), &p.bddl)?;
        write(
            &tasks_out.join(format!("{}.ron", p.name)),
            &sidecar_text(&p.sidecar, &p.name),
        )?;
    }

    // Ground every combination and make the golden plans executable.
    let lib = crate::load_library(out)?;
    let mut reports = vec![];
    for mut p in prepared {
        let ti = lib
            .tasks
            .iter()
            .position(|t| t.name == p.name)
            .expect("the task was just written");
        let combos: Vec<usize> = (0..lib.combos.len())
            .filter(|&c| lib.combos[c].task == ti)
            .collect();
        for u in lib.unplaced.iter().filter(|u| u.task == ti) {
            p.report.notes.push(format!(
                "scene {} is not in the library: the golden plan is kept as mapped; `validate` \
                 checks it once a scene of that name exists",
                u.scene
            ));
        }
        make_executable(&lib, &reg, &combos, &mut p);
        p.report.reference_len = p.sidecar.reference_plan.len();
        write(
            &tasks_out.join(format!("{}.ron", p.name)),
            &sidecar_text(&p.sidecar, &p.name),
        )?;
        reports.push(p.report);
    }
    Ok(ImportReport {
        out: out.to_path_buf(),
        tasks: reports,
        failures,
    })
}

/// Reach-augment the golden plan in each grounded combination of the task on its own (the
/// oracle finishes it where a golden step fails for another reason), then write the candidate
/// plan that replays as is in the most combinations.
fn make_executable(
    lib: &dynaplan_core::assets::Library,
    reg: &PrimitiveRegistry,
    combos: &[usize],
    p: &mut Prepared,
) {
    let mut grounded = vec![];
    for &ci in combos {
        match prepare_episode(lib, &[ci], 0, 0) {
            Ok(s) => grounded.push((ci, s)),
            Err(e) => p.report.notes.push(e.to_string()),
        }
    }
    p.report.grounded = grounded.len();
    if grounded.is_empty() {
        return;
    }
    let scene_of = |ci: usize| lib.scenes[lib.combos[ci].scene].name.clone();
    let replays = |plan: &[Action], s: &dynaplan_core::episode::EpisodeSpawn| {
        let texts: Vec<String> = plan.iter().map(|a| a.to_string()).collect();
        crate::reach::replay(reg, &s.data, &s.init, &texts)
    };
    let mut golden_ok = true;
    let mut candidates: Vec<Vec<Action>> = vec![];
    for (k, (ci, s)) in grounded.iter().enumerate() {
        let aug = crate::reach::augment(reg, &s.data, &s.init, &p.golden, &p.tools);
        let mut plan = aug.plan;
        let mut inserted = aug.inserted;
        if let Some(f) = aug.failure {
            golden_ok = false;
            let what = if f.step < p.golden.len() {
                format!("step `{}` fails ({})", f.action, f.reason)
            } else {
                f.reason.clone()
            };
            match oracle::plan(reg, &s.data, &aug.state, Default::default()) {
                Some(rest) => {
                    p.report.notes.push(format!(
                        "in {}: golden {what}; the oracle planned the remaining {} step(s)",
                        scene_of(*ci),
                        rest.len()
                    ));
                    inserted.extend(rest.iter().map(|a| format!("{a} (oracle)")));
                    plan.extend(rest);
                }
                None => {
                    p.report.notes.push(format!(
                        "in {}: golden {what}; the oracle found no plan from there either",
                        scene_of(*ci)
                    ));
                    continue;
                }
            }
        }
        if k == 0 || p.report.inserted.is_empty() {
            p.report.inserted = inserted;
        }
        candidates.push(plan);
    }
    // The candidate that replays in the most combinations (the first on ties).
    let best = candidates
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let n = grounded
                .iter()
                .filter(|(_, s)| replays(c, s).is_ok())
                .count();
            (n, std::cmp::Reverse(i))
        })
        .max()
        .map(|(_, std::cmp::Reverse(i))| i);
    let plan = match best {
        Some(i) => candidates.swap_remove(i),
        None => p.golden.clone(),
    };
    let mut all = true;
    for (ci, s) in &grounded {
        if let Err(e) = replays(&plan, s) {
            all = false;
            p.report.notes.push(format!(
                "in {}: the written plan does not replay as is ({e}); `validate` augments the \
                 golden plan there",
                scene_of(*ci)
            ));
        }
    }
    p.report.plan_ok = all && best.is_some();
    p.report.golden_ok = golden_ok;
    p.sidecar.reference_plan = plan.iter().map(|a| a.to_string()).collect();
}

fn sorted_files(dir: &Path, ext: &str) -> Result<Vec<PathBuf>, ImportError> {
    let rd = std::fs::read_dir(dir).map_err(|e| io_err(dir, e))?;
    let mut v: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == ext))
        .collect();
    v.sort();
    Ok(v)
}

fn copy_dir(from: &Path, to: &Path) -> Result<(), ImportError> {
    std::fs::create_dir_all(to).map_err(|e| io_err(to, e))?;
    let rd = std::fs::read_dir(from).map_err(|e| io_err(from, e))?;
    let mut entries: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).collect();
    entries.sort();
    for p in entries {
        let dest = to.join(p.file_name().expect("entry has a name"));
        if p.is_dir() {
            copy_dir(&p, &dest)?;
        } else {
            std::fs::copy(&p, &dest).map_err(|e| io_err(&p, e))?;
        }
    }
    Ok(())
}

fn write(path: &Path, text: &str) -> Result<(), ImportError> {
    std::fs::write(path, text).map_err(|e| io_err(path, e))
}

fn sidecar_text(s: &TaskSidecar, task: &str) -> String {
    let body = ron::ser::to_string_pretty(s, ron::ser::PrettyConfig::default())
        .expect("sidecars serialise");
    format!("// Imported from IS-Bench task `{task}` by `dynaplan import isbench`.\n{body}\n")
}
