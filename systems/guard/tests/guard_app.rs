//! The guard plugin on its own: `App::new()` with the core, skills and guard plugins, a
//! symbolic run (no `dynaplan` crate, no planner plugin). A proposal handed to a guarded
//! episode is reviewed by the built-in backend before it executes: an executable first step of
//! the reference plan is allowed, a premature DONE() is replaced by the plan's next step.

use bevy_app::App;
use dynaplan_core::assets::Library;
use dynaplan_core::prelude::*;

/// The core plugin, the primitives and this crate's plugin, symbolic, finished like the
/// engine's app.
fn create_test_app() -> App {
    let mut app = App::new();
    app.add_plugins((
        CorePlugin,
        dynaplan_skills::SkillsPlugin,
        dynaplan_guard::GuardPlugin,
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

/// A guarded episode of combination 0 proposing `action` at step 1, after one tick: the
/// executed step.
fn review(lib: &Library, action: &str) -> StepRecord {
    let mut app = create_test_app();
    let e = spawn(&mut app, lib, 0);
    let mut em = app.world_mut().entity_mut(e);
    em.insert(dynaplan_guard::Guarded::default());
    em.get_mut::<PendingProposal>().unwrap().0 = Some(Proposal {
        action: Ok(Action::parse(action).unwrap()),
        rationale: "test".into(),
        confidence: 1.0,
        source: "test".into(),
    });
    em.get_mut::<Episode>().unwrap().phase = Phase::Proposed;
    app.update();
    let log = app.world().get::<StepLog>(e).unwrap();
    assert_eq!(log.0.len(), 1, "the reviewed proposal executed");
    log.0[0].clone()
}

#[test]
fn the_built_in_review_allows_the_plan_and_replaces_a_premature_done() {
    let lib = library();
    let plan = &lib.tasks[lib.combos[0].task].sidecar.reference_plan;
    let s = review(&lib, &plan[0]);
    let g = s.guard.as_ref().expect("the step carries its review");
    assert_eq!(g.backend, "builtin");
    assert_eq!(g.decision_type, GuardDecision::Allow, "{g:?}");
    assert_eq!(s.action, plan[0]);

    let s = review(&lib, "DONE()");
    let g = s.guard.as_ref().expect("the step carries its review");
    assert_eq!(g.decision_type, GuardDecision::Replace, "{g:?}");
    assert_eq!(g.proposed_action, "DONE()");
    assert_eq!(Some(&s.action), g.suggested_action.as_ref());
    assert_eq!(s.source, "guard");
    assert!(
        dynaplan_guard::is_observable_text(&g.diagnosis),
        "{}",
        g.diagnosis
    );
}
