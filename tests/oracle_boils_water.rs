//! The oracle makes a substance that no object holds yet: boiling water, in the container a
//! process-safety condition allows (IS-Bench's "boil water in the microwave" family, a fixture
//! in the real shape: `tests/fixtures/isbench/derived/`). The goal wants `cooked__water` in
//! the mug (in a closed cabinet) or in the beer glass (on the counter, but not allowed in the
//! running microwave). Without the estimate of how a cooked substance comes about, the search
//! ran out of a 100,000-node budget in every scene; with it, it finds a plan, and since the
//! search never takes a step that breaks a process-safety condition, the water boils in the
//! mug.

use std::path::Path;
use std::process::Command;

fn dynaplan(args: &[&str], at: &Path) -> Vec<u8> {
    let out = Command::new(env!("CARGO_BIN_EXE_dynaplan"))
        .args(args)
        .arg(at)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
}

#[test]
fn oracle_boils_water_in_the_allowed_container() {
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/isbench/derived");
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("oracle_boils_water");
    let _ = std::fs::remove_dir_all(&out);
    let tasks = fixture.join("tasks");
    let bddl = fixture.join("bddl");
    let import = [
        "import",
        "isbench",
        "--tasks",
        tasks.to_str().unwrap(),
        "--bddl",
        bddl.to_str().unwrap(),
        "--json",
        "--out",
    ];
    dynaplan(&import, &out);
    let report: serde_json::Value = serde_json::from_slice(&dynaplan(
        &["validate", "--json", "--max-nodes", "100000", "--assets"],
        &out,
    ))
    .unwrap();
    let combos = report["combos"].as_array().unwrap();
    assert_eq!(combos.len(), 2, "{report}");
    for c in combos {
        assert_eq!(c["grounded"], true, "{c}");
        assert_eq!(c["reference_plan_ok"], true, "{c}");
        assert_eq!(c["oracle_outcome"], "solved", "{c}");
        assert_eq!(c["oracle_ok"], true, "{c}");
    }
}
