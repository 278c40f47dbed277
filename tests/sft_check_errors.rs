//! `sft check` on a folder it cannot read: a missing file is named by its path, a bad line by
//! its file and line and what was expected there; the command exits 1 with that message.

use std::path::Path;

fn fixture() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/sft_check")
}

/// A copy of the fixture folder with `messages.jsonl` replaced by `messages` (None: removed).
fn folder(messages: Option<&str>) -> tempfile::TempDir {
    let d = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(d.path().join("sft")).unwrap();
    std::fs::copy(
        fixture().join("trajectories.jsonl"),
        d.path().join("trajectories.jsonl"),
    )
    .unwrap();
    if let Some(m) = messages {
        std::fs::write(d.path().join("sft/messages.jsonl"), m).unwrap();
    }
    d
}

fn error(dir: &Path) -> String {
    dynaplan::sft_check::check(dir).unwrap_err().to_string()
}

fn first_line() -> String {
    std::fs::read_to_string(fixture().join("sft/messages.jsonl"))
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .to_string()
}

#[test]
fn missing_files_are_named() {
    let d = tempfile::tempdir().unwrap();
    let e = error(d.path());
    assert!(
        e.contains(&d.path().join("trajectories.jsonl").display().to_string()),
        "{e}"
    );
    let d = folder(None);
    let e = error(d.path());
    let want = d.path().join("sft").join("messages.jsonl");
    assert!(e.contains(&want.display().to_string()), "{e}");
    assert!(e.contains("no such file"), "{e}");
}

#[test]
fn bad_lines_are_named_with_what_was_expected() {
    let good = first_line();
    let cases = [
        (format!("{good}\nnot json\n"), ":2: expected a JSON object"),
        (
            good.replace("ep000000_s001", "sample-1"),
            ":1: id `sample-1`: expected ep<episode>_s<step>",
        ),
        (
            good.replace("ep000000_s001", "ep000009_s001"),
            ":1: sample `ep000009_s001` names episode 9 step 1, which",
        ),
        (
            good.replace(r#"{\"primitive\""#, r#"{\"verb\""#),
            ":1: the assistant text: expected a target",
        ),
        (
            good.replace(r#""role":"user""#, r#""role":"human""#),
            ":1: expected a `user` message",
        ),
    ];
    for (text, want) in cases {
        let d = folder(Some(&text));
        let e = error(d.path());
        assert!(e.contains("messages.jsonl"), "{e}");
        assert!(e.contains(want), "expected `{want}` in: {e}");
    }
    // A bad trajectory line is named too.
    let d = folder(Some(&good));
    std::fs::write(d.path().join("trajectories.jsonl"), "{}\n").unwrap();
    let e = error(d.path());
    assert!(e.contains("trajectories.jsonl:1: not a trajectory"), "{e}");
}

#[test]
fn the_command_exits_1_with_the_message() {
    let d = folder(Some("[]\n"));
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_dynaplan"))
        .args(["sft", "check"])
        .arg(d.path())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8(o.stderr).unwrap();
    assert!(
        err.contains("messages.jsonl:1: expected a string `id`"),
        "{err}"
    );
}
