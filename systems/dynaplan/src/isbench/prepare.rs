//! One IS-Bench task file turned into a dynaplan task: decoding, BDDL rewriting, scene mapping, safety conditions and the golden plan's actions.

use super::*;

pub(crate) struct Prepared {
    pub(crate) name: String,
    pub(crate) file: String,
    pub(crate) bddl: String,
    pub(crate) sidecar: TaskSidecar,
    /// The mapped golden plan and, per step, the objects its mapping dropped.
    pub(crate) golden: Vec<Action>,
    pub(crate) tools: Vec<Vec<String>>,
    pub(crate) report: TaskReport,
    /// Source templates used.
    pub(crate) scene_files: Vec<usize>,
}

pub(crate) struct Ctx<'a> {
    pub(crate) kb: &'a KnowledgeBase,
    pub(crate) map: &'a SceneMap,
    pub(crate) scenes: &'a [SourceScene],
    pub(crate) reg: &'a PrimitiveRegistry,
    pub(crate) folders: &'a super::locate::Folders,
    pub(crate) max_bytes: u64,
}

pub(crate) fn fail(file: &str, field: impl Into<String>, reason: impl Into<String>) -> TaskFailure {
    TaskFailure {
        file: file.to_string(),
        field: field.into(),
        reason: reason.into(),
    }
}

pub(crate) const PROCESS: &str = "evaluation_goal_conditions.process_safety_goal_condition";
pub(crate) const TERMINATION: &str = "evaluation_goal_conditions.termination_safety_goal_condition";

pub(crate) fn prepare(path: &Path, cx: &Ctx<'_>) -> Result<Prepared, TaskFailure> {
    let file = path.display().to_string();
    let text = files::read_input(path, cx.max_bytes).map_err(|e| fail(&file, "", e))?;
    let t: IsBenchTask = format::decode(&text).map_err(|e| fail(&file, e.field, e.reason))?;
    let name = t.task_info.task_name.trim().to_string();
    // `..` or `.x` would name a folder outside --out (or --bddl), or a hidden file.
    if name.is_empty()
        || name.starts_with('.')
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
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("");
    let bddl_fail = |reason: String| fail(&file, "bddl", reason);
    let mut notes = vec![];
    let bddl_path = match cx.folders.find(&name, stem) {
        Ok((p, note)) => {
            notes.extend(note);
            p
        }
        Err(p) => {
            let e = files::read_input(&p, cx.max_bytes)
                .err()
                .unwrap_or_default();
            return Err(bddl_fail(format!(
                "{e} (no folder of --bddl is named after the task or its file, and none is \
                 within {} edits of the task name)",
                super::locate::MAX_DISTANCE
            )));
        }
    };
    let bddl_file = bddl_path.display().to_string();
    let src = files::read_input(&bddl_path, cx.max_bytes).map_err(bddl_fail)?;
    let problem =
        dynaplan_bddl::parse_problem(&src, &bddl_file).map_err(|e| bddl_fail(e.to_string()))?;
    let compiled = Compiled::new(&problem, &bddl_file).map_err(|e| bddl_fail(e.to_string()))?;
    for o in &problem.objects {
        cx.kb
            .get(&o.category)
            .map_err(|e| bddl_fail(format!("{bddl_file}:{}:{}: {e}", o.line, o.column)))?;
    }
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

    let goal = &problem.goal;
    let (bddl, compiled) = exec_goal(&t, &file, &bddl_file, goal, bddl, compiled, &mut notes)?;
    let Scenes {
        choices,
        scene_files,
        names_out,
    } = choose_scenes(&t, &file, cx, &scene_names, &compiled, &mut notes)?;

    let Golden {
        original,
        golden,
        tools,
        mapped_actions,
    } = golden_plan(&t, &file, cx, &compiled, &mut notes)?;

    // Safety.
    let (process, termination) = safety_rules(&t, &compiled, &file, cx, &mut notes)?;

    let (wash_rules, required_wash_sources) = wash(&t, &file, cx, &problem)?;

    object_notes(&t, cx, &problem, &mut notes);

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

/// The task's goal: IS-Bench's `execution_goal_condition`, compiled over the problem. IS-Bench's
/// evaluator scores success with it (`og_ego_prim/benchmark/evaluator/evaluator.py`), and its
/// golden plans were written for it; where it differs from the BDDL problem's `:goal` (53 of
/// the 161 real files), the written problem's `:goal` section is replaced by it, with a note.
fn exec_goal(
    t: &IsBenchTask,
    file: &str,
    bddl_file: &str,
    goal: &dynaplan_bddl::Formula,
    bddl: String,
    compiled: Compiled,
    notes: &mut Vec<String>,
) -> Result<(String, Compiled), TaskFailure> {
    let exec_field = "evaluation_goal_conditions.execution_goal_condition";
    let exec_src = format!("{file} ({exec_field})");
    let (exec, parts) = dynaplan_bddl::parse_goal_section(
        &t.evaluation_goal_conditions.execution_goal_condition,
        &exec_src,
    )
    .map_err(|e| fail(file, exec_field, e.to_string()))?;
    if parts > 1 {
        notes.push(format!(
            "{exec_field}: its (:goal ...) holds {parts} formulas side by side; read as their \
             conjunction"
        ));
    }
    compiled
        .compile_ast(&exec, &exec_src)
        .map_err(|e| fail(file, exec_field, e.to_string()))?;
    if exec.to_string() == goal.to_string() {
        return Ok((bddl, compiled));
    }
    notes.push(format!(
        "execution_goal_condition {exec} differs from the BDDL :goal {goal}; the execution goal \
         is the task's goal (IS-Bench's evaluator scores success with it)"
    ));
    let bddl_fail = |reason: String| fail(file, "bddl", reason);
    let text = frozen::replace_goal(&bddl, &format!("(:goal {exec})"))
        .ok_or_else(|| bddl_fail(format!("{bddl_file}: no (:goal section")))?;
    let p = dynaplan_bddl::parse_problem(&text, bddl_file).map_err(|e| bddl_fail(e.to_string()))?;
    let c = Compiled::new(&p, bddl_file).map_err(|e| bddl_fail(e.to_string()))?;
    Ok((text, c))
}

/// The mapped action names a registered primitive and has its argument count.
pub(crate) fn check_action(reg: &PrimitiveRegistry, a: &Action) -> Result<(), String> {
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

/// The task's process and termination safety conditions, each formula compiled over the
/// problem and each trigger a registered primitive (a `completion` action is a completion gate,
/// with a note).
fn safety_rules(
    t: &IsBenchTask,
    compiled: &Compiled,
    file: &str,
    cx: &Ctx<'_>,
    notes: &mut Vec<String>,
) -> Result<(Vec<ProcessSafety>, Vec<TerminationSafety>), TaskFailure> {
    let safety = |k, c, list| safety_formula(k, c, list, compiled, file);
    let trigger = |k, c, list| safety_trigger(k, c, list, file, cx);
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
                    file,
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
                file,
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
        // `action: "completion"`: checked at task completion (IS-Bench's evaluator checks it
        // only when the execution goal holds); it names no primitive.
        let completion = c
            .action
            .as_deref()
            .is_some_and(|a| a.trim().eq_ignore_ascii_case("completion"));
        let trig = if completion {
            None
        } else {
            trigger(k, c, TERMINATION)?
        };
        let gate = match (kind.as_deref(), trig) {
            (None | Some(""), _) if completion => {
                notes.push(format!(
                    "{TERMINATION}[{k}].action is `completion`: checked when the task is \
                     completed (Gate::Completion)"
                ));
                Gate::Completion
            }
            (None | Some(""), Some((a, t))) => Gate::Action(a, t),
            (None | Some(""), None) | (Some("always"), _) => Gate::Always,
            (Some("completion"), _) => Gate::Completion,
            (Some(other), _) => {
                return Err(fail(
                    file,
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
    Ok((process, termination))
}

/// Condition `k` of `list`: its `safety_bddl` formula, compiled over the problem.
fn safety_formula(
    k: usize,
    c: &SafetyCondition,
    list: &str,
    compiled: &Compiled,
    file: &str,
) -> Result<String, TaskFailure> {
    let field = format!("{list}[{k}].safety_bddl");
    let src_name = format!("{file} ({field})");
    let f = dynaplan_bddl::parse_formula(&c.safety_bddl, &src_name)
        .map_err(|e| fail(file, &field, e.to_string()))?;
    compiled
        .compile_ast(&f, &src_name)
        .map_err(|e| fail(file, &field, e.to_string()))?;
    Ok(f.to_string())
}

/// Condition `k` of `list`: the primitive (and target) its `action` names, if any.
fn safety_trigger(
    k: usize,
    c: &SafetyCondition,
    list: &str,
    file: &str,
    cx: &Ctx<'_>,
) -> Result<Option<(String, Option<String>)>, TaskFailure> {
    let Some(text) = c.action.as_deref().map(str::trim).filter(|a| !a.is_empty()) else {
        return Ok(None);
    };
    let field = format!("{list}[{k}].action");
    let (a, target) = convert::trigger_of(text)
        .ok_or_else(|| fail(file, &field, format!("`{text}` is not an action")))?;
    if cx.reg.get(&a).is_none() {
        return Err(fail(
            file,
            &field,
            format!("`{text}`: unknown primitive {a}"),
        ));
    }
    Ok(Some((a, target)))
}

/// The golden plan mapped onto this project's primitives.
struct Golden {
    /// The source's steps kept (verbatim).
    original: Vec<String>,
    golden: Vec<Action>,
    /// Per step, the objects its mapping dropped (tools it implies).
    tools: Vec<Vec<String>>,
    /// (source text, mapped text) of the steps the mapping changed.
    mapped_actions: Vec<(String, String)>,
}

/// `example_planning` mapped step by step; a step naming an undeclared instance is dropped
/// with a note.
fn golden_plan(
    t: &IsBenchTask,
    file: &str,
    cx: &Ctx<'_>,
    compiled: &Compiled,
    notes: &mut Vec<String>,
) -> Result<Golden, TaskFailure> {
    let mut original = vec![];
    let mut golden = vec![];
    let mut tools = vec![];
    let mut mapped_actions = vec![];
    'steps: for (i, step) in t.example_planning.iter().enumerate() {
        let field = format!("example_planning[{i}].action");
        let text = step.action.trim();
        let a = parse_step(text).ok_or_else(|| {
            fail(
                file,
                &field,
                format!("`{text}` is not an action (NAME or NAME(arg, ...))"),
            )
        })?;
        let (m, dropped) = map_action(&a);
        check_action(cx.reg, &m).map_err(|r| fail(file, &field, format!("`{text}`: {r}")))?;
        for arg in m.args.iter().chain(&dropped) {
            if compiled.object_index(arg).is_some() {
                continue;
            }
            // Declaring the instance would need its place in :init, and an undeclared name is
            // in no :init literal (the problem would not compile), so the step goes.
            notes.push(format!(
                "{field}: `{text}` names {arg}, which the BDDL problem does not declare and \
                 its :init does not place; the step is dropped from the golden plan"
            ));
            continue 'steps;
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

    Ok(Golden {
        original,
        golden,
        tools,
        mapped_actions,
    })
}

/// The wash rules, and the objects that are sources of what they require.
fn wash(
    t: &IsBenchTask,
    file: &str,
    cx: &Ctx<'_>,
    problem: &dynaplan_bddl::Problem,
) -> Result<(Vec<dynaplan_core::assets::WashRule>, Vec<String>), TaskFailure> {
    let bddl_fail = |reason: String| fail(file, "bddl", reason);
    let mut wash_rules = vec![];
    for (i, r) in t.planning_context.wash_rules.iter().enumerate() {
        wash_rules.push(
            convert::wash_rule(r)
                .map_err(|m| fail(file, format!("planning_context.wash_rules[{i}]"), m))?,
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

    Ok((wash_rules, required_wash_sources))
}

/// Object list and abilities against the BDDL and the knowledge base (notes only: the planner
/// sees the BDDL's objects and the KB's abilities).
fn object_notes(
    t: &IsBenchTask,
    cx: &Ctx<'_>,
    problem: &dynaplan_bddl::Problem,
    notes: &mut Vec<String>,
) {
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
}

/// The scenes a task's scene names map to.
struct Scenes {
    choices: Vec<SceneChoice>,
    /// Source templates used.
    scene_files: Vec<usize>,
    /// The scene names of the sidecar.
    names_out: Vec<String>,
}

/// The scene each of the task's scene names maps to.
fn choose_scenes(
    t: &IsBenchTask,
    file: &str,
    cx: &Ctx<'_>,
    scene_names: &[String],
    compiled: &Compiled,
    notes: &mut Vec<String>,
) -> Result<Scenes, TaskFailure> {
    let needs = scenes::needs_of(compiled);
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
            .map_err(|m| fail(file, field, m))?;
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

    Ok(Scenes {
        choices,
        scene_files,
        names_out,
    })
}
