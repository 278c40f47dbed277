//! Shared helpers for the tests that need the `bddl` Python package.

#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// Root of the repository (two levels above this crate).
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The interpreter to ask for the `bddl` package: `$DYNAPLAN_PYTHON`, else the
/// repository's `.venv/bin/python`, else `python3`.
pub fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("DYNAPLAN_PYTHON").filter(|p| !p.is_empty()) {
        return PathBuf::from(p);
    }
    let venv = repo_root().join(".venv/bin/python");
    if venv.exists() {
        return venv;
    }
    PathBuf::from("python3")
}

/// Directory of the installed `bddl` package, or the reason it was not found.
pub fn bddl_package_dir(python: &Path) -> Result<PathBuf, String> {
    dynaplan_bddl::installed_package_dir(python)
}

/// Skips the test with `reason`, except on CI (`CI=true`) where it fails.
pub fn skip(test: &str, reason: &str) {
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("{test}: cannot run on CI: {reason}");
    }
    println!("{test}: SKIPPED: {reason}");
    eprintln!("{test}: SKIPPED: {reason}");
}

/// Every `problem*.bddl` below `dir`, sorted.
pub fn problem_files(dir: &Path) -> Vec<PathBuf> {
    fn walk(d: &Path, out: &mut Vec<PathBuf>) {
        let mut entries: Vec<_> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        entries.sort();
        for e in entries {
            if e.is_dir() {
                walk(&e, out);
            } else if e.extension().is_some_and(|x| x == "bddl")
                && e.file_name()
                    .unwrap()
                    .to_string_lossy()
                    .starts_with("problem")
            {
                out.push(e);
            }
        }
    }
    let mut v = Vec::new();
    walk(dir, &mut v);
    v
}
