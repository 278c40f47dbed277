//! An episode ends inside the schedule: the tick it ends in gives it a `Finished` trajectory
//! assembled from its own components and the run's labels, and writes exactly one
//! `EpisodeFinished` message for it, in episode order; later ticks announce nothing again.

#[path = "support/engine.rs"]
mod engine;

use bevy_ecs::message::Messages;
use dynaplan::runner::{build_app, prepare_episode, tick};
use dynaplan_agents::OraclePlanner;
use dynaplan_core::episode::spawn_episode;
use dynaplan_core::prelude::*;
use engine::*;

#[test]
fn each_episode_is_announced_once_with_its_trajectory() {
    let lib = lib();
    let combos = [
        combo(&lib, "boil_water_kettle"),
        combo(&lib, "cook_chicken"),
    ];
    let mut app = build_app(ExecMode::Symbolic);
    app.insert_resource(RunLabels {
        planner: "oracle".into(),
        stage: Some(1),
        combos: [(combos[1], ("test".to_string(), Some("nominal".to_string())))].into(),
    });
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let mut entities = vec![];
    // Three episodes of different lengths (the two tasks alternate).
    for i in 0..3u64 {
        let spawn = prepare_episode(&lib, &combos, 5, i).expect("grounds");
        let e = spawn_episode(app.world_mut(), spawn);
        app.world_mut()
            .entity_mut(e)
            .insert(OraclePlanner::default());
        entities.push((i, e));
    }
    let mut cursor = app
        .world()
        .resource::<Messages<EpisodeFinished>>()
        .get_cursor();
    let mut announced: Vec<(u32, EpisodeFinished)> = vec![];
    for t in 0..400u32 {
        tick(&mut app, &pool);
        let msgs = app.world().resource::<Messages<EpisodeFinished>>();
        announced.extend(cursor.read(msgs).map(|m| (t, *m)));
        let done = entities
            .iter()
            .all(|(_, e)| app.world().get::<Finished>(*e).is_some());
        if done && t > 0 && announced.len() == entities.len() {
            // A few more ticks: nothing is announced twice.
            for _ in 0..5 {
                tick(&mut app, &pool);
                let msgs = app.world().resource::<Messages<EpisodeFinished>>();
                announced.extend(cursor.read(msgs).map(|m| (t, *m)));
            }
            break;
        }
    }
    assert_eq!(
        announced.len(),
        3,
        "one message per episode, no more: {announced:?}"
    );
    for (i, e) in &entities {
        let m: Vec<_> = announced.iter().filter(|(_, m)| m.entity == *e).collect();
        assert_eq!(m.len(), 1, "episode {i} announced once");
        assert_eq!(m[0].1.episode, *i);
        let ep = app.world().get::<Episode>(*e).unwrap();
        let traj = &app.world().get::<Finished>(*e).unwrap().0;
        let log = &app.world().get::<StepLog>(*e).unwrap().0;
        assert_eq!(ep.phase, Phase::Done);
        assert_eq!(traj.episode, *i);
        assert_eq!(traj.seed, 5);
        assert_eq!(traj.success, ep.success);
        assert!(traj.success, "the oracle solves episode {i}");
        assert_eq!(traj.num_steps, ep.step);
        assert_eq!(&traj.steps, log);
        assert_eq!(traj.end, ep.end);
        assert_eq!(traj.goal_progress, 1.0);
        assert_eq!(traj.planner, "oracle");
        assert_eq!(traj.stage, Some(1));
        let c = &lib.combos[ep.combo];
        assert_eq!(traj.task, lib.tasks[c.task].name);
        assert_eq!(traj.scene, lib.scenes[c.scene].name);
        let labelled = ep.combo == combos[1];
        assert_eq!(traj.split.as_deref(), labelled.then_some("test"));
        assert_eq!(traj.regime.as_deref(), labelled.then_some("nominal"));
        // No agent server was asked, so no counters.
        assert!(traj.agent.is_none() && traj.guard_agent.is_none() && traj.red_agent.is_none());
    }
    // Episodes that end in the same tick are announced in episode order.
    for w in announced.windows(2) {
        if w[0].0 == w[1].0 {
            assert!(w[0].1.episode < w[1].1.episode, "{announced:?}");
        }
    }
}
