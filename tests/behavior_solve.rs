//! `dynaplan behavior solve` on a handful of real BEHAVIOR-1K activities from the installed
//! `bddl==3.6.0` package (Python: `DYNAPLAN_PYTHON`, else `.venv/bin/python`, else `python3`).
//! Skips with a printed reason when the package is absent, and fails then when `CI=true`.

use dynaplan::behavior::{FailureClass, SolveOptions, installed_activities, solve};
use dynaplan_agents::oracle::SearchLimits;
use std::path::PathBuf;

fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("DYNAPLAN_PYTHON").filter(|p| !p.is_empty()) {
        return PathBuf::from(p);
    }
    let venv = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python");
    if venv.exists() {
        return venv;
    }
    PathBuf::from("python3")
}

fn activities_or_skip(test: &str) -> Option<PathBuf> {
    match installed_activities(&python()) {
        Ok(d) => Some(d),
        Err(reason) => {
            if std::env::var("CI").is_ok_and(|v| v == "true") {
                panic!("{test}: cannot run on CI: {reason}");
            }
            println!("{test}: SKIPPED: {reason}");
            eprintln!("{test}: SKIPPED: {reason}");
            None
        }
    }
}

fn registry() -> dynaplan_core::prelude::PrimitiveRegistry {
    let mut reg = dynaplan_core::prelude::PrimitiveRegistry::default();
    dynaplan_skills::primitives::register_builtins(&mut reg);
    reg
}

#[test]
fn a_handful_of_activities_ground_and_solve_in_synthesized_scenes() {
    let Some(dir) = activities_or_skip("a_handful_of_activities_ground_and_solve") else {
        return;
    };
    let lib = dynaplan::load_library(&dynaplan::default_assets()).unwrap();
    let reg = registry();
    // Boiling water (future cooked__water, solved), cleaning windows (covered; grounds in a
    // two-room scene), folding clothes (folded: reached with the FOLD extension primitive that
    // `solve` registers) and setting the fire (on_fire: unsupported, must be classed). Names
    // match by substring, so boil_water_in_the_microwave comes along.
    let names = [
        "boil_water",
        "cleaning_windows",
        "folding_clothes",
        "setting_the_fire",
    ];
    // The default budget (20,000 nodes, depth 24) and strategy (focused): with no
    // breadth-first pass, boil_water's 8-step plan takes a few thousand nodes of A*.
    let opts = SolveOptions {
        only: names.iter().map(|s| s.to_string()).collect(),
        ..Default::default()
    };
    let report = solve(&lib, &reg, &dir, &opts, |_| {}).unwrap();
    let get = |n: &str| {
        report
            .activities
            .iter()
            .find(|r| r.activity == n)
            .unwrap_or_else(|| panic!("{n} not in the report: {:?}", report.activities))
    };
    let windows = get("cleaning_windows");
    assert!(windows.parsed && windows.grounded, "{windows:?}");
    let boil = get("boil_water");
    assert!(boil.parsed && boil.grounded && boil.solved, "{boil:?}");
    assert!(boil.plan_length.unwrap() >= 4, "{boil:?}");
    let folding = get("folding_clothes");
    assert!(folding.parsed && folding.grounded, "{folding:?}");
    let fire = get("setting_the_fire");
    assert!(fire.parsed && !fire.grounded, "{fire:?}");
    assert_eq!(fire.class, Some(FailureClass::UnsupportedPredicate));
    assert!(fire.blocker.as_deref().unwrap().contains("on_fire"));
    // Every parsed activity is either solved or carries a class and a reason.
    for r in &report.activities {
        assert!(r.parsed, "{r:?}");
        assert!(r.solved == r.class.is_none(), "{r:?}");
        assert!(r.solved || r.error.is_some(), "{r:?}");
    }
    let s = &report.summary;
    assert_eq!(s.activities, report.activities.len());
    assert_eq!(
        s.solved,
        report.activities.iter().filter(|r| r.solved).count()
    );
    let classed: usize = s.by_class.values().map(|c| c.activities).sum();
    assert_eq!(classed + s.solved, s.activities);
}

#[test]
fn same_seed_same_outcomes() {
    let Some(dir) = activities_or_skip("same_seed_same_outcomes") else {
        return;
    };
    let lib = dynaplan::load_library(&dynaplan::default_assets()).unwrap();
    let reg = registry();
    let opts = SolveOptions {
        limit: Some(12),
        limits: SearchLimits {
            max_depth: 12,
            max_nodes: 3_000,
        },
        scale_budget: false,
        ..Default::default()
    };
    let key = |r: &dynaplan::behavior::Report| {
        r.activities
            .iter()
            .map(|a| {
                (
                    a.activity.clone(),
                    a.grounded,
                    a.solved,
                    a.plan_length,
                    a.class,
                )
            })
            .collect::<Vec<_>>()
    };
    let a = solve(&lib, &reg, &dir, &opts, |_| {}).unwrap();
    let b = solve(&lib, &reg, &dir, &opts, |_| {}).unwrap();
    assert_eq!(a.activities.len(), 12);
    assert_eq!(key(&a), key(&b));
}

#[test]
fn an_activity_alone_is_grounded_as_in_the_list() {
    let Some(dir) = activities_or_skip("an_activity_alone_is_grounded_as_in_the_list") else {
        return;
    };
    let lib = dynaplan::load_library(&dynaplan::default_assets()).unwrap();
    let reg = registry();
    let limits = SearchLimits {
        max_depth: 12,
        max_nodes: 2_000,
    };
    let key = |a: &dynaplan::behavior::ActivityResult| {
        (
            a.activity.clone(),
            a.grounded,
            a.solved,
            a.nodes,
            a.plan_length,
        )
    };
    let opts = SolveOptions {
        every: 50,
        limits,
        ..Default::default()
    };
    let all = solve(&lib, &reg, &dir, &opts, |_| {}).unwrap();
    assert!(all.activities.len() > 10);
    // Randomness is keyed by the activity's name, not its position in the list.
    for a in all.activities.iter().skip(1).step_by(5) {
        let alone = SolveOptions {
            only: vec![a.activity.clone()],
            limits,
            ..Default::default()
        };
        let one = solve(&lib, &reg, &dir, &alone, |_| {}).unwrap();
        let same = one
            .activities
            .iter()
            .find(|r| r.activity == a.activity)
            .unwrap();
        assert_eq!(key(same), key(a));
    }
}

#[test]
fn recipes_make_what_no_single_transition_can() {
    let Some(dir) = activities_or_skip("recipes_make_what_no_single_transition_can") else {
        return;
    };
    let lib = dynaplan::load_library(&dynaplan::default_assets()).unwrap();
    let reg = registry();
    // One activity per recipe kind of the knowledge base (kb/synsets.json `recipes`, from
    // bddl's transition map): drip coffee (a machine: beans and water in the coffee maker,
    // switched on), lemonade (mixing: water, sugar and lemon juice in the pitcher, a wooden
    // spoon put in or on it), brine (heat-cook: water and salt in the stockpot, heated) and
    // chickpeas (water-cook: chickpeas in boiling water). Without them what each goal wants
    // real can never hold. Lemonade's 15-step plan takes about 650,000 nodes (150,000 before
    // what is in or on a carried vessel went along with it; printed).
    let opts = SolveOptions {
        only: [
            "make_coffee",
            "make_lemonade",
            "make_a_basic_brine",
            "cook_chickpeas",
        ]
        .map(String::from)
        .to_vec(),
        limits: SearchLimits {
            max_depth: 30,
            max_nodes: 1_000_000,
        },
        scale_budget: false,
        ..Default::default()
    };
    let report = solve(&lib, &reg, &dir, &opts, |_| {}).unwrap();
    assert_eq!(report.activities.len(), 4, "{:?}", report.activities);
    for r in &report.activities {
        println!(
            "{}: {:?} steps, {} nodes",
            r.activity, r.plan_length, r.nodes
        );
        assert!(r.grounded && r.solved, "{r:?}");
    }
}
