//! A synthesis run killed mid-way (SIGKILL) and continued with `--resume` writes the same
//! trajectories, SFT files and summary as an uninterrupted run, and its log holds every episode
//! exactly once.

mod support;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

fn synth(out: &Path, resume: bool) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_dynaplan"));
    c.args([
        "synthesize",
        "--stage",
        "2",
        "--episodes",
        "8",
        "--seed",
        "3",
        "--split",
        "all",
        "--batch",
        "1",
        "--symbolic",
        "--out",
    ])
    .arg(out);
    if resume {
        c.arg("--resume");
    }
    c
}

#[test]
fn killed_then_resumed_synthesis_equals_an_uninterrupted_one() {
    let tmp = tempfile::tempdir().unwrap();
    let whole = tmp.path().join("whole");
    assert!(synth(&whole, false).status().unwrap().success());

    let cut = tmp.path().join("cut");
    let mut child = synth(&cut, false)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let log = cut.join("episodes.mcap");
    let t0 = Instant::now();
    let mut killed_after = 0;
    loop {
        if let Ok((_, done)) = dynaplan_record::finished_episodes(&log)
            && done.len() >= 2
        {
            killed_after = done.len();
            break;
        }
        if child.try_wait().unwrap().is_some() || t0.elapsed() > Duration::from_secs(300) {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().ok();
    child.wait().unwrap();
    assert!(
        killed_after >= 2,
        "the run finished before it could be killed"
    );
    assert!(
        !cut.join("summary.json").exists(),
        "killed before writing outputs"
    );
    let (_, done) = dynaplan_record::finished_episodes(&log).unwrap();
    assert!(done.len() < 8, "killed mid-way");

    assert!(synth(&cut, true).status().unwrap().success());
    for f in [
        "trajectories.jsonl",
        "summary.json",
        "sft/messages.jsonl",
        "sft/sharegpt.jsonl",
    ] {
        assert_eq!(
            support::output_file(&whole, f),
            support::output_file(&cut, f),
            "{f} differs after resume"
        );
    }
    let a = dynaplan_record::read_log(whole.join("episodes.mcap")).unwrap();
    let b = dynaplan_record::read_log(cut.join("episodes.mcap")).unwrap();
    assert_eq!(a.trajectories_jsonl(), b.trajectories_jsonl());
    assert_eq!(b.episodes.len(), 8);
    for ch in &a.channels {
        assert_eq!(ch.messages, b.count(&ch.topic), "{}", ch.topic);
    }
}
