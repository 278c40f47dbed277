//! Recovery, RIAR and retry success split by the kind of failure (genuine / injected), worked
//! out by hand.

mod common;

use common::{close, traj};
use dynaplan_core::primitive::Reason;
use dynaplan_metrics::{Metric, MetricsConfig, compute};

#[test]
fn recovery_and_riar_split_by_failure_kind() {
    // Episode 0 (success): 0 GRASP(a) injected, 1 GRASP(a) genuine (repeats the injected one),
    // 2 GRASP(a) genuine (repeats the genuine step 1), 3 ok, 4 DONE.
    //   Opportunities: steps 0, 1, 2; all recover within W = 3 (step 3 is a success).
    //   Repeats: step 1 (of injected 0), step 2 (of genuine 1).
    // Episode 1 (failure): 0 PLACE(x) injected, 1 ok, 2 GRASP(b) genuine (last record).
    //   Opportunities: step 0 (injected), not recovered (the episode failed); step 2 is terminal.
    // Genuine: 3 failures, 2 opportunities, 2 recovered, 1 repeat of a genuine failure.
    // Injected: 2 failures, 2 opportunities, 1 recovered, 1 repeat of an injected failure.
    // Retries (same call right after a failure): step 1 of injected 0 (failed), step 2 of
    // genuine 1 (failed), step 3 of genuine 2 (succeeded): genuine 1/2, injected 0/1.
    let e0 = traj(0, "t")
        .fail("GRASP", &["a"], Reason::ExecutionFailed)
        .injected()
        .fail("GRASP", &["a"], Reason::OutOfRange)
        .fail("GRASP", &["a"], Reason::OutOfRange)
        .ok("GRASP", &["a"])
        .done()
        .build();
    let e1 = traj(1, "t")
        .fail("PLACE_ON_TOP", &["x", "y"], Reason::ExecutionFailed)
        .injected()
        .ok("NAVIGATE_TO", &["b"])
        .fail("GRASP", &["b"], Reason::Precondition)
        .build();
    let m = compute(
        &[e0, e1],
        &MetricsConfig {
            bootstrap: 200,
            ..Default::default()
        },
    );
    let o = &m.overall;
    assert_eq!(o.counts.invalid_steps, 5);
    assert_eq!(o.counts.injected_invalid_steps, 2);
    assert_eq!(o.counts.injected_recoverable_invalid_steps, 2);
    assert_eq!(o.counts.injected_recovered_steps, 1);
    assert_eq!(o.counts.injected_repeated_invalid_steps, 1);
    assert!(close(o.recovery_genuine.unwrap(), 1.0));
    assert!(close(o.recovery_injected.unwrap(), 0.5));
    assert!(close(o.riar_genuine.unwrap(), 1.0 / 3.0));
    assert!(close(o.riar_injected.unwrap(), 0.5));
    assert_eq!((o.counts.retries, o.counts.retries_succeeded), (3, 1));
    assert_eq!(
        (
            o.counts.injected_retries,
            o.counts.injected_retries_succeeded
        ),
        (1, 0)
    );
    assert!(close(o.retry_success_genuine.unwrap(), 0.5));
    assert!(close(o.retry_success_injected.unwrap(), 0.0));
    // The kinds add up to the pooled metrics: Recovery 3/4, RIAR 2/5.
    assert!(close(o.recovery.unwrap(), 0.75));
    assert!(close(o.riar.unwrap(), 0.4));
    for metric in Metric::BY_FAILURE_KIND {
        let (v, ci) = (o.get(metric).unwrap(), o.ci95.get(metric).unwrap());
        assert!(ci.contains(v), "{metric:?}: {v} not in {ci:?}");
    }
}

#[test]
fn a_kind_without_failures_is_undefined() {
    let t = traj(0, "t")
        .fail("GRASP", &["a"], Reason::Precondition)
        .ok("GRASP", &["a"])
        .done()
        .build();
    let m = compute(&[t], &MetricsConfig::default());
    assert_eq!(m.overall.recovery_genuine, Some(1.0));
    assert_eq!(m.overall.recovery_injected, None);
    assert_eq!(m.overall.riar_injected, None);
    assert_eq!(m.overall.ci95.riar_injected, None);
    assert_eq!(m.overall.retry_success_genuine, Some(1.0));
    assert_eq!(m.overall.retry_success_injected, None);
}
