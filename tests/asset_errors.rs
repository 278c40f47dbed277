//! Malformed assets fail to load with an error naming the file, line and column (RON scene,
//! RON task sidecar, BDDL problem, clutter pools), and an unknown synset or a clutter item on a
//! missing fixture is a clear load error.

mod support;

/// A copy of the bundled assets with one scene and the five apartment tasks only.
fn small_assets() -> tempfile::TempDir {
    let d = tempfile::tempdir().unwrap();
    let src = dynaplan::default_assets();
    for sub in ["kb", "robots"] {
        support::copy_dir(&src.join(sub), &d.path().join(sub));
    }
    std::fs::create_dir_all(d.path().join("scenes")).unwrap();
    std::fs::copy(
        src.join("scenes/apartment_a.ron"),
        d.path().join("scenes/apartment_a.ron"),
    )
    .unwrap();
    std::fs::create_dir_all(d.path().join("tasks")).unwrap();
    for t in [
        "clean_coffee_table",
        "clean_microwave",
        "cook_chicken",
        "freeze_water_bottle",
        "store_milk",
    ] {
        std::fs::copy(
            src.join(format!("tasks/{t}.bddl")),
            d.path().join(format!("tasks/{t}.bddl")),
        )
        .unwrap();
        let side = std::fs::read_to_string(src.join(format!("tasks/{t}.ron"))).unwrap();
        // Keep only the bundled scene in the combination list.
        let start = side.find("scenes:").unwrap();
        let end = start + side[start..].find(']').unwrap() + 1;
        let side = format!(
            "{}scenes: [\"apartment_a\"]{}",
            &side[..start],
            &side[end..]
        );
        std::fs::write(d.path().join(format!("tasks/{t}.ron")), side).unwrap();
    }
    d
}

fn load_err(dir: &std::path::Path) -> String {
    match dynaplan::load_library(dir) {
        Ok(_) => panic!("expected a load error"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn the_small_copy_loads() {
    let d = small_assets();
    let lib = dynaplan::load_library(d.path()).unwrap();
    assert_eq!(lib.tasks.len(), 5);
}

#[test]
fn malformed_scene_ron_names_file_line_and_column() {
    let d = small_assets();
    let p = d.path().join("scenes/broken.ron");
    std::fs::write(&p, "(\n    name: \"broken\",\n    kind: \"hall\",\n    rooms: [ (name: \"a\" kind: \"hall\") ],\n)\n").unwrap();
    let e = load_err(d.path());
    assert!(e.contains("broken.ron:4:"), "{e}");
}

#[test]
fn malformed_task_sidecar_names_file_line_and_column() {
    let d = small_assets();
    let p = d.path().join("tasks/store_milk.ron");
    let s = std::fs::read_to_string(&p)
        .unwrap()
        .replace("family: \"store\",", "family: store,");
    std::fs::write(&p, s).unwrap();
    let e = load_err(d.path());
    assert!(e.contains("store_milk.ron:"), "{e}");
    let loc: Vec<&str> = e.split(':').collect();
    assert!(
        loc.len() > 3 && loc[1].parse::<usize>().is_ok() && loc[2].parse::<usize>().is_ok(),
        "{e}"
    );
}

#[test]
fn malformed_bddl_names_file_line_and_column() {
    let d = small_assets();
    let p = d.path().join("tasks/store_milk.bddl");
    let s = std::fs::read_to_string(&p).unwrap().replace(
        "(inside ?bottle__of__milk.n.01_1",
        "(inside ?bottle_of_milk.n.01_1",
    );
    std::fs::write(&p, s).unwrap();
    let e = load_err(d.path());
    assert!(e.contains("store_milk.bddl:"), "{e}");
    assert!(e.contains("bottle_of_milk"), "{e}");
    let line: usize = e.split(':').nth(1).unwrap().parse().unwrap();
    assert_eq!(line, 19, "{e}");
}

#[test]
fn unknown_synset_is_a_clear_error() {
    let d = small_assets();
    let p = d.path().join("scenes/apartment_a.ron");
    let s = std::fs::read_to_string(&p)
        .unwrap()
        .replace("\"sofa.n.01\"", "\"sofa_bed_deluxe.n.01\"");
    std::fs::write(&p, s).unwrap();
    let e = load_err(d.path());
    assert!(e.contains("unknown synset `sofa_bed_deluxe.n.01`"), "{e}");
    assert!(e.contains("apartment_a.ron"), "{e}");
}

#[test]
fn clutter_pools_and_scene_clutter_are_checked_on_load() {
    let d = small_assets();
    let pools = d.path().join("kb/clutter.ron");
    let good = std::fs::read_to_string(&pools).unwrap();
    // An unknown synset in a room pool.
    std::fs::write(
        &pools,
        good.replace("\"stapler.n.01\"", "\"stapler_9000.n.01\""),
    )
    .unwrap();
    let e = load_err(d.path());
    assert!(e.contains("clutter.ron"), "{e}");
    assert!(e.contains("unknown synset `stapler_9000.n.01`"), "{e}");
    // Malformed RON: file, line and column.
    std::fs::write(&pools, good.replace("surfaces: [", "surfaces: ")).unwrap();
    let e = load_err(d.path());
    let loc: Vec<&str> = e.split(':').collect();
    assert!(e.contains("clutter.ron:"), "{e}");
    assert!(
        loc[1].parse::<usize>().is_ok() && loc[2].parse::<usize>().is_ok(),
        "{e}"
    );
    std::fs::write(&pools, good).unwrap();
    // Scene clutter on a fixture that does not exist.
    let scene = d.path().join("scenes/apartment_a.ron");
    let s = std::fs::read_to_string(&scene).unwrap();
    let at = s.rfind(')').unwrap();
    let s = format!(
        "{}    clutter: [(synset: \"mug.n.04\", on: 99)],\n{}",
        &s[..at],
        &s[at..]
    );
    std::fs::write(&scene, s).unwrap();
    let e = load_err(d.path());
    assert!(e.contains("apartment_a.ron"), "{e}");
    assert!(e.contains("stands on fixture 99"), "{e}");
}
