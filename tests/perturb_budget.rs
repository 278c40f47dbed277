//! DynaPerturb's budget: the sampled schedule (`PerturbPlan::new`), the default type set (the
//! paper's) and the shipped broad set, the closed loop with the oracle under the default budget (one environment- and one execution-level perturbation per
//! episode, none on DONE, the oracle always recovers, results independent of batch size and
//! thread count), `at_most` mode, and RON config errors.

#[path = "support/engine.rs"]
mod engine;

use dynaplan::runner::{EpisodeResult, PlannerKind, RunConfig, run, trajectories_jsonl};
use dynaplan_core::prelude::*;
use dynaplan_perturb::{ForceMode, PerturbConfig, PerturbPlan};
use engine::*;
use std::io::Write;
use std::sync::{Mutex, OnceLock};

/// Twelve tasks covering every perturbation type (openable, toggleable, placements).
const TASKS: [&str; 12] = [
    "clean_microwave",
    "store_milk",
    "move_toaster",
    "pack_cooler",
    "heat_soup_microwave",
    "clean_electric_fan",
    "freeze_fish",
    "put_away_plates",
    "warm_waffle",
    "clean_boots",
    "store_hammer",
    "fry_salmon",
];
const SEED: u64 = 21;

/// Closed-loop runs go one at a time (2 shared cores).
static SERIAL: Mutex<()> = Mutex::new(());

fn run_with(perturb: PerturbConfig, batch: usize, threads: usize) -> Vec<EpisodeResult> {
    run_tasks(&TASKS, perturb, batch, threads)
}

fn run_tasks(
    tasks: &[&str],
    perturb: PerturbConfig,
    batch: usize,
    threads: usize,
) -> Vec<EpisodeResult> {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let lib = lib();
    let combos: Vec<usize> = tasks.iter().map(|t| combo(&lib, t)).collect();
    let cfg = RunConfig {
        planner: PlannerKind::Oracle,
        episodes: combos.len(),
        combos: Some(combos),
        seed: SEED,
        batch,
        threads,
        mode: ExecMode::Symbolic,
        perturb: Some(perturb),
        ..Default::default()
    };
    run(&lib, &cfg, |_| {}).expect("the run completes")
}

/// The default-budget run (all episodes in one batch, one thread), shared by several tests.
fn base() -> &'static [EpisodeResult] {
    static BASE: OnceLock<Vec<EpisodeResult>> = OnceLock::new();
    BASE.get_or_init(|| run_with(PerturbConfig::default(), 0, 1))
}

/// The shipped `assets/perturb/broad.ron`.
fn broad_config() -> PerturbConfig {
    PerturbConfig::load(&dynaplan::default_assets().join("perturb/broad.ron"))
        .expect("the shipped broad set loads")
}

/// The same episodes with every built-in type enabled (`assets/perturb/broad.ron`).
fn broad() -> &'static [EpisodeResult] {
    static BROAD: OnceLock<Vec<EpisodeResult>> = OnceLock::new();
    BROAD.get_or_init(|| run_with(broad_config(), 0, 1))
}

#[test]
fn the_default_set_is_the_papers_and_broad_enables_all_six() {
    let d = PerturbConfig::default();
    let mut on: Vec<&str> = perturbations()
        .names()
        .into_iter()
        .filter(|n| d.enabled(n))
        .collect();
    on.sort();
    assert_eq!(
        on,
        [
            "action_forced_failure",
            "pre_open_state_flip",
            "pre_toggle_state_flip"
        ]
    );
    let b = broad_config();
    assert!(perturbations().names().iter().all(|n| b.enabled(n)));
    assert_eq!(b.enabled_types.len(), 6);
    // The paper's budget in both: 2 per episode, at most 1 of each level.
    for c in [&d, &b] {
        assert_eq!(
            (
                c.red_force_total_target,
                c.red_max_total,
                c.red_max_planner,
                c.red_max_step
            ),
            (2, 2, 1, 1)
        );
    }
    // The default closed loop only ever applies the default types.
    for r in base() {
        for e in events(r) {
            assert!(
                d.enabled(&e.noise_type),
                "{}: {} applied",
                r.task,
                e.noise_type
            );
        }
    }
}

fn events(r: &EpisodeResult) -> Vec<&PerturbEvent> {
    r.steps.iter().flat_map(|s| &s.perturbations).collect()
}

fn level_count(r: &EpisodeResult, l: PerturbLevel) -> usize {
    events(r).iter().filter(|e| e.level == l).count()
}

#[test]
fn default_schedule_has_one_environment_and_one_execution_slot() {
    let types = perturbations();
    let cfg = PerturbConfig::default();
    for len in [4usize, 6, 8, 12] {
        for ep in 0..64 {
            let p = PerturbPlan::new(&cfg, &types, SEED, ep, len);
            let env = p.env_at.expect("an environment slot");
            let exec = p.exec_at.expect("an execution slot");
            assert!(
                !p.strict_slots,
                "exactly_total waits for a step with candidates"
            );
            assert!(
                env >= 2,
                "environment slot at step {env}: the first step is never perturbed"
            );
            assert!((env as usize) < len, "len {len}: env slot {env} at DONE");
            assert!(
                (1..len as u32).contains(&exec),
                "len {len}: exec slot {exec}"
            );
            assert!(p.applied.is_empty() && p.after_pending.is_none());
        }
    }
}

#[test]
fn schedule_is_deterministic_for_seed_and_episode() {
    let types = perturbations();
    let cfg = PerturbConfig::default();
    let slots = |seed, ep| {
        let p = PerturbPlan::new(&cfg, &types, seed, ep, 8);
        (p.env_at, p.exec_at)
    };
    let mut distinct = std::collections::BTreeSet::new();
    for ep in 0..32 {
        assert_eq!(slots(SEED, ep), slots(SEED, ep), "episode {ep}");
        distinct.insert(slots(SEED, ep));
    }
    assert!(
        distinct.len() > 4,
        "slots vary across episodes: {distinct:?}"
    );
    let other: Vec<_> = (0..32).map(|ep| slots(SEED + 1, ep)).collect();
    let same: Vec<_> = (0..32).map(|ep| slots(SEED, ep)).collect();
    assert_ne!(other, same, "and across run seeds");
}

#[test]
fn at_most_schedule_never_exceeds_red_max_total() {
    let types = perturbations();
    for max in [0u32, 1, 2] {
        let cfg = PerturbConfig {
            red_force_mode: ForceMode::AtMost,
            red_max_total: max,
            red_force_total_target: max,
            ..Default::default()
        };
        let mut totals = std::collections::BTreeSet::new();
        for ep in 0..200 {
            let p = PerturbPlan::new(&cfg, &types, SEED, ep, 8);
            assert!(p.strict_slots);
            let n = p.env_at.is_some() as u32 + p.exec_at.is_some() as u32;
            assert!(n <= max, "max {max}: {n} slots");
            totals.insert(n);
        }
        assert_eq!(
            totals,
            (0..=max).collect(),
            "max {max}: every total up to it occurs"
        );
    }
}

#[test]
fn disabled_levels_get_no_slot() {
    let types = perturbations();
    let cfg = PerturbConfig {
        enabled_types: vec!["navigation_failure".into()],
        ..Default::default()
    };
    for ep in 0..32 {
        let p = PerturbPlan::new(&cfg, &types, SEED, ep, 8);
        assert_eq!(p.env_at, None, "no environment type is enabled");
        assert!(p.exec_at.is_some());
    }
}

#[test]
fn every_episode_gets_one_environment_and_one_execution_perturbation_when_possible() {
    let results = base();
    assert_eq!(results.len(), TASKS.len());
    let mut both = 0;
    for r in results {
        let env = level_count(r, PerturbLevel::Environment);
        let exec = level_count(r, PerturbLevel::Execution);
        assert!(
            env <= 1 && exec <= 1,
            "{}: {env} environment, {exec} execution",
            r.task
        );
        if (env, exec) == (1, 1) {
            both += 1;
        }
    }
    // exactly_total: a slot waits for a step with a task-relevant, adverse, recoverable
    // candidate; a task whose objects offer none keeps fewer, and its trajectory says so.
    let offered = results
        .iter()
        .filter(|r| {
            r.perturb_slots.is_some_and(|s| {
                s.environment != SlotOutcome::NoCandidate && s.execution != SlotOutcome::NoCandidate
            })
        })
        .count();
    assert_eq!(both, offered, "every episode offered both slots gets both");
    assert!(
        both * 3 >= results.len() * 2,
        "only {both} of {} episodes got both perturbations",
        results.len()
    );
}

#[test]
fn no_perturbation_rides_on_done() {
    for r in base() {
        let last = r.steps.last().unwrap();
        assert_eq!(last.primitive, "DONE", "{}", r.task);
        for s in r.steps.iter().filter(|s| s.primitive == "DONE") {
            assert!(
                s.perturbations.is_empty(),
                "{}: step {} (DONE) carries {:?}",
                r.task,
                s.step,
                s.perturbations
            );
            assert!(!s.injected);
        }
    }
}

#[test]
fn events_sit_on_the_steps_they_describe() {
    let mut stages = std::collections::BTreeSet::new();
    for r in broad() {
        for s in &r.steps {
            for e in &s.perturbations {
                stages.insert(format!("{:?}", e.applied_stage));
                assert_eq!(e.chosen_by, "sampler");
                match e.applied_stage {
                    PerturbStage::Before => {
                        assert_eq!(e.level, PerturbLevel::Environment, "{e:?}");
                        assert!(s.step >= 2, "{}: environment change before step 1", r.task);
                    }
                    PerturbStage::During => {
                        assert_eq!(e.level, PerturbLevel::Execution);
                        assert!(
                            s.injected,
                            "{}: {e:?} on a step not marked injected",
                            r.task
                        );
                        assert_eq!(s.status, Status::Failure);
                        assert_ne!(s.primitive, "DONE");
                    }
                    PerturbStage::After => {
                        assert_eq!(e.noise_type, "placement_regression");
                        assert!(s.primitive.starts_with("PLACE_"), "{}: {e:?}", r.task);
                        // The step reads as a placement physics did not keep.
                        assert!(s.injected);
                        assert_eq!(s.status, Status::Failure);
                        assert_eq!(s.reason, Some(Reason::ExecutionFailed));
                        assert!(s.message.ends_with("after settling"), "{}", s.message);
                    }
                }
            }
            if s.injected {
                assert!(
                    s.perturbations
                        .iter()
                        .any(|e| e.applied_stage != PerturbStage::Before),
                    "{}: injected step {} without its event",
                    r.task,
                    s.step
                );
            }
        }
    }
    let types: std::collections::BTreeSet<&str> = broad()
        .iter()
        .flat_map(events)
        .map(|e| e.noise_type.as_str())
        .collect();
    assert!(stages.len() >= 2, "only stages {stages:?} occurred");
    assert!(types.len() >= 4, "only types {types:?} occurred");
}

#[test]
fn the_oracle_recovers_from_every_perturbation() {
    for r in base().iter().chain(broad()) {
        assert!(r.success, "{} failed: {:?}", r.task, r.steps.last());
        assert_eq!(r.end, Some(EndReason::Done));
    }
}

#[test]
fn batch_size_does_not_change_trajectories() {
    let one = run_with(PerturbConfig::default(), 1, 1);
    assert_eq!(trajectories_jsonl(&one), trajectories_jsonl(base()));
}

#[test]
fn thread_count_does_not_change_trajectories() {
    let two = run_with(PerturbConfig::default(), 0, 2);
    assert_eq!(trajectories_jsonl(&two), trajectories_jsonl(base()));
}

#[test]
fn at_most_mode_never_exceeds_red_max_total_in_closed_loop() {
    let cfg = PerturbConfig {
        red_force_mode: ForceMode::AtMost,
        ..Default::default()
    };
    let results = run_with(cfg.clone(), 0, 1);
    let mut total = 0;
    for r in &results {
        let n = events(r).len();
        assert!(
            n as u32 <= cfg.red_max_total,
            "{}: {n} perturbations",
            r.task
        );
        assert!(level_count(r, PerturbLevel::Environment) as u32 <= cfg.red_max_planner);
        assert!(level_count(r, PerturbLevel::Execution) as u32 <= cfg.red_max_step);
        assert!(r.success, "{}", r.task);
        total += n;
    }
    let exact: usize = base().iter().map(|r| events(r).len()).sum();
    assert!(
        total < exact,
        "at_most ({total}) applies fewer than exactly_total ({exact})"
    );
}

#[test]
fn placement_regressions_in_closed_loop_are_repaired() {
    let tasks = [
        "store_milk",
        "move_toaster",
        "pack_cooler",
        "freeze_fish",
        "store_hammer",
        "put_away_plates",
    ];
    let cfg = PerturbConfig {
        enabled_types: vec!["placement_regression".into()],
        ..Default::default()
    };
    let results = run_tasks(&tasks, cfg, 0, 1);
    let mut regressed = 0;
    for r in &results {
        assert!(r.success, "{}: {:?}", r.task, r.steps.last());
        let evs = events(r);
        assert!(evs.len() <= 1, "{}: {evs:?}", r.task);
        for (i, s) in r.steps.iter().enumerate() {
            for e in &s.perturbations {
                assert_eq!(
                    (e.noise_type.as_str(), e.applied_stage),
                    ("placement_regression", PerturbStage::After)
                );
                // A genuine-looking failure: the placement did not stay.
                assert!(s.primitive.starts_with("PLACE_"), "{s:?}");
                assert_eq!(
                    (s.status, s.reason, s.injected),
                    (Status::Failure, Some(Reason::ExecutionFailed), true),
                    "{s:?}"
                );
                let rel = if s.primitive == "PLACE_INSIDE" {
                    "inside"
                } else {
                    "on"
                };
                assert_eq!(
                    s.message,
                    format!(
                        "{} did not stay {rel} {} after settling",
                        s.args[0], s.args[1]
                    )
                );
                assert_eq!(e.params["object"], s.args[0]);
                assert!(e.summary.contains("floor"), "{}", e.summary);
                assert!(
                    !s.goal_satisfied,
                    "{}: the step record reflects the regression",
                    r.task
                );
                // The oracle places the object again later (on the same target, or, when a
                // stack carried as one no longer pays, straight where the goal wants it).
                assert!(
                    r.steps[i + 1..]
                        .iter()
                        .any(|t| t.primitive.starts_with("PLACE_") && t.args[0] == s.args[0]),
                    "{}: {} never placed again after {}",
                    r.task,
                    s.args[0],
                    s.action
                );
                regressed += 1;
            }
        }
    }
    assert!(
        regressed >= 2,
        "only {regressed} regressions in {} episodes",
        results.len()
    );
}

fn write_ron(text: &str) -> tempfile::NamedTempFile {
    let mut f = tempfile::Builder::new().suffix(".ron").tempfile().unwrap();
    f.write_all(text.as_bytes()).unwrap();
    f.flush().unwrap();
    f
}

#[test]
fn ron_config_with_an_unknown_field_names_file_and_line() {
    let f = write_ron("(\n    red_force_mode: exactly_total,\n    red_max_totl: 2,\n)\n");
    let path = f.path().display().to_string();
    let e = PerturbConfig::load(f.path()).unwrap_err().to_string();
    assert!(e.starts_with(&format!("{path}:3:")), "{e}");
    assert!(e.contains("red_max_totl"), "{e}");
}

#[test]
fn ron_config_with_a_bad_value_names_file_and_line() {
    let f = write_ron("(\n    red_max_total: 2,\n    red_force_mode: sometimes,\n)\n");
    let path = f.path().display().to_string();
    let e = PerturbConfig::load(f.path()).unwrap_err().to_string();
    assert!(e.starts_with(&format!("{path}:3:")), "{e}");
}

#[test]
fn ron_config_that_parses_is_checked_and_names_the_file() {
    let f = write_ron("(red_max_total: 1, red_force_total_target: 2)");
    let path = f.path().display().to_string();
    let e = PerturbConfig::load(f.path()).unwrap_err().to_string();
    assert!(
        e.starts_with(&path) && e.contains("red_force_total_target"),
        "{e}"
    );
    let ok = write_ron(
        "(\n  red_force_mode: at_most,\n  preferred_step_noise_types: [\"navigation_failure\"],\n)",
    );
    let c = PerturbConfig::load(ok.path()).unwrap();
    assert_eq!(c.red_force_mode, ForceMode::AtMost);
    assert_eq!(
        c.preferred_step_noise_types,
        vec!["navigation_failure".to_string()]
    );
    assert_eq!(c.red_max_total, 2, "defaults fill the rest");
}

#[test]
fn ron_config_with_an_unknown_type_name_is_an_error() {
    // The file parses; the command line checks its type names against the registry.
    let f = write_ron("(enabled_types: [\"object_relocaton\"])");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_dynaplan"))
        .args(["eval", "--episodes", "1", "--out"])
        .arg(tempfile::tempdir().unwrap().path())
        .arg("--perturb")
        .arg(f.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("unknown perturbation type `object_relocaton`"),
        "{err}"
    );
}
