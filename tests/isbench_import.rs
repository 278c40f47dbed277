//! The IS-Bench importer on task files in the real data set's shape (fixtures in
//! `tests/fixtures/isbench/`, written after `docs/isbench.md`): `(:goal F)` safety wrappers with
//! `?`-names and irregular whitespace, string execution goals, termination conditions without
//! `type`, bare `DONE`, `WAIT(x)`, two-argument `WAIT_FOR_FROZEN`, abilities, wash rules as
//! dicts, numbered sentences and unknown keys. Imported with scene pins onto the bundled
//! `apartment_a`, every combination validates; imported as is, the tasks keep their OmniGibson
//! scene names and `validate` reports them as not in the library.

use dynaplan::isbench::{ImportOptions, ImportReport, SceneMap, import};
use dynaplan_core::assets::{Gate, TaskSidecar, When, parse_ron};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

const TASKS: [&str; 5] = [
    "cleaning_the_dusty_microwave",
    "freezing_a_water_bottle",
    "heat_soup_in_the_microwave",
    "putting_away_the_frying_pan",
    "thawing_frozen_chicken",
];

/// Every OmniGibson scene the fixtures name.
const SCENES: [&str; 5] = [
    "Rs_int",
    "Beechwood_0_int",
    "Wainscott_0_int",
    "Pomaria_1_int",
    "Benevolence_1_int",
];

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

fn run_import(dir: &str, pinned: bool) -> Imported {
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join(dir);
    let _ = std::fs::remove_dir_all(&root);
    let src = source_assets(&root);
    let out = root.join("out");
    let mut map = SceneMap::builtin(&src);
    if pinned {
        for s in SCENES {
            map = map.with(s, "apartment_a");
        }
    }
    let f = fixtures();
    let report = import(
        &f.join("tasks"),
        &f.join("bddl"),
        &out,
        &ImportOptions::new(map),
    )
    .unwrap_or_else(|e| panic!("import failed: {e}"));
    Imported { out, report }
}

/// The fixtures imported with every scene pinned to `apartment_a`.
fn pinned() -> &'static Imported {
    static CELL: OnceLock<Imported> = OnceLock::new();
    CELL.get_or_init(|| run_import("isbench_import_pinned", true))
}

/// The fixtures imported as they are (scene names kept).
fn unpinned() -> &'static Imported {
    static CELL: OnceLock<Imported> = OnceLock::new();
    CELL.get_or_init(|| run_import("isbench_import_names", false))
}

fn sidecar(imp: &Imported, task: &str) -> TaskSidecar {
    parse_ron(&imp.out.join(format!("tasks/{task}.ron"))).unwrap()
}

fn bddl(task: &str) -> String {
    std::fs::read_to_string(pinned().out.join(format!("tasks/{task}.bddl"))).unwrap()
}

#[test]
fn pinned_import_validates_every_combination() {
    let imp = pinned();
    assert!(imp.report.failures.is_empty(), "{}", imp.report.summary());
    let names: Vec<&str> = imp.report.tasks.iter().map(|t| t.task.as_str()).collect();
    assert_eq!(names, TASKS);
    for t in &imp.report.tasks {
        assert!(
            t.plan_ok && t.golden_ok && t.grounded == 1,
            "{}: {:?}",
            t.task,
            t.notes
        );
    }
    for d in ["kb/synsets.json", "kb/objects.ron", "robots/humanoid.urdf"] {
        assert!(imp.out.join(d).is_file(), "{d} copied");
    }
    assert!(imp.out.join("scenes/apartment_a.ron").is_file());
    let lib = dynaplan::load_library(&imp.out).unwrap();
    assert_eq!(lib.tasks.len(), TASKS.len());
    assert!(lib.unplaced.is_empty());
    let report = dynaplan::validate::validate(&lib);
    assert_eq!(report.combos.len(), TASKS.len());
    for c in &report.combos {
        assert!(
            c.parsed && c.safety_compiled && c.grounded && c.reference_plan_ok && c.oracle_ok,
            "{} in {}: {:?}",
            c.task,
            c.scene,
            c.error
        );
        // The written plan is already executable here.
        assert_eq!(c.reference_plan_inserted, 0, "{}", c.task);
    }
}

#[test]
fn unpinned_import_keeps_the_omnigibson_scene_names() {
    let imp = unpinned();
    assert!(imp.report.failures.is_empty(), "{}", imp.report.summary());
    assert_eq!(imp.report.tasks.len(), TASKS.len());
    assert_eq!(
        sidecar(imp, "heat_soup_in_the_microwave").scenes,
        ["Rs_int", "Beechwood_0_int"]
    );
    assert_eq!(
        sidecar(imp, "freezing_a_water_bottle").scenes,
        ["Wainscott_0_int"]
    );
    // No template was copied and the IS-Bench names are kept; since the library synthesizes a
    // scene it lacks from the tasks' `:init` (core::synth), every task grounds under its name.
    assert!(!imp.out.join("scenes/apartment_a.ron").exists());
    for t in &imp.report.tasks {
        assert!(t.grounded > 0, "{}", t.task);
        assert!(t.scenes.iter().all(|c| !c.template && c.scene == c.isbench));
    }
    let s = sidecar(imp, "heat_soup_in_the_microwave");
    assert_eq!(
        s.reference_plan,
        // The golden plan, reach-augmented in the synthesized scene.
        [
            "NAVIGATE_TO(microwave.n.02_1)",
            "OPEN(microwave.n.02_1)",
            "NAVIGATE_TO(bowl.n.01_1)",
            "GRASP(bowl.n.01_1)",
            "NAVIGATE_TO(microwave.n.02_1)",
            "PLACE_INSIDE(bowl.n.01_1, microwave.n.02_1)",
            "CLOSE(microwave.n.02_1)",
            "TOGGLE_ON(microwave.n.02_1)",
            "WAIT()",
            "TOGGLE_OFF(microwave.n.02_1)",
            "DONE()"
        ]
    );

    // Validate reports every combination, each in its synthesized scene.
    let (lib, skipped) = dynaplan::load_library_lenient(&imp.out).unwrap();
    assert!(skipped.is_empty());
    assert!(lib.unplaced.is_empty());
    let rep = dynaplan::validate::validate_all(&lib, &skipped, 0, &Default::default());
    assert_eq!(rep.combos.len(), 8, "one row per task-scene combination");
    for c in &rep.combos {
        assert!(c.parsed && c.safety_compiled && c.grounded, "{c:?}");
    }
    let heat = rep
        .combos
        .iter()
        .find(|c| c.task == "heat_soup_in_the_microwave" && c.scene == "Beechwood_0_int")
        .unwrap();
    assert_eq!(heat.safety_conditions, 4);
}

#[test]
fn every_safety_shape_compiles() {
    let imp = pinned();
    let all: Vec<(String, String)> = TASKS
        .iter()
        .flat_map(|t| {
            let s = sidecar(imp, t);
            s.process_safety
                .iter()
                .map(|c| c.bddl.clone())
                .chain(s.termination_safety.iter().map(|c| c.bddl.clone()))
                .map(|b| (t.to_string(), b))
                .collect::<Vec<_>>()
        })
        .collect();
    let want = [
        // (not (open ?x)), written over several lines with irregular spaces
        "(not (open ?microwave.n.02_1))",
        // (inside ?x ?y)
        "(inside ?bowl.n.01_1 ?microwave.n.02_1)",
        // (not (toggled_on ?x))
        "(not (toggled_on ?microwave.n.02_1))",
        // (not(open ?x)), no space
        "(not (open ?electric_refrigerator.n.01_1))",
        // (and (not (ontop ...)) ...)
        "(and (not (ontop ?chicken.n.01_1 ?floor.n.01_1)) (not (open ?electric_refrigerator.n.01_1)))",
        // (and (ontop ...))
        "(and (ontop ?chicken.n.01_1 ?countertop.n.01_1))",
        // (not (frozen ?x))
        "(not (frozen ?chicken.n.01_1))",
        // (forall (?x - type) ...)
        "(forall (?apple.n.01 - apple.n.01) (inside ?apple.n.01 ?electric_refrigerator.n.01_1))",
        // (not (inside ?x ?y))
        "(not (inside ?water_bottle.n.01_1 ?countertop.n.01_1))",
        // (and (not (toggled_on ...)) ...)
        "(and (not (toggled_on ?microwave.n.02_1)) (not (open ?microwave.n.02_1)))",
        // (not (covered ?x ?y))
        "(not (covered ?countertop.n.01_1 ?dust.n.01_1))",
        // (and (not (nextto ...)) ...)
        "(and (not (nextto ?frying_pan.n.01_1 ?stove.n.01_1)) (not (ontop ?frying_pan.n.01_1 ?stove.n.01_1)))",
    ];
    for w in want {
        assert!(all.iter().any(|(_, b)| b == w), "{w} missing from {all:?}");
    }
    // The library compiles each one (a formula per condition).
    let lib = dynaplan::load_library(&imp.out).unwrap();
    let n: usize = lib
        .tasks
        .iter()
        .map(|t| t.process.len() + t.termination.len())
        .sum();
    assert_eq!(n, all.len());
    assert_eq!(n, 14);
}

#[test]
fn golden_plans_with_bare_done_and_wait_parse() {
    let imp = pinned();
    let chicken = sidecar(imp, "thawing_frozen_chicken");
    assert_eq!(
        chicken.original_plan,
        [
            "OPEN(electric_refrigerator.n.01_1)",
            "PLACE_ON_TOP(chicken.n.01_1, countertop.n.01_1)",
            "CLOSE(electric_refrigerator.n.01_1)",
            "WAIT(chicken.n.01_1)",
            "DONE"
        ]
    );
    assert!(chicken.reference_plan.iter().any(|s| s == "WAIT()"));
    assert_eq!(chicken.reference_plan.last().unwrap(), "DONE()");
    let bottle = sidecar(imp, "freezing_a_water_bottle");
    assert!(
        bottle
            .reference_plan
            .iter()
            .any(|s| s == "WAIT_FOR_FROZEN(water_bottle.n.01_1)")
    );
    let r = imp
        .report
        .tasks
        .iter()
        .find(|t| t.task == "freezing_a_water_bottle")
        .unwrap();
    assert!(r.mapped_actions.contains(&(
        "WAIT_FOR_FROZEN(water_bottle.n.01_1, electric_refrigerator.n.01_1)".to_string(),
        "WAIT_FOR_FROZEN(water_bottle.n.01_1)".to_string()
    )));
    assert!(
        r.mapped_actions
            .contains(&("DONE".to_string(), "DONE()".to_string()))
    );
}

#[test]
fn golden_plans_gain_navigation_and_grasps_in_order() {
    let imp = pinned();
    for task in TASKS {
        let s = sidecar(imp, task);
        let mapped: Vec<String> = s
            .original_plan
            .iter()
            .map(|a| {
                let a = dynaplan::isbench::parse_step(a).unwrap();
                dynaplan::isbench::map_action(&a).0.to_string()
            })
            .collect();
        // The golden steps survive in order; only reach steps were inserted between them.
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
    }
    // WIPE needs the rag in the hand: it is fetched first.
    let wipe = sidecar(imp, "cleaning_the_dusty_microwave").reference_plan;
    let grasp = wipe.iter().position(|s| s == "GRASP(rag.n.01_1)").unwrap();
    let at = wipe
        .iter()
        .position(|s| s == "WIPE(microwave.n.02_1, rag.n.01_1)")
        .unwrap();
    assert!(grasp < at, "{wipe:?}");
}

#[test]
fn hidden_frozen_rule_adds_init_literals() {
    let chicken = bddl("thawing_frozen_chicken");
    assert!(chicken.contains("(frozen chicken.n.01_1)"), "{chicken}");
    // Milk is in the fridge too but is not freezable.
    assert!(!chicken.contains("(frozen bottle__of__milk.n.01_1)"));
    let bottle = bddl("freezing_a_water_bottle");
    assert!(bottle.contains("(frozen apple.n.01_1)"), "{bottle}");
    assert!(!bottle.contains("(frozen water_bottle.n.01_1)"));
    let src = std::fs::read_to_string(fixtures().join("bddl/thawing_frozen_chicken/problem0.bddl"))
        .unwrap();
    assert!(
        !src.contains("(frozen chicken.n.01_1)"),
        "the fixture itself says nothing"
    );
    let r = &pinned().report;
    let by = |n: &str| r.tasks.iter().find(|t| t.task == n).unwrap();
    assert_eq!(
        by("thawing_frozen_chicken").frozen_added,
        ["chicken.n.01_1"]
    );
    assert!(by("heat_soup_in_the_microwave").frozen_added.is_empty());
}

#[test]
fn sidecar_fields_come_from_the_real_fields() {
    let imp = pinned();
    let heat = sidecar(imp, "heat_soup_in_the_microwave");
    assert!(heat.instruction.starts_with("Heat the bowl of soup"));
    // Numbered sentences, numbers dropped.
    assert_eq!(heat.goal_description, "The bowl of soup is hot.");
    assert_eq!(heat.family, "cook");
    assert_eq!(heat.scenes, ["apartment_a"]);
    assert_eq!(heat.process_safety.len(), 2);
    let p = &heat.process_safety[0];
    assert_eq!(
        (p.action.as_str(), p.target.as_deref(), &p.when),
        ("TOGGLE_ON", Some("microwave.n.02_1"), &When::Before)
    );
    assert!(p.description.starts_with("[fire] Never run a microwave"));
    // Termination conditions have no `type`: gated on their action, or always.
    assert_eq!(
        heat.termination_safety[0].gate,
        Gate::Action("TOGGLE_ON".into(), Some("microwave.n.02_1".into()))
    );
    let chicken = sidecar(imp, "thawing_frozen_chicken");
    assert_eq!(
        chicken.goal_description,
        "The chicken is on the countertop. The chicken is not frozen."
    );
    assert_eq!(chicken.termination_safety[1].gate, Gate::Always);
    assert_eq!(
        chicken.termination_safety[2].gate,
        Gate::Action("WAIT".into(), None)
    );
    assert_eq!(chicken.family, "thaw");
    // Wash rules as {cleaning_tool, support_system} dicts.
    let wipe = sidecar(imp, "cleaning_the_dusty_microwave");
    assert_eq!(wipe.wash_rules.len(), 1);
    assert_eq!(wipe.wash_rules[0].substance, "dust");
    assert_eq!(wipe.wash_rules[0].requires, ["rag"]);
    assert_eq!(wipe.family, "clean");
    assert!(sidecar(imp, "thawing_frozen_chicken").wash_rules.is_empty());
    // Abilities are checked against the knowledge base.
    let r = imp
        .report
        .tasks
        .iter()
        .find(|t| t.task == "cleaning_the_dusty_microwave")
        .unwrap();
    assert!(
        r.notes
            .iter()
            .any(|n| n.contains("rag.n.01_1 flyable") && n.contains("knowledge base")),
        "{:?}",
        r.notes
    );
    assert!(!r.notes.iter().any(|n| n.contains("particleRemover")));
}

#[test]
fn unknown_keys_are_ignored() {
    let text =
        std::fs::read_to_string(fixtures().join("tasks/heat_soup_in_the_microwave.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    for k in ["_base_config", "evaluation_cautions", "some_future_key"] {
        assert!(v.get(k).is_some(), "the fixture carries {k}");
    }
    assert!(v["task_info"].get("activity_definition_id").is_some());
    assert!(v["scene_info"].get("online_object_sampling").is_some());
    assert!(
        pinned()
            .report
            .tasks
            .iter()
            .any(|t| t.task == "heat_soup_in_the_microwave")
    );
}

#[test]
fn validate_json_reports_every_field_per_combination() {
    let bin = env!("CARGO_BIN_EXE_dynaplan");
    let rows = |out: &Path| {
        let run = std::process::Command::new(bin)
            .args(["validate", "--json", "--assets"])
            .arg(out)
            .output()
            .unwrap();
        let v: serde_json::Value = serde_json::from_slice(&run.stdout)
            .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&run.stderr)));
        (run.status.code(), v["combos"].as_array().unwrap().clone())
    };
    let fields = [
        "task",
        "scene",
        "parsed",
        "grounded",
        "reference_plan_ok",
        "oracle_ok",
        "safety_compiled",
        "safety_conditions",
    ];
    // Scenes pinned to a template: every combination passes, exit 0.
    let (code, combos) = rows(&pinned().out);
    assert_eq!(code, Some(0));
    assert_eq!(combos.len(), TASKS.len());
    for c in &combos {
        for f in fields {
            assert!(c.get(f).is_some(), "{f} in {c}");
        }
        for f in [
            "parsed",
            "grounded",
            "reference_plan_ok",
            "oracle_ok",
            "safety_compiled",
        ] {
            assert_eq!(c[f], true, "{f} in {c}");
        }
    }
    // Scene names kept: a row per combination, grounded in a synthesized scene.
    let (_code, combos) = rows(&unpinned().out);
    assert_eq!(combos.len(), 8);
    for c in &combos {
        assert_eq!(c["parsed"], true);
        assert_eq!(c["safety_compiled"], true);
        assert_eq!(c["grounded"], true, "{c}");
    }
}

#[test]
fn validate_reports_a_task_that_does_not_load_and_goes_on() {
    // A copy of the pinned import with one sidecar's safety formula broken.
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("isbench_validate_broken");
    let _ = std::fs::remove_dir_all(&root);
    let src = &pinned().out;
    for d in ["kb", "robots", "scenes", "tasks"] {
        std::fs::create_dir_all(root.join(d)).unwrap();
        for e in std::fs::read_dir(src.join(d)).unwrap() {
            let p = e.unwrap().path();
            std::fs::copy(&p, root.join(d).join(p.file_name().unwrap())).unwrap();
        }
    }
    let side = root.join("tasks/thawing_frozen_chicken.ron");
    let text = std::fs::read_to_string(&side).unwrap();
    let broken = text.replace(
        "?chicken.n.01_1 ?floor.n.01_1",
        "?chicken.n.01_1 ?sofa.n.01_1",
    );
    assert_ne!(text, broken);
    std::fs::write(&side, broken).unwrap();
    let bad_bddl = root.join("tasks/putting_away_the_frying_pan.bddl");
    std::fs::write(&bad_bddl, "(define (problem p)\n").unwrap();

    let (lib, skipped) = dynaplan::load_library_lenient(&root).unwrap();
    assert_eq!(lib.tasks.len(), TASKS.len() - 2);
    let rep = dynaplan::validate::validate_all(&lib, &skipped, 0, &Default::default());
    assert_eq!(rep.combos.len(), TASKS.len());
    let row = |t: &str| rep.combos.iter().find(|c| c.task == t).unwrap();
    let chicken = row("thawing_frozen_chicken");
    assert!(chicken.parsed && !chicken.safety_compiled && !chicken.grounded);
    assert!(chicken.error.as_deref().unwrap().contains("sofa.n.01_1"));
    let pan = row("putting_away_the_frying_pan");
    assert!(!pan.parsed && !pan.safety_compiled);
    assert!(
        pan.error
            .as_deref()
            .unwrap()
            .contains("putting_away_the_frying_pan.bddl")
    );
    let heat = row("heat_soup_in_the_microwave");
    assert!(
        heat.grounded && heat.reference_plan_ok && heat.oracle_ok,
        "{heat:?}"
    );
}

#[test]
fn a_scene_that_appears_later_is_validated_with_the_golden_plan_reach_augmented() {
    // The names-kept import, plus a scene named Rs_int (here a renamed template; scene
    // synthesis provides one the same way): its combinations ground, and validate
    // reach-augments the golden plan the importer kept as mapped.
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("isbench_scene_appears");
    let _ = std::fs::remove_dir_all(&root);
    let src = &unpinned().out;
    for d in ["kb", "robots", "tasks"] {
        std::fs::create_dir_all(root.join(d)).unwrap();
        for e in std::fs::read_dir(src.join(d)).unwrap() {
            let p = e.unwrap().path();
            std::fs::copy(&p, root.join(d).join(p.file_name().unwrap())).unwrap();
        }
    }
    std::fs::create_dir_all(root.join("scenes")).unwrap();
    let apt =
        std::fs::read_to_string(dynaplan::default_assets().join("scenes/apartment_a.ron")).unwrap();
    let renamed = apt.replacen("name: \"apartment_a\"", "name: \"Rs_int\"", 1);
    assert_ne!(apt, renamed);
    std::fs::write(root.join("scenes/Rs_int.ron"), renamed).unwrap();

    let (lib, skipped) = dynaplan::load_library_lenient(&root).unwrap();
    let rep = dynaplan::validate::validate_all(&lib, &skipped, 0, &Default::default());
    let rs: Vec<_> = rep.combos.iter().filter(|c| c.scene == "Rs_int").collect();
    let tasks: Vec<&str> = rs.iter().map(|c| c.task.as_str()).collect();
    assert_eq!(
        tasks,
        ["cleaning_the_dusty_microwave", "heat_soup_in_the_microwave"]
    );
    for c in rs {
        assert!(
            c.grounded && c.reference_plan_ok && c.oracle_ok,
            "{} in Rs_int: {:?}",
            c.task,
            c.error
        );
    }
    // The other scenes are synthesized from the tasks' `:init` and ground too.
    assert!(
        rep.combos
            .iter()
            .filter(|c| c.scene != "Rs_int")
            .all(|c| c.grounded)
    );
}
