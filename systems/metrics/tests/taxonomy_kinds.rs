//! The error taxonomy on hand-made trajectories: each kind, the precedence between them, the
//! decisive error and the latent verdict of failed episodes, and the paired changes.

mod common;

use common::traj;
use dynaplan_core::primitive::{Reason, Unmet};
use dynaplan_core::trajectory::{Diagnosis, NoReturn, PerturbStage, Trajectory};
use dynaplan_metrics::taxonomy::{
    Decisive, ErrorKind, Latent, classify, failed_episode, paired_errors,
};
use dynaplan_metrics::{MetricsConfig, compute};

fn kinds(t: &Trajectory) -> Vec<Option<&'static str>> {
    classify(t)
        .iter()
        .map(|k| k.map(|e| e.kind.as_str()))
        .collect()
}

fn with(mut t: Trajectory, d: Diagnosis) -> Trajectory {
    t.diagnosis = Some(d);
    t
}

#[test]
fn each_failed_step_gets_one_kind_by_precedence() {
    let mut t = traj(0, "t")
        .fail("GRASP", &["unicorn"], Reason::InvalidAction) // 1 unknown object
        .fail("GRASP", &["unicorn"], Reason::InvalidAction) // 2 repeated
        .fail("FLY", &["cup"], Reason::InvalidAction) // 3 invalid call
        .fail("GRASP", &["table"], Reason::Affordance) // 4 missing ability
        .fail("GRASP", &["cup"], Reason::Precondition) // 5 closed (code below)
        .fail("OPEN", &["fridge"], Reason::Precondition) // 6 wrong state (no code)
        .fail("GRASP", &["mug"], Reason::OutOfRange) // 7 out of reach
        .fail("NAVIGATE_TO", &["cup"], Reason::NavFailed) // 8 execution
        .premature_done() // 9
        .parse_error() // 10
        .fail("GRASP", &["cup"], Reason::ExecutionFailed) // 11 injected, same call as 5
        .injected()
        .ok("GRASP", &["cup"]) // 12 no error
        .fail("GRASP", &["unicorn"], Reason::InvalidAction) // 13 repeated beats unknown
        .build();
    t.steps[4].unmet = Some(Unmet::Closed);
    let t = with(
        t,
        Diagnosis {
            unknown_object: vec![1, 2, 13],
            ..Default::default()
        },
    );
    assert_eq!(
        kinds(&t),
        vec![
            Some("unknown_object"),
            Some("repeated_failed_call"),
            Some("invalid_call"),
            Some("missing_ability"),
            Some("unmet_precondition"),
            Some("unmet_precondition"),
            Some("unmet_precondition"),
            Some("execution_failed"),
            Some("premature_done"),
            Some("unparsable"),
            Some("injected"),
            None,
            Some("repeated_failed_call"),
        ]
    );
    let unmet: Vec<Option<Unmet>> = classify(&t)
        .iter()
        .map(|k| k.and_then(|e| e.unmet))
        .collect();
    assert_eq!(unmet[4], Some(Unmet::Closed));
    assert_eq!(unmet[5], Some(Unmet::WrongState));
    assert_eq!(unmet[6], Some(Unmet::OutOfReach));
    let m = compute(&[t], &MetricsConfig::default());
    let tax = &m.taxonomy.overall;
    assert_eq!(tax.error_steps, 12);
    assert_eq!(
        tax.steps.values().sum::<u64>(),
        12,
        "one kind per error step"
    );
    assert_eq!(tax.steps["repeated_failed_call"], 2);
    assert_eq!(
        tax.unmet["closed"] + tax.unmet["wrong_state"] + tax.unmet["out_of_reach"],
        3
    );
    assert_eq!(tax.steps.len(), ErrorKind::ALL.len(), "every kind listed");
}

#[test]
fn an_injected_failure_does_not_make_its_retry_a_repeat() {
    let t = traj(0, "t")
        .fail("GRASP", &["cup"], Reason::ExecutionFailed)
        .injected()
        .fail("GRASP", &["cup"], Reason::Precondition)
        .build();
    assert_eq!(
        kinds(&t),
        vec![Some("injected"), Some("unmet_precondition")]
    );
}

#[test]
fn wrong_order_marks_a_successful_step_that_undid_the_goal() {
    let t = with(
        traj(0, "t")
            .ok("PLACE_ON_TOP", &["cup", "table"])
            .ok("GRASP", &["cup"])
            .build(),
        Diagnosis {
            undid_goal: vec![2],
            ..Default::default()
        },
    );
    assert_eq!(kinds(&t), vec![None, Some("wrong_order")]);
}

#[test]
fn a_latent_failure_is_the_decisive_error_of_its_episode() {
    let t = with(
        traj(0, "t")
            .ok("GRASP", &["carton"])
            .ok("POUR_INTO", &["carton", "counter"])
            .fail("POUR_INTO", &["carton", "mug"], Reason::Precondition)
            .fail("POUR_INTO", &["carton", "mug"], Reason::Precondition)
            .build(),
        Diagnosis {
            no_return: Some(NoReturn::Step { step: 2 }),
            ..Default::default()
        },
    );
    let f = failed_episode(&t, &classify(&t)).expect("failed");
    assert_eq!(f.latent, Latent::Irreversible);
    assert_eq!(f.decisive, Decisive::Latent);
    assert_eq!(f.step, Some(2));
    assert!(f.budget_exhausted);
}

#[test]
fn without_a_point_of_no_return_the_decisive_error_is_where_progress_stopped() {
    let mut t = traj(0, "t")
        .fail("GRASP", &["cup"], Reason::OutOfRange) // progress 0 before; rises later
        .ok("NAVIGATE_TO", &["cup"])
        .ok("GRASP", &["cup"])
        .fail("PLACE_INSIDE", &["cup", "box"], Reason::Precondition) // never rises again
        .fail("GRASP", &["box"], Reason::Affordance)
        .build();
    for (i, p) in [0.0, 0.0, 0.5, 0.5, 0.5].into_iter().enumerate() {
        t.steps[i].progress = p;
    }
    let t = with(
        t,
        Diagnosis {
            no_return: Some(NoReturn::Reachable),
            ..Default::default()
        },
    );
    let f = failed_episode(&t, &classify(&t)).expect("failed");
    assert_eq!(f.latent, Latent::None, "not a latent failure");
    assert_eq!(f.step, Some(4));
    assert_eq!(f.decisive, Decisive::Error(ErrorKind::UnmetPrecondition));
    // Every step succeeding and the budget running out: the step budget decides.
    let t = traj(1, "t")
        .ok("NAVIGATE_TO", &["a"])
        .ok("NAVIGATE_TO", &["b"])
        .build();
    let f = failed_episode(&t, &classify(&t)).expect("failed");
    assert_eq!(f.decisive, Decisive::StepBudget);
    assert_eq!(f.latent, Latent::NotAnalysed);
    // An injected failure is the world's: the planner's own error after it decides.
    let t = traj(3, "t")
        .fail("GRASP", &["a"], Reason::ExecutionFailed)
        .injected()
        .premature_done()
        .build();
    let f = failed_episode(&t, &classify(&t)).expect("failed");
    assert_eq!(f.decisive, Decisive::Error(ErrorKind::PrematureDone));
    let t = traj(4, "t")
        .fail("GRASP", &["a"], Reason::ExecutionFailed)
        .injected()
        .ok("GRASP", &["a"])
        .build();
    let f = failed_episode(&t, &classify(&t)).expect("failed");
    assert_eq!(f.decisive, Decisive::StepBudget);
    let ok = traj(2, "t").ok("GRASP", &["a"]).done().build();
    assert!(failed_episode(&ok, &classify(&ok)).is_none());
}

#[test]
fn a_decisive_step_after_an_unseen_change_is_unobserved() {
    let t = traj(0, "t")
        .ok("NAVIGATE_TO", &["cup"])
        .perturb("relocate", PerturbStage::Before)
        .fail("GRASP", &["cup"], Reason::OutOfRange)
        .build();
    let seen = |s: Option<u32>| {
        with(
            t.clone(),
            Diagnosis {
                perturbation_seen: vec![s],
                ..Default::default()
            },
        )
    };
    use dynaplan_metrics::taxonomy::AfterPerturbation::{Observed, Unobserved};
    let f = |t: &Trajectory| failed_episode(t, &classify(t)).unwrap().after_perturbation;
    assert_eq!(f(&seen(None)), Unobserved);
    assert_eq!(
        f(&seen(Some(3))),
        Unobserved,
        "seen only after the decisive step"
    );
    assert_eq!(f(&seen(Some(1))), Observed);
}

#[test]
fn paired_changes_count_removed_and_added_kinds() {
    let base = vec![
        traj(0, "t")
            .fail("GRASP", &["x"], Reason::Affordance)
            .build(),
        traj(1, "t").ok("GRASP", &["a"]).done().build(),
    ];
    let run = vec![
        traj(0, "t").ok("GRASP", &["a"]).done().build(),
        traj(1, "t").premature_done().build(),
    ];
    let c = paired_errors(&base, &run);
    let k = |name: &str| c.steps.iter().find(|k| k.kind == name).unwrap().clone();
    assert_eq!(
        (k("missing_ability").removed, k("missing_ability").added),
        (1, 0)
    );
    assert_eq!(k("missing_ability").episodes_removed, 1);
    assert_eq!(
        (k("premature_done").removed, k("premature_done").added),
        (0, 1)
    );
    assert_eq!(c.fixed["missing_ability"], 1);
    assert_eq!(c.broken["premature_done"], 1);
}
