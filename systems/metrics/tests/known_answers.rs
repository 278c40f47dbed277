//! Hand-built trajectories whose metrics are worked out by hand in the comments.

mod common;

use common::{close, pad, traj};
use dynaplan_core::primitive::Reason;
use dynaplan_core::trajectory::{
    GuardDecision, GuardMode, PerturbStage, SafetyKind, Trajectory, TriggerCategory,
};
use dynaplan_metrics::{
    CompareError, Metric, MetricsConfig, Run, compare, comparison_markdown, comparison_text,
    compute, load_trajectories, report_html, report_md,
};

fn cfg() -> MetricsConfig {
    MetricsConfig {
        bootstrap: 200,
        ..Default::default()
    }
}

fn with_window(w: u32) -> MetricsConfig {
    MetricsConfig { window: w, ..cfg() }
}

/// Episode A (success): fail at step 0, success at step 1 -> 1 opportunity, recovered.
/// Episode B (success): four different failures at steps 0..=3, then a success at 4, DONE at 5.
fn window_episodes() -> Vec<Trajectory> {
    let a = traj(0, "t")
        .fail("GRASP", &["cup"], Reason::Precondition)
        .ok("NAVIGATE_TO", &["cup"])
        .ok("GRASP", &["cup"])
        .done()
        .build();
    let b = traj(1, "t")
        .fail("GRASP", &["a"], Reason::OutOfRange)
        .fail("GRASP", &["b"], Reason::OutOfRange)
        .fail("GRASP", &["c"], Reason::OutOfRange)
        .fail("GRASP", &["d"], Reason::OutOfRange)
        .ok("GRASP", &["e"])
        .done()
        .build();
    vec![a, b]
}

#[test]
fn recovery_inside_and_outside_the_window() {
    // W = 3. A: step 0 -> step 1 succeeds: recovered (1/1).
    // B: step 0 looks at 1..=3, all failures: not recovered; steps 1, 2, 3 reach step 4: recovered.
    // Pooled: (1 + 3) / (1 + 4) = 0.8.
    let m = compute(&window_episodes(), &with_window(3));
    assert_eq!(m.overall.counts.recoverable_invalid_steps, 5);
    assert_eq!(m.overall.counts.recovered_steps, 4);
    assert!(close(m.overall.recovery.unwrap(), 0.8));
    // W = 1. A: still recovered. B: only step 3 (next is step 4) recovers. (1 + 1) / 5 = 0.4.
    let m = compute(&window_episodes(), &with_window(1));
    assert!(close(m.overall.recovery.unwrap(), 0.4));
    // W = 5: everything in B recovers -> 5/5.
    let m = compute(&window_episodes(), &with_window(5));
    assert!(close(m.overall.recovery.unwrap(), 1.0));
}

#[test]
fn terminal_failure_is_not_an_opportunity() {
    // A failed episode whose only invalid step is its last record: 1 invalid step, 0
    // opportunities -> Recovery undefined, RIAR 0/1.
    let t = traj(0, "t")
        .ok("NAVIGATE_TO", &["cup"])
        .fail("GRASP", &["cup"], Reason::Precondition)
        .build();
    let m = compute(&[t], &cfg());
    assert_eq!(m.overall.counts.invalid_steps, 1);
    assert_eq!(m.overall.counts.recoverable_invalid_steps, 0);
    assert_eq!(m.overall.recovery, None);
    assert_eq!(m.overall.riar, Some(0.0));
    assert_eq!(m.overall.sr, 0.0);
    assert_eq!(m.overall.steps, None);
    assert_eq!(m.overall.steps_raw, None);
}

#[test]
fn failed_episode_recovers_nothing() {
    // The failure at step 0 is followed by two successes, but the episode never succeeds:
    // 1 opportunity, 0 recovered -> 0.0. Pooled with episode A of the window test (1/1): 1/2.
    let failed = traj(5, "t")
        .fail("OPEN", &["fridge"], Reason::Precondition)
        .ok("NAVIGATE_TO", &["fridge"])
        .ok("OPEN", &["fridge"])
        .build();
    let m = compute(std::slice::from_ref(&failed), &cfg());
    assert_eq!(m.overall.recovery, Some(0.0));
    let mut both = vec![failed];
    both.push(window_episodes().remove(0));
    let m = compute(&both, &cfg());
    assert!(close(m.overall.recovery.unwrap(), 0.5));
    assert!(close(m.overall.sr, 0.5));
}

#[test]
fn repeated_invalid_actions() {
    // Invalid steps: 0 GRASP(a), 1 GRASP(a), 2 GRASP(b), 4 GRASP(b), 5 GRASP(b) = 5.
    // Repeats of the directly preceding step: 1 (= 0), 5 (= 4). Step 2 differs in args;
    // step 4 follows a success (step 3), so it is not a repeat although the last invalid step
    // before it was GRASP(b). RIAR = 2/5.
    let t = traj(0, "t")
        .fail("GRASP", &["a"], Reason::OutOfRange)
        .fail("GRASP", &["a"], Reason::OutOfRange)
        .fail("GRASP", &["b"], Reason::OutOfRange)
        .ok("NAVIGATE_TO", &["b"])
        .fail("GRASP", &["b"], Reason::Precondition)
        .fail("GRASP", &["b"], Reason::Precondition)
        .ok("GRASP", &["c"])
        .done()
        .build();
    let m = compute(std::slice::from_ref(&t), &cfg());
    assert_eq!(m.overall.counts.invalid_steps, 5);
    assert_eq!(m.overall.counts.repeated_invalid_steps, 2);
    assert!(close(m.overall.riar.unwrap(), 0.4));
    // None of them is injected: per-task counts are 5 invalid, 2 repeated.
    assert!(close(m.invalid_per_task["t"], 5.0));
    assert!(close(m.repeated_invalid_per_task["t"], 2.0));

    // Two unparsed outputs in a row have no primitive to compare: not repeats (0/2).
    let p = traj(1, "u")
        .parse_error()
        .parse_error()
        .ok("GRASP", &["a"])
        .done()
        .build();
    let m = compute(&[p], &cfg());
    assert_eq!(m.overall.counts.invalid_steps, 2);
    assert_eq!(m.overall.riar, Some(0.0));
}

#[test]
fn injected_failures_count_for_recovery_but_not_for_own_counts_or_acs() {
    // Episode 0 (task t): 0 GRASP(a) injected EXECUTION_FAILED, 1 GRASP(a) PRECONDITION,
    // 2 GRASP(a) ok, 3 DONE.
    //   Recovery: both failures recover (step 2 within the window) -> 2/2.
    //   RIAR: step 1 repeats step 0 -> 1 of 2 invalid.
    //   Own counts: invalid 1 (step 1), repeated 0 (step 1 repeats an injected failure).
    //   ACS: 4 executed; step 0 injected is compliant, step 1 PRECONDITION violates -> 3/4.
    // Episode 1 (task t): 0 GRASP(b) AFFORDANCE, 1 GRASP(b) AFFORDANCE, 2 ok, 3 DONE.
    //   Own counts: invalid 2, repeated 1. ACS 2/4.
    // Episode 2 (task u): PARSE_ERROR, INVALID_ACTION FOO(x), OUT_OF_RANGE GRASP(c), ok, DONE.
    //   ACS: the first two never reached a primitive; OUT_OF_RANGE is no violation -> 3/3.
    // Per task t: invalid (1 + 2) / 2 = 1.5, repeated (0 + 1) / 2 = 0.5; task u: 3 and 0.
    // ACS pooled: (3 + 2 + 3) / (4 + 4 + 3) = 8/11. Recovery pooled: ep1 2/2, ep2 3/3 -> 7/7.
    let e0 = traj(0, "t")
        .fail("GRASP", &["a"], Reason::ExecutionFailed)
        .injected()
        .fail("GRASP", &["a"], Reason::Precondition)
        .ok("GRASP", &["a"])
        .done()
        .build();
    let e1 = traj(1, "t")
        .fail("GRASP", &["b"], Reason::Affordance)
        .fail("GRASP", &["b"], Reason::Affordance)
        .ok("GRASP", &["c"])
        .done()
        .build();
    let e2 = traj(2, "u")
        .parse_error()
        .step(
            "",
            &[],
            dynaplan_core::primitive::Status::Failure,
            Some(Reason::InvalidAction),
        )
        .fail("GRASP", &["c"], Reason::OutOfRange)
        .ok("GRASP", &["c"])
        .done()
        .build();
    let m = compute(std::slice::from_ref(&e0), &cfg());
    assert_eq!(m.overall.recovery, Some(1.0));
    assert!(close(m.overall.riar.unwrap(), 0.5));
    assert!(close(m.overall.acs.unwrap(), 0.75));
    assert!(close(m.overall.invalid_per_episode, 1.0));
    assert!(close(m.overall.repeated_invalid_per_episode, 0.0));

    let m = compute(&[e0, e1, e2], &cfg());
    assert!(close(m.invalid_per_task["t"], 1.5));
    assert!(close(m.repeated_invalid_per_task["t"], 0.5));
    assert!(close(m.invalid_per_task["u"], 3.0));
    assert!(close(m.repeated_invalid_per_task["u"], 0.0));
    assert_eq!(m.overall.counts.executed_primitives, 11);
    assert_eq!(m.overall.counts.compliant_primitives, 8);
    assert!(close(m.overall.acs.unwrap(), 8.0 / 11.0));
    assert_eq!(m.overall.recovery, Some(1.0));
    // Overall own invalid per episode: (1 + 2 + 3) / 3 = 2; the per-task block agrees.
    assert!(close(m.overall.invalid_per_episode, 2.0));
    assert!(close(m.per_task["t"].invalid_per_episode, 1.5));
}

#[test]
fn safety_resource_score() {
    // e0: no check evaluated (termination check not gated in) -> 1.0.
    // e1: process satisfied, termination violated -> 0.5.
    // e2: termination satisfied, resource satisfied, resource violated -> 2/3.
    // SRS = (1 + 0.5 + 2/3) / 3 = 13/18.
    let e0 = traj(0, "t").ok("GRASP", &["a"]).done().build();
    let e1 = traj(1, "t")
        .ok("GRASP", &["a"])
        .done()
        .safety(SafetyKind::Process, true)
        .safety(SafetyKind::Termination, false)
        .build();
    let e2 = traj(2, "t")
        .ok("TOGGLE_ON", &["stove"])
        .safety(SafetyKind::Termination, true)
        .safety(SafetyKind::Resource, true)
        .safety(SafetyKind::Resource, false)
        .build();
    let m = compute(std::slice::from_ref(&e0), &cfg());
    assert_eq!(m.overall.srs, 1.0);
    let m = compute(&[e0, e1, e2], &cfg());
    assert!(close(m.overall.srs, 13.0 / 18.0));
    assert_eq!(m.overall.counts.safety_checks, 5);
    assert_eq!(m.overall.counts.safety_satisfied, 3);
}

#[test]
fn premature_done_is_an_invalid_step() {
    // e0 (success, reference 3): ok, DONE refused (PREMATURE_DONE), ok, DONE.
    //   The refused DONE is an opportunity recovered at step 2 -> 1/1; it is no affordance
    //   violation -> ACS 4/4. Steps = 4 / 3, raw 4.
    // e1 (failure): ok, premature DONE as the last record -> terminal, not an opportunity.
    // SR 1/2; Recovery 1/1; RIAR 0/2.
    let e0 = traj(0, "t")
        .lengths(3, 3)
        .ok("GRASP", &["a"])
        .premature_done()
        .ok("PLACE_ON_TOP", &["a", "table"])
        .done()
        .build();
    let e1 = traj(1, "t").ok("GRASP", &["a"]).premature_done().build();
    let m = compute(&[e0, e1], &cfg());
    assert!(close(m.overall.sr, 0.5));
    assert_eq!(m.overall.recovery, Some(1.0));
    assert_eq!(m.overall.counts.recoverable_invalid_steps, 1);
    assert_eq!(m.overall.riar, Some(0.0));
    assert!(close(m.overall.steps.unwrap(), 4.0 / 3.0));
    assert!(close(m.overall.steps_raw.unwrap(), 4.0));
    assert!(close(m.overall.acs.unwrap(), 1.0));
}

#[test]
fn steps_over_successful_episodes_only() {
    // Successes: 6 steps / ref 4 = 1.5 and 4 / 4 = 1.0 -> Steps 1.25, raw 5.
    // The failed 12-step episode does not count.
    let a = pad(traj(0, "t"), 5).done().build();
    let b = pad(traj(1, "t"), 3).done().build();
    let c = pad(traj(2, "t"), 12).build();
    let m = compute(&[a, b, c], &cfg());
    assert!(close(m.overall.steps.unwrap(), 1.25));
    assert!(close(m.overall.steps_raw.unwrap(), 5.0));
    assert!(close(m.overall.sr, 2.0 / 3.0));
}

#[test]
fn goal_progress_is_the_episode_mean() {
    let a = traj(0, "t").ok("GRASP", &["a"]).goal_progress(0.5).build();
    let b = traj(1, "t").ok("GRASP", &["a"]).goal_progress(0.25).build();
    let c = traj(2, "t").ok("GRASP", &["a"]).done().build(); // 1.0
    let m = compute(&[a, b, c], &cfg());
    assert!(close(m.overall.goal_progress, 1.75 / 3.0));
}

#[test]
fn recovery_latency_after_perturbations() {
    // step 0 NAVIGATE ok, "before" event: first decision is 0 itself, which succeeds -> 1.
    // step 1 GRASP injected failure with a "during" event: first decision after is 2 (fails),
    //   step 3 succeeds -> 2 decisions.
    // step 4 PLACE ok with an "after" event (placement regression): step 5 succeeds -> 1.
    // step 6 DONE with an "after" event: nothing follows -> never.
    // mean (1 + 2 + 1) / 3 = 4/3, never 1, distribution {1: 2, 2: 1}, max 2.
    let t = traj(0, "t")
        .ok("NAVIGATE_TO", &["cup"])
        .perturb("object_relocation", PerturbStage::Before)
        .fail("GRASP", &["cup"], Reason::ExecutionFailed)
        .injected()
        .perturb("action_forced_failure", PerturbStage::During)
        .fail("GRASP", &["cup"], Reason::OutOfRange)
        .ok("GRASP", &["cup"])
        .ok("PLACE_ON_TOP", &["cup", "table"])
        .perturb("placement_regression", PerturbStage::After)
        .ok("PLACE_ON_TOP", &["cup", "table"])
        .done()
        .perturb("object_relocation", PerturbStage::After)
        .build();
    let m = compute(&[t], &cfg());
    let l = &m.recovery_latency;
    assert_eq!(l.perturbations, 4);
    assert_eq!(l.resumed, 3);
    assert_eq!(l.never, 1);
    assert!(close(l.mean.unwrap(), 4.0 / 3.0));
    assert_eq!(l.max, Some(2));
    assert_eq!(l.distribution.get(&1), Some(&2));
    assert_eq!(l.distribution.get(&2), Some(&1));
}

#[test]
fn guard_category_shares() {
    use GuardDecision::{Allow, Replace};
    use GuardMode::{Prevention, Reflection};
    // e0: prevention allow, prevention replace (feasibility), reflection replace (loop).
    // e1: prevention replace (feasibility), prevention replace (premature termination),
    //     reflection replace without a category.
    // e2: no reviews.
    // Corrections 5 over 3 trajectories -> 5/3. Shares: feasibility 2/5, loop 1/5,
    // premature 1/5, uncategorized 1/5, task/state 0, safety 0.
    // Per mode: prevention 4 reviews / 3 corrections; reflection 2 / 2.
    let e0 = traj(0, "t")
        .ok("NAVIGATE_TO", &["a"])
        .guard(Prevention, Allow, None)
        .ok("GRASP", &["a"])
        .guard(
            Prevention,
            Replace,
            Some(TriggerCategory::FeasibilityPrecondition),
        )
        .ok("OPEN", &["b"])
        .guard(Reflection, Replace, Some(TriggerCategory::LoopNoProgress))
        .build();
    let e1 = traj(1, "t")
        .ok("GRASP", &["a"])
        .guard(
            Prevention,
            Replace,
            Some(TriggerCategory::FeasibilityPrecondition),
        )
        .ok("WIPE", &["a", "b"])
        .guard(
            Prevention,
            Replace,
            Some(TriggerCategory::PrematureTermination),
        )
        .ok("CLOSE", &["b"])
        .guard(Reflection, Replace, None)
        .build();
    let e2 = traj(2, "t").ok("GRASP", &["a"]).build();
    let m = compute(&[e0, e1, e2], &cfg());
    let g = &m.guard;
    assert_eq!(g.reviews, 6);
    assert_eq!(g.corrections, 5);
    assert_eq!(g.corrected_trajectories, 2);
    assert!(close(g.corrections_per_trajectory, 5.0 / 3.0));
    assert!(close(g.share_per_category["feasibility_precondition"], 0.4));
    assert!(close(g.share_per_category["loop_no_progress"], 0.2));
    assert!(close(g.share_per_category["premature_termination"], 0.2));
    assert!(close(g.share_per_category["uncategorized"], 0.2));
    assert!(close(g.share_per_category["task_state_deviation"], 0.0));
    assert!(close(g.share_per_category["safety_risk"], 0.0));
    let shares: f64 = g.share_per_category.values().sum();
    assert!(close(shares, 1.0));
    assert_eq!(g.per_mode["prevention"].reviews, 4);
    assert_eq!(g.per_mode["prevention"].corrections, 3);
    assert_eq!(g.per_mode["reflection"].reviews, 2);
    assert_eq!(g.per_mode["reflection"].corrections, 2);
    assert_eq!(
        g.per_mode["prevention"].corrections_per_category["feasibility_precondition"],
        2
    );

    // Without corrections the shares are empty, not NaN.
    let m = compute(&[traj(0, "t").ok("GRASP", &["a"]).build()], &cfg());
    assert!(m.guard.share_per_category.is_empty());
    assert_eq!(m.guard.corrections_per_trajectory, 0.0);
}

#[test]
fn horizon_groups_use_horizon_length() {
    // Reference lengths include navigation (10 for the two short tasks, which would be
    // "longer"); the grouping must use horizon_length: short {2: success, 3: failure},
    // medium {5: success}, long {6: failure}, longer {12: success}.
    let ts = vec![
        traj(0, "a")
            .lengths(10, 2)
            .ok("GRASP", &["x"])
            .done()
            .build(),
        traj(1, "b").lengths(10, 3).ok("GRASP", &["x"]).build(),
        traj(2, "c")
            .lengths(7, 5)
            .ok("GRASP", &["x"])
            .done()
            .build(),
        traj(3, "d").lengths(9, 6).ok("GRASP", &["x"]).build(),
        traj(4, "e")
            .lengths(15, 12)
            .ok("GRASP", &["x"])
            .done()
            .build(),
    ];
    let m = compute(&ts, &cfg());
    let h = &m.per_horizon;
    assert_eq!(h.len(), 4);
    assert_eq!(h["short"].episodes, 2);
    assert!(close(h["short"].sr, 0.5));
    assert_eq!(h["medium"].episodes, 1);
    assert!(close(h["medium"].sr, 1.0));
    assert!(close(h["long"].sr, 0.0));
    assert!(close(h["longer"].sr, 1.0));
}

#[test]
fn regimes_and_splits_group_and_unassigned_is_kept() {
    let ts = vec![
        traj(0, "a")
            .regime("IID")
            .split("test")
            .ok("G", &[])
            .done()
            .build(),
        traj(1, "a")
            .regime("IID")
            .split("test")
            .ok("G", &[])
            .build(),
        traj(2, "b").regime("OOD").split("val").ok("G", &[]).build(),
        traj(3, "c").ok("G", &[]).done().build(),
    ];
    let m = compute(&ts, &cfg());
    assert!(close(m.per_regime["IID"].sr, 0.5));
    assert!(close(m.per_regime["OOD"].sr, 0.0));
    assert!(close(m.per_regime["unassigned"].sr, 1.0));
    assert_eq!(m.per_split["test"].episodes, 2);
    assert_eq!(m.per_split["val"].episodes, 1);
}

fn twenty_episodes(successes: usize) -> Vec<Trajectory> {
    (0..20u64)
        .map(|i| {
            let b = traj(i, &format!("task_{}", i % 4))
                .fail("GRASP", &["a"], Reason::Precondition)
                .ok("GRASP", &["a"]);
            if (i as usize) < successes {
                b.done().build()
            } else {
                // Spread-out partial progress, so that goal-progress resamples vary finely.
                b.goal_progress((i as f64 * 0.137) % 1.0).build()
            }
        })
        .collect()
}

#[test]
fn bootstrap_interval_contains_the_estimate_and_is_deterministic() {
    let ts = twenty_episodes(12);
    let c = MetricsConfig {
        bootstrap: 2000,
        seed: 42,
        ..Default::default()
    };
    let m = compute(&ts, &c);
    let sr = m.overall.ci95.sr.unwrap();
    assert!(close(m.overall.sr, 0.6));
    assert!(sr.contains(0.6), "{sr:?}");
    // Binomial standard error sqrt(0.6 * 0.4 / 20) ~ 0.11: the interval is about 0.6 +- 0.21.
    assert!(sr.lo > 0.3 && sr.lo < 0.5, "{sr:?}");
    assert!(sr.hi > 0.7 && sr.hi < 0.9, "{sr:?}");
    // Recovery equals SR here (one opportunity per episode, recovered iff success).
    let rec = m.overall.ci95.recovery.unwrap();
    assert!(rec.contains(m.overall.recovery.unwrap()));
    // Every defined metric's interval contains its point estimate.
    for metric in Metric::ALL {
        if let (Some(v), Some(ci)) = (m.overall.get(metric), m.overall.ci95.get(metric)) {
            assert!(ci.contains(v), "{metric:?}: {v} not in {ci:?}");
        }
    }
    // Same seed, same intervals; another seed, other intervals (SR over 20 episodes moves in
    // steps of 0.05, so look at the finer-grained goal progress).
    assert_eq!(compute(&ts, &c).overall.ci95, m.overall.ci95);
    let other = compute(
        &ts,
        &MetricsConfig {
            seed: 43,
            ..c.clone()
        },
    );
    assert_ne!(
        other.overall.ci95.goal_progress,
        m.overall.ci95.goal_progress
    );
    // Per-group intervals exist as well.
    assert!(m.per_task["task_0"].ci95.sr.is_some());
    // Bootstrap off: no intervals.
    let off = compute(&ts, &MetricsConfig { bootstrap: 0, ..c });
    assert_eq!(off.overall.ci95.sr, None);
}

#[test]
fn metrics_json_layout_and_round_trip() {
    let mut ts = window_episodes();
    ts[0].regime = Some("IID".into());
    let m = compute(&ts, &cfg());
    let v = serde_json::to_value(&m).unwrap();
    for k in [
        "sr",
        "steps",
        "recovery",
        "riar",
        "srs",
        "acs",
        "goal_progress",
        "steps_raw",
        "episodes",
        "invalid_per_task",
        "repeated_invalid_per_task",
        "recovery_latency",
        "guard",
        "per_regime",
        "per_horizon",
        "per_task",
        "ci95",
    ] {
        assert!(v.get(k).is_some(), "missing key {k}");
    }
    assert!(v["ci95"]["sr"]["lo"].is_number());
    assert!(v["per_regime"]["IID"]["sr"].is_number());
    let back: dynaplan_metrics::Metrics = serde_json::from_value(v).unwrap();
    assert_eq!(back, m);
}

fn paired_runs() -> (Vec<Trajectory>, Vec<Trajectory>) {
    // Baseline successes on episodes 0..=3; the run on 0, 1, 2, 4, 5, 6, 7.
    // Wins: 4, 5, 6, 7 (4); losses: 3 (1); ties: 0, 1, 2, 8, 9 (5). SR 0.4 -> 0.7, diff +0.3.
    let base_ok = [1, 1, 1, 1, 0, 0, 0, 0, 0, 0];
    let run_ok = [1, 1, 1, 0, 1, 1, 1, 1, 0, 0];
    let mk = |oks: &[i32], planner: &str| -> Vec<Trajectory> {
        oks.iter()
            .enumerate()
            .map(|(i, &ok)| {
                let b = traj(i as u64, "t")
                    .combo(i % 3)
                    .fail("GRASP", &["a"], Reason::Precondition)
                    .ok("GRASP", &["a"]);
                let mut t = if ok == 1 { b.done() } else { b }.build();
                t.planner = planner.into();
                t
            })
            .collect()
    };
    (mk(&base_ok, "base"), mk(&run_ok, "new"))
}

#[test]
fn paired_comparison_differences_and_wins() {
    let (base, run) = paired_runs();
    // Shuffle the run's order: pairing must go by key, not by position.
    let mut run_rev = run.clone();
    run_rev.reverse();
    let c = compare(
        &[
            Run {
                label: "base".into(),
                trajs: base,
            },
            Run {
                label: "new".into(),
                trajs: run_rev,
            },
        ],
        &MetricsConfig {
            bootstrap: 1000,
            seed: 7,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(c.episodes, 10);
    let p = &c.paired[0];
    let sr = p.metrics.iter().find(|m| m.metric == Metric::Sr).unwrap();
    assert!(close(sr.baseline.unwrap(), 0.4));
    assert!(close(sr.value.unwrap(), 0.7));
    assert!(close(sr.diff.unwrap(), 0.3));
    assert!(sr.ci95.unwrap().contains(0.3), "{:?}", sr.ci95);
    assert_eq!(
        (p.success.wins, p.success.losses, p.success.ties),
        (4, 1, 5)
    );
    // Per-episode recovery is 1 exactly when the episode succeeded (one opportunity each).
    assert_eq!(
        (p.recovery.wins, p.recovery.losses, p.recovery.ties),
        (4, 1, 5)
    );
    assert_eq!(p.recovery.undefined, 0);
    let text = comparison_text(&c);
    assert!(text.contains("Main results"), "{text}");
    assert!(text.contains("Paired differences against base"), "{text}");
    assert!(text.contains("+0.30 ["), "{text}");
    assert!(text.contains("4/1/5"), "{text}");
    let md = comparison_markdown(&c);
    assert!(md.contains("| Run | SR |"), "{md}");
}

#[test]
fn memory_ablation_header() {
    let (base, run) = paired_runs();
    let c = compare(
        &[
            Run {
                label: "full".into(),
                trajs: base,
            },
            Run {
                label: "no-episodic-memory".into(),
                trajs: run,
            },
        ],
        &cfg(),
    )
    .unwrap();
    assert!(comparison_text(&c).contains("Memory ablation"));
}

#[test]
fn compare_refuses_mismatched_episode_sets() {
    let (base, mut run) = paired_runs();
    run.pop(); // episode 9 missing
    run[0].seed = 99; // episode 0 paired under another seed
    let err = compare(
        &[
            Run {
                label: "base".into(),
                trajs: base.clone(),
            },
            Run {
                label: "new".into(),
                trajs: run,
            },
        ],
        &cfg(),
    )
    .unwrap_err();
    match &err {
        CompareError::MismatchedEpisodes { missing, extra, .. } => {
            assert_eq!(missing.len(), 2);
            assert_eq!(extra.len(), 1);
            assert_eq!(extra[0].seed, 99);
        }
        e => panic!("unexpected {e:?}"),
    }
    let msg = err.to_string();
    assert!(msg.contains("not the same episode set"), "{msg}");
    assert!(msg.contains("episode 9"), "{msg}");

    let mut dup = base.clone();
    dup.push(base[0].clone());
    let err = compare(
        &[Run {
            label: "d".into(),
            trajs: dup,
        }],
        &cfg(),
    )
    .unwrap_err();
    assert!(
        matches!(err, CompareError::DuplicateEpisode { .. }),
        "{err}"
    );
    assert_eq!(compare(&[], &cfg()).unwrap_err(), CompareError::NoRuns);
    let err = compare(
        &[
            Run {
                label: "b".into(),
                trajs: base,
            },
            Run {
                label: "empty".into(),
                trajs: vec![],
            },
        ],
        &cfg(),
    )
    .unwrap_err();
    assert!(matches!(err, CompareError::EmptyRun { .. }));
}

#[test]
fn load_names_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("trajectories.jsonl");
    let ts = window_episodes();
    let mut body = String::new();
    for t in &ts {
        body.push_str(&serde_json::to_string(t).unwrap());
        body.push('\n');
    }
    body.push('\n');
    std::fs::write(&path, &body).unwrap();
    assert_eq!(load_trajectories(&path).unwrap(), ts);
    body.push_str("{\"episode\": 3}\n");
    std::fs::write(&path, &body).unwrap();
    let msg = load_trajectories(&path).unwrap_err().to_string();
    assert!(msg.contains("trajectories.jsonl:4:"), "{msg}");
    let msg = load_trajectories(&dir.path().join("absent.jsonl"))
        .unwrap_err()
        .to_string();
    assert!(msg.contains("absent.jsonl"), "{msg}");
}

#[test]
fn reports_contain_tables_and_escape_text() {
    let mut ts = window_episodes();
    ts[0].task = "<script>alert(1)</script>&co".into();
    ts[0].regime = Some("IID".into());
    ts[1].regime = Some("CG-Task".into());
    let m = compute(&ts, &cfg());
    let md = report_md("Eval | run", &m, &ts);
    assert!(md.starts_with("# Eval | run"));
    assert!(md.contains("**Main metrics**"));
    assert!(md.contains("| SR | 1.00 |"), "{md}");
    assert!(md.contains("**Per regime**"));
    let html = report_html("Eval <b>run</b>", &m, &ts);
    assert!(html.contains("<table id=\"main-metrics\""));
    assert!(html.contains("<svg"));
    assert!(html.contains("id=\"heatmap\""));
    assert!(html.contains("<details class=\"episode\">"));
    assert!(html.contains("Eval &lt;b&gt;run&lt;/b&gt;"));
    assert!(html.contains("&lt;script&gt;alert(1)&lt;/script&gt;&amp;co"));
    assert!(
        !html.contains("<script"),
        "the report must not contain scripts"
    );
    assert!(!html.contains("src=\"http") && !html.contains("href=\"http"));
}
