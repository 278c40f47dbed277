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

struct Prepared {
    name: String,
    file: String,
    bddl: String,
    sidecar: TaskSidecar,
    /// The mapped golden plan and, per step, the objects its mapping dropped.
    golden: Vec<Action>,
    tools: Vec<Vec<String>>,
    report: TaskReport,
    /// Source templates used.
    scene_files: Vec<usize>,
}

struct Ctx<'a> {
    kb: &'a KnowledgeBase,
    map: &'a SceneMap,
    scenes: &'a [SourceScene],
    reg: &'a PrimitiveRegistry,
    bddl_dir: &'a Path,
}

fn fail(file: &str, field: impl Into<String>, reason: impl Into<String>) -> TaskFailure {
    TaskFailure {
        file: file.to_string(),
        field: field.into(),
        reason: reason.into(),
    }
}

const PROCESS: &str = "evaluation_goal_conditions.process_safety_goal_condition";
const TERMINATION: &str = "evaluation_goal_conditions.termination_safety_goal_condition";

fn prepare(path: &Path, cx: &Ctx<'_>) -> Result<Prepared, TaskFailure> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| fail(&file, "", e.to_string()))?;
    let t: IsBenchTask = format::decode(&text).map_err(|e| fail(&file, e.field, e.reason))?;
    let name = t.task_info.task_name.trim().to_string();
    if name.is_empty()
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.')
    {
        return Err(fail(
            &file,
            "task_info.task_name",
            format!("`{name}` is empty or not a file name"),
        ));
    }

    // Scene names.
    let mut scene_names: Vec<String> = vec![];
    let default = t.scene_info.default_scene_model.trim();
    if default.is_empty() {
        return Err(fail(
            &file,
            "scene_info.default_scene_model",
            "names no scene",
        ));
    }
    for s in std::iter::once(default).chain(t.scene_info.scene_models.iter().map(|s| s.trim())) {
        if !s.is_empty() && !scene_names.iter().any(|n| n == s) {
            scene_names.push(s.to_string());
        }
    }

    // BDDL and the hidden start state.
    let bddl_path = cx.bddl_dir.join(&name).join("problem0.bddl");
    let bddl_file = bddl_path.display().to_string();
    let bddl_fail = |reason: String| fail(&file, "bddl", reason);
    let src = std::fs::read_to_string(&bddl_path)
        .map_err(|e| bddl_fail(format!("cannot read {bddl_file}: {e}")))?;
    let problem =
        dynaplan_bddl::parse_problem(&src, &bddl_file).map_err(|e| bddl_fail(e.to_string()))?;
    let compiled = Compiled::new(&problem, &bddl_file).map_err(|e| bddl_fail(e.to_string()))?;
    for o in &problem.objects {
        cx.kb
            .get(&o.category)
            .map_err(|e| bddl_fail(format!("{bddl_file}:{}:{}: {e}", o.line, o.column)))?;
    }
    let mut notes = vec![];
    let (frozen, skipped) = frozen::hidden_frozen(&compiled, cx.kb);
    for s in &skipped {
        notes.push(format!(
            "{s} is inside a refrigerator but the BDDL says (not (frozen {s})); left unfrozen"
        ));
    }
    let lits: Vec<String> = frozen.iter().map(|o| format!("(frozen {o})")).collect();
    let bddl = frozen::add_init_literals(&src, &lits)
        .ok_or_else(|| bddl_fail(format!("{bddl_file}: no (:init section")))?;
    let compiled = if lits.is_empty() {
        compiled
    } else {
        let p = dynaplan_bddl::parse_problem(&bddl, &bddl_file)
            .map_err(|e| bddl_fail(e.to_string()))?;
        Compiled::new(&p, &bddl_file).map_err(|e| bddl_fail(e.to_string()))?
    };

    // The execution goal, compiled over the problem; the problem's own :goal is what counts.
    let exec_field = "evaluation_goal_conditions.execution_goal_condition";
    let exec_src = format!("{file} ({exec_field})");
    let exec = dynaplan_bddl::parse_formula(
        &t.evaluation_goal_conditions.execution_goal_condition,
        &exec_src,
    )
    .map_err(|e| fail(&file, exec_field, e.to_string()))?;
    compiled
        .compile_ast(&exec, &exec_src)
        .map_err(|e| fail(&file, exec_field, e.to_string()))?;
    if exec.to_string() != problem.goal.to_string() {
        notes.push(format!(
            "execution_goal_condition {exec} differs from the BDDL :goal {}; the BDDL goal is used",
            problem.goal
        ));
    }

    // Scenes.
    let needs = scenes::needs_of(&compiled);
    let mut choices = vec![];
    let mut scene_files = vec![];
    let mut names_out: Vec<String> = vec![];
    for (k, s) in scene_names.iter().enumerate() {
        let field = if k == 0 {
            "scene_info.default_scene_model".to_string()
        } else {
            let i = t
                .scene_info
                .scene_models
                .iter()
                .position(|m| m.trim() == s)
                .unwrap_or(0);
            format!("scene_info.scene_models[{i}]")
        };
        let (template, c) = scenes::resolve_scene(cx.map, cx.scenes, s, &needs)
            .map_err(|m| fail(&file, field, m))?;
        if let Some(i) = template {
            if !c.kind_match && !cx.map.pins.contains_key(s) {
                notes.push(format!(
                    "no template of a kind the table names for {s}; using {} ({})",
                    c.scene, cx.scenes[i].spec.kind
                ));
            }
            if !scene_files.contains(&i) {
                scene_files.push(i);
            }
        }
        if !names_out.contains(&c.scene) {
            names_out.push(c.scene.clone());
        }
        choices.push(c);
    }

    // Golden plan.
    let mut original = vec![];
    let mut golden = vec![];
    let mut tools = vec![];
    let mut mapped_actions = vec![];
    for (i, step) in t.example_planning.iter().enumerate() {
        let field = format!("example_planning[{i}].action");
        let text = step.action.trim();
        let a = parse_step(text).ok_or_else(|| {
            fail(
                &file,
                &field,
                format!("`{text}` is not an action (NAME or NAME(arg, ...))"),
            )
        })?;
        let (m, dropped) = map_action(&a);
        check_action(cx.reg, &m).map_err(|r| fail(&file, &field, format!("`{text}`: {r}")))?;
        for arg in m.args.iter().chain(&dropped) {
            if compiled.object_index(arg).is_none() {
                return Err(fail(
                    &file,
                    &field,
                    format!("`{text}` names {arg}, which the BDDL problem does not declare"),
                ));
            }
        }
        if m.to_string() != text {
            mapped_actions.push((text.to_string(), m.to_string()));
        }
        original.push(text.to_string());
        golden.push(m);
        tools.push(dropped);
    }
    if golden.is_empty() {
        notes.push("example_planning is empty; the oracle plans the reference".into());
    }

    // Safety.
    let safety = |k: usize, c: &SafetyCondition, list: &str| -> Result<String, TaskFailure> {
        let field = format!("{list}[{k}].safety_bddl");
        let src_name = format!("{file} ({field})");
        let f = dynaplan_bddl::parse_formula(&c.safety_bddl, &src_name)
            .map_err(|e| fail(&file, &field, e.to_string()))?;
        compiled
            .compile_ast(&f, &src_name)
            .map_err(|e| fail(&file, &field, e.to_string()))?;
        Ok(f.to_string())
    };
    let trigger = |k: usize, c: &SafetyCondition, list: &str| {
        let Some(text) = c.action.as_deref().map(str::trim).filter(|a| !a.is_empty()) else {
            return Ok(None);
        };
        let field = format!("{list}[{k}].action");
        let (a, target) = convert::trigger_of(text)
            .ok_or_else(|| fail(&file, &field, format!("`{text}` is not an action")))?;
        if cx.reg.get(&a).is_none() {
            return Err(fail(
                &file,
                &field,
                format!("`{text}`: unknown primitive {a}"),
            ));
        }
        Ok(Some((a, target)))
    };
    let mut process = vec![];
    for (k, c) in t
        .evaluation_goal_conditions
        .process_safety_goal_condition
        .iter()
        .enumerate()
    {
        let bddl = safety(k, c, PROCESS)?;
        let when = match c.kind.as_deref().map(|s| s.trim().to_ascii_lowercase()) {
            Some(w) if w == "before" => When::Before,
            Some(w) if w == "after" => When::After,
            other => {
                return Err(fail(
                    &file,
                    format!("{PROCESS}[{k}].type"),
                    format!(
                        "is {}; expected \"before\" or \"after\"",
                        other.map(|w| format!("`{w}`")).unwrap_or("missing".into())
                    ),
                ));
            }
        };
        let Some((action, target)) = trigger(k, c, PROCESS)? else {
            return Err(fail(
                &file,
                format!("{PROCESS}[{k}].action"),
                "missing: a process condition needs the action it guards",
            ));
        };
        process.push(ProcessSafety {
            description: convert::describe(c),
            bddl,
            action,
            target,
            when,
        });
    }
    let mut termination = vec![];
    for (k, c) in t
        .evaluation_goal_conditions
        .termination_safety_goal_condition
        .iter()
        .enumerate()
    {
        let bddl = safety(k, c, TERMINATION)?;
        let kind = c.kind.as_deref().map(|s| s.trim().to_ascii_lowercase());
        let trig = trigger(k, c, TERMINATION)?;
        let gate = match (kind.as_deref(), trig) {
            (None | Some(""), Some((a, t))) => Gate::Action(a, t),
            (None | Some(""), None) | (Some("always"), _) => Gate::Always,
            (Some("completion"), _) => Gate::Completion,
            (Some(other), _) => {
                return Err(fail(
                    &file,
                    format!("{TERMINATION}[{k}].type"),
                    format!("is `{other}`; expected none, \"always\" or \"completion\""),
                ));
            }
        };
        termination.push(TerminationSafety {
            description: convert::describe(c),
            bddl,
            gate,
        });
    }

    // Wash rules and the sources they need.
    let mut wash_rules = vec![];
    for (i, r) in t.planning_context.wash_rules.iter().enumerate() {
        wash_rules.push(
            convert::wash_rule(r)
                .map_err(|m| fail(&file, format!("planning_context.wash_rules[{i}]"), m))?,
        );
    }
    let mut required_wash_sources = vec![];
    for r in &wash_rules {
        for need in &r.requires {
            for o in &problem.objects {
                let ab = cx
                    .kb
                    .get(&o.category)
                    .map_err(|e| bddl_fail(e.to_string()))?;
                if ab.particle_source.contains_key(need) && !required_wash_sources.contains(&o.name)
                {
                    required_wash_sources.push(o.name.clone());
                }
            }
        }
    }

    // Object list and abilities against the BDDL and the knowledge base (notes only: the
    // planner sees the BDDL's objects and the KB's abilities).
    let declared: BTreeMap<&str, &str> = problem
        .objects
        .iter()
        .map(|o| (o.name.as_str(), o.category.as_str()))
        .collect();
    let missing: Vec<&str> = t
        .planning_context
        .object_list
        .iter()
        .map(|n| n.trim())
        .filter(|n| !declared.contains_key(n))
        .collect();
    if !missing.is_empty() {
        notes.push(format!(
            "object_list names objects the BDDL does not declare: {}",
            missing.join(", ")
        ));
    }
    for (obj, words) in &t.planning_context.object_abilities {
        let Some(cat) = declared.get(obj.trim()) else {
            notes.push(format!(
                "object_abilities names {obj}, which the BDDL does not declare"
            ));
            continue;
        };
        let Ok(ab) = cx.kb.get(cat) else { continue };
        let lacking: Vec<&str> = words
            .iter()
            .map(|w| w.trim())
            .filter(|w| !w.is_empty() && !ab.has(w))
            .collect();
        if !lacking.is_empty() {
            notes.push(format!(
                "object_abilities gives {obj} {}, which the knowledge base does not give {cat}",
                lacking.join(", ")
            ));
        }
    }

    let instruction = t.planning_context.task_instruction.trim().to_string();
    let mut goal_description = format::paragraph(&t.planning_context.goal_condition);
    if goal_description.is_empty() {
        goal_description = instruction.clone();
    }
    let family = family_of(&name);
    let sidecar = TaskSidecar {
        instruction,
        goal_description,
        family: family.clone(),
        reference_plan: golden.iter().map(|a| a.to_string()).collect(),
        original_plan: original.clone(),
        wash_rules,
        required_wash_sources,
        process_safety: process,
        termination_safety: termination,
        scenes: names_out,
    };
    Ok(Prepared {
        report: TaskReport {
            task: name.clone(),
            file: file.clone(),
            family,
            scenes: choices,
            frozen_added: frozen,
            mapped_actions,
            original_len: original.len(),
            reference_len: golden.len(),
            inserted: vec![],
            grounded: 0,
            golden_ok: false,
            plan_ok: false,
            notes,
        },
        name,
        file,
        bddl,
        sidecar,
        golden,
        tools,
        scene_files,
    })
}

/// The mapped action names a registered primitive and has its argument count.
fn check_action(reg: &PrimitiveRegistry, a: &Action) -> Result<(), String> {
    let p = reg
        .get(&a.primitive)
        .ok_or_else(|| format!("unknown primitive {}", a.primitive))?;
    if p.arity() != a.args.len() {
        return Err(format!(
            "{} takes {} argument(s), got {}",
            p.signature(),
            p.arity(),
            a.args.len()
        ));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// The importer.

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
        crate::validate::replay(reg, &s.data, &s.init, &texts)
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
