//! `dynaplan splits` over an assets folder that holds the bundled tasks and imported IS-Bench
//! tasks (imported into a copy of the bundled assets, their scenes pinned to a template): the
//! imported tasks join the combinations, every regime's definition holds, and CG-Task holds
//! out several families.

mod support;
use dynaplan::isbench::{ImportOptions, SceneMap, import};
use dynaplan::splits::{SplitConfig, make_splits};
use std::path::Path;

#[test]
fn imported_and_bundled_tasks_split_together() {
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("splits_imported");
    let _ = std::fs::remove_dir_all(&root);
    support::copy_dir(&dynaplan::default_assets(), &root);
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/isbench");
    let mut map = SceneMap::builtin(&root);
    for s in [
        "Rs_int",
        "Beechwood_0_int",
        "Wainscott_0_int",
        "Pomaria_1_int",
        "Benevolence_1_int",
    ] {
        map = map.with(s, "apartment_a");
    }
    let rep = import(
        &fixtures.join("tasks"),
        &fixtures.join("bddl"),
        &root,
        &ImportOptions::new(map),
    )
    .unwrap();
    assert!(rep.failures.is_empty(), "{}", rep.summary());

    let bundled = dynaplan::load_library(&dynaplan::default_assets()).unwrap();
    let lib = dynaplan::load_library(&root).unwrap();
    assert_eq!(lib.tasks.len(), bundled.tasks.len() + rep.tasks.len());
    let s = make_splits(&lib, 0, &SplitConfig::default());
    s.check().unwrap();
    assert_eq!(s.combos.len(), lib.combos.len());
    for t in &rep.tasks {
        assert!(
            s.combos.iter().any(|c| c.task == t.task),
            "{} is in the split",
            t.task
        );
    }
    assert!(s.held_out_tasks.len() >= 2, "{}", s.summary());
    assert!(s.counts.cg_task > 0, "{}", s.summary());
}
