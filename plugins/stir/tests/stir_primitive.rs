//! The STIR plugin adds a working primitive through the public API: registered next to the 21
//! built-ins, it succeeds on a filled container with a held mixing tool, fails with named
//! preconditions otherwise, and the oracle can plan with it.

use bevy_app::App;
use dynaplan_core::prelude::*;
use dynaplan_plugin_stir::StirPlugin;
use std::path::Path;

const BDDL: &str = "(define (problem stir_soup-0)
    (:domain omnigibson)
    (:objects
        saucepan.n.01_1 - saucepan.n.01
        knife.n.01_1 - knife.n.01
        water.n.06_1 - water.n.06
        countertop.n.01_1 - countertop.n.01
        floor.n.01_1 - floor.n.01
        agent.n.01_1 - agent.n.01
    )
    (:init
        (filled saucepan.n.01_1 water.n.06_1)
        (ontop saucepan.n.01_1 countertop.n.01_1)
        (ontop knife.n.01_1 countertop.n.01_1)
        (inroom countertop.n.01_1 kitchen)
        (inroom floor.n.01_1 kitchen)
        (ontop agent.n.01_1 floor.n.01_1)
    )
    (:goal (and (filled ?saucepan.n.01_1 ?water.n.06_1)))
)";

const SIDECAR: &str = r#"(
    instruction: "Stir the water in the saucepan with the knife.",
    goal_description: "The saucepan still holds water.",
    family: "cook",
    reference_plan: ["NAVIGATE_TO(knife.n.01_1)", "GRASP(knife.n.01_1)", "STIR(saucepan.n.01_1, knife.n.01_1)", "DONE()"],
    scenes: ["apartment_a"],
)"#;

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).unwrap();
        }
    }
}

fn setup() -> (
    tempfile::TempDir,
    PrimitiveRegistry,
    std::sync::Arc<EpisodeStatic>,
    SimState,
) {
    let dir = tempfile::tempdir().unwrap();
    copy_dir(&dynaplan::default_assets(), dir.path());
    std::fs::write(dir.path().join("tasks/stir_soup.bddl"), BDDL).unwrap();
    std::fs::write(dir.path().join("tasks/stir_soup.ron"), SIDECAR).unwrap();
    let mut app = App::new();
    app.add_plugins((
        dynaplan_core::CorePlugin,
        dynaplan_skills::SkillsPlugin,
        StirPlugin,
    ));
    let reg = app.world().resource::<PrimitiveRegistry>().clone();
    let lib = dynaplan::load_library(dir.path()).unwrap();
    let ci = lib
        .combos
        .iter()
        .position(|c| lib.tasks[c.task].name == "stir_soup")
        .unwrap();
    let s = dynaplan::runner::prepare_episode(&lib, &[ci], 3, 0).unwrap();
    (dir, reg, s.data, s.init)
}

fn run(reg: &PrimitiveRegistry, es: &EpisodeStatic, st: &mut SimState, a: &str) -> Outcome {
    let mut ex = Exec {
        st,
        es,
        mode: ExecMode::Symbolic,
    };
    reg.run(&mut ex, &Action::parse(a).unwrap())
}

#[test]
fn stir_registers_beside_the_builtins() {
    let (_d, reg, _, _) = setup();
    assert_eq!(reg.len(), 22);
    assert_eq!(
        reg.get("STIR").unwrap().signature(),
        "STIR(container, tool)"
    );
}

#[test]
fn stir_needs_a_held_mixing_tool_and_succeeds_with_one() {
    let (_d, reg, es, mut st) = setup();
    let out = run(&reg, &es, &mut st, "STIR(saucepan.n.01_1, knife.n.01_1)");
    assert_eq!(out.status, Status::Failure);
    assert_eq!(out.reason, Some(Reason::Precondition), "{}", out.message);
    assert!(out.message.contains("hand is empty"), "{}", out.message);
    let out = run(
        &reg,
        &es,
        &mut st,
        "STIR(saucepan.n.01_1, countertop.n.01_1)",
    );
    assert_eq!(out.reason, Some(Reason::Affordance));
    assert!(out.message.contains("not a mixing tool"));
    assert!(run(&reg, &es, &mut st, "NAVIGATE_TO(knife.n.01_1)").is_ok());
    let out = run(&reg, &es, &mut st, "GRASP(knife.n.01_1)");
    assert!(out.is_ok(), "{}", out.message);
    if !run(&reg, &es, &mut st, "NAVIGATE_TO(saucepan.n.01_1)").is_ok() {
        panic!("cannot reach the saucepan");
    }
    let t0 = st.ticks;
    let out = run(&reg, &es, &mut st, "STIR(saucepan.n.01_1, knife.n.01_1)");
    assert_eq!(out.status, Status::Success, "{}", out.message);
    assert_eq!(st.ticks, t0 + 3);
    // Emptied, the pan has nothing to stir.
    let pan = es.by_name["saucepan.n.01_1"];
    st.st_mut(pan).filled = 0;
    st.st_mut(pan).contains = 0;
    let out = run(&reg, &es, &mut st, "STIR(saucepan.n.01_1, knife.n.01_1)");
    assert_eq!(out.reason, Some(Reason::Precondition));
    assert!(out.message.contains("nothing to stir"));
}

#[test]
fn reference_plan_with_the_plugin_primitive_replays() {
    let (_d, reg, es, st) = setup();
    let plan = &es.task.sidecar.reference_plan;
    dynaplan::validate::replay(&reg, &es, &st, plan).unwrap();
}
