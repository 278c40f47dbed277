//! Scene synthesis from a problem's `:init` (systems/core/src/synth.rs): the floor plan is
//! connected, every fixture is in reach, the `:init` holds once the task is grounded in the
//! synthesized scene, the same seed gives the same scene, and a scene written as RON loads
//! back (alone, and as a template of an assets folder).

use dynaplan_core::assets::{SceneSpec, TaskDef, parse_ron_str};
use dynaplan_core::prelude::*;
use dynaplan_core::rng::{Rng, stream};
use dynaplan_core::synth::{bare_task, requirements, synthesize};
use dynaplan_core::variant::{check_layout, scene_nav};
use dynaplan_core::world::{ground_task, verify_init};
use std::sync::{Arc, OnceLock};

fn library() -> &'static Library {
    static LIB: OnceLock<Library> = OnceLock::new();
    LIB.get_or_init(|| dynaplan::load_library(&dynaplan::default_assets()).expect("assets load"))
}

/// Three rooms, two floors in the kitchen, movables on, in and next to fixtures and to each
/// other, and the symbolic states the synthesizer must set up.
const PROBLEM: &str = r#"
(define (problem synth_fixture-0)
    (:domain omnigibson)
    (:objects
        countertop.n.01_1 countertop.n.01_2 - countertop.n.01
        sink.n.01_1 - sink.n.01
        stove.n.01_1 - stove.n.01
        electric_refrigerator.n.01_1 - electric_refrigerator.n.01
        cabinet.n.01_1 - cabinet.n.01
        coffee_table.n.01_1 - coffee_table.n.01
        washer.n.03_1 - washer.n.03
        floor.n.01_1 floor.n.01_2 floor.n.01_3 floor.n.01_4 - floor.n.01
        bowl.n.01_1 - bowl.n.01
        apple.n.01_1 - apple.n.01
        plate.n.04_1 - plate.n.04
        steak.n.01_1 - steak.n.01
        chicken.n.01_1 - chicken.n.01
        rag.n.01_1 - rag.n.01
        pot.n.01_1 - pot.n.01
        water.n.06_1 - water.n.06
        dust.n.01_1 - dust.n.01
        cooked__water.n.01_1 - cooked__water.n.01
        agent.n.01_1 - agent.n.01
    )
    (:init
        (inroom countertop.n.01_1 kitchen)
        (inroom countertop.n.01_2 kitchen)
        (inroom sink.n.01_1 kitchen)
        (inroom stove.n.01_1 kitchen)
        (inroom electric_refrigerator.n.01_1 kitchen)
        (inroom cabinet.n.01_1 kitchen)
        (inroom coffee_table.n.01_1 living_room)
        (inroom washer.n.03_1 utility_room)
        (inroom floor.n.01_1 kitchen)
        (inroom floor.n.01_2 kitchen)
        (inroom floor.n.01_3 living_room)
        (inroom floor.n.01_4 utility_room)
        (ontop bowl.n.01_1 countertop.n.01_1)
        (inside apple.n.01_1 bowl.n.01_1)
        (nextto plate.n.04_1 bowl.n.01_1)
        (inside steak.n.01_1 electric_refrigerator.n.01_1)
        (frozen steak.n.01_1)
        (ontop chicken.n.01_1 countertop.n.01_2)
        (cooked chicken.n.01_1)
        (hot chicken.n.01_1)
        (ontop rag.n.01_1 coffee_table.n.01_1)
        (covered coffee_table.n.01_1 dust.n.01_1)
        (ontop pot.n.01_1 floor.n.01_4)
        (filled pot.n.01_1 water.n.06_1)
        (insource sink.n.01_1 water.n.06_1)
        (open cabinet.n.01_1)
        (toggled_on washer.n.03_1)
        (future cooked__water.n.01_1)
        (not (cooked steak.n.01_1))
        (ontop agent.n.01_1 floor.n.01_3)
    )
    (:goal (and (not (covered ?coffee_table.n.01_1 ?dust.n.01_1))))
)
"#;

fn task() -> TaskDef {
    bare_task(
        "synth_fixture",
        std::path::Path::new("synth_fixture/problem0.bddl"),
        PROBLEM,
        &library().kb,
    )
    .expect("the fixture problem compiles")
}

fn scene(seed: u64) -> SceneSpec {
    let lib = library();
    let t = task();
    synthesize(
        "synth_fixture",
        &[t.compiled.as_ref()],
        lib.synth_assets(),
        seed,
    )
    .expect("synthesizes")
}

#[test]
fn rooms_and_fixtures_follow_the_inroom_facts() {
    let s = scene(0);
    let kinds: Vec<&str> = s.rooms.iter().map(|r| r.kind.as_str()).collect();
    // Two kitchen floors -> two kitchens; one of each other room.
    assert_eq!(kinds.iter().filter(|k| **k == "kitchen").count(), 2);
    assert_eq!(kinds.iter().filter(|k| **k == "living_room").count(), 1);
    assert_eq!(kinds.iter().filter(|k| **k == "utility_room").count(), 1);
    let count = |syn: &str| s.fixtures.iter().filter(|f| f.synset == syn).count();
    assert_eq!(count("countertop.n.01"), 2);
    assert_eq!(count("sink.n.01"), 1);
    assert_eq!(count("washer.n.03"), 1);
    assert_eq!(s.fixtures.len(), 8);
    // Sizes come from kb/fixture_sizes.ron.
    let fridge = s
        .fixtures
        .iter()
        .find(|f| f.synset == "electric_refrigerator.n.01")
        .unwrap();
    assert_eq!(
        fridge.size,
        library().fixture_sizes.synsets["electric_refrigerator.n.01"]
    );
    // Every fixture stands inside the room it names.
    for f in &s.fixtures {
        let r = s.rooms.iter().find(|r| r.name == f.room).unwrap();
        assert!(
            f.at.0 - f.size.0 / 2.0 >= r.min.0
                && f.at.0 + f.size.0 / 2.0 <= r.max.0
                && f.at.1 - f.size.1 / 2.0 >= r.min.1
                && f.at.1 + f.size.1 / 2.0 <= r.max.1,
            "{} sticks out of {}",
            f.synset,
            f.room
        );
    }
}

#[test]
fn floor_plan_is_connected_and_every_fixture_is_in_reach() {
    let lib = library();
    for seed in 0..8 {
        let s = scene(seed);
        let nav = scene_nav(&s, &lib.robot);
        check_layout(&s, &nav, &lib.robot)
            .unwrap_or_else(|e| panic!("seed {seed}: layout check fails: {e}"));
        // Every pair of rooms is joined by a free path.
        let cell_of = |r: &dynaplan_core::assets::RoomSpec| {
            nav.free_cells_in(r.min.0, r.min.1, r.max.0, r.max.1)
                .into_iter()
                .find(|&c| nav.in_main(c))
                .unwrap_or_else(|| panic!("seed {seed}: {} has no reachable cell", r.name))
        };
        let first = cell_of(&s.rooms[0]);
        for r in &s.rooms[1..] {
            assert!(
                nav.path_len(first, cell_of(r)).is_some(),
                "seed {seed}: no path from {} to {}",
                s.rooms[0].name,
                r.name
            );
        }
        assert_eq!(s.doors.len(), s.rooms.len() - 1);
    }
}

#[test]
fn init_holds_in_the_grounded_state() {
    let lib = library();
    let t = Arc::new(task());
    for seed in 0..5 {
        let s = Arc::new(scene(seed));
        let nav = Arc::new(scene_nav(&s, &lib.robot));
        let (es, st) = ground_task(
            lib,
            t.clone(),
            s,
            nav,
            &mut Rng::new(seed, 0, stream::GROUND),
        )
        .unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        verify_init(&es, &st, &t.compiled).unwrap();
        // And independently of verify_init: a few literals read off the state.
        let id = |n: &str| es.by_name[n];
        assert!(st.inside(&es, id("apple.n.01_1"), id("bowl.n.01_1")));
        assert!(st.next_to(&es, id("plate.n.04_1"), id("bowl.n.01_1")));
        assert!(st.st(id("steak.n.01_1")).frozen());
        assert!(st.st(id("cabinet.n.01_1")).has(flags::OPEN));
        assert!(st.st(id("washer.n.03_1")).has(flags::TOGGLED_ON));
        assert_ne!(st.st(id("coffee_table.n.01_1")).covered, 0);
        // The robot starts in the living room (agent on floor 3).
        let f3 = st.aabb(&es, id("floor.n.01_3"));
        assert!(f3.contains_xy(&Vec3::new(st.robot.x, st.robot.y, 0.0)));
    }
}

#[test]
fn same_seed_same_scene_and_seeds_differ() {
    assert_eq!(scene(7), scene(7));
    let distinct: std::collections::BTreeSet<String> =
        (0..6).map(|s| format!("{:?}", scene(s).fixtures)).collect();
    assert!(distinct.len() > 1, "every seed gave the same layout");
}

#[test]
fn ron_round_trip_and_loads_as_a_template() {
    let s = scene(3);
    let text = ron::ser::to_string_pretty(&s, ron::ser::PrettyConfig::new()).unwrap();
    let back: SceneSpec = parse_ron_str(&text, "synth_fixture.ron").unwrap();
    assert_eq!(back, s);

    // As a template in an assets folder, with the task naming it.
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    copy_base_assets(root);
    std::fs::write(root.join("scenes/synth_fixture.ron"), &text).unwrap();
    std::fs::write(root.join("tasks/synth_fixture.bddl"), PROBLEM).unwrap();
    std::fs::write(
        root.join("tasks/synth_fixture.ron"),
        sidecar("synth_fixture"),
    )
    .unwrap();
    let lib = dynaplan::load_library(root).expect("the folder loads");
    assert_eq!(lib.scenes.len(), 1);
    assert_eq!(*lib.scenes[0], s);
    let report = dynaplan::validate::validate_with(&lib, 0, &Default::default());
    // Grounded, and the oracle solves it (the sidecar has no reference plan to replay).
    assert!(
        report.combos.iter().all(|c| c.grounded && c.oracle_ok),
        "{:?}",
        report.combos
    );
}

#[test]
fn a_scene_name_missing_from_the_library_is_synthesized_at_load() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    copy_base_assets(root);
    std::fs::write(root.join("tasks/synth_fixture.bddl"), PROBLEM).unwrap();
    std::fs::write(root.join("tasks/synth_fixture.ron"), sidecar("Rs_int")).unwrap();
    let lib = dynaplan::load_library(root).expect("the folder loads");
    assert_eq!(lib.scenes.len(), 1);
    assert_eq!(lib.scenes[0].name, "Rs_int");
    assert_eq!(lib.scenes[0].kind, "synthesized");
    assert_eq!(lib.combos.len(), 1);
    let report = dynaplan::validate::validate_with(&lib, 0, &Default::default());
    assert!(
        report.combos[0].grounded && report.combos[0].oracle_ok,
        "{:?}",
        report.combos[0]
    );
    // Loading twice gives the same scene.
    let again = dynaplan::load_library(root).unwrap();
    assert_eq!(again.scenes[0], lib.scenes[0]);
}

#[test]
fn requirements_take_the_most_demanding_problem() {
    let lib = library();
    let a = task();
    let b = bare_task(
        "b",
        std::path::Path::new("b.bddl"),
        r#"(define (problem b-0) (:domain omnigibson)
            (:objects sink.n.01_1 sink.n.01_2 sink.n.01_3 - sink.n.01
                      floor.n.01_1 - floor.n.01 agent.n.01_1 - agent.n.01)
            (:init (inroom sink.n.01_1 kitchen) (inroom sink.n.01_2 kitchen)
                   (inroom sink.n.01_3 bathroom) (inroom floor.n.01_1 bathroom)
                   (ontop agent.n.01_1 floor.n.01_1))
            (:goal (and (toggled_on ?sink.n.01_1))))"#,
        &lib.kb,
    )
    .unwrap();
    let need = requirements(&[a.compiled.as_ref(), b.compiled.as_ref()], &lib.geoms);
    let kitchen = &need.iter().find(|(k, _)| k == "kitchen").unwrap().1;
    assert_eq!(kitchen.rooms, 2);
    assert_eq!(kitchen.fixtures["sink.n.01"], 2);
    assert_eq!(kitchen.fixtures["countertop.n.01"], 2);
    let bath = &need.iter().find(|(k, _)| k == "bathroom").unwrap().1;
    assert_eq!(bath.rooms, 1);
    assert_eq!(bath.fixtures["sink.n.01"], 1);
}

fn sidecar(scene: &str) -> String {
    format!(
        r#"(instruction: "clean the coffee table", goal_description: "the table is clean",
            family: "synth", reference_plan: [], scenes: ["{scene}"])"#
    )
}

/// kb/ and robots/ of the bundled assets, empty scenes/ and tasks/.
fn copy_base_assets(root: &std::path::Path) {
    let src = dynaplan::default_assets();
    for d in ["kb", "robots"] {
        std::fs::create_dir_all(root.join(d)).unwrap();
        for e in std::fs::read_dir(src.join(d)).unwrap() {
            let p = e.unwrap().path();
            std::fs::copy(&p, root.join(d).join(p.file_name().unwrap())).unwrap();
        }
    }
    std::fs::create_dir_all(root.join("scenes")).unwrap();
    std::fs::create_dir_all(root.join("tasks")).unwrap();
}
