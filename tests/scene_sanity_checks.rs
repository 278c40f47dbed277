//! Scene and object geometry is checked while the assets load: a zero or negative fixture size
//! (which used to panic in reach), a non-finite coordinate, an object of negative size and a
//! room too large for the free-space grid (a 100000 m room used to abort on a 1 TB allocation)
//! are errors naming the file and the line, and nothing runs.

mod support;

use std::path::Path;
use support::copy_dir;

/// A copy of the bundled kb/ and robots/ with one scene and one task.
fn small_assets() -> tempfile::TempDir {
    let d = tempfile::tempdir().unwrap();
    let src = dynaplan::default_assets();
    for sub in ["kb", "robots"] {
        copy_dir(&src.join(sub), &d.path().join(sub));
    }
    std::fs::create_dir_all(d.path().join("scenes")).unwrap();
    std::fs::copy(
        src.join("scenes/apartment_a.ron"),
        d.path().join("scenes/apartment_a.ron"),
    )
    .unwrap();
    std::fs::create_dir_all(d.path().join("tasks")).unwrap();
    std::fs::copy(
        src.join("tasks/store_milk.bddl"),
        d.path().join("tasks/store_milk.bddl"),
    )
    .unwrap();
    let side = std::fs::read_to_string(src.join("tasks/store_milk.ron")).unwrap();
    let start = side.find("scenes:").unwrap();
    let end = start + side[start..].find(']').unwrap() + 1;
    let side = format!(
        "{}scenes: [\"apartment_a\"]{}",
        &side[..start],
        &side[end..]
    );
    std::fs::write(d.path().join("tasks/store_milk.ron"), side).unwrap();
    d
}

/// Replace `from` by `to` in `rel` of the copy; returns the 1-based line of the change.
fn edit(dir: &Path, rel: &str, from: &str, to: &str) -> usize {
    let p = dir.join(rel);
    let s = std::fs::read_to_string(&p).unwrap();
    let at = s
        .find(from)
        .unwrap_or_else(|| panic!("{from} not in {rel}"));
    std::fs::write(&p, s.replacen(from, to, 1)).unwrap();
    s[..at].matches('\n').count() + 1
}

fn load_err(dir: &Path) -> String {
    match dynaplan::load_library(dir) {
        Ok(_) => panic!("expected a load error"),
        Err(e) => e.to_string(),
    }
}

/// The error is `FILE:LINE:COLUMN: message` with this file and line.
fn assert_located(e: &str, file: &str, line: usize, words: &str) {
    assert!(e.contains(&format!("{file}:{line}:")), "{e}");
    assert!(e.contains(words), "{e}");
}

#[test]
fn the_small_copy_loads() {
    let d = small_assets();
    dynaplan::load_library(d.path()).unwrap();
}

#[test]
fn negative_and_zero_fixture_sizes_are_located_errors() {
    for bad in ["(-0.8, 0.7, 1.8)", "(0.8, 0.0, 1.8)", "(0.8, 0.7, 1000.0)"] {
        let d = small_assets();
        let line = edit(
            d.path(),
            "scenes/apartment_a.ron",
            "size: (0.8, 0.7, 1.8)",
            &format!("size: {bad}"),
        );
        let e = load_err(d.path());
        assert_located(&e, "apartment_a.ron", line, "a size must be greater than 0");
    }
}

#[test]
fn non_finite_coordinates_are_located_errors() {
    for bad in ["(inf, 3.3)", "(NaN, 3.3)", "(0.45, -inf)"] {
        let d = small_assets();
        let line = edit(
            d.path(),
            "scenes/apartment_a.ron",
            "at: (0.45, 3.3)",
            &format!("at: {bad}"),
        );
        let e = load_err(d.path());
        assert_located(&e, "apartment_a.ron", line, "must be a finite number");
    }
    let d = small_assets();
    let line = edit(
        d.path(),
        "scenes/apartment_a.ron",
        "(at: (5.0, 2.0), width: 1.2)",
        "(at: (5.0, 2.0), width: -1.2)",
    );
    assert_located(&load_err(d.path()), "apartment_a.ron", line, "a width");
}

#[test]
fn huge_and_empty_rooms_are_located_errors() {
    // A 100000 m room (it aborted on a 1 TB grid allocation): its coordinate is out of range.
    let d = small_assets();
    let line = edit(
        d.path(),
        "scenes/apartment_a.ron",
        "max: (10.0, 4.0)",
        "max: (100000.0, 100000.0)",
    );
    assert_located(&load_err(d.path()), "apartment_a.ron", line, "out of range");
    // 900 m: every coordinate in range, but the scene is too large for its grid.
    let d = small_assets();
    let line = edit(
        d.path(),
        "scenes/apartment_a.ron",
        "max: (10.0, 4.0)",
        "max: (900.0, 4.0)",
    );
    assert_located(
        &load_err(d.path()),
        "apartment_a.ron",
        line,
        "the rooms span",
    );
    // min above max.
    let d = small_assets();
    let line = edit(
        d.path(),
        "scenes/apartment_a.ron",
        "min: (5.0, 0.0), max: (10.0, 4.0)",
        "min: (10.0, 0.0), max: (5.0, 4.0)",
    );
    assert_located(
        &load_err(d.path()),
        "apartment_a.ron",
        line,
        "must be below max",
    );
}

#[test]
fn negative_object_sizes_are_located_errors() {
    let d = small_assets();
    let line = edit(
        d.path(),
        "kb/objects.ron",
        "\"bottle__of__milk.n.01\": (size: (0.08, 0.08, 0.22))",
        "\"bottle__of__milk.n.01\": (size: (0.08, -0.08, 0.22))",
    );
    assert_located(&load_err(d.path()), "objects.ron", line, "a size");
}
