//! `dynaplan behavior solve`: every BEHAVIOR-1K activity of the installed `bddl` package,
//! grounded in a scene synthesized from its `:init` ([`dynaplan_core::synth`]) and handed to the
//! privileged oracle under a search budget. Per activity: parsed / grounded / solved / plan
//! length / milliseconds, and the first thing that stopped it, by class.

pub mod goal_sizes;

use dynaplan_agents::oracle::{self, SearchLimits, SearchOptions, Strategy};
use dynaplan_bddl::Formula;
use dynaplan_core::assets::{Library, TaskDef};
use dynaplan_core::prelude::*;
use dynaplan_core::rng::{Rng, name_key, stream};
use dynaplan_core::world::{SUPPORTED_PREDICATES, ground_task};
use rayon::prelude::*;
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// Why an activity did not solve (the first stage that stopped it).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureClass {
    /// The BDDL does not parse or compile.
    Parse,
    /// An object category is not in the knowledge base.
    UnknownSynset,
    /// `:init` or `:goal` uses a predicate the engine does not model.
    UnsupportedPredicate,
    /// No scene could be synthesized, or the task could not be grounded in it.
    Ungroundable,
    /// The oracle found no plan within its node and depth budget.
    UnsolvedInBudget,
    /// The oracle returned a plan that does not replay to an accepted DONE (an engine bug).
    InvalidPlan,
}

/// One activity's outcome.
#[derive(Clone, Debug, Serialize)]
pub struct ActivityResult {
    pub activity: String,
    pub file: String,
    pub parsed: bool,
    pub grounded: bool,
    pub solved: bool,
    /// Primitives in the oracle's plan, DONE included.
    pub plan_length: Option<usize>,
    /// Wall time of synthesis, grounding and search.
    pub ms: f64,
    /// Search states the oracle generated (0 when it did not run).
    pub nodes: usize,
    /// The oracle's estimate of the primitives the goal takes from the grounded scene (the
    /// goal's size; 0 when it did not run).
    pub estimate: u32,
    /// The node and depth budget this activity's search had (scaled with `estimate`, see
    /// [`SolveOptions::scale_budget`]).
    pub max_nodes: usize,
    pub max_depth: usize,
    /// Declared objects (agent included).
    pub objects: usize,
    pub class: Option<FailureClass>,
    /// What blocked it, e.g. `folded` for an unsupported predicate.
    pub blocker: Option<String>,
    pub error: Option<String>,
}

#[derive(Clone, Debug, Serialize)]
pub struct ClassSummary {
    pub activities: usize,
    /// Blockers within the class, most frequent first (predicates, synsets, messages).
    pub blockers: Vec<(String, usize)>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    pub activities: usize,
    pub parsed: usize,
    pub grounded: usize,
    pub solved: usize,
    /// Solved (grounded and solved) over all activities.
    pub solved_share: f64,
    pub grounded_share: f64,
    pub max_nodes: usize,
    pub max_depth: usize,
    pub by_class: BTreeMap<FailureClass, ClassSummary>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub activities_dir: String,
    pub summary: Summary,
    pub activities: Vec<ActivityResult>,
}

/// Options of a solve run.
#[derive(Clone, Debug)]
pub struct SolveOptions {
    /// At most this many activities (in name order).
    pub limit: Option<usize>,
    /// Every k-th activity only (in name order; 1 = all): a deterministic sample.
    pub every: usize,
    /// Only activities whose name contains one of these (all when empty).
    pub only: Vec<String>,
    pub limits: SearchLimits,
    /// The oracle's strategy (default: [`Strategy::Focused`], for large scenes; episodes use
    /// [`Strategy::default`]).
    pub strategy: Strategy,
    /// Size the movable containers a goal fills for their goal load ([`goal_sizes`]).
    pub goal_sizes: bool,
    /// Seed of scene synthesis and grounding.
    pub seed: u64,
    /// Scale each activity's budget with the size of its goal ([`scaled_limits`]); `limits`
    /// is then the budget of a small goal.
    pub scale_budget: bool,
}

/// The search budget for a goal the oracle estimates at `estimate` primitives: the depth
/// covers the estimate with half again as slack (at least `base`'s, at most 64), and the
/// node budget grows by `base`'s for every 12 estimated primitives (at most five times).
pub fn scaled_limits(base: SearchLimits, estimate: u32) -> SearchLimits {
    let e = estimate as usize;
    SearchLimits {
        max_depth: base.max_depth.max((e + e / 2 + 4).min(64)),
        max_nodes: base.max_nodes * e.div_ceil(12).clamp(1, 5),
    }
}

impl Default for SolveOptions {
    fn default() -> Self {
        Self {
            limit: None,
            every: 1,
            only: vec![],
            limits: SearchLimits {
                max_depth: 24,
                max_nodes: 20_000,
            },
            strategy: Strategy::Focused { weight_tenths: 20 },
            goal_sizes: true,
            seed: 0,
            scale_budget: true,
        }
    }
}

/// `activity_definitions/` of the `bddl` package that `python` imports.
pub fn installed_activities(python: &Path) -> Result<PathBuf, String> {
    dynaplan_bddl::installed_package_dir(python).map(|d| d.join("activity_definitions"))
}

/// The interpreter to ask for `bddl`: `$DYNAPLAN_PYTHON`, else `.venv/bin/python` in the
/// current folder, else `python3`.
pub fn default_python() -> PathBuf {
    if let Some(p) = std::env::var_os("DYNAPLAN_PYTHON").filter(|p| !p.is_empty()) {
        return PathBuf::from(p);
    }
    let venv = PathBuf::from(".venv/bin/python");
    if venv.exists() {
        return venv;
    }
    PathBuf::from("python3")
}

/// `(activity, DIR/<activity>/problem0.bddl)` for every activity folder, sorted by name.
pub fn activities(dir: &Path) -> std::io::Result<Vec<(String, PathBuf)>> {
    let mut v = vec![];
    for e in std::fs::read_dir(dir)? {
        let p = e?.path();
        let f = p.join("problem0.bddl");
        if p.is_dir() && f.is_file() {
            v.push((p.file_name().unwrap().to_string_lossy().to_string(), f));
        }
    }
    v.sort();
    Ok(v)
}

/// Every predicate a formula names.
pub fn predicates(f: &Formula, out: &mut BTreeSet<String>) {
    match f {
        Formula::Atom(a) => {
            out.insert(a.predicate.clone());
        }
        Formula::Not(x) => predicates(x, out),
        Formula::And(xs) | Formula::Or(xs) => xs.iter().for_each(|x| predicates(x, out)),
        Formula::Imply(a, b) => {
            predicates(a, out);
            predicates(b, out);
        }
        Formula::ForAll(q) | Formula::Exists(q) | Formula::ForN(_, q) => predicates(&q.body, out),
        Formula::ForPairs(p) | Formula::ForNPairs(_, p) => predicates(&p.body, out),
    }
}

/// Predicates of the task's `:init` and `:goal` the engine does not model.
pub fn unsupported(task: &TaskDef) -> Vec<String> {
    let mut used = BTreeSet::new();
    for f in &task.problem.init {
        predicates(f, &mut used);
    }
    predicates(&task.problem.goal, &mut used);
    used.into_iter()
        .filter(|p| !SUPPORTED_PREDICATES.contains(&p.as_str()))
        .collect()
}

impl ActivityResult {
    /// The result of `name` before anything is known: not parsed, grounded or solved.
    fn unsolved(name: &str, file: &Path) -> Self {
        Self {
            activity: name.to_string(),
            file: file.display().to_string(),
            parsed: false,
            grounded: false,
            solved: false,
            plan_length: None,
            ms: 0.0,
            nodes: 0,
            estimate: 0,
            max_nodes: 0,
            max_depth: 0,
            objects: 0,
            class: None,
            blocker: None,
            error: None,
        }
    }
}

/// Synthesize, ground and solve one activity. Its randomness is keyed by its name
/// ([`dynaplan_core::rng::name_key`]), so an activity solved alone (`--only`, `--every`) is
/// grounded as in the full run.
pub fn solve_one(
    lib: &Library,
    reg: &PrimitiveRegistry,
    name: &str,
    file: &Path,
    opts: &SolveOptions,
) -> ActivityResult {
    let t0 = Instant::now();
    let mut r = ActivityResult::unsolved(name, file);
    let finish = |mut r: ActivityResult, class: Option<FailureClass>, blocker, error| {
        r.class = class;
        r.blocker = blocker;
        r.error = error;
        r.ms = t0.elapsed().as_secs_f64() * 1000.0;
        r
    };
    let text = match std::fs::read_to_string(file) {
        Ok(t) => t,
        Err(e) => return finish(r, Some(FailureClass::Parse), None, Some(e.to_string())),
    };
    let task = match dynaplan_core::synth::bare_task(name, file, &text, &lib.kb) {
        Ok(t) => t,
        Err(e) => {
            let (parsed, class, blocker) = why_unloadable(lib, &text, &r.file);
            r.parsed = parsed;
            return finish(r, Some(class), blocker, Some(e.to_string()));
        }
    };
    r.parsed = true;
    r.objects = task.problem.objects.len();
    let missing = unsupported(&task);
    if !missing.is_empty() {
        let msg = format!("unsupported predicate(s): {}", missing.join(", "));
        return finish(
            r,
            Some(FailureClass::UnsupportedPredicate),
            Some(missing.join("+")),
            Some(msg),
        );
    }
    let task = Arc::new(task);
    // Containers the goal fills are sized for their goal load (see [`goal_sizes`]); when the
    // grown containers leave no spot for what `:init` puts around them, the activity is
    // grounded with the sizes of kb/objects.ron.
    let sized = opts
        .goal_sizes
        .then(|| goal_sizes::goal_sized(&task, &lib.geoms, &lib.kb))
        .flatten()
        .map(|geoms| {
            let mut l = lib.clone();
            l.geoms = geoms;
            l
        });
    let mut grounded = synth_and_ground(sized.as_ref().unwrap_or(lib), &task, name, opts);
    if grounded.is_err() && sized.is_some() {
        grounded = synth_and_ground(lib, &task, name, opts);
    }
    let (es, st) = match grounded {
        Ok(g) => g,
        Err((blocker, error)) => {
            return finish(
                r,
                Some(FailureClass::Ungroundable),
                Some(blocker),
                Some(error),
            );
        }
    };
    r.grounded = true;
    r.estimate = oracle::heuristic::GoalModel::new(&es.task).estimate(&es, &st);
    let limits = if opts.scale_budget {
        scaled_limits(opts.limits, r.estimate)
    } else {
        opts.limits
    };
    (r.max_nodes, r.max_depth) = (limits.max_nodes, limits.max_depth);
    let search = SearchOptions {
        strategy: opts.strategy,
        ..SearchOptions::new(limits)
    };
    let report = oracle::plan_with_report(reg, &es, &st, &search);
    r.nodes = report.nodes;
    let Some(plan) = report.plan.as_deref() else {
        let (blocker, msg) = unsolved(&es, &st, &report, limits);
        return finish(r, Some(FailureClass::UnsolvedInBudget), blocker, Some(msg));
    };
    // The plan must replay, step by step, to an accepted DONE.
    let accepted = replays_to_done(reg, &es, &st, plan);
    if !accepted {
        return finish(
            r,
            Some(FailureClass::InvalidPlan),
            None,
            Some("the oracle's plan does not replay to an accepted DONE".into()),
        );
    }
    r.solved = true;
    r.plan_length = Some(plan.len());
    finish(r, None, None, None)
}

/// Why a file that does not load as a task fails: whether it parses, the failure class and the
/// unknown synset (parse errors and unknown synsets both surface in loading; the parser runs
/// first).
fn why_unloadable(lib: &Library, text: &str, file: &str) -> (bool, FailureClass, Option<String>) {
    let parsed = dynaplan_bddl::parse_problem(text, file)
        .ok()
        .and_then(|p| dynaplan_bddl::Compiled::new(&p, file).ok().map(|_| p));
    match &parsed {
        None => (false, FailureClass::Parse, None),
        Some(p) => (
            true,
            FailureClass::UnknownSynset,
            p.objects
                .iter()
                .find(|o| lib.kb.get(&o.category).is_err())
                .map(|o| o.category.clone()),
        ),
    }
}

/// The blocker and message of a search that found no plan: what the state it rated closest to
/// the goal still misses.
fn unsolved(
    es: &EpisodeStatic,
    st: &SimState,
    report: &oracle::SearchReport,
    limits: SearchLimits,
) -> (Option<String>, String) {
    let unmet = report.closest.as_ref().map_or_else(Vec::new, |c| {
        oracle::heuristic::GoalModel::new(&es.task).unmet(es, c)
    });
    let preds: BTreeSet<String> = unmet
        .iter()
        .map(|l| {
            if no_remover(es, st, l) {
                return "no means: covered".to_string();
            }
            let l = l.trim_start_matches("(not ").trim_start_matches('(');
            format!("unmet: {}", l.split_whitespace().next().unwrap_or("?"))
        })
        .collect();
    let how = match report.outcome {
        oracle::SearchOutcome::Exhausted => "every state within the depth explored",
        oracle::SearchOutcome::Time => "time guard",
        _ => "node budget spent",
    };
    let mut msg = format!(
        "no plan within {} nodes / depth {} ({how})",
        limits.max_nodes, limits.max_depth
    );
    if !unmet.is_empty() {
        let shown: Vec<&str> = unmet.iter().take(8).map(|s| s.as_str()).collect();
        msg.push_str(&format!("; closest state misses {}", shown.join(" ")));
        if unmet.len() > 8 {
            msg.push_str(&format!(" and {} more", unmet.len() - 8));
        }
    }
    let blocker = (!preds.is_empty()).then(|| preds.into_iter().collect::<Vec<_>>().join("+"));
    (blocker, msg)
}

/// Whether `literal` (printed) is `(not (covered x s))` and no object of the episode can
/// remove `s` from `st`, nor be readied to ([`oracle::removable`]): the knowledge base gives
/// the goal no means (BEHAVIOR's `clean_a_watch` has a tissue, which is no remover of dirt;
/// `clean_a_purse` has saddle soap, which is not among the liquids a rag needs for a stain).
fn no_remover(es: &EpisodeStatic, st: &SimState, literal: &str) -> bool {
    let Some(rest) = literal.strip_prefix("(not (covered ") else {
        return false;
    };
    let Some(s) = rest.trim_end_matches(')').split_whitespace().nth(1) else {
        return false;
    };
    match es
        .task
        .compiled
        .object_index(s)
        .and_then(|i| es.bindings.get(i))
    {
        Some(dynaplan_core::world::Binding::Substance(k)) => !oracle::removable(es, st, *k),
        _ => false,
    }
}

/// Whether `plan` replays from `st`, step by step, to an accepted DONE.
fn replays_to_done(
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    st: &SimState,
    plan: &[Action],
) -> bool {
    let mut s = st.clone();
    let mut accepted = false;
    for a in plan {
        let mut ex = Exec {
            st: &mut s,
            es,
            mode: ExecMode::Symbolic,
        };
        let o = reg.run(&mut ex, a);
        if !o.is_ok() {
            break;
        }
        accepted = o.done;
    }
    accepted
}

/// Synthesize a scene for `task` and ground it there; on failure (blocker, message).
fn synth_and_ground(
    lib: &Library,
    task: &Arc<TaskDef>,
    name: &str,
    opts: &SolveOptions,
) -> Result<(EpisodeStatic, SimState), (String, String)> {
    let scene = dynaplan_core::synth::synthesize(
        name,
        &[task.compiled.as_ref()],
        lib.synth_assets(),
        opts.seed,
    )
    .map_err(|e| ("scene synthesis".to_string(), e.to_string()))?;
    let scene = Arc::new(scene);
    let nav = Arc::new(dynaplan_core::variant::scene_nav(&scene, &lib.robot));
    let mut rng = Rng::new(opts.seed, name_key(name), stream::GROUND);
    ground_task(lib, task.clone(), scene, nav, &mut rng)
        .map_err(|e| (ground_blocker(&e.message), e.to_string()))
}

/// A short, countable reason out of a grounding error message.
fn ground_blocker(message: &str) -> String {
    if let Some(rest) = message.strip_prefix("init literal ") {
        // "(pred a b) (line N) does not hold ..." -> "init does not hold: pred"
        let pred = rest
            .trim_start_matches("(not ")
            .trim_start_matches('(')
            .split_whitespace()
            .next()
            .unwrap_or("?");
        return format!("init literal does not hold: {pred}");
    }
    if let Some(p) = message.strip_prefix("cannot ground (") {
        return format!("no spot: {}", p.split_whitespace().next().unwrap_or("?"));
    }
    if message.contains(":init gives it no") {
        return "object without ontop/inside/nextto".into();
    }
    if message.contains("more than 16 substances") {
        return "more than 16 substances".into();
    }
    message.split(':').next().unwrap_or(message).to_string()
}

/// Solve every activity of `dir` (in parallel, results in name order). `reg` gains the
/// extension primitives (FOLD, UNFOLD: [`dynaplan_skills::extensions`]) the BEHAVIOR-1K
/// cloth states need.
pub fn solve(
    lib: &Library,
    reg: &PrimitiveRegistry,
    dir: &Path,
    opts: &SolveOptions,
    progress: impl Fn(&ActivityResult) + Sync,
) -> std::io::Result<Report> {
    let mut list = activities(dir)?;
    if !opts.only.is_empty() {
        list.retain(|(n, _)| opts.only.iter().any(|o| n.contains(o.as_str())));
    }
    let k = opts.every.max(1);
    list = list
        .into_iter()
        .enumerate()
        .filter(|(i, _)| i % k == 0)
        .map(|(_, a)| a)
        .collect();
    if let Some(n) = opts.limit {
        list.truncate(n);
    }
    let mut reg = reg.clone();
    dynaplan_skills::extensions::register_extensions(&mut reg);
    let reg = &reg;
    let results: Vec<ActivityResult> = list
        .par_iter()
        .map(|(name, file)| {
            let r = solve_one(lib, reg, name, file, opts);
            progress(&r);
            r
        })
        .collect();
    Ok(Report {
        activities_dir: dir.display().to_string(),
        summary: summarize(&results, opts),
        activities: results,
    })
}

pub fn summarize(results: &[ActivityResult], opts: &SolveOptions) -> Summary {
    let n = results.len();
    let count = |f: fn(&ActivityResult) -> bool| results.iter().filter(|r| f(r)).count();
    let mut by: BTreeMap<FailureClass, BTreeMap<String, usize>> = BTreeMap::new();
    let mut sizes: BTreeMap<FailureClass, usize> = BTreeMap::new();
    for r in results {
        if let Some(c) = r.class {
            *sizes.entry(c).or_default() += 1;
            if let Some(b) = &r.blocker {
                for part in b.split('+') {
                    *by.entry(c)
                        .or_default()
                        .entry(part.to_string())
                        .or_default() += 1;
                }
            }
        }
    }
    let by_class = sizes
        .into_iter()
        .map(|(c, k)| {
            let mut blockers: Vec<(String, usize)> =
                by.remove(&c).unwrap_or_default().into_iter().collect();
            blockers.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
            (
                c,
                ClassSummary {
                    activities: k,
                    blockers,
                },
            )
        })
        .collect();
    let solved = count(|r| r.solved);
    let grounded = count(|r| r.grounded);
    let share = |k: usize| if n == 0 { 0.0 } else { k as f64 / n as f64 };
    Summary {
        activities: n,
        parsed: count(|r| r.parsed),
        grounded,
        solved,
        solved_share: share(solved),
        grounded_share: share(grounded),
        max_nodes: opts.limits.max_nodes,
        max_depth: opts.limits.max_depth,
        by_class,
    }
}
