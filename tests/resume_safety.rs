//! `--resume` never loses the only copy of finished episodes and never mixes configurations:
//! a resume that was itself killed during its copy-over (a partial `episodes.mcap` next to the
//! complete `episodes.mcap.interrupted`) resumes from the interrupted log, which keeps every
//! episode, and the result equals an uninterrupted run; `--resume` with another `--seed` or
//! `--stage` is refused before any file is touched.

mod support;

use std::path::Path;
use std::process::Command;

fn synth(out: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_dynaplan"))
        .args([
            "synthesize",
            "--episodes",
            "6",
            "--split",
            "all",
            "--batch",
            "2",
            "--symbolic",
            "--no-variants",
            "--out",
        ])
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

fn finished(p: &Path) -> usize {
    dynaplan_record::finished_episodes(p).unwrap().1.len()
}

#[test]
fn a_resume_killed_during_its_copy_over_loses_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let whole = tmp.path().join("whole");
    let o = synth(&whole, &["--stage", "1", "--seed", "3"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let full = std::fs::read(whole.join("episodes.mcap")).unwrap();

    // The state a killed resume leaves: it moved the log aside, then died while copying the
    // finished episodes into the new log (a cut copy of the old one).
    let cut = tmp.path().join("cut");
    std::fs::create_dir_all(&cut).unwrap();
    let interrupted = cut.join("episodes.mcap.interrupted");
    std::fs::write(&interrupted, &full).unwrap();
    let partial = &full[..full.len() * 2 / 5];
    std::fs::write(cut.join("episodes.mcap"), partial).unwrap();
    let in_partial = finished(&cut.join("episodes.mcap"));
    assert!(
        in_partial < 6,
        "the cut copy must lack episodes ({in_partial})"
    );

    let o = synth(&cut, &["--stage", "1", "--seed", "3", "--resume"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The interrupted log still holds all six finished episodes; the partial one is kept.
    assert_eq!(finished(&interrupted), 6, "the only copy was overwritten");
    assert_eq!(
        std::fs::read(cut.join("episodes.mcap.partial")).unwrap(),
        partial
    );
    for f in ["trajectories.jsonl", "summary.json", "sft/messages.jsonl"] {
        assert_eq!(
            support::output_file(&whole, f),
            support::output_file(&cut, f),
            "{f} differs after the resume"
        );
    }
    assert_eq!(finished(&cut.join("episodes.mcap")), 6);
}

#[test]
fn a_resume_with_another_seed_or_stage_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let o = synth(&out, &["--stage", "1", "--seed", "3"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let log = std::fs::read(out.join("episodes.mcap")).unwrap();
    let trajs = std::fs::read(out.join("trajectories.jsonl")).unwrap();
    for (flags, field) in [
        (["--stage", "1", "--seed", "4"], "seed: 3 in the log, 4 now"),
        (
            ["--stage", "2", "--seed", "3"],
            "stage: 1 in the log, 2 now",
        ),
    ] {
        let mut args = flags.to_vec();
        args.push("--resume");
        let o = synth(&out, &args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{flags:?}: {err}");
        assert!(
            err.contains("--resume refused") && err.contains(field),
            "{err}"
        );
        // Nothing moved or rewritten.
        assert_eq!(std::fs::read(out.join("episodes.mcap")).unwrap(), log);
        assert!(!out.join("episodes.mcap.interrupted").exists());
        assert_eq!(
            std::fs::read(out.join("trajectories.jsonl")).unwrap(),
            trajs
        );
    }
    // The same flags resume (nothing left to run) and write the same files.
    let o = synth(&out, &["--stage", "1", "--seed", "3", "--resume"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read(out.join("trajectories.jsonl")).unwrap(),
        trajs
    );
}
