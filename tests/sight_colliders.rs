//! The boxes the camera sees and the rays are cast against (`dynaplan_memory::sight`) are the
//! episode's rapier colliders (`dynaplan_physics::build_world`): with every container open,
//! each collider's bounding box is one of the scene's parts and each part one collider, except
//! the door of each open openable fixture (the wall facing the camera, which the colliders
//! keep shut). Checked on the first episode of every bundled combination, at its start.

use dynaplan_core::prelude::*;
use dynaplan_memory::sight::scene_parts;
use dynaplan_memory::view::Camera;

type Key = [i64; 6];

fn key(min: [f32; 3], max: [f32; 3]) -> Key {
    let q = |v: f32| (v * 1e3).round() as i64;
    [
        q(min[0]),
        q(min[1]),
        q(min[2]),
        q(max[0]),
        q(max[1]),
        q(max[2]),
    ]
}

fn sorted(mut v: Vec<Key>) -> Vec<Key> {
    v.sort();
    v
}

#[test]
fn scene_parts_are_the_rapier_colliders_but_open_doors() {
    let lib = dynaplan::load_library(&dynaplan::default_assets()).unwrap();
    let mut combos = 0;
    for ci in 0..lib.combos.len() {
        let Ok(s) = dynaplan::runner::prepare_episode(&lib, &[ci], 0, 0) else {
            continue;
        };
        let es = &s.data;
        let mut st = s.init.clone();
        let mut doors = 0;
        for (o, so) in es.objs.iter().enumerate() {
            if so.abilities.openable {
                st.st_mut(o as ObjId).set(flags::OPEN, true);
                if so.kind == ObjKind::Fixture && so.interior.is_some() && !so.open_top {
                    doors += 1;
                }
            }
        }
        let world = dynaplan_physics::build_world(es, &st).world;
        let colliders: Vec<Key> = world
            .colliders
            .iter()
            .map(|(_, c)| {
                let a = c.compute_aabb();
                key(a.mins.into(), a.maxs.into())
            })
            .collect();
        let parts: Vec<Key> = scene_parts(es, &st, &Camera::head(es, &st))
            .iter()
            .map(|p| {
                let a = dynaplan_core::geom::Aabb::from_pose(&p.pose, &p.half);
                key(a.min.into(), a.max.into())
            })
            .collect();
        let (colliders, parts) = (sorted(colliders), sorted(parts));
        // Every part is a collider (multiset inclusion) ...
        let mut rest = colliders.clone();
        for p in &parts {
            let i = rest
                .iter()
                .position(|c| c == p)
                .unwrap_or_else(|| panic!("combo {ci}: part {p:?} is no collider"));
            rest.remove(i);
        }
        // ... and the colliders left are the open doors.
        assert_eq!(
            rest.len(),
            doors,
            "combo {ci}: colliders without a part: {rest:?}"
        );
        combos += 1;
    }
    assert!(combos > 100, "{combos} combinations checked");
}
