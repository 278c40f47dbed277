//! Placement sampling: free resting poses on a support's top or inside a container's cavity.

use crate::geom::{Aabb, Pose, Vec3};
use crate::rng::Rng;
use crate::state::{ObjId, SimState};
use crate::world::EpisodeStatic;

const STEP: f32 = 0.05;
const MARGIN: f32 = 0.01;

fn candidates(
    st: &SimState,
    es: &EpisodeStatic,
    region: &Aabb,
    floor_z: f32,
    support: ObjId,
    obj: ObjId,
) -> Vec<Pose> {
    let half = es.objs[obj as usize].half;
    let (x0, x1) = (
        region.min.x + half.x + MARGIN,
        region.max.x - half.x - MARGIN,
    );
    let (y0, y1) = (
        region.min.y + half.y + MARGIN,
        region.max.y - half.y - MARGIN,
    );
    let xs: Vec<f32> = if x1 < x0 {
        vec![(region.min.x + region.max.x) / 2.0]
    } else {
        let n = ((x1 - x0) / STEP).floor() as usize;
        (0..=n).map(|i| x0 + i as f32 * STEP).collect()
    };
    let ys: Vec<f32> = if y1 < y0 {
        vec![(region.min.y + region.max.y) / 2.0]
    } else {
        let n = ((y1 - y0) / STEP).floor() as usize;
        (0..=n).map(|i| y0 + i as f32 * STEP).collect()
    };
    let z = floor_z + half.z + 0.001;
    // Everything that could be in the way, gathered once.
    let others: Vec<Aabb> = (0..st.objs.len() as ObjId)
        .filter(|&o| o != obj && o != support && !st.is_held(o))
        .map(|o| st.aabb(es, o))
        .filter(|a| a.max.z > floor_z + 0.002 && a.min.z < z + half.z && a.overlaps_xy(region))
        .collect();
    let mut out = vec![];
    for &y in &ys {
        for &x in &xs {
            let pose = Pose::at(x, y, z);
            let a = Aabb::from_pose(&pose, &half).shrink(0.002);
            if !others.iter().any(|o| o.overlaps(&a)) {
                out.push(pose);
            }
        }
    }
    out
}

fn choose(mut c: Vec<Pose>, prefer: Option<Vec3>, rng: Option<&mut Rng>) -> Option<Pose> {
    if c.is_empty() {
        return None;
    }
    if let Some(p) = prefer {
        c.sort_by(|a, b| {
            let da = (a.pos.xy() - p.xy()).norm_squared();
            let db = (b.pos.xy() - p.xy()).norm_squared();
            da.total_cmp(&db)
        });
        return Some(c[0]);
    }
    match rng {
        Some(r) => {
            let i = r.below(c.len());
            Some(c[i])
        }
        None => Some(c[c.len() / 2]),
    }
}

/// A free pose for `obj` resting on `support`'s top face: nearest to `prefer` if given, else
/// drawn from `rng`, else the middle candidate.
pub fn spot_on_top(
    st: &SimState,
    es: &EpisodeStatic,
    support: ObjId,
    obj: ObjId,
    prefer: Option<Vec3>,
    rng: Option<&mut Rng>,
) -> Option<Pose> {
    let a = st.aabb(es, support);
    let c = candidates(st, es, &a, a.max.z, support, obj);
    choose(c, prefer, rng)
}

/// A free pose for `obj` inside `container`'s cavity, resting on its floor; None if the
/// container has no cavity, the object does not fit, or there is no free spot.
pub fn spot_inside(
    st: &SimState,
    es: &EpisodeStatic,
    container: ObjId,
    obj: ObjId,
    prefer: Option<Vec3>,
    rng: Option<&mut Rng>,
) -> Option<Pose> {
    let g = st.geom(es, container);
    let int = g.interior?;
    let half = es.objs[obj as usize].half;
    let cap = if es.objs[container as usize].open_top {
        f32::INFINITY
    } else {
        int.max.z - int.min.z
    };
    if 2.0 * half.z > cap {
        return None;
    }
    let c = candidates(st, es, &int, int.min.z, container, obj);
    choose(c, prefer, rng)
}

/// Where a released object comes to rest below the hand: on the highest surface under it.
pub fn drop_pose(st: &SimState, es: &EpisodeStatic, obj: ObjId, hand: Vec3) -> Pose {
    let half = es.objs[obj as usize].half;
    let mut top = 0.0f32;
    for o in 0..st.objs.len() as ObjId {
        if o == obj || st.is_held(o) {
            continue;
        }
        let a = st.aabb(es, o);
        // The arm lifts the object over anything up to half a metre above the hand.
        if a.contains_xy(&hand) && a.max.z <= hand.z + 0.5 {
            let t = match st.geom(es, o).interior {
                Some(i) if es.objs[o as usize].open_top => i.min.z,
                _ => a.max.z,
            };
            top = top.max(t);
        }
    }
    Pose::at(hand.x, hand.y, top + half.z + 0.001)
}

/// Every free resting pose for `obj` on (or inside) `dest`, in grid order.
pub fn free_spots(
    st: &SimState,
    es: &EpisodeStatic,
    dest: ObjId,
    obj: ObjId,
    inside: bool,
) -> Vec<Pose> {
    if inside {
        let g = st.geom(es, dest);
        let Some(int) = g.interior else {
            return vec![];
        };
        let half = es.objs[obj as usize].half;
        if !es.objs[dest as usize].open_top && 2.0 * half.z > int.max.z - int.min.z {
            return vec![];
        }
        candidates(st, es, &int, int.min.z, dest, obj)
    } else {
        let a = st.aabb(es, dest);
        candidates(st, es, &a, a.max.z, dest, obj)
    }
}
