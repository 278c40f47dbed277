//! The rapier world of an episode settles what primitives placed: an object set slightly above
//! a support comes to rest on it and the world sleeps within the step cap; an object let go
//! past a support's edge falls to the floor (its derived support changes); a sleeping world
//! takes zero steps; held objects are out of the world. Settling also steps a freshly built
//! world and a body re-posed and woken in a sleeping one (rapier lists active bodies only once
//! it has stepped).

use dynaplan_core::geom::{Aabb, Pose};
use dynaplan_core::prelude::*;
use dynaplan_physics::{EpisodePhysics, PhysicsConfig, build_world, settle};
use std::sync::Arc;

const RAG: &str = "rag.n.01_1";
const COUNTER: &str = "countertop.n.01_1";
const KITCHEN_FLOOR: &str = "floor.n.01_1";

struct Scene {
    es: Arc<EpisodeStatic>,
    st: SimState,
}

impl Scene {
    /// clean_coffee_table in apartment_a, episode 0 of seed 0 (the rag lies on the kitchen
    /// counter).
    fn new() -> Self {
        let lib = dynaplan::load_library(&dynaplan::default_assets()).expect("bundled assets");
        let ci = lib
            .combos
            .iter()
            .position(|c| {
                lib.tasks[c.task].name == "clean_coffee_table"
                    && lib.scenes[c.scene].name == "apartment_a"
            })
            .expect("bundled combination");
        let spawn = dynaplan::runner::prepare_episode(&lib, &[ci], 0, 0).expect("grounds");
        Self {
            es: spawn.data,
            st: spawn.init,
        }
    }
    fn id(&self, name: &str) -> ObjId {
        self.es.by_name[name]
    }
    fn aabb(&self, name: &str) -> Aabb {
        self.st.aabb(&self.es, self.id(name))
    }
    fn on_top(&self, a: &str, b: &str) -> bool {
        self.st.on_top(&self.es, self.id(a), self.id(b))
    }
    fn set_pose(&mut self, name: &str, pose: Pose) {
        let o = self.id(name);
        self.st.objs[o as usize].pose = pose;
    }
    /// Copy every dynamic body's pose back into the snapshot.
    fn write_back(&mut self, phys: &EpisodePhysics) {
        for i in 0..phys.bodies.len() {
            if phys.bodies[i].is_some() {
                self.st.objs[i].pose = body_pose(phys, i);
            }
        }
    }
}

/// The pose of object `i`'s dynamic body, as a dynaplan pose (the quaternion goes through its
/// serde form `[i, j, k, w]`, since this test crate does not name nalgebra).
fn body_pose(phys: &EpisodePhysics, i: usize) -> Pose {
    let h = phys.bodies[i].expect("a dynamic body");
    let p = phys.world.bodies[h].position();
    let (t, r) = (p.translation, p.rotation);
    serde_json::from_value(serde_json::json!({
        "pos": [t.x, t.y, t.z],
        "rot": [r.x, r.y, r.z, r.w],
    }))
    .expect("a pose")
}

fn cap() -> u32 {
    PhysicsConfig::default().max_settle_steps
}

fn asleep(phys: &EpisodePhysics) -> bool {
    phys.world.islands.active_bodies().next().is_none()
}

/// The rag lifted 5 cm above its resting height on the counter.
fn rag_above_counter(sc: &mut Scene) -> (f32, f32, f32) {
    let top = sc.aabb(COUNTER).max.z;
    let c = sc.aabb(RAG).center();
    let half = sc.es.objs[sc.id(RAG) as usize].half;
    sc.set_pose(RAG, Pose::at(c.x, c.y, top + half.z + 0.05));
    assert!(!sc.on_top(RAG, COUNTER), "5 cm up is not resting on it");
    (c.x, c.y, top)
}

/// The rag rests flat on the counter near (x, y).
#[track_caller]
fn assert_rests_on_counter(sc: &Scene, (x, y, top): (f32, f32, f32)) {
    assert!(sc.on_top(RAG, COUNTER), "rag at {:?}", sc.aabb(RAG));
    let a = sc.aabb(RAG);
    assert!(
        (a.min.z - top).abs() < 0.01,
        "bottom {} vs top {top}",
        a.min.z
    );
    let c = a.center();
    assert!(
        (c.x - x).abs() < 0.02 && (c.y - y).abs() < 0.02,
        "drifted to {c:?}"
    );
    assert!(sc.st.objs[sc.id(RAG) as usize].pose.tilt() < 0.05);
}

#[test]
fn an_object_set_slightly_above_a_support_settles_onto_it_and_sleeps() {
    let mut sc = Scene::new();
    let spot = rag_above_counter(&mut sc);
    let mut phys = build_world(&sc.es, &sc.st);
    let n = settle(&mut phys, cap());
    assert!(
        n > 1 && n < cap(),
        "settled in {n} of at most {} steps",
        cap()
    );
    assert!(asleep(&phys), "the world sleeps once settled");
    sc.write_back(&phys);
    assert_rests_on_counter(&sc, spot);
}

#[test]
fn settle_simulates_a_freshly_built_world() {
    let mut sc = Scene::new();
    let spot = rag_above_counter(&mut sc);
    let mut phys = build_world(&sc.es, &sc.st);
    let n = settle(&mut phys, cap());
    assert!(
        n > 0 && n < cap(),
        "settled in {n} of at most {} steps",
        cap()
    );
    assert!(asleep(&phys));
    sc.write_back(&phys);
    assert_rests_on_counter(&sc, spot);
}

#[test]
fn settle_simulates_a_body_woken_in_a_sleeping_world() {
    let mut sc = Scene::new();
    let mut phys = build_world(&sc.es, &sc.st);
    settle(&mut phys, cap());
    assert!(asleep(&phys));
    // Re-pose the rag 5 cm above the counter and wake it, as the engine's sync stage does.
    let spot = rag_above_counter(&mut sc);
    let z = sc.st.objs[sc.id(RAG) as usize].pose.pos.z;
    let h = phys.bodies[sc.id(RAG) as usize].expect("a dynamic body");
    let body = &mut phys.world.bodies[h];
    let mut p = *body.position();
    p.translation.z = z;
    body.set_position(p, true);
    body.wake_up(true);
    let n = settle(&mut phys, cap());
    assert!(
        n > 0 && n < cap(),
        "settled in {n} of at most {} steps",
        cap()
    );
    sc.write_back(&phys);
    assert_rests_on_counter(&sc, spot);
}

#[test]
fn a_sleeping_world_takes_zero_steps() {
    let sc = Scene::new();
    let mut phys = build_world(&sc.es, &sc.st);
    settle(&mut phys, cap());
    assert!(asleep(&phys));
    let steps = phys.steps;
    assert_eq!(settle(&mut phys, cap()), 0);
    assert_eq!(phys.last_settle_steps, 0);
    assert_eq!(phys.steps, steps, "no simulation step was taken");
}

#[test]
fn grounded_placements_are_stable_under_settling() {
    let mut sc = Scene::new();
    assert!(sc.on_top(RAG, COUNTER));
    let mut phys = build_world(&sc.es, &sc.st);
    assert!(settle(&mut phys, cap()) < cap());
    assert!(asleep(&phys));
    sc.write_back(&phys);
    assert!(sc.on_top(RAG, COUNTER));
    assert_eq!(sc.st.support_of(&sc.es, sc.id(RAG)), Some(sc.id(COUNTER)));
}

#[test]
fn an_object_let_go_past_the_edge_of_a_support_falls_to_the_floor() {
    let mut sc = Scene::new();
    let counter = sc.aabb(COUNTER);
    let half = sc.es.objs[sc.id(RAG) as usize].half;
    // Level with the counter top, its centre 3 cm past the front edge: most of it overhangs.
    let x = counter.center().x;
    sc.set_pose(
        RAG,
        Pose::at(x, counter.max.y + 0.03, counter.max.z + half.z + 0.002),
    );
    assert!(!sc.on_top(RAG, COUNTER) && !sc.on_top(RAG, KITCHEN_FLOOR));
    let mut phys = build_world(&sc.es, &sc.st);
    let n = settle(&mut phys, cap());
    assert!(n < cap(), "the fall settles within the cap");
    assert!(asleep(&phys));
    sc.write_back(&phys);
    assert!(!sc.on_top(RAG, COUNTER));
    assert!(sc.on_top(RAG, KITCHEN_FLOOR), "rag at {:?}", sc.aabb(RAG));
    assert_eq!(
        sc.st.support_of(&sc.es, sc.id(RAG)),
        Some(sc.id(KITCHEN_FLOOR))
    );
}

#[test]
fn held_objects_and_fixtures_do_not_move() {
    let mut sc = Scene::new();
    // Held in mid-air: the body is disabled and stays where the hand is.
    let at = Pose::at(1.5, 1.5, 1.0);
    sc.set_pose(RAG, at);
    sc.st.robot.held = Some(sc.id(RAG));
    let mut phys = build_world(&sc.es, &sc.st);
    assert!(
        phys.bodies[sc.id(COUNTER) as usize].is_none(),
        "fixtures are fixed colliders"
    );
    assert!(phys.bodies[sc.id(RAG) as usize].is_some());
    for _ in 0..30 {
        phys.world.step();
    }
    let p = body_pose(&phys, sc.id(RAG) as usize);
    assert!(
        (p.pos - at.pos).norm() < 1e-5,
        "held rag moved to {:?}",
        p.pos
    );
}
