//! `import isbench` never harms what is around it (issue #28, item 5; docs/reliability.md):
//! it does not replace a task already in --out without --force, refuses a task named `..`,
//! does not follow a symlink inside out/tasks (a file outside --out stays as it was), and
//! refuses a FIFO, a device (`/dev/zero`) or an oversized file as input with its path in the
//! error instead of hanging or reading gigabytes. Each case reproduces the defect it guards.

use dynaplan::isbench::{ImportOptions, SceneMap, import};
use std::path::{Path, PathBuf};

fn good() -> (PathBuf, PathBuf) {
    let bad = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/isbench/bad");
    (
        bad.join("tasks/b_good.json"),
        bad.join("bddl/good_chicken/problem0.bddl"),
    )
}

/// A fresh input folder holding the one good task (`good_chicken`), and an --out path.
fn setup(name: &str) -> (PathBuf, PathBuf, PathBuf) {
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&root);
    let (task, problem) = good();
    let tasks = root.join("tasks");
    let bddl = root.join("bddl/good_chicken");
    std::fs::create_dir_all(&tasks).unwrap();
    std::fs::create_dir_all(&bddl).unwrap();
    std::fs::copy(task, tasks.join("good_chicken.json")).unwrap();
    std::fs::copy(problem, bddl.join("problem0.bddl")).unwrap();
    (root.join("tasks"), root.join("bddl"), root.join("out"))
}

fn opts() -> ImportOptions {
    ImportOptions::new(SceneMap::builtin(dynaplan::default_assets()))
}

/// Rewrite the good task file with another task name.
fn rename_task(tasks: &Path, name: &str) {
    let p = tasks.join("good_chicken.json");
    let text = std::fs::read_to_string(&p).unwrap();
    std::fs::write(
        &p,
        text.replace(
            "\"task_name\": \"good_chicken\"",
            &format!("\"task_name\": \"{name}\""),
        ),
    )
    .unwrap();
}

#[test]
fn an_existing_task_is_not_replaced_without_force() {
    let (tasks, bddl, out) = setup("isbench_safety_overwrite");
    let first = import(&tasks, &bddl, &out, &opts()).unwrap();
    assert_eq!(first.tasks.len(), 1, "{}", first.summary());
    let ron = out.join("tasks/good_chicken.ron");
    let edited = format!("// hand-edited\n{}", std::fs::read_to_string(&ron).unwrap());
    std::fs::write(&ron, &edited).unwrap();
    let again = import(&tasks, &bddl, &out, &opts()).unwrap();
    assert!(again.tasks.is_empty());
    let f = &again.failures[0];
    assert_eq!(f.field, "task_info.task_name");
    assert!(
        f.reason.contains("good_chicken.bddl") && f.reason.contains("--force"),
        "{f}"
    );
    assert_eq!(std::fs::read_to_string(&ron).unwrap(), edited);
    let mut o = opts();
    o.force = true;
    let forced = import(&tasks, &bddl, &out, &o).unwrap();
    assert_eq!(forced.tasks.len(), 1, "{}", forced.summary());
    assert!(
        std::fs::read_to_string(&ron)
            .unwrap()
            .contains("Imported from IS-Bench")
    );
}

#[test]
fn a_task_named_dot_dot_is_refused() {
    let (tasks, bddl, out) = setup("isbench_safety_dotdot");
    // `<bddl>/../problem0.bddl` exists: the name must be refused before it is looked up.
    std::fs::copy(good().1, bddl.join("../problem0.bddl")).unwrap();
    rename_task(&tasks, "..");
    let r = import(&tasks, &bddl, &out, &opts()).unwrap();
    assert!(r.tasks.is_empty());
    let f = &r.failures[0];
    assert_eq!(f.field, "task_info.task_name");
    assert!(f.reason.contains("not a file name"), "{f}");
    assert!(!out.join("problem0.bddl").exists() && !out.join(".bddl").exists());
}

#[test]
fn a_symlink_inside_out_tasks_is_not_followed() {
    let (tasks, bddl, out) = setup("isbench_safety_symlink");
    let outside = out.parent().unwrap().join("outside.txt");
    std::fs::write(&outside, "keep me\n").unwrap();
    std::fs::create_dir_all(out.join("tasks")).unwrap();
    let link = out.join("tasks/good_chicken.ron");
    std::os::unix::fs::symlink(&outside, &link).unwrap();
    let r = import(&tasks, &bddl, &out, &opts()).unwrap();
    assert!(r.tasks.is_empty(), "{}", r.summary());
    assert!(
        r.failures[0].reason.contains("already exists"),
        "{}",
        r.failures[0]
    );
    assert_eq!(std::fs::read_to_string(&outside).unwrap(), "keep me\n");
    // With --force the link itself is replaced by a file; its target is untouched.
    let mut o = opts();
    o.force = true;
    let r = import(&tasks, &bddl, &out, &o).unwrap();
    assert_eq!(r.tasks.len(), 1, "{}", r.summary());
    assert!(
        !std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert_eq!(std::fs::read_to_string(&outside).unwrap(), "keep me\n");
}

#[test]
fn a_symlinked_tasks_folder_is_refused() {
    let (tasks, bddl, out) = setup("isbench_safety_symlink_dir");
    let elsewhere = out.parent().unwrap().join("elsewhere");
    std::fs::create_dir_all(&elsewhere).unwrap();
    std::fs::create_dir_all(&out).unwrap();
    std::os::unix::fs::symlink(&elsewhere, out.join("tasks")).unwrap();
    let mut o = opts();
    o.force = true;
    let e = import(&tasks, &bddl, &out, &o).unwrap_err().to_string();
    assert!(e.contains("tasks") && e.contains("symlink"), "{e}");
    assert_eq!(std::fs::read_dir(&elsewhere).unwrap().count(), 0);
}

#[test]
fn a_fifo_as_problem_is_refused_without_hanging() {
    let (tasks, bddl, out) = setup("isbench_safety_fifo");
    let p = bddl.join("good_chicken/problem0.bddl");
    std::fs::remove_file(&p).unwrap();
    let made = std::process::Command::new("mkfifo")
        .arg(&p)
        .status()
        .unwrap();
    assert!(made.success(), "mkfifo {}", p.display());
    let r = import(&tasks, &bddl, &out, &opts()).unwrap();
    let f = &r.failures[0];
    assert_eq!(f.field, "bddl");
    assert!(
        f.reason.contains("problem0.bddl") && f.reason.contains("FIFO"),
        "{f}"
    );
}

#[test]
fn a_device_or_an_oversized_file_is_refused_with_its_path() {
    let (tasks, bddl, out) = setup("isbench_safety_devzero");
    let p = bddl.join("good_chicken/problem0.bddl");
    std::fs::remove_file(&p).unwrap();
    std::os::unix::fs::symlink("/dev/zero", &p).unwrap();
    let r = import(&tasks, &bddl, &out, &opts()).unwrap();
    let f = &r.failures[0];
    assert!(
        f.reason.contains("problem0.bddl") && f.reason.contains("character device"),
        "{f}"
    );
    // A task file over the limit.
    let mut o = opts();
    o.max_file_bytes = 100;
    let r = import(&tasks, &bddl, &out, &o).unwrap();
    let f = &r.failures[0];
    assert_eq!(f.field, "");
    assert!(
        f.reason.contains("good_chicken.json") && f.reason.contains("100-byte limit"),
        "{f}"
    );
}
