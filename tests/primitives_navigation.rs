//! NAVIGATE_TO moves the base to a free pose from which the target is in reach (carrying the
//! held object), is DegradedSuccess on a fallback pose, and fails with NAV_FAILED when no
//! standing pose is connected to the robot, or INVALID_ACTION for the object in the hand.

mod primitives_support;

use dynaplan_core::nav::NavGrid;
use primitives_support::*;
use std::sync::Arc;

const MILK: &str = "bottle__of__milk.n.01_1";
const SINK: &str = "sink.n.01_1";

fn wall(x0: f32, y0: f32, x1: f32, y1: f32) -> Aabb {
    Aabb {
        min: Vec3::new(x0, y0, 0.0),
        max: Vec3::new(x1, y1, 2.0),
    }
}

/// Replace the episode's free-space grid by one with a walled pocket in front of the kitchen
/// sink (its opening is the sink and the counter, which the base cannot cross). Returns the
/// pocket's component label.
fn wall_off_the_sink(s: &mut Sim) -> u32 {
    let mut obstacles = s.es.walls.clone();
    for (i, o) in s.es.objs.iter().enumerate() {
        if o.kind == ObjKind::Fixture {
            obstacles.push(s.st.aabb(&s.es, i as ObjId));
        }
    }
    obstacles.push(wall(2.65, 0.7, 2.7, 1.75));
    obstacles.push(wall(3.9, 0.7, 3.95, 1.75));
    obstacles.push(wall(2.65, 1.7, 3.95, 1.75));
    let rooms: Vec<_> =
        s.es.scene
            .rooms
            .iter()
            .map(|r| (r.min.0, r.min.1, r.max.0, r.max.1))
            .collect();
    let grid = NavGrid::build(&rooms, &obstacles, s.es.robot.base_radius);
    let pocket = grid.comp[grid.cell_of(3.3, 1.2).expect("on the grid")];
    let main = grid.comp[grid.cell_of(8.0, 1.0).expect("on the grid")];
    assert_ne!(pocket, u32::MAX, "the pocket has free cells");
    assert_ne!(pocket, main, "the pocket is cut off from the rest");
    s.edit_static(|es| es.nav = Arc::new(grid));
    pocket
}

fn comp_of_robot(s: &Sim) -> u32 {
    let c =
        s.es.nav
            .cell_of(s.st.robot.x, s.st.robot.y)
            .expect("on the grid");
    s.es.nav.comp[c]
}

#[test]
fn navigate_to_brings_the_target_into_reach() {
    // store_milk starts the humanoid in the living room, far from the milk.
    let mut s = Sim::task("store_milk");
    let start = s.st.robot;
    assert!(!s.in_reach(MILK));
    let out = s.ok("NAVIGATE_TO(bottle__of__milk.n.01_1)");
    assert_says(&out, &["at", MILK]);
    assert_ne!(s.st.robot, start);
    assert!(s.in_reach(MILK));
    let cell = s.es.nav.cell_of(s.st.robot.x, s.st.robot.y).unwrap();
    assert!(s.es.nav.is_free(cell), "the robot stands on a free cell");
    assert_eq!(comp_of_robot(&s), {
        let c = s.es.nav.cell_of(start.x, start.y).unwrap();
        s.es.nav.comp[c]
    });
    // It faces the target.
    let c = s.aabb(MILK).center();
    let facing = (c.y - s.st.robot.y).atan2(c.x - s.st.robot.x);
    assert!((facing - s.st.robot.yaw).abs() < 1e-3);
    assert_eq!(s.held(), None);
    s.ok("GRASP(bottle__of__milk.n.01_1)");
}

#[test]
fn navigate_carries_the_held_object() {
    let mut s = Sim::task("store_milk");
    s.script(&[
        "NAVIGATE_TO(bottle__of__milk.n.01_1)",
        "GRASP(bottle__of__milk.n.01_1)",
        "NAVIGATE_TO(coffee_table.n.01_1)",
    ]);
    assert_eq!(s.held(), Some(s.id(MILK)));
    assert!(s.in_reach("coffee_table.n.01_1"));
    let hand = hand_point(&s.st.robot, &s.es.robot);
    let pos = s.st.objs[s.id(MILK) as usize].pose.pos;
    assert!(
        (pos - hand).norm() < 1e-4,
        "milk at {pos:?}, hand at {hand:?}"
    );
}

#[test]
fn navigate_takes_time_along_the_path() {
    let mut s = Sim::task("store_milk");
    s.mode = ExecMode::Physical;
    let t0 = s.st.ticks;
    let out = s.ok("NAVIGATE_TO(bottle__of__milk.n.01_1)");
    // Living room to kitchen counter is several metres: more than one tick.
    assert!(out.ticks > 1, "ticks {}", out.ticks);
    assert_eq!(s.st.ticks, t0 + out.ticks);
    // Symbolic mode does not search the path: one tick.
    let mut s = Sim::task("store_milk");
    let out = s.ok("NAVIGATE_TO(bottle__of__milk.n.01_1)");
    assert_eq!(out.ticks, 1);
}

#[test]
fn navigate_to_the_held_object_is_an_invalid_action() {
    let mut s = Sim::task("store_milk");
    s.script(&[
        "NAVIGATE_TO(bottle__of__milk.n.01_1)",
        "GRASP(bottle__of__milk.n.01_1)",
    ]);
    let robot = s.st.robot;
    let out = s.run("NAVIGATE_TO(bottle__of__milk.n.01_1)");
    assert_fail(&out, Reason::InvalidAction, &[MILK, "in the hand"]);
    assert_eq!(s.st.robot, robot);
}

#[test]
fn navigate_to_a_target_outside_every_room_fails() {
    let mut s = Sim::task("store_milk");
    // The milk bottle is moved far outside the apartment: no free cell has it in reach.
    s.set_pose(MILK, Pose::at(50.0, 50.0, 0.5));
    let robot = s.st.robot;
    let out = s.run("NAVIGATE_TO(bottle__of__milk.n.01_1)");
    assert_fail(
        &out,
        Reason::NavFailed,
        &["no reachable standing pose", MILK],
    );
    assert_eq!(
        s.st.robot, robot,
        "a failed navigation does not move the base"
    );
}

#[test]
fn navigate_from_a_cut_off_component_fails() {
    let mut s = Sim::task("store_milk");
    let pocket = wall_off_the_sink(&mut s);
    // Put the robot inside the pocket: the coffee table's standing poses are not connected.
    s.st.robot.x = 3.3;
    s.st.robot.y = 1.2;
    assert_eq!(comp_of_robot(&s), pocket);
    let robot = s.st.robot;
    let out = s.run("NAVIGATE_TO(coffee_table.n.01_1)");
    assert_fail(
        &out,
        Reason::NavFailed,
        &["no reachable standing pose", "coffee_table.n.01_1"],
    );
    assert_eq!(s.st.robot, robot);
    // The sink, at the pocket's mouth, is still reachable from inside.
    s.ok("NAVIGATE_TO(sink.n.01_1)");
    assert!(s.in_reach(SINK));
}

#[test]
fn navigate_to_a_fallback_pose_is_degraded_success() {
    let mut s = Sim::task("store_milk");
    let pocket = wall_off_the_sink(&mut s);
    assert_ne!(comp_of_robot(&s), pocket);
    // The best poses in front of the sink are walled off; a pose beside it still reaches it.
    let out = s.run("NAVIGATE_TO(sink.n.01_1)");
    assert_eq!(out.status, Status::DegradedSuccess, "{}", out.message);
    assert_eq!(out.reason, None);
    assert_says(&out, &["fallback", SINK]);
    assert_ne!(comp_of_robot(&s), pocket);
    assert!(s.in_reach(SINK));
}
