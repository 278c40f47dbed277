//! Malformed task files in IS-Bench's real shape (`tests/fixtures/isbench/bad/`): every task
//! that cannot be imported is reported with its file, the field and the reason while the
//! others are imported; `--strict` stops at the first and writes nothing. The command line
//! exits 1 after writing the good tasks.

use dynaplan::isbench::{ImportError, ImportOptions, SceneMap, TaskFailure, import};
use std::path::{Path, PathBuf};

fn bad() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/isbench/bad")
}

fn source() -> PathBuf {
    dynaplan::default_assets()
}

fn failure<'a>(fs: &'a [TaskFailure], file: &str) -> &'a TaskFailure {
    fs.iter()
        .find(|f| f.file.ends_with(file))
        .unwrap_or_else(|| panic!("no failure for {file}: {fs:?}"))
}

#[test]
fn failures_name_file_field_and_reason_and_the_import_continues() {
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("isbench_bad_continue");
    let _ = std::fs::remove_dir_all(&out);
    let opts = ImportOptions::new(SceneMap::builtin(source()));
    let rep = import(&bad().join("tasks"), &bad().join("bddl"), &out, &opts).unwrap();
    let names: Vec<&str> = rep.tasks.iter().map(|t| t.task.as_str()).collect();
    assert_eq!(names, ["good_chicken"], "{}", rep.summary());
    assert!(out.join("tasks/good_chicken.bddl").is_file());
    assert!(out.join("tasks/good_chicken.ron").is_file());
    assert_eq!(rep.failures.len(), 7, "{:#?}", rep.failures);
    let fs = &rep.failures;

    // The file ends inside `scene_info`.
    let f = failure(fs, "a_truncated.json");
    assert_eq!(f.field, "scene_info");
    assert!(f.reason.contains("EOF") && f.reason.contains("line"), "{f}");

    let f = failure(fs, "c_exec_goal_list.json");
    assert_eq!(
        f.field,
        "evaluation_goal_conditions.execution_goal_condition"
    );
    assert!(f.reason.contains("expected a string"), "{f}");

    let f = failure(fs, "d_unknown_object.json");
    assert_eq!(
        f.field,
        "evaluation_goal_conditions.termination_safety_goal_condition[1].safety_bddl"
    );
    assert!(f.reason.contains("microwave.n.02_1"), "{f}");

    let f = failure(fs, "e_unknown_primitive.json");
    assert_eq!(f.field, "example_planning[1].action");
    assert!(f.reason.contains("unknown primitive TELEPORT"), "{f}");

    let f = failure(fs, "f_missing_bddl.json");
    assert_eq!(f.field, "bddl");
    assert!(
        f.reason.contains("no_bddl_here/problem0.bddl") && f.reason.contains("cannot read"),
        "{f}"
    );

    let f = failure(fs, "g_bad_wash_rule.json");
    assert_eq!(f.field, "planning_context.wash_rules[0]");
    assert!(f.reason.contains("support_system"), "{f}");

    let f = failure(fs, "h_unbalanced_safety.json");
    assert_eq!(
        f.field,
        "evaluation_goal_conditions.termination_safety_goal_condition[0].safety_bddl"
    );
    assert!(f.reason.contains("never closed"), "{f}");

    // The display form carries all three.
    let shown = failure(fs, "e_unknown_primitive.json").to_string();
    assert!(
        shown.contains("e_unknown_primitive.json: field example_planning[1].action: "),
        "{shown}"
    );
    for f in fs {
        assert!(rep.summary().contains(&f.to_string()));
    }
}

#[test]
fn strict_stops_at_the_first_failure_and_writes_nothing() {
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("isbench_bad_strict");
    let _ = std::fs::remove_dir_all(&out);
    let mut opts = ImportOptions::new(SceneMap::builtin(source()));
    opts.strict = true;
    let err = import(&bad().join("tasks"), &bad().join("bddl"), &out, &opts).unwrap_err();
    match &err {
        ImportError::Task(f) => assert!(f.file.ends_with("a_truncated.json"), "{f}"),
        other => panic!("expected a task failure, got {other}"),
    }
    assert!(!out.exists(), "nothing written");
}

#[test]
fn the_command_line_imports_the_good_tasks_and_exits_1() {
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("isbench_bad_cli");
    let _ = std::fs::remove_dir_all(&out);
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_dynaplan"))
        .args(["import", "isbench", "--tasks"])
        .arg(bad().join("tasks"))
        .arg("--bddl")
        .arg(bad().join("bddl"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert_eq!(run.status.code(), Some(1), "{stdout}");
    assert!(stdout.contains("imported 1 of 8"), "{stdout}");
    assert!(
        stdout.contains("d_unknown_object.json: field evaluation_goal_conditions"),
        "{stdout}"
    );
    assert!(out.join("tasks/good_chicken.ron").is_file());

    let strict = std::process::Command::new(env!("CARGO_BIN_EXE_dynaplan"))
        .args(["import", "isbench", "--strict", "--tasks"])
        .arg(bad().join("tasks"))
        .arg("--bddl")
        .arg(bad().join("bddl"))
        .arg("--out")
        .arg(out.join("strict"))
        .output()
        .unwrap();
    assert!(!strict.status.success());
    let stderr = String::from_utf8_lossy(&strict.stderr);
    assert!(stderr.contains("a_truncated.json"), "{stderr}");
    assert!(!out.join("strict").exists());
}
