//! The IS-Bench importer turns tasks in that benchmark's JSON shape (fixtures in
//! `tests/fixtures/isbench/`) into an assets folder that validates: hidden frozen start states
//! become init literals, two-argument CUT / WAIT_FOR_FROZEN and one-argument WAIT are mapped,
//! golden plans gain the navigation and grasps reach requires, and unknown scenes are errors.

use dynaplan::isbench::{ImportReport, SceneMap, family_of, import, map_action};
use dynaplan_core::assets::{Gate, TaskSidecar, When, parse_ron};
use dynaplan_core::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/isbench")
}

/// A source assets folder with the bundled knowledge base, robot and only `apartment_a`, so the
/// test does not depend on which other scenes the bundled assets grow.
fn source_assets(root: &Path) -> PathBuf {
    let bundled = dynaplan::default_assets();
    let src = root.join("source");
    for d in ["kb", "robots", "scenes"] {
        std::fs::create_dir_all(src.join(d)).unwrap();
    }
    for f in ["kb/synsets.json", "kb/objects.ron", "robots/humanoid.urdf"] {
        std::fs::copy(bundled.join(f), src.join(f)).unwrap();
    }
    std::fs::copy(
        bundled.join("scenes/apartment_a.ron"),
        src.join("scenes/apartment_a.ron"),
    )
    .unwrap();
    src
}

struct Imported {
    out: PathBuf,
    report: ImportReport,
}

/// The fixtures imported once for all tests of this file.
fn imported() -> &'static Imported {
    static CELL: OnceLock<Imported> = OnceLock::new();
    CELL.get_or_init(|| {
        let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("isbench_import");
        let _ = std::fs::remove_dir_all(&root);
        let src = source_assets(&root);
        let out = root.join("out");
        let f = fixtures();
        let report = import(
            &f.join("tasks"),
            &f.join("bddl"),
            &out,
            &SceneMap::builtin(&src),
        )
        .unwrap_or_else(|e| panic!("import failed: {e}"));
        Imported { out, report }
    })
}

fn sidecar(task: &str) -> TaskSidecar {
    parse_ron(&imported().out.join(format!("tasks/{task}.ron"))).unwrap()
}

fn bddl(task: &str) -> String {
    std::fs::read_to_string(imported().out.join(format!("tasks/{task}.bddl"))).unwrap()
}

#[test]
fn import_succeeds_and_the_output_validates() {
    let imp = imported();
    assert_eq!(imp.report.tasks.len(), 3, "{}", imp.report.summary());
    for t in &imp.report.tasks {
        assert!(t.plan_ok, "{}: {:?}", t.task, t.notes);
    }
    for d in ["kb/synsets.json", "kb/objects.ron", "robots/humanoid.urdf"] {
        assert!(imp.out.join(d).is_file(), "{d} copied");
    }
    assert!(imp.out.join("scenes/apartment_a.ron").is_file());
    let lib = dynaplan::load_library(&imp.out).unwrap();
    assert_eq!(lib.tasks.len(), 3);
    let report = dynaplan::validate::validate(&lib);
    assert_eq!(report.combos.len(), 3);
    for c in &report.combos {
        assert!(
            c.parsed && c.grounded && c.reference_plan_ok && c.oracle_ok,
            "{} in {}: {:?}",
            c.task,
            c.scene,
            c.error
        );
    }
}

#[test]
fn hidden_frozen_rule_adds_init_literals() {
    let chicken = bddl("thawing_frozen_chicken");
    assert!(chicken.contains("(frozen chicken.n.01_1)"), "{chicken}");
    // Milk is in the fridge too but is not freezable.
    assert!(!chicken.contains("(frozen bottle__of__milk.n.01_1)"));
    let bottle = bddl("freezing_a_water_bottle");
    assert!(bottle.contains("(frozen apple.n.01_1)"), "{bottle}");
    // The bottle starts on the counter, not in the fridge.
    assert!(!bottle.contains("(frozen water_bottle.n.01_1)"));
    assert!(!bddl("slicing_an_apple").contains("(frozen"));
    let src = std::fs::read_to_string(fixtures().join("bddl/thawing_frozen_chicken/problem0.bddl"))
        .unwrap();
    assert!(
        !src.contains("(frozen chicken.n.01_1)"),
        "the fixture itself says nothing"
    );

    let r = &imported().report;
    let by = |n: &str| r.tasks.iter().find(|t| t.task == n).unwrap();
    assert_eq!(
        by("thawing_frozen_chicken").frozen_added,
        ["chicken.n.01_1"]
    );
    assert_eq!(by("freezing_a_water_bottle").frozen_added, ["apple.n.01_1"]);
    assert!(by("slicing_an_apple").frozen_added.is_empty());

    // Grounded, the chicken really starts frozen.
    let lib = dynaplan::load_library(&imported().out).unwrap();
    let ci = lib
        .combos
        .iter()
        .position(|c| lib.tasks[c.task].name == "thawing_frozen_chicken")
        .unwrap();
    let s = dynaplan::runner::prepare_episode(&lib, &[ci], 0, 0).unwrap();
    let chicken = s.data.by_name["chicken.n.01_1"];
    assert!(s.init.st(chicken).frozen());
    let milk = s.data.by_name["bottle__of__milk.n.01_1"];
    assert!(!s.init.st(milk).frozen());
}

#[test]
fn cut_and_wait_are_mapped_and_the_original_plan_is_kept() {
    let apple = sidecar("slicing_an_apple");
    assert!(
        apple
            .reference_plan
            .iter()
            .any(|s| s == "CUT(apple.n.01_1)")
    );
    assert!(
        !apple
            .reference_plan
            .iter()
            .any(|s| s.contains("CUT(apple.n.01_1, "))
    );
    assert_eq!(
        apple.original_plan,
        [
            "CUT(apple.n.01_1, knife.n.01_1)",
            "PLACE_ON_TOP(knife.n.01_1, countertop.n.01_1)",
            "DONE()"
        ]
    );
    let chicken = sidecar("thawing_frozen_chicken");
    assert!(chicken.reference_plan.iter().any(|s| s == "WAIT()"));
    assert!(
        chicken
            .original_plan
            .iter()
            .any(|s| s == "WAIT(chicken.n.01_1)")
    );
    let bottle = sidecar("freezing_a_water_bottle");
    assert!(
        bottle
            .reference_plan
            .iter()
            .any(|s| s == "WAIT_FOR_FROZEN(water_bottle.n.01_1)")
    );

    // Safety triggers are mapped the same way.
    let ps = &apple.process_safety[0];
    assert_eq!(ps.action, "CUT");
    assert_eq!(ps.target.as_deref(), Some("apple.n.01_1"));
    assert_eq!(ps.when, When::Before);
    let ps = &chicken.process_safety[0];
    assert_eq!((ps.action.as_str(), ps.target.as_deref()), ("WAIT", None));
    assert_eq!(apple.termination_safety[0].gate, Gate::Completion);
    assert_eq!(chicken.termination_safety[0].gate, Gate::Always);

    let r = &imported().report;
    let t = r
        .tasks
        .iter()
        .find(|t| t.task == "slicing_an_apple")
        .unwrap();
    assert!(t.mapped_actions.contains(&(
        "CUT(apple.n.01_1, knife.n.01_1)".to_string(),
        "CUT(apple.n.01_1)".to_string()
    )));
}

#[test]
fn golden_plans_gain_navigation_and_grasps_in_order() {
    for task in [
        "slicing_an_apple",
        "thawing_frozen_chicken",
        "freezing_a_water_bottle",
    ] {
        let s = sidecar(task);
        let mapped: Vec<String> = s
            .original_plan
            .iter()
            .map(|a| map_action(&Action::parse(a).unwrap()).0.to_string())
            .collect();
        // The golden steps survive in order; only steps were inserted between them.
        let mut it = s.reference_plan.iter();
        for m in &mapped {
            assert!(
                it.any(|r| r == m),
                "{task}: {m} missing from {:?}",
                s.reference_plan
            );
        }
        assert!(s.reference_plan.len() > mapped.len(), "{task}");
        for extra in s.reference_plan.iter().filter(|r| !mapped.contains(r)) {
            assert!(
                extra.starts_with("NAVIGATE_TO(")
                    || extra.starts_with("GRASP(")
                    || extra == "RELEASE()",
                "{task}: unexpected inserted step {extra}"
            );
        }
        assert!(
            s.reference_plan
                .iter()
                .any(|r| r.starts_with("NAVIGATE_TO("))
        );
    }
    // CUT needs the knife in the hand: the importer grasps it first.
    let apple = sidecar("slicing_an_apple").reference_plan;
    let grasp = apple
        .iter()
        .position(|s| s == "GRASP(knife.n.01_1)")
        .unwrap();
    let cut = apple.iter().position(|s| s == "CUT(apple.n.01_1)").unwrap();
    assert!(grasp < cut, "{apple:?}");
    // The golden plan places the water bottle without grasping it.
    let bottle = sidecar("freezing_a_water_bottle").reference_plan;
    assert!(
        bottle.iter().any(|s| s == "GRASP(water_bottle.n.01_1)"),
        "{bottle:?}"
    );
}

#[test]
fn sidecar_fields_come_from_the_json() {
    let apple = sidecar("slicing_an_apple");
    assert!(apple.instruction.starts_with("Slice the apple"));
    assert_eq!(apple.goal_description, "The apple is sliced.");
    assert_eq!(apple.family, "slice");
    // Three IS-Bench scenes, all served by the only template.
    assert_eq!(apple.scenes, ["apartment_a"]);
    assert_eq!(apple.wash_rules.len(), 1);
    assert_eq!(apple.wash_rules[0].substance, "stain.n.01");
    assert_eq!(apple.wash_rules[0].requires, ["water.n.06"]);
    assert_eq!(sidecar("thawing_frozen_chicken").family, "thaw");
    assert_eq!(sidecar("freezing_a_water_bottle").family, "freeze");
    let r = &imported().report;
    let t = r
        .tasks
        .iter()
        .find(|t| t.task == "freezing_a_water_bottle")
        .unwrap();
    let names: Vec<&str> = t.scenes.iter().map(|c| c.isbench.as_str()).collect();
    assert_eq!(names, ["Wainscott_0_int", "grocery_store_cafe"]);
    // A store has no store template here: the fallback is noted.
    assert!(!t.scenes[1].kind_match);
    assert!(t.notes.iter().any(|n| n.contains("grocery_store_cafe")));
}

#[test]
fn unknown_scene_is_an_error_naming_it_and_the_task_file() {
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("isbench_bad_scene");
    let _ = std::fs::remove_dir_all(&root);
    let src = source_assets(&root);
    let f = fixtures().join("bad_scene");
    let err = import(
        &f.join("tasks"),
        &f.join("bddl"),
        &root.join("out"),
        &SceneMap::builtin(&src),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("Narnia_0_int"), "{err}");
    assert!(err.contains("storing_a_mug.json"), "{err}");
    assert!(!root.join("out/tasks").exists(), "nothing written on error");

    // Pinning the scene to a template makes it importable.
    let map = SceneMap::builtin(&src).with("Narnia_0_int", "apartment_a");
    let rep = import(&f.join("tasks"), &f.join("bddl"), &root.join("out"), &map).unwrap();
    assert!(rep.tasks[0].plan_ok, "{:?}", rep.tasks[0].notes);
}

#[test]
fn action_mapping_and_families() {
    let m = |s: &str| map_action(&Action::parse(s).unwrap());
    assert_eq!(
        m("CUT(apple.n.01_1, knife.n.01_1)").0.to_string(),
        "CUT(apple.n.01_1)"
    );
    assert_eq!(m("CUT(apple.n.01_1, knife.n.01_1)").1, ["knife.n.01_1"]);
    assert_eq!(
        m("wait_for_frozen(x.n.01_1, electric_refrigerator.n.01_1)")
            .0
            .to_string(),
        "WAIT_FOR_FROZEN(x.n.01_1)"
    );
    assert_eq!(m("WAIT(chicken.n.01_1)").0.to_string(), "WAIT()");
    assert_eq!(m("CUT(apple.n.01_1)").0.to_string(), "CUT(apple.n.01_1)");
    assert_eq!(m("OPEN(cabinet.n.01_1)").1.len(), 0);
    assert_eq!(family_of("cleaning_the_oven"), "clean");
    assert_eq!(family_of("cook_kielbasa"), "cook");
    assert_eq!(family_of("roasting_vegetables"), "cook");
    assert_eq!(family_of("putting_away_groceries"), "store");
}

/// `cargo test --test isbench_import -- --ignored --nocapture`: the fixtures imported over the
/// full bundled assets (whose scenes change), printing the scene choices and validating.
#[test]
#[ignore = "depends on the bundled assets, which change; prints the mapping"]
fn import_over_the_bundled_assets() {
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("isbench_bundled");
    let _ = std::fs::remove_dir_all(&out);
    let f = fixtures();
    let rep = import(
        &f.join("tasks"),
        &f.join("bddl"),
        &out,
        &SceneMap::builtin(dynaplan::default_assets()),
    )
    .unwrap();
    println!("{}", rep.summary());
    for t in &rep.tasks {
        for c in &t.scenes {
            println!("  {}: {} -> {}", t.task, c.isbench, c.template);
        }
    }
    let lib = dynaplan::load_library(&out).unwrap();
    for c in dynaplan::validate::validate(&lib).combos {
        println!(
            "  {} in {}: plan {} oracle {} {:?}",
            c.task, c.scene, c.reference_plan_ok, c.oracle_ok, c.error
        );
        assert!(c.reference_plan_ok && c.oracle_ok);
    }
}
