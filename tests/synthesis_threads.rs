//! Stage-2 synthesis as `dynaplan bench` measures it (noisy belief planner, built-in guard,
//! default DynaPerturb, seeded scene variants, physics, MCAP recording, SFT export) writes
//! byte-identical files whatever the thread count (the guard reviews, the belief decisions and
//! the perturbation world stage run in parallel across episodes, and their results are
//! committed in query order), and the same trajectories, summary and SFT files whatever the
//! batch size (the MCAP log interleaves the episodes of a batch, so its bytes follow the
//! batch).

use dynaplan::jobs::{SYNTHESIS_VARIATION, synthesis_config, synthesize};
use dynaplan::runner::{GuardKind, PlannerKind, RunConfig};
use dynaplan_core::prelude::ExecMode;
use std::collections::BTreeMap;
use std::path::Path;

/// Every file under `dir` (relative path -> bytes).
fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                todo.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().to_string_lossy().into_owned();
                out.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

#[test]
fn stage_two_synthesis_does_not_depend_on_threads_or_batch() {
    let lib = dynaplan::load_library(&dynaplan::default_assets()).unwrap();
    // One output path for every run (the SFT lines name their image files by path).
    let dir = std::env::temp_dir().join(format!("dynaplan-synth-threads-{}", std::process::id()));
    let n = 6;
    let mut outs = vec![];
    for (batch, threads) in [(n, 1), (n, 2), (4, 1), (4, 2)] {
        let _ = std::fs::remove_dir_all(&dir);
        let base = RunConfig {
            planner: PlannerKind::Belief { noise: 0.3 },
            episodes: n,
            seed: 11,
            batch,
            threads,
            mode: ExecMode::Physical,
            perturb: Some(dynaplan_perturb::PerturbConfig::default()),
            record: Some(dir.join("episodes.mcap")),
            variation: SYNTHESIS_VARIATION,
            ..Default::default()
        };
        let cfg = synthesis_config(base, 2, GuardKind::Builtin);
        let (results, _) = synthesize(&lib, &cfg, &dir, |_| {}).expect("synthesis runs");
        assert_eq!(results.len(), n);
        outs.push(((batch, threads), files(&dir)));
    }
    let _ = std::fs::remove_dir_all(&dir);
    let (_, first) = &outs[0];
    assert!(
        first.keys().any(|k| k.ends_with(".mcap")) && first.keys().any(|k| k.ends_with(".jsonl")),
        "the run wrote a log and SFT lines: {:?}",
        first.keys().collect::<Vec<_>>()
    );
    let same = |a: usize, b: usize, with_log: bool| {
        let ((ba, ta), x) = &outs[a];
        let ((bb, tb), y) = &outs[b];
        assert_eq!(x.keys().collect::<Vec<_>>(), y.keys().collect::<Vec<_>>());
        for (k, v) in x {
            if with_log || !k.ends_with(".mcap") {
                assert!(
                    v == &y[k],
                    "{k}: batch {ba}, {ta} thread(s) vs batch {bb}, {tb} thread(s)"
                );
            }
        }
    };
    // Threads: every file, the log included.
    same(0, 1, true);
    same(2, 3, true);
    // Batch: everything but the log.
    same(0, 2, false);
}
