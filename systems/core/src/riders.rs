//! What moves with an object: the movables resting on it or sitting in its cavity, and what
//! rests on or sits in those (the cups on a tray, the apples in a basket). Carrying, placing,
//! dropping or relocating an object moves them with it by the same rigid motion, so a
//! container's contents stay its contents (`SimState::riders`, `SimState::move_with_riders`).

use crate::geom::{Aabb, BodyGeom, Pose};
use crate::ids::ObjId;
use crate::model::{EpisodeStatic, ObjKind};

/// The geometry of object `o` at `pose` (its box, and its cavity if it has one).
pub fn geom_at(es: &EpisodeStatic, o: ObjId, pose: &Pose) -> BodyGeom {
    let s = &es.objs[o as usize];
    let aabb = Aabb::from_pose(pose, &s.half);
    let interior = s.interior.map(|wall| {
        let mut i = aabb.shrink(wall);
        if s.open_top {
            i.max.z = aabb.max.z;
        }
        i
    });
    BodyGeom {
        aabb,
        interior,
        open_top: s.open_top,
    }
}

/// The movables riding on or in `o` (transitively), with every object's pose from `pose`:
/// each is on top of, or inside, `o` or another rider. Fixtures, floors and `held` (the
/// object in the hand, when it is not `o`) never ride.
pub fn riders_with(
    es: &EpisodeStatic,
    o: ObjId,
    held: Option<ObjId>,
    pose: impl Fn(ObjId) -> Pose,
) -> Vec<ObjId> {
    let n = es.objs.len() as ObjId;
    let movable = |r: ObjId| es.objs[r as usize].kind == ObjKind::Movable;
    if !movable(o) {
        return vec![];
    }
    let geoms: Vec<Option<BodyGeom>> = (0..n)
        .map(|r| (r == o || (movable(r) && Some(r) != held)).then(|| geom_at(es, r, &pose(r))))
        .collect();
    let mut out = vec![];
    let mut frontier = vec![o];
    while let Some(c) = frontier.pop() {
        let Some(gc) = geoms[c as usize] else {
            continue;
        };
        for r in 0..n {
            let Some(gr) = geoms[r as usize].filter(|_| r != o && !out.contains(&r)) else {
                continue;
            };
            if crate::geom::inside(&gr, &gc) || crate::geom::on_top(&gr, &gc) {
                out.push(r);
                frontier.push(r);
            }
        }
    }
    out.sort_unstable();
    out
}

#[cfg(test)]
mod tests {
    // Exercised through the primitives in tests/carried_contents.rs (real scenes); the rigid
    // motion itself is checked here.
    use crate::geom::Pose;
    use nalgebra::{UnitQuaternion, Vector3};

    #[test]
    fn the_rigid_motion_keeps_offsets_in_the_moved_frame() {
        let from = Pose::with_yaw(1.0, 0.0, 0.5, 0.0);
        let to = Pose::with_yaw(3.0, 2.0, 1.0, std::f32::consts::FRAC_PI_2);
        let turn = to.rot * from.rot.inverse();
        let rider = Vector3::new(1.2, 0.0, 0.6);
        let moved = to.pos + turn * (rider - from.pos);
        assert!(
            (moved - Vector3::new(3.0, 2.2, 1.1)).norm() < 1e-5,
            "{moved}"
        );
        let _ = UnitQuaternion::<f32>::identity();
    }
}
