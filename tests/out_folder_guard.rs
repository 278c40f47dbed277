//! `--out` over an old results folder: a non-empty folder is refused (nothing written) unless
//! `--force`, which deletes only what the command writes there, so a smaller run leaves no
//! stale `sft/images` of the larger one and files that are not the command's stay.

use std::collections::BTreeSet;
use std::path::Path;
use std::process::Command;

fn synth(out: &Path, episodes: &str, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_dynaplan"))
        .args(["synthesize", "--stage", "1", "--symbolic", "--split", "all"])
        .args(["--episodes", episodes, "--seed", "5", "--out"])
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

fn images(out: &Path) -> BTreeSet<String> {
    std::fs::read_dir(out.join("sft/images"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect()
}

/// Image files the SFT samples reference.
fn referenced(out: &Path) -> BTreeSet<String> {
    let text = std::fs::read_to_string(out.join("sft/sharegpt.jsonl")).unwrap();
    let mut v = BTreeSet::new();
    for line in text.lines() {
        let j: serde_json::Value = serde_json::from_str(line).unwrap();
        for i in j["images"].as_array().into_iter().flatten() {
            v.insert(
                i.as_str()
                    .unwrap()
                    .trim_start_matches("images/")
                    .to_string(),
            );
        }
    }
    v
}

#[test]
fn a_non_empty_out_is_refused_and_force_replaces_only_the_commands_outputs() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("synth");
    let o = synth(&out, "6", &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(images(&out), referenced(&out));
    let big = images(&out);
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let before = std::fs::read(out.join("trajectories.jsonl")).unwrap();

    let o = synth(&out, "2", &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("is not empty") && err.contains("--force"),
        "{err}"
    );
    assert_eq!(
        std::fs::read(out.join("trajectories.jsonl")).unwrap(),
        before
    );
    assert_eq!(images(&out), big, "nothing written");

    let o = synth(&out, "2", &["--force"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let small = images(&out);
    assert!(small.len() < big.len(), "{} vs {}", small.len(), big.len());
    assert_eq!(small, referenced(&out), "no stale images");
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine"
    );
    let lines = std::fs::read_to_string(out.join("trajectories.jsonl")).unwrap();
    assert_eq!(lines.lines().count(), 2);
}

#[test]
fn an_empty_or_missing_out_needs_no_force() {
    let tmp = tempfile::tempdir().unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_dynaplan"))
        .args(["run", "--symbolic", "--out"])
        .arg(tmp.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = Command::new(env!("CARGO_BIN_EXE_dynaplan"))
        .args(["run", "--symbolic", "--out"])
        .arg(tmp.path())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let o = Command::new(env!("CARGO_BIN_EXE_dynaplan"))
        .args(["run", "--symbolic", "--force", "--out"])
        .arg(tmp.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}
