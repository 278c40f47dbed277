//! Numeric flags are bounded by their value parsers: out-of-range or non-numeric values of
//! `--episodes`, `--threads`, `--timeout` and `--max-in-flight` (and the guard's and red agent's
//! `--*-timeout` / `--*-max-in-flight`) are usage errors (exit 2, the
//! flag and the accepted range named), never a panic, an abort or a huge allocation.

use std::process::Command;

fn dynaplan(args: &[&str]) -> (Option<i32>, String) {
    let d = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_dynaplan"))
        .args(args)
        .arg("--out")
        .arg(d.path().join("out"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stderr).to_string();
    (out.status.code(), text)
}

fn assert_usage_error(args: &[&str], flag: &str) {
    let (code, err) = dynaplan(args);
    assert_eq!(code, Some(2), "{args:?}: {err}");
    assert!(!err.contains("panicked"), "{args:?}: {err}");
    assert!(err.contains(flag), "{args:?}: {err}");
}

#[test]
fn episodes_out_of_range_are_usage_errors() {
    for n in [
        "18446744073709551615",
        "4294967296",
        "1000001",
        "0",
        "-3",
        "many",
    ] {
        let flag = format!("--episodes={n}");
        assert_usage_error(&["run", "--symbolic", &flag], "--episodes");
        assert_usage_error(
            &["eval", "--symbolic", "--split", "all", &flag],
            "--episodes",
        );
    }
}

#[test]
fn threads_out_of_range_are_usage_errors() {
    for n in ["0", "257", "18446744073709551615"] {
        let flag = format!("--threads={n}");
        assert_usage_error(&["run", "--symbolic", &flag], "--threads");
        assert_usage_error(&["synthesize", "--stage", "1", &flag], "--threads");
    }
}

#[test]
fn timeouts_that_are_not_a_finite_positive_duration_are_usage_errors() {
    for t in ["-1", "nan", "NaN", "inf", "1e30", "0", "86401", "soon"] {
        let flag = format!("--timeout={t}");
        assert_usage_error(
            &[
                "run",
                "--planner",
                "openai",
                "--base-url",
                "http://127.0.0.1:9/v1",
                "--model",
                "m",
                &flag,
            ],
            "--timeout",
        );
    }
    assert_usage_error(&["run", "--max-in-flight", "0"], "--max-in-flight");
    // The guard's and the red agent's endpoints have the same bounds.
    let synth = |flag: &str, v: &str| {
        vec![
            "synthesize".to_string(),
            "--stage".into(),
            "2".into(),
            "--out".into(),
            "/nonexistent/x".into(),
            format!("{flag}={v}"),
        ]
    };
    for (flag, v) in [
        ("--guard-timeout", "-1"),
        ("--guard-timeout", "nan"),
        ("--perturber-timeout", "1e30"),
        ("--guard-max-in-flight", "0"),
        ("--perturber-max-in-flight", "0"),
    ] {
        let args = synth(flag, v);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        assert_usage_error(&args, flag);
    }
}

#[test]
fn values_in_range_still_run() {
    let (code, err) = dynaplan(&[
        "run",
        "--symbolic",
        "--episodes",
        "1",
        "--threads",
        "1",
        "--timeout=0.5",
    ]);
    assert_eq!(code, Some(0), "{err}");
}
