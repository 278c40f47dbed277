//! Same config and seed give byte-identical trajectories.jsonl whatever the batch size and the
//! thread count (physics on).

use dynaplan::runner::{RunConfig, run, trajectories_jsonl};

#[test]
fn trajectories_do_not_depend_on_batch_or_threads() {
    let lib = dynaplan::load_library(&dynaplan::default_assets()).unwrap();
    // 12 episodes over the first 6 combinations (each twice, different groundings).
    let n = 12;
    let base = RunConfig {
        episodes: n,
        seed: 7,
        combos: Some((0..6.min(lib.combos.len())).collect()),
        ..Default::default()
    };
    let mut outs = vec![];
    for (batch, threads) in [(1, 1), (n, 1), (n, 2), (3, 2)] {
        let cfg = RunConfig {
            batch,
            threads,
            ..base.clone()
        };
        let r = run(&lib, &cfg, |_| {}).unwrap();
        assert!(r.iter().all(|e| e.success), "oracle failed an episode");
        outs.push(trajectories_jsonl(&r));
    }
    for o in &outs[1..] {
        assert_eq!(o, &outs[0]);
    }
    // A different seed gives a different run.
    let other = run(&lib, &RunConfig { seed: 8, ..base }, |_| {}).unwrap();
    assert_ne!(trajectories_jsonl(&other), outs[0]);
}
