//! `dynaplan validate`: every combination grounds, its reference plan replays to success and
//! the oracle solves it; safety formulas compile. One row per task-scene combination, also
//! for tasks that did not load (`parsed: false` or `safety_compiled: false`) and for scenes
//! the library does not have (`grounded: false`, "scene not in library"): errors do not stop
//! the report.

pub use crate::reach::replay;
use crate::runner::{ground_variant, prepare_episode};
use dynaplan_agents::oracle::{SearchLimits, SearchOptions, SearchOutcome};
use dynaplan_core::assets::{Library, LoadStage, TaskLoadError};
use dynaplan_core::prelude::*;
use dynaplan_core::variant::SceneVariation;
use serde::Serialize;

/// How `validate` words a search that ended without a plan: `budget` (the node budget ran out),
/// `time` (the wall-clock guard fired first) or `exhausted` (no plan within the depth limit).
pub fn outcome_name(o: SearchOutcome) -> &'static str {
    o.as_str()
}

#[derive(Clone, Debug, Serialize)]
pub struct ComboReport {
    pub task: String,
    pub scene: String,
    pub parsed: bool,
    /// The task's process and termination safety formulas compiled.
    pub safety_compiled: bool,
    /// Safety conditions of the task (process + termination).
    pub safety_conditions: usize,
    pub grounded: bool,
    /// The reference plan replays to an accepted DONE; for an imported task (its sidecar keeps
    /// the source's `original_plan`) after reach augmentation here (see `crate::reach`).
    pub reference_plan_ok: bool,
    /// Steps reach augmentation inserted into the reference plan in this scene.
    pub reference_plan_inserted: usize,
    pub oracle_ok: bool,
    pub oracle_length: Option<usize>,
    /// How the oracle's search ended: solved, budget (node budget ran out: "unsolved:
    /// budget"), time (wall-clock guard) or exhausted (no plan within the depth limit).
    pub oracle_outcome: Option<&'static str>,
    /// Wall time of the oracle's search, in milliseconds.
    pub oracle_ms: f64,
    /// Seeded scene variants checked (ground, reference plan, oracle) and how many passed.
    pub variants_checked: usize,
    pub variants_ok: usize,
    pub error: Option<String>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub combos: Vec<ComboReport>,
}

pub fn validate(lib: &Library) -> Report {
    validate_with(lib, 0, &SceneVariation::default())
}

/// Replay a task's reference plan in one grounded episode. An imported task's plan (its
/// sidecar keeps `original_plan`) was made executable in other scenes, or not at all; when it
/// does not replay as is, it is reach-augmented here, and failing that the source's golden
/// plan (as the importer maps it) is. Ok: steps inserted.
pub fn replay_reference(
    reg: &PrimitiveRegistry,
    task: &dynaplan_core::assets::TaskDef,
    es: &EpisodeStatic,
    st: &SimState,
) -> Result<usize, String> {
    let plan = &task.sidecar.reference_plan;
    let first = match replay(reg, es, st, plan) {
        Ok(()) => return Ok(0),
        Err(e) => e,
    };
    if task.sidecar.original_plan.is_empty() {
        return Err(first);
    }
    // The stored plan first (made for other scenes), then the source's golden plan as mapped.
    let mut stored = vec![];
    for (i, text) in plan.iter().enumerate() {
        match Action::parse(text) {
            Some(a) => stored.push((a, vec![])),
            None => return Err(format!("step {}: cannot parse `{text}`", i + 1)),
        }
    }
    let golden: Option<Vec<(Action, Vec<String>)>> = task
        .sidecar
        .original_plan
        .iter()
        .map(|t| crate::isbench::parse_step(t).map(|a| crate::isbench::map_action(&a)))
        .collect();
    let mut last = first;
    for candidate in [Some(stored), golden].into_iter().flatten() {
        let (actions, tools): (Vec<Action>, Vec<Vec<String>>) = candidate.into_iter().unzip();
        let aug = crate::reach::augment(reg, es, st, &actions, &tools);
        match aug.failure {
            None if aug.done => return Ok(aug.inserted.len()),
            Some(f) => {
                last = format!(
                    "reference step {} {} failed after reach augmentation: {}",
                    f.step + 1,
                    f.action,
                    f.reason
                )
            }
            None => {}
        }
    }
    Err(last)
}

/// Check one grounded episode: reference plan replay and an oracle plan. Returns the oracle's
/// plan length and search time.
fn check_episode(
    reg: &PrimitiveRegistry,
    lib: &Library,
    ci: usize,
    es: &EpisodeStatic,
    st: &SimState,
    budget: &Budget,
) -> (
    Result<usize, String>,
    Result<usize, String>,
    f64,
    &'static str,
) {
    let task = &lib.tasks[lib.combos[ci].task];
    let replayed = replay_reference(reg, task, es, st);
    let t = std::time::Instant::now();
    let limits = budget.limits;
    let report = dynaplan_agents::oracle::plan_with_report(reg, es, st, &budget.search());
    let ms = t.elapsed().as_secs_f64() * 1000.0;
    // The oracle's plan must itself replay to the completed task and an accepted DONE.
    let oracle = match report.plan {
        None => Err(format!(
            "the oracle found no plan: unsolved: {} ({} search nodes, limit {}, depth {})",
            outcome_name(report.outcome),
            report.nodes,
            limits.max_nodes,
            limits.max_depth
        )),
        Some(p) => {
            let texts: Vec<String> = p.iter().map(|a| a.to_string()).collect();
            replay(reg, es, st, &texts)
                .map_err(|e| format!("the oracle's plan does not replay: {e}"))
                .map(|()| p.len())
        }
    };
    (oracle, replayed, ms, outcome_name(report.outcome))
}

/// Like [`validate`], also checking `variants` seeded variants of every combination's scene
/// (variant of episode 0 for seeds 1..=variants): each must ground without falling back to
/// the template, replay its reference plan and be solved by the oracle.
pub fn validate_with(lib: &Library, variants: usize, variation: &SceneVariation) -> Report {
    validate_all(lib, &[], variants, variation)
}

fn row(task: &str, scene: &str) -> ComboReport {
    ComboReport {
        task: task.to_string(),
        scene: scene.to_string(),
        parsed: true,
        safety_compiled: true,
        safety_conditions: 0,
        grounded: false,
        reference_plan_ok: false,
        reference_plan_inserted: 0,
        oracle_ok: false,
        oracle_length: None,
        oracle_outcome: None,
        oracle_ms: 0.0,
        variants_checked: 0,
        variants_ok: 0,
        error: None,
    }
}

/// The reason `validate` gives for a combination whose scene the library does not have.
pub const SCENE_NOT_IN_LIBRARY: &str = "scene not in library";

/// Like [`validate_with`], with rows for the tasks a lenient load left out (`skipped`, see
/// `Library::load_lenient`) and for every combination whose scene is not in the library.
pub fn validate_all(
    lib: &Library,
    skipped: &[TaskLoadError],
    variants: usize,
    variation: &SceneVariation,
) -> Report {
    validate_limited(
        lib,
        skipped,
        variants,
        variation,
        SearchLimits::default(),
        &crate::runner::AppSetup::default(),
    )
}

/// The oracle budget of every search `validate` runs: nodes and depth, and a wall-clock limit
/// per search (None: the node budget only).
#[derive(Clone, Copy, Debug)]
pub struct Budget {
    pub limits: SearchLimits,
    pub time_limit: Option<std::time::Duration>,
}

impl Default for Budget {
    /// 400,000 nodes, depth 30, 30 s per search.
    fn default() -> Self {
        Self {
            limits: SearchLimits::default(),
            time_limit: Some(std::time::Duration::from_secs(30)),
        }
    }
}

impl Budget {
    pub fn search(&self) -> SearchOptions {
        let o = SearchOptions::new(self.limits);
        match self.time_limit {
            Some(t) => o.with_time_guard(t),
            None => o,
        }
    }
}

/// [`validate_all`] with the oracle's search limits: every search of every combination stops
/// at `limits.max_nodes` (and at the default wall-clock guard); an unsolved combination's
/// error says why (`unsolved: budget`, `unsolved: time`, `unsolved: exhausted`). Plans are
/// replayed and searched with the primitives of the engine with `setup`'s plugins.
pub fn validate_limited(
    lib: &Library,
    skipped: &[TaskLoadError],
    variants: usize,
    variation: &SceneVariation,
    limits: SearchLimits,
    setup: &crate::runner::AppSetup,
) -> Report {
    let budget = Budget {
        limits,
        ..Default::default()
    };
    validate_budget(lib, skipped, variants, variation, &budget, setup)
}

/// [`validate_limited`] with a full [`Budget`]. Combinations are checked in parallel on the
/// caller's rayon pool; the rows keep the combinations' order.
pub fn validate_budget(
    lib: &Library,
    skipped: &[TaskLoadError],
    variants: usize,
    variation: &SceneVariation,
    budget: &Budget,
    setup: &crate::runner::AppSetup,
) -> Report {
    use rayon::prelude::*;
    let reg = setup.registry();
    let mut combos: Vec<ComboReport> = (0..lib.combos.len())
        .into_par_iter()
        .map(|ci| check_combo(&reg, lib, ci, variants, variation, budget))
        .collect();
    for e in skipped {
        let mut r = row(&e.task, "");
        r.parsed = e.stage != LoadStage::Bddl;
        r.safety_compiled = false;
        r.error = Some(e.error.to_string());
        combos.push(r);
    }
    for u in &lib.unplaced {
        let task = &lib.tasks[u.task];
        let mut r = row(&task.name, &u.scene);
        r.safety_conditions = task.process.len() + task.termination.len();
        r.error = Some(format!("{SCENE_NOT_IN_LIBRARY}: {}", u.scene));
        combos.push(r);
    }
    Report { combos }
}

/// One combination's row: ground, replay, oracle, and the scene variants.
fn check_combo(
    reg: &PrimitiveRegistry,
    lib: &Library,
    ci: usize,
    variants: usize,
    variation: &SceneVariation,
    budget: &Budget,
) -> ComboReport {
    let limits = budget;
    {
        let c = &lib.combos[ci];
        let task = &lib.tasks[c.task];
        let mut r = row(&task.name, &lib.scenes[c.scene].name);
        r.safety_conditions = task.process.len() + task.termination.len();
        match prepare_episode(lib, &[ci], 0, 0) {
            Err(e) => r.error = Some(e.to_string()),
            Ok(s) => {
                r.grounded = true;
                let (oracle, replayed, ms, outcome) =
                    check_episode(reg, lib, ci, &s.data, &s.init, limits);
                r.oracle_ms = ms;
                r.oracle_outcome = Some(outcome);
                match replayed {
                    Ok(n) => {
                        r.reference_plan_ok = true;
                        r.reference_plan_inserted = n;
                    }
                    Err(e) => r.error = Some(e),
                }
                match oracle {
                    Ok(n) => {
                        r.oracle_ok = true;
                        r.oracle_length = Some(n);
                    }
                    Err(e) => {
                        r.error.get_or_insert(e);
                    }
                }
            }
        }
        if !variation.is_none() {
            for seed in 1..=variants as u64 {
                r.variants_checked += 1;
                let id = dynaplan_core::variant::variant_id(seed, 0);
                let outcome = ground_variant(lib, ci, seed, 0, variation)
                    .map_err(|e| e.to_string())
                    .and_then(|(es, st)| {
                        let (oracle, replayed, _, _) =
                            check_episode(reg, lib, ci, &es, &st, limits);
                        replayed.and(oracle).map(|_| ())
                    });
                match outcome {
                    Ok(()) => r.variants_ok += 1,
                    Err(e) => {
                        r.error.get_or_insert_with(|| {
                            format!("scene variant {id} (seed {seed}): {e}")
                        });
                    }
                }
            }
        }
        r
    }
}
