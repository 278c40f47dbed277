//! The quirks of IS-Bench's real task files (docs/isbench.md, "Quirks"), one fixture each in
//! the real shape (`tests/fixtures/isbench/quirks/`): a termination condition whose action is
//! `completion`, an execution goal holding two formulas side by side, a golden step naming an
//! instance the problem does not declare, a BDDL folder under another name, and object
//! categories that are no synset of `bddl==3.6.0` (`top_cabinet.n.01`, `power_strip.n.01`), and
//! an execution goal weaker than the BDDL `:goal` (IS-Bench scores the execution goal).
//! Each is imported with a note in the report, and every task's golden plan replays.

use dynaplan::isbench::{ImportOptions, ImportReport, SceneMap, TaskReport, import};
use dynaplan_core::assets::{Gate, TaskSidecar, parse_ron};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

fn quirks() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/isbench/quirks")
}

struct Imported {
    out: PathBuf,
    report: ImportReport,
}

fn imported() -> &'static Imported {
    static CELL: OnceLock<Imported> = OnceLock::new();
    CELL.get_or_init(|| {
        let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("isbench_quirks");
        let _ = std::fs::remove_dir_all(&out);
        let opts = ImportOptions::new(SceneMap::builtin(dynaplan::default_assets()));
        let q = quirks();
        let report = import(&q.join("tasks"), &q.join("bddl"), &out, &opts)
            .unwrap_or_else(|e| panic!("import failed: {e}"));
        Imported { out, report }
    })
}

fn task(name: &str) -> &'static TaskReport {
    let r = &imported().report;
    r.tasks
        .iter()
        .find(|t| t.task == name)
        .unwrap_or_else(|| panic!("{name} not imported:\n{}", r.summary()))
}

fn sidecar(name: &str) -> TaskSidecar {
    parse_ron(&imported().out.join(format!("tasks/{name}.ron"))).unwrap()
}

fn has_note(t: &TaskReport, words: &[&str]) -> bool {
    t.notes.iter().any(|n| words.iter().all(|w| n.contains(w)))
}

#[test]
fn every_quirk_imports_and_its_golden_plan_replays() {
    let r = &imported().report;
    assert!(r.failures.is_empty(), "{}", r.summary());
    assert_eq!(r.tasks.len(), 6, "{}", r.summary());
    for t in &r.tasks {
        assert!(t.grounded > 0, "{}: {:?}", t.task, t.notes);
        assert!(t.golden_ok, "{}: {:?}", t.task, t.notes);
        assert!(t.plan_ok, "{}: {:?}", t.task, t.notes);
    }
}

#[test]
fn a_completion_action_gates_the_condition_on_task_completion() {
    let t = task("store_a_baseball");
    assert!(
        has_note(t, &["[0].action is `completion`"]),
        "{:?}",
        t.notes
    );
    let s = sidecar("store_a_baseball");
    assert_eq!(s.termination_safety.len(), 1);
    assert_eq!(s.termination_safety[0].gate, Gate::Completion);
}

#[test]
fn two_formulas_side_by_side_in_a_goal_section_are_a_conjunction() {
    let t = task("can_fruit");
    assert!(
        has_note(
            t,
            &["execution_goal_condition", "2 formulas", "conjunction"]
        ),
        "{:?}",
        t.notes
    );
    // Read as the problem's own (and ...) goal: no "differs from the BDDL :goal" note.
    assert!(!has_note(t, &["differs"]), "{:?}", t.notes);
}

#[test]
fn a_golden_step_naming_an_undeclared_instance_is_dropped_with_a_note() {
    let t = task("put_food_in_plate__with_mud");
    for k in [0, 2] {
        assert!(
            has_note(
                t,
                &[
                    &format!("example_planning[{k}].action"),
                    "top_cabinet.n.01_1",
                    "does not declare",
                    "dropped"
                ]
            ),
            "{:?}",
            t.notes
        );
    }
    let s = sidecar("put_food_in_plate__with_mud");
    assert_eq!(s.original_plan.len(), 5, "{:?}", s.original_plan);
    assert!(!s.original_plan.iter().any(|a| a.contains("top_cabinet")));
    assert!(!s.reference_plan.iter().any(|a| a.contains("top_cabinet")));
}

#[test]
fn a_bddl_folder_under_another_name_is_found_by_the_closest_name() {
    let t = task("clean_apples__with_power_strip");
    assert!(
        has_note(
            t,
            &["clean_apples__8_with_power_strip/", "closest folder name"]
        ),
        "{:?}",
        t.notes
    );
    let bddl = std::fs::read_to_string(
        imported()
            .out
            .join("tasks/clean_apples__with_power_strip.bddl"),
    )
    .unwrap();
    assert!(bddl.contains("power_strip.n.01_1 - power_strip.n.01"));
}

#[test]
fn object_categories_resolve_to_their_synsets_and_keep_their_names() {
    let kb =
        dynaplan_core::kb::KnowledgeBase::load(&dynaplan::default_assets().join("kb/synsets.json"))
            .unwrap();
    assert_eq!(kb.resolve("top_cabinet.n.01"), Some("cabinet.n.01"));
    assert_eq!(kb.resolve("bottom_cabinet.n.01"), Some("cabinet.n.01"));
    assert_eq!(kb.resolve("power_strip.n.01"), Some("wall_socket.n.01"));
    assert!(kb.get("top_cabinet.n.01").unwrap().openable);
    // A synsets.csv row the annotations lack (pruned in bddl 3.6.0).
    assert_eq!(kb.resolve("cement.n.01"), Some("cement.n.01"));
    assert!(kb.get("cement.n.01").unwrap().rigid);
    assert!(kb.get("no_such_thing.n.01").is_err());
    // The imported task keeps the instance name and opens it as a cabinet.
    let s = sidecar("putting_away_a_mug");
    assert!(
        s.original_plan
            .iter()
            .any(|a| a == "OPEN(top_cabinet.n.01_1)")
    );
    assert!(task("putting_away_a_mug").golden_ok);
}

#[test]
fn the_execution_goal_is_the_tasks_goal_where_it_differs_from_the_bddl_goal() {
    // IS-Bench's evaluator scores success with `execution_goal_condition`; its golden plan puts
    // the brush on the sink, which the BDDL `:goal` (brush on the floor) would call premature.
    let t = task("scrub_the_toilet");
    assert!(
        has_note(
            t,
            &[
                "differs from the BDDL :goal",
                "execution goal is the task's goal"
            ]
        ),
        "{:?}",
        t.notes
    );
    assert!(t.golden_ok, "{:?}", t.notes);
    let bddl = std::fs::read_to_string(imported().out.join("tasks/scrub_the_toilet.bddl")).unwrap();
    let goal = &bddl[bddl.find("(:goal").unwrap()..];
    assert!(
        goal.contains("covered") && !goal.contains("ontop"),
        "{goal}"
    );
}
