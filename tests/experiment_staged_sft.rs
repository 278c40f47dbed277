//! `experiment staged-sft` at its quick sizes, twice with the same seed (different folders and
//! thread counts): report.md and report.json come out byte-identical and hold every table;
//! the wall times live in timing.json only.

use dynaplan::experiment::{StagedSftOptions, staged_sft};
use std::path::Path;

const TABLES: [&str; 11] = [
    "## Synthesis data",
    "## Matched ablation on test",
    "## Matched ablation on val",
    "## By generalization regime",
    "## Paired differences",
    "## Recovery and RIAR by failure kind",
    "## Learning curve",
    "## Memory ablation",
    "## Horizon (test)",
    "## DynaGuard interventions during synthesis",
    "## Definitions",
];

const ROWS: [&str; 12] = [
    "Base (untrained weights)",
    "belief planner (reference)",
    "SFT-stage1",
    "Stage 2: matched nominal SFT",
    "Stage 2: perturbed SFT w/o DynaGuard",
    "Stage 2: full recovery supervision",
    "| full − nominal | test |",
    "| full − perturbed w/o guard | test |",
    "| perturbed w/o guard − nominal | test |",
    "| stage 2 (full) − stage 1 | test |",
    "w/o episodic memory",
    "| 1/4 |",
];

#[test]
fn same_seed_gives_the_same_report() {
    let lib = dynaplan::load_library(&dynaplan::default_assets()).unwrap();
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("experiment_staged_sft");
    let _ = std::fs::remove_dir_all(&root);
    let mut reports = vec![];
    for (name, threads) in [("a", 1), ("b", 2)] {
        let out = root.join(name);
        let opts = StagedSftOptions {
            seed: 3,
            threads,
            ..StagedSftOptions::quick()
        };
        let r = staged_sft(&lib, &out, &opts, |_| {}).unwrap();
        let md = std::fs::read_to_string(out.join("report.md")).unwrap();
        assert_eq!(md, r.table);
        let json = std::fs::read_to_string(out.join("report.json")).unwrap();
        let timing: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("timing.json")).unwrap())
                .unwrap();
        assert!(timing["total_seconds"].as_f64().is_some());
        reports.push((md, json));
    }
    let (md, json) = &reports[0];
    assert_eq!(md, &reports[1].0, "report.md differs between two runs");
    assert_eq!(json, &reports[1].1, "report.json differs between two runs");
    for t in TABLES.iter().chain(&ROWS) {
        assert!(md.contains(t), "report.md lacks `{t}`:\n{md}");
    }
    assert!(!md.contains("seconds") && !md.contains(root.to_str().unwrap()));
    let v: serde_json::Value = serde_json::from_str(json).unwrap();
    for k in [
        "settings",
        "data",
        "models",
        "regimes",
        "paired",
        "failure_kinds",
        "learning_curve",
        "memory",
        "horizon",
        "guard",
    ] {
        assert!(!v[k].is_null(), "report.json lacks {k}");
    }
    assert_eq!(v["models"].as_array().unwrap().len(), 6);
    // Every stage-2 variant trained on the same number of samples.
    let used: Vec<u64> = v["data"].as_array().unwrap()[1..]
        .iter()
        .map(|d| d["used"].as_u64().unwrap())
        .collect();
    assert!(used.windows(2).all(|w| w[0] == w[1]), "{used:?}");
    let _ = std::fs::remove_dir_all(&root);
}
