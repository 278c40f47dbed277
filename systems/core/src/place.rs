//! Placement sampling: free resting poses on a support's top or inside a container's cavity.

use crate::geom::{Aabb, Pose, Vec3};
use crate::rng::Rng;
use crate::state::{ObjId, SimState};
use crate::world::EpisodeStatic;

const STEP: f32 = 0.05;
const MARGIN: f32 = 0.01;

/// The sampling grid of a region: candidate positions in grid order (rows of y, x within a
/// row) and what could be in the way, gathered once.
struct Grid {
    xs: Vec<f32>,
    ys: Vec<f32>,
    z: f32,
    half: Vec3,
    others: Vec<Aabb>,
}

impl Grid {
    fn new(
        st: &SimState,
        es: &EpisodeStatic,
        region: &Aabb,
        floor_z: f32,
        support: ObjId,
        obj: ObjId,
    ) -> Self {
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
        let others: Vec<Aabb> = (0..st.objs.len() as ObjId)
            .filter(|&o| o != obj && o != support && !st.is_held(o))
            .map(|o| st.aabb(es, o))
            .filter(|a| a.max.z > floor_z + 0.002 && a.min.z < z + half.z && a.overlaps_xy(region))
            .collect();
        Self {
            xs,
            ys,
            z,
            half,
            others,
        }
    }

    /// Every candidate pose, in grid order.
    fn poses(&self) -> impl Iterator<Item = Pose> + '_ {
        self.ys
            .iter()
            .flat_map(move |&y| self.xs.iter().map(move |&x| Pose::at(x, y, self.z)))
    }

    fn free(&self, pose: &Pose) -> bool {
        let a = Aabb::from_pose(pose, &self.half).shrink(0.002);
        !self.others.iter().any(|o| o.overlaps(&a))
    }

    /// The free candidate nearest to `p` (in the xy plane), the first of equals in grid
    /// order: the one choosing over every free candidate would pick, testing for collisions
    /// only the candidates nearer than the best so far.
    fn nearest_free(&self, p: Vec3) -> Option<Pose> {
        let mut best: Option<(f32, Pose)> = None;
        for pose in self.poses() {
            let d = (pose.pos.xy() - p.xy()).norm_squared();
            if best.is_some_and(|(b, _)| d.total_cmp(&b).is_ge()) {
                continue;
            }
            if self.free(&pose) {
                best = Some((d, pose));
            }
        }
        best.map(|(_, pose)| pose)
    }
}

fn candidates(
    st: &SimState,
    es: &EpisodeStatic,
    region: &Aabb,
    floor_z: f32,
    support: ObjId,
    obj: ObjId,
) -> Vec<Pose> {
    let g = Grid::new(st, es, region, floor_z, support, obj);
    g.poses().filter(|p| g.free(p)).collect()
}

/// A free pose from `g`: nearest to `prefer` if given, else drawn from `rng`, else the middle
/// candidate.
fn choose(g: Grid, prefer: Option<Vec3>, rng: Option<&mut Rng>) -> Option<Pose> {
    if let Some(p) = prefer {
        return g.nearest_free(p);
    }
    let c: Vec<Pose> = g.poses().filter(|p| g.free(p)).collect();
    if c.is_empty() {
        return None;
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
    choose(Grid::new(st, es, &a, a.max.z, support, obj), prefer, rng)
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
    choose(
        Grid::new(st, es, &int, int.min.z, container, obj),
        prefer,
        rng,
    )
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
