//! Four shards of a stage-2 synthesis merged equal the unsharded run byte for byte.

use dynaplan::jobs;
use dynaplan::runner::{GuardKind, PlannerKind, RunConfig};
use dynaplan_core::prelude::ExecMode;
use std::collections::BTreeMap;
use std::path::Path;

mod support;

fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut m = BTreeMap::new();
    for rel in [
        "trajectories.jsonl",
        "summary.json",
        "sft/messages.jsonl",
        "sft/sharegpt.jsonl",
        "sft/dataset_info.json",
    ] {
        m.insert(rel.to_string(), support::output_file(dir, rel));
    }
    for e in std::fs::read_dir(dir.join("sft/images")).unwrap() {
        let e = e.unwrap();
        m.insert(
            format!("sft/images/{}", e.file_name().to_string_lossy()),
            std::fs::read(e.path()).unwrap(),
        );
    }
    m
}

#[test]
fn four_shards_merged_equal_the_unsharded_run() {
    let lib = support::lib();
    let tmp = tempfile::tempdir().unwrap();
    let base = RunConfig {
        planner: PlannerKind::Belief { noise: 0.3 },
        episodes: 9,
        seed: 11,
        mode: ExecMode::Symbolic,
        combos: Some((0..lib.combos.len()).step_by(7).collect()),
        perturb: Some(dynaplan_perturb::PerturbConfig::default()),
        ..Default::default()
    };
    let cfg = jobs::synthesis_config(base, 2, GuardKind::Builtin);
    let whole = tmp.path().join("whole");
    jobs::synthesize(&lib, &cfg, &whole, |_| {}).unwrap();
    let mut shards = vec![];
    for i in 0..4 {
        let d = tmp.path().join(format!("shard-{i}"));
        let c = dynaplan::runner::RunConfig {
            only: jobs::shard_indices(cfg.episodes, Some((i, 4))),
            ..cfg.clone()
        };
        let (r, _) = jobs::synthesize(&lib, &c, &d, |_| {}).unwrap();
        assert!(r.iter().all(|t| t.episode % 4 == i));
        shards.push(d);
    }
    let merged = tmp.path().join("merged");
    jobs::merge(&shards, &merged).unwrap();
    let a = files(&whole);
    let b = files(&merged);
    assert_eq!(
        a.keys().collect::<Vec<_>>(),
        b.keys().collect::<Vec<_>>(),
        "same files"
    );
    for (k, v) in &a {
        assert!(
            v == &b[k],
            "{k} differs between the unsharded run and the merge"
        );
    }
}

#[test]
fn merging_a_shard_twice_is_an_error() {
    let lib = support::lib();
    let tmp = tempfile::tempdir().unwrap();
    let cfg = RunConfig {
        planner: PlannerKind::Oracle,
        episodes: 2,
        mode: ExecMode::Symbolic,
        ..Default::default()
    };
    let cfg = jobs::synthesis_config(cfg, 1, GuardKind::Builtin);
    let d = tmp.path().join("s");
    jobs::synthesize(&lib, &cfg, &d, |_| {}).unwrap();
    let e = jobs::merge(&[d.clone(), d], &tmp.path().join("m")).unwrap_err();
    assert!(e.to_string().contains("appears in both"), "{e}");
}

#[test]
fn merged_eval_shards_give_the_metrics_and_reports_of_one_eval() {
    let lib = support::lib();
    let tmp = tempfile::tempdir().unwrap();
    let cfg = RunConfig {
        planner: PlannerKind::Belief { noise: 0.0 },
        episodes: 6,
        seed: 2,
        mode: ExecMode::Symbolic,
        combos: Some((0..lib.combos.len()).step_by(13).collect()),
        perturb: Some(dynaplan_perturb::PerturbConfig::default()),
        ..Default::default()
    };
    let mcfg = dynaplan_metrics::MetricsConfig {
        seed: 2,
        ..Default::default()
    };
    let eval = |c: &RunConfig, d: &Path| {
        let r = dynaplan::runner::run(&lib, c, |_| {}).unwrap();
        jobs::write_eval(d, &r, c, &mcfg).unwrap();
    };
    let whole = tmp.path().join("whole");
    eval(&cfg, &whole);
    let mut shards = vec![];
    for i in 0..2 {
        let d = tmp.path().join(format!("shard-{i}"));
        let c = RunConfig {
            only: jobs::shard_indices(cfg.episodes, Some((i, 2))),
            ..cfg.clone()
        };
        eval(&c, &d);
        shards.push(d);
    }
    let merged = tmp.path().join("merged");
    jobs::merge(&shards, &merged).unwrap();
    for f in [
        "trajectories.jsonl",
        "summary.json",
        "metrics.json",
        "report.md",
        "report.html",
    ] {
        assert!(
            std::fs::read(whole.join(f)).unwrap() == std::fs::read(merged.join(f)).unwrap(),
            "{f} differs between the unsharded eval and the merge"
        );
    }
}
