//! `sft check` on a hand-written folder (`tests/fixtures/sft_check/`) whose every defect is
//! known: each measure counts exactly the samples planted for it, and the command line prints
//! the same report, as JSON with sorted keys, and fails it under `--strict`.
//!
//! The fixture: episode 0 (kept) fails GRASP genuinely and retries it with success (the target
//! after it repeats it), has an injected OPEN failure repeated into a genuine one (no target in
//! between: the target after them answers the later one and does not repeat it); episode 1
//! (kept) has an injected GRASP failure retried with success; episode 2 (filtered, no samples)
//! fails a GRASP and does something else. Ten samples: two share a context up to instance ids
//! and step numbers and disagree (ep0 s1 / ep1 s1), two pairs share one and agree (s3, and the
//! DONE steps); ep1 s3 (a think block) names `bowl.n.01_1` and ep1 s4 `countertop_3` (a step
//! argument of the episode) absent from their contexts, while ep0 s3's `kitchen_0` is not an
//! object of the episode; ep1 s1 comes from belief's noise and ep1 s4 says "at random"; ep0 s6
//! and s7 are printouts (one after the failure sentence); ep0 s2 and ep1 s2 failed.

use dynaplan::sft_check::{self, KindStats};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn fixture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/sft_check")
}

fn stats(
    failed: usize,
    (retried, retry_succeeded): (usize, usize),
    (answered, repeat_targets): (usize, usize),
) -> KindStats {
    let rate = |a: usize, b: usize| (b > 0).then(|| a as f64 / b as f64);
    KindStats {
        failed,
        retried,
        retry_succeeded,
        retry_success_rate: rate(retry_succeeded, retried),
        answered,
        repeat_targets,
        repeat_target_share: rate(repeat_targets, answered),
    }
}

#[test]
fn each_measure_counts_its_planted_defects() {
    let r = sft_check::check(&fixture()).unwrap();
    let t = &r.totals;
    assert_eq!(
        (
            t.samples,
            t.episodes,
            t.kept_episodes,
            t.episodes_with_samples,
            t.steps
        ),
        (10, 3, 2, 2, 14)
    );
    assert_eq!((t.failed_steps_genuine, t.failed_steps_injected), (3, 2));

    // 1. Failure kinds.
    let g = &r.failures.genuine;
    assert_eq!(g.by_kind["OUT_OF_RANGE/GRASP"], stats(2, (1, 1), (1, 1)));
    assert_eq!(g.by_kind["PRECONDITION/OPEN"], stats(1, (0, 0), (1, 0)));
    assert_eq!(g.by_kind.len(), 2);
    assert_eq!(g.by_reason["OUT_OF_RANGE"], g.by_kind["OUT_OF_RANGE/GRASP"]);
    assert_eq!(g.total, stats(3, (1, 1), (2, 1)));
    let i = &r.failures.injected;
    assert_eq!(i.by_kind["PRECONDITION/OPEN"], stats(1, (1, 0), (0, 0)));
    assert_eq!(i.by_kind["OUT_OF_RANGE/GRASP"], stats(1, (1, 1), (1, 1)));
    assert_eq!(i.total, stats(2, (2, 1), (1, 1)));
    assert_eq!(i.total.retry_success_rate, Some(0.5));
    assert_eq!(g.total.repeat_target_share, Some(0.5));

    // 2. Contradictions.
    let c = &r.contradictions;
    assert_eq!((c.groups, c.contradicting_groups, c.samples), (7, 1, 2));
    assert_eq!(c.rate, 0.2);
    assert_eq!(c.examples[0].ids, ["ep000000_s001", "ep000001_s001"]);
    assert_eq!(
        c.examples[0].actions,
        ["NAVIGATE_TO(cup.n.01_#)", "OPEN(fridge.n.01_#)"]
    );

    // 3. Rationales naming objects absent from the context.
    assert_eq!(r.unseen_objects.count, 2);
    let ex: Vec<(&str, Vec<&str>)> = r
        .unseen_objects
        .examples
        .iter()
        .map(|e| {
            (
                e.id.as_str(),
                e.objects.iter().map(String::as_str).collect(),
            )
        })
        .collect();
    assert_eq!(
        ex,
        [
            ("ep000001_s003", vec!["bowl.n.01_1"]),
            ("ep000001_s004", vec!["countertop_3"])
        ]
    );

    // 4. Noise targets; 5. printout rationales; 6. failed targets.
    assert_eq!(r.noise_targets.count, 2);
    assert_eq!(r.noise_targets.examples, ["ep000001_s001", "ep000001_s004"]);
    assert_eq!(r.printout_rationales.count, 2);
    assert_eq!(
        r.printout_rationales.examples,
        ["ep000000_s006", "ep000000_s007"]
    );
    assert_eq!((r.failed_targets.count, r.failed_targets.injected), (2, 1));
    assert_eq!(
        r.failed_targets.examples,
        ["ep000000_s002", "ep000001_s002"]
    );

    assert_eq!(r.strict_failures().len(), 4);
}

fn dynaplan(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_dynaplan"))
        .args(args)
        .output()
        .unwrap()
}

/// Whether every object of `v` has its keys in sorted order, at every depth.
fn sorted(text: &str) -> bool {
    // serde_json without `preserve_order` sorts on parse: printing the parsed value again
    // gives the same text only if the keys were sorted already.
    let v: Value = serde_json::from_str(text).unwrap();
    serde_json::to_string_pretty(&v).unwrap() + "\n" == text
}

#[test]
fn the_command_prints_the_report() {
    let dir = fixture();
    let dir = dir.to_str().unwrap();
    let o = dynaplan(&["sft", "check", dir, "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8(o.stdout).unwrap();
    assert!(sorted(&text), "keys not sorted:\n{text}");
    let lib = sft_check::check(&fixture()).unwrap();
    assert_eq!(text, lib.to_json());
    let v: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["contradictions"]["rate"], 0.2);
    assert_eq!(
        v["failures"]["injected"]["by_kind"]["PRECONDITION/OPEN"]["repeat_target_share"],
        Value::Null
    );

    let o = dynaplan(&["sft", "check", dir]);
    assert!(o.status.success());
    let table = String::from_utf8(o.stdout).unwrap();
    assert!(table.contains("OUT_OF_RANGE/GRASP"), "{table}");
    assert!(table.contains("ep000001_s003: bowl.n.01_1"), "{table}");

    let o = dynaplan(&["sft", "check", dir, "--strict"]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8(o.stderr).unwrap();
    assert!(err.contains("2 noise targets"), "{err}");
    assert!(err.contains("contradiction rate 20.0% > 2.0%"), "{err}");
}
