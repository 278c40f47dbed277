//! `merge` refuses folders that are not the complete set of shards of one run (seeds, stages or
//! commands mixed, a shard missing, a shard cut short) with exit 1 and the differing fields,
//! and refuses an `--out` that is one of its inputs, deleting nothing.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn dynaplan(args: &[&str], paths: &[&Path]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_dynaplan"));
    c.args(args);
    for p in paths {
        c.arg(p);
    }
    c.output().unwrap()
}

/// A tiny symbolic run of `command` into `dir` (oracle planner, 4 episodes) as shard `shard`.
fn shard(dir: &Path, command: &str, extra: &[&str], shard: &str) -> PathBuf {
    let mut args = vec![
        command,
        "--planner",
        "oracle",
        "--episodes",
        "4",
        "--symbolic",
        "--shard",
        shard,
    ];
    args.extend_from_slice(extra);
    args.push("--out");
    let r = dynaplan(&args, &[dir]);
    assert!(
        r.status.success(),
        "{command} {extra:?}: {}",
        String::from_utf8_lossy(&r.stderr)
    );
    dir.to_path_buf()
}

/// `merge --out OUT [--force] DIRS...`, which must exit 1; its stderr.
fn refused(dirs: &[&Path], out: &Path, force: bool) -> String {
    let mut c = Command::new(env!("CARGO_BIN_EXE_dynaplan"));
    c.arg("merge").arg("--out").arg(out);
    if force {
        c.arg("--force");
    }
    let r = c.args(dirs).output().unwrap();
    assert_eq!(
        r.status.code(),
        Some(1),
        "merge of {dirs:?} was not refused: {}",
        String::from_utf8_lossy(&r.stdout)
    );
    String::from_utf8_lossy(&r.stderr).into_owned()
}

#[test]
fn merge_refuses_mixed_incomplete_and_self_overwriting_sets() {
    let t = tempfile::tempdir().unwrap();
    let p = |n: &str| t.path().join(n);
    let s1 = ["--stage", "1", "--seed", "1"];
    let a0 = shard(&p("a0"), "synthesize", &s1, "0/2");
    let a1 = shard(&p("a1"), "synthesize", &s1, "1/2");
    let seed2 = shard(
        &p("seed2"),
        "synthesize",
        &["--stage", "1", "--seed", "2"],
        "1/2",
    );
    let stage2 = shard(
        &p("stage2"),
        "synthesize",
        &["--stage", "2", "--seed", "1"],
        "1/2",
    );
    let eval = shard(&p("eval"), "eval", &["--seed", "1"], "1/2");
    let third = shard(&p("third"), "synthesize", &s1, "0/3");

    let e = refused(&[&a0, &seed2], &p("m1"), false);
    assert!(e.contains("differ in") && e.contains("seed: 1 vs 2"), "{e}");
    let e = refused(&[&a0, &stage2], &p("m2"), false);
    assert!(e.contains("stage: 1 vs 2"), "{e}");
    let e = refused(&[&a0, &eval], &p("m3"), false);
    assert!(e.contains("command: \"synthesize\" vs \"eval\""), "{e}");
    let e = refused(&[&third], &p("m4"), false);
    assert!(
        e.contains("not the whole run") && e.contains("1 of 3 shards"),
        "{e}"
    );

    // A shard cut short: one trajectory line gone.
    let cut = p("cut");
    std::fs::create_dir_all(&cut).unwrap();
    for f in ["episodes.mcap", "summary.json"] {
        std::fs::copy(a1.join(f), cut.join(f)).unwrap();
    }
    let lines = std::fs::read_to_string(a1.join("trajectories.jsonl")).unwrap();
    let first = lines.lines().next().unwrap().to_string() + "\n";
    std::fs::write(cut.join("trajectories.jsonl"), first).unwrap();
    let e = refused(&[&a0, &cut], &p("m5"), false);
    assert!(
        e.contains("is incomplete") && e.contains("lacks [3]"),
        "{e}"
    );

    // --out is an input: nothing is deleted, even with --force.
    let before = std::fs::read(a0.join("trajectories.jsonl")).unwrap();
    let e = refused(&[&a0, &a1], &a0, true);
    assert!(e.contains("is an input folder"), "{e}");
    assert_eq!(
        std::fs::read(a0.join("trajectories.jsonl")).unwrap(),
        before
    );
    assert!(a0.join("sft/messages.jsonl").is_file());

    // The complete, matching pair still merges.
    let r = dynaplan(&["merge", "--out"], &[&p("ok"), &a0, &a1]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
}
