//! `validate` bounds every oracle search: a task whose goal cannot be reached (one conjunct
//! freezes a table) is reported unsolved within `--max-nodes` with the reason,
//! `"oracle_outcome": "budget"` (the error text is "the oracle found no plan: unsolved:
//! budget (...)" unless the reference plan's failure comes first), instead of searching on.

mod support;

use std::path::Path;
use std::process::Command;
use support::copy_dir;

#[test]
fn an_unreachable_goal_is_unsolved_within_the_node_budget() {
    let d = tempfile::tempdir().unwrap();
    let src = dynaplan::default_assets();
    for sub in ["kb", "robots"] {
        copy_dir(&src.join(sub), &d.path().join(sub));
    }
    std::fs::create_dir_all(d.path().join("scenes")).unwrap();
    std::fs::copy(
        src.join("scenes/house_a.ron"),
        d.path().join("scenes/house_a.ron"),
    )
    .unwrap();
    std::fs::create_dir_all(d.path().join("tasks")).unwrap();
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/oracle_scale");
    let bddl = std::fs::read_to_string(fixtures.join("tidy_kitchen_12.bddl")).unwrap();
    let goal = "(ontop ?cup.n.01_1 ?table.n.02_2)";
    assert!(bddl.contains(goal));
    // Nothing in the scene freezes a table: the goal is unreachable.
    let bddl = bddl.replace(goal, &format!("{goal}\n            (frozen ?table.n.02_2)"));
    std::fs::write(d.path().join("tasks/tidy_kitchen_12.bddl"), bddl).unwrap();
    let side = std::fs::read_to_string(fixtures.join("tidy_kitchen_12.ron")).unwrap();
    // A one-step reference plan (it fails: the goal does not hold).
    let start = side.find("reference_plan:").unwrap();
    let end = start + side[start..].find(']').unwrap() + 1;
    let side = format!(
        "{}reference_plan: [\"DONE()\"]{}",
        &side[..start],
        &side[end..]
    );
    std::fs::write(d.path().join("tasks/tidy_kitchen_12.ron"), side).unwrap();

    let out = Command::new(env!("CARGO_BIN_EXE_dynaplan"))
        .args(["validate", "--json", "--max-nodes", "20000", "--assets"])
        .arg(d.path())
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rows = v["combos"].as_array().unwrap();
    assert_eq!(rows.len(), 1);
    let r = &rows[0];
    assert_eq!(r["oracle_ok"], false);
    assert_eq!(r["oracle_outcome"], "budget", "{r}");
    let e = r["error"].as_str().unwrap();
    assert!(
        e.contains("PREMATURE_DONE") || e.contains("unsolved: budget"),
        "{e}"
    );
}

#[test]
fn the_node_budget_flag_is_bounded() {
    for n in ["0", "1", "18446744073709551615"] {
        let out = Command::new(env!("CARGO_BIN_EXE_dynaplan"))
            .args(["validate", "--max-nodes", n])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{n}");
    }
}
