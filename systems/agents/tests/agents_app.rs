//! The agents plugin on its own: `App::new()` with the core, skills and agents plugins, a
//! symbolic run (no `dynaplan` crate, no physics). The oracle planner solves a bundled task,
//! and the context-reading planners get their contexts built.

use bevy_app::App;
use bevy_ecs::prelude::*;
use dynaplan_core::prelude::*;

/// The core plugin, the primitives and this crate's plugin, symbolic, finished like the
/// engine's app.
fn create_test_app() -> App {
    let mut app = App::new();
    app.add_plugins((
        CorePlugin,
        dynaplan_skills::SkillsPlugin,
        dynaplan_agents::AgentsPlugin,
    ));
    app.insert_resource(EngineConfig {
        mode: ExecMode::Symbolic,
        ..Default::default()
    });
    app.finish();
    app.cleanup();
    app
}

use dynaplan_skills::testing::{library, spawn};

/// Tick until the episode's trajectory is assembled (at most `ticks`).
fn run_to_end(app: &mut App, e: Entity, ticks: usize) -> Trajectory {
    for _ in 0..ticks {
        app.update();
        if let Some(f) = app.world().get::<Finished>(e) {
            return f.0.clone();
        }
    }
    panic!("the episode did not end in {ticks} ticks");
}

#[test]
fn the_oracle_planner_solves_a_bundled_task() {
    let lib = library();
    let mut app = create_test_app();
    let e = spawn(&mut app, &lib, 0);
    app.world_mut()
        .entity_mut(e)
        .insert(dynaplan_agents::OraclePlanner::default());
    let t = run_to_end(&mut app, e, 200);
    assert!(t.success, "{:?} after {} steps", t.end, t.num_steps);
    assert!(t.steps.iter().all(|s| s.source == "oracle"));
    assert_eq!(t.steps.last().unwrap().action, "DONE()");
}

#[test]
fn a_belief_planner_decides_from_a_context_built_for_it() {
    let lib = library();
    let mut app = create_test_app();
    let e = spawn(&mut app, &lib, 0);
    app.world_mut()
        .entity_mut(e)
        .insert(dynaplan_agents::belief::BeliefPlanner::new(0.0));
    app.update();
    let ctx = app
        .world()
        .get::<dynaplan_agents::context::PlannerContext>(e)
        .expect("the belief planner requires a context");
    assert_eq!(ctx.step, Some(0), "the first step's context was built");
    let instruction = &lib.tasks[lib.combos[0].task].sidecar.instruction;
    assert_eq!(ctx.json["task_instruction"], *instruction);
    assert!(
        ctx.json["execution_history_tail"]
            .as_array()
            .unwrap()
            .is_empty()
    );
    let log = app.world().get::<StepLog>(e).unwrap();
    assert_eq!(
        log.0.len(),
        1,
        "one step decided and executed in the first tick"
    );
    assert_eq!(log.0[0].source, "belief");
}
