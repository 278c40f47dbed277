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
pub mod files;
pub mod format;
pub mod frozen;
mod locate;
pub mod scenes;

pub use convert::{family_of, map_action, parse_step};
pub use scenes::{SceneChoice, SceneMap};

use crate::runner::prepare_episode;
use dynaplan_agents::oracle::{self, SearchLimits, SearchOptions};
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
use std::time::Duration;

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
    /// Replace files already in `--out` (without it, a task or asset file that exists with
    /// other content is refused; an identical one is left as it is).
    pub force: bool,
    /// Budget of every oracle search the import runs (where a golden step fails): nodes and
    /// depth; a search that runs out reports `unsolved: budget` in the task's notes.
    pub limits: SearchLimits,
    /// Wall-clock limit of each such search (`unsolved: time`); None: the node budget only.
    pub time_limit: Option<Duration>,
    /// Largest input file read (see [`files::MAX_INPUT_BYTES`]).
    pub max_file_bytes: u64,
}

/// The import's default oracle budget: 50,000 nodes, depth 30.
pub const IMPORT_LIMITS: SearchLimits = SearchLimits {
    max_depth: 30,
    max_nodes: 50_000,
};

impl ImportOptions {
    pub fn new(scene_map: SceneMap) -> Self {
        Self {
            scene_map,
            strict: false,
            setup: Default::default(),
            force: false,
            limits: IMPORT_LIMITS,
            time_limit: Some(Duration::from_secs(10)),
            max_file_bytes: files::MAX_INPUT_BYTES,
        }
    }

    /// The oracle options of the import's searches.
    pub fn search(&self) -> SearchOptions {
        let o = SearchOptions::new(self.limits);
        match self.time_limit {
            Some(t) => o.with_time_guard(t),
            None => o,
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
    let files = task_files(tasks_dir)?;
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
    let folders = locate::Folders::scan(bddl_dir, &files);
    let cx = Ctx {
        kb: &kb,
        map: &opts.scene_map,
        scenes: &scenes,
        reg: &reg,
        folders: &folders,
        max_bytes: opts.max_file_bytes,
    };

    let same = match (src.canonicalize(), out.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    let tasks_out = out.join("tasks");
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
            None => not_overwritten(&tasks_out, p, opts.force),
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

    write_assets(src, out, &scenes, &prepared, same, opts.force)?;

    // Ground every combination and make the golden plans executable, tasks in parallel on the
    // caller's rayon pool (the results do not depend on the thread count).
    let lib = crate::load_library(out)?;
    use rayon::prelude::*;
    let search = opts.search();
    let finished: Vec<Prepared> = prepared
        .into_par_iter()
        .map(|mut p| {
            finish_task(&lib, &reg, &search, &mut p);
            p
        })
        .collect();
    let mut reports = vec![];
    for p in finished {
        // The run's own file: replaced.
        write(
            &tasks_out.join(format!("{}.ron", p.name)),
            &sidecar_text(&p.sidecar, &p.name),
            true,
        )?;
        reports.push(p.report);
    }
    Ok(ImportReport {
        out: out.to_path_buf(),
        tasks: reports,
        failures,
    })
}

/// Write the assets folder: the knowledge base, robots and used scenes copied, the prepared
/// tasks' files. Importing into the source folder itself (`same`) only adds tasks. Every
/// destination is checked before anything is written.
fn write_assets(
    src: &Path,
    out: &Path,
    scenes: &[SourceScene],
    prepared: &[Prepared],
    same: bool,
    force: bool,
) -> Result<(), ImportError> {
    let tasks_out = out.join("tasks");
    let used: BTreeSet<usize> = prepared
        .iter()
        .flat_map(|p| p.scene_files.iter().copied())
        .collect();
    let mut copies = vec![];
    if !same {
        for d in ["kb", "robots"] {
            tree_copies(&src.join(d), &out.join(d), &mut copies)?;
        }
        for i in used {
            let p = &scenes[i].path;
            let dest = out
                .join("scenes")
                .join(p.file_name().expect("scene file name"));
            copies.push((p.clone(), dest));
        }
    }
    let copies = asset_copies_allowed(copies, force)?;
    for d in [out.to_path_buf(), out.join("scenes"), tasks_out.clone()] {
        files::ensure_dir(&d).map_err(refused)?;
    }
    for (from, dest) in &copies {
        if let Some(parent) = dest.parent() {
            files::ensure_dir(parent).map_err(refused)?;
        }
        files::copy_new(from, dest, force).map_err(refused)?;
    }
    for p in prepared {
        // Not `with_extension`: a task name may hold a '.'.
        write(&tasks_out.join(format!("{}.bddl", p.name)), &p.bddl, force)?;
        write(
            &tasks_out.join(format!("{}.ron", p.name)),
            &sidecar_text(&p.sidecar, &p.name),
            force,
        )?;
    }
    Ok(())
}

/// A task whose files already exist in `out/tasks` is refused without `force`.
fn not_overwritten(tasks_out: &Path, p: Prepared, force: bool) -> Result<Prepared, TaskFailure> {
    for ext in ["bddl", "ron"] {
        let dest = tasks_out.join(format!("{}.{ext}", p.name));
        if !force && files::exists(&dest) {
            return Err(fail(
                &p.file,
                "task_info.task_name",
                format!(
                    "{} already exists (a task of that name is in --out); --force replaces it",
                    dest.display()
                ),
            ));
        }
    }
    Ok(p)
}

/// The asset copies still to make: an identical file already there is left as it is; one with
/// other content (or a symlink) is refused without `force`, before anything is written.
fn asset_copies_allowed(
    copies: Vec<(PathBuf, PathBuf)>,
    force: bool,
) -> Result<Vec<(PathBuf, PathBuf)>, ImportError> {
    let mut todo = vec![];
    for (from, dest) in copies {
        let is_link = std::fs::symlink_metadata(&dest).is_ok_and(|m| m.file_type().is_symlink());
        if !files::exists(&dest) {
            todo.push((from, dest));
            continue;
        }
        let identical = !is_link
            && std::fs::read(&from)
                .ok()
                .is_some_and(|a| std::fs::read(&dest).ok() == Some(a));
        if identical {
            continue;
        }
        if !force {
            return Err(ImportError::Io {
                path: dest.display().to_string(),
                message: format!(
                    "{} and differs from {}; the importer does not replace files without --force",
                    if is_link { "is a symlink" } else { "exists" },
                    from.display()
                ),
            });
        }
        todo.push((from, dest));
    }
    Ok(todo)
}

fn refused(e: files::WriteRefused) -> ImportError {
    ImportError::Io {
        path: e.path.display().to_string(),
        message: e.reason,
    }
}

/// Ground the task's combinations and make its golden plan executable; record the plan.
fn finish_task(
    lib: &dynaplan_core::assets::Library,
    reg: &PrimitiveRegistry,
    search: &SearchOptions,
    p: &mut Prepared,
) {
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
    make_executable(lib, reg, &combos, p, search);
    p.report.reference_len = p.sidecar.reference_plan.len();
}

/// One grounded combination's candidate plan: the golden plan reach-augmented, the oracle
/// finishing it where a golden step fails for another reason.
struct Candidate {
    plan: Option<Vec<Action>>,
    inserted: Vec<String>,
    golden_ok: bool,
    note: Option<String>,
}

fn candidate(
    reg: &PrimitiveRegistry,
    s: &dynaplan_core::episode::EpisodeSpawn,
    scene: &str,
    p: &Prepared,
    search: &SearchOptions,
) -> Candidate {
    let aug = crate::reach::augment(reg, &s.data, &s.init, &p.golden, &p.tools);
    let Some(f) = aug.failure else {
        return Candidate {
            plan: Some(aug.plan),
            inserted: aug.inserted,
            golden_ok: true,
            note: None,
        };
    };
    let what = if f.step < p.golden.len() {
        format!("step `{}` fails ({})", f.action, f.reason)
    } else {
        f.reason.clone()
    };
    let r = oracle::plan_with_report(reg, &s.data, &aug.state, search);
    match r.plan {
        Some(rest) => {
            let note = format!(
                "in {scene}: golden {what}; the oracle planned the remaining {} step(s)",
                rest.len()
            );
            let mut inserted = aug.inserted;
            inserted.extend(rest.iter().map(|a| format!("{a} (oracle)")));
            let mut plan = aug.plan;
            plan.extend(rest);
            Candidate {
                plan: Some(plan),
                inserted,
                golden_ok: false,
                note: Some(note),
            }
        }
        None => Candidate {
            plan: None,
            inserted: aug.inserted,
            golden_ok: false,
            note: Some(format!(
                "in {scene}: golden {what}; the oracle found no plan from there either \
                 (unsolved: {}, {} search nodes, limit {})",
                r.outcome.as_str(),
                r.nodes,
                search.limits.max_nodes
            )),
        },
    }
}

/// Reach-augment the golden plan in each grounded combination of the task on its own (the
/// oracle finishes it where a golden step fails for another reason), then write the candidate
/// plan that replays as is in the most combinations. Combinations run in parallel.
fn make_executable(
    lib: &dynaplan_core::assets::Library,
    reg: &PrimitiveRegistry,
    combos: &[usize],
    p: &mut Prepared,
    search: &SearchOptions,
) {
    use rayon::prelude::*;
    let spawned: Vec<_> = combos
        .par_iter()
        .map(|&ci| (ci, prepare_episode(lib, &[ci], 0, 0)))
        .collect();
    let mut grounded = vec![];
    for (ci, r) in spawned {
        match r {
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
    let pr: &Prepared = p;
    let found: Vec<Candidate> = grounded
        .par_iter()
        .map(|(ci, s)| candidate(reg, s, &scene_of(*ci), pr, search))
        .collect();
    let golden_ok = found.iter().all(|c| c.golden_ok);
    let mut candidates: Vec<Vec<Action>> = vec![];
    for (k, c) in found.into_iter().enumerate() {
        p.report.notes.extend(c.note);
        let Some(plan) = c.plan else { continue };
        if k == 0 || p.report.inserted.is_empty() {
            p.report.inserted = c.inserted;
        }
        candidates.push(plan);
    }
    // The candidate that replays in the most combinations (the first on ties).
    let best = candidates
        .par_iter()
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

/// The task files: every `*.json` entry that is not a folder (a FIFO or device named so is
/// kept, and refused when read, so it is reported).
fn task_files(dir: &Path) -> Result<Vec<PathBuf>, ImportError> {
    let rd = std::fs::read_dir(dir).map_err(|e| io_err(dir, e))?;
    let mut v: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| !p.is_dir() && p.extension().is_some_and(|x| x == "json"))
        .collect();
    v.sort();
    Ok(v)
}

/// The file copies of the tree `from` into `to` (regular files; symlinks in the source are
/// copied as the files they name).
fn tree_copies(
    from: &Path,
    to: &Path,
    out: &mut Vec<(PathBuf, PathBuf)>,
) -> Result<(), ImportError> {
    let rd = std::fs::read_dir(from).map_err(|e| io_err(from, e))?;
    let mut entries: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).collect();
    entries.sort();
    for p in entries {
        let dest = to.join(p.file_name().expect("entry has a name"));
        if p.is_dir() {
            tree_copies(&p, &dest, out)?;
        } else if p.is_file() {
            out.push((p, dest));
        }
    }
    Ok(())
}

fn write(path: &Path, text: &str, force: bool) -> Result<(), ImportError> {
    files::write_new(path, text.as_bytes(), force).map_err(refused)
}

fn sidecar_text(s: &TaskSidecar, task: &str) -> String {
    let body = ron::ser::to_string_pretty(s, ron::ser::PrettyConfig::default())
        .expect("sidecars serialise");
    format!("// Imported from IS-Bench task `{task}` by `dynaplan import isbench`.\n{body}\n")
}
