//! After every executed step the humanoid's link entities stand where `link_pose` puts them
//! for the robot's current base pose (bit for bit), and the episode's objects hold exactly the
//! engine's snapshot: the Execute stage writes back every object a step changed and only
//! those.

#[path = "support/engine.rs"]
mod engine;

use dynaplan::runner::{build_app, prepare_episode, tick};
use dynaplan_agents::OraclePlanner;
use dynaplan_core::episode::{link_pose, spawn_episode};
use dynaplan_core::prelude::*;
use engine::*;

#[test]
fn links_and_objects_match_the_snapshot_after_every_step() {
    let lib = lib();
    let combos = [combo(&lib, "boil_water_kettle")];
    let mut app = build_app(ExecMode::Symbolic);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let spawn = prepare_episode(&lib, &combos, 3, 0).expect("grounds");
    let e = spawn_episode(app.world_mut(), spawn);
    app.world_mut()
        .entity_mut(e)
        .insert(OraclePlanner::default());
    let mut moved = 0;
    let mut last_robot = *app.world().get::<RobotState>(e).unwrap();
    for _ in 0..200 {
        tick(&mut app, &pool);
        let world = app.world_mut();
        let robot = *world.get::<RobotState>(e).unwrap();
        if robot != last_robot {
            moved += 1;
            last_robot = robot;
        }
        let members: Vec<_> = world.get::<EpisodeMembers>(e).unwrap().entities().to_vec();
        let kernel = world.get::<Kernel>(e).unwrap().0.clone();
        let mut links = 0;
        for (i, m) in members.iter().enumerate() {
            let pose = world.get::<WorldPose>(*m).unwrap().0;
            if let Some(l) = world.get::<RobotLink>(*m) {
                assert_eq!(pose, link_pose(&robot, l.offset), "link {}", l.name);
                links += 1;
            } else {
                let state = *world.get::<ObjectState>(*m).unwrap();
                assert_eq!(pose, kernel.objs[i].pose, "object {i}");
                assert_eq!(state, kernel.objs[i].state, "object {i}");
            }
        }
        assert!(links > 0, "the robot has links");
        if world.get::<Episode>(e).unwrap().phase == Phase::Done {
            break;
        }
    }
    assert!(
        moved >= 2,
        "the robot moved during the episode ({moved} times)"
    );
}
