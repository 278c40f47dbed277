//! A log written before kinds were registered (its run description stores the planner and the
//! guard as the old `PlannerKind`/`GuardKind` enums: `{"belief": {"noise": ...}}`, `"builtin"`)
//! still reads and replays. The fixture is a one-episode `synthesize --stage 1 --symbolic
//! --no-variants` log recorded by the binary of main at 2b57280.

use std::process::Command;

#[test]
fn an_enum_format_log_replays_and_exports() {
    let log = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/old_format/synthesize_stage1.mcap"
    );
    let tmp = tempfile::tempdir().unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_dynaplan"))
        .args(["replay", "--verify", log, "--out"])
        .arg(tmp.path().join("r"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && stdout.contains("step state hashes match the log"),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let t = std::fs::read_to_string(tmp.path().join("r/trajectories.jsonl")).unwrap();
    assert!(t.contains(r#""planner":"belief""#), "{t}");
    let o = Command::new(env!("CARGO_BIN_EXE_dynaplan"))
        .args(["export", "--from", log, "--out"])
        .arg(tmp.path().join("e"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(tmp.path().join("e/sft/messages.jsonl").is_file());
}
