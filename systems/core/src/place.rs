//! Placement sampling: free resting poses on a support's top or inside a container's cavity.

use crate::geom::{Aabb, Pose, Vec3};
use crate::model::EpisodeStatic;
use crate::rng::Rng;
use crate::state::{ObjId, SimState};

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
        nested: bool,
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
        // With `nested`, a container the support stands in is no obstacle (its walls are
        // outside the region).
        let others: Vec<Aabb> = (0..st.objs.len() as ObjId)
            .filter(|&o| o != obj && o != support && !st.is_held(o))
            .filter(|&o| {
                !nested || es.objs[o as usize].interior.is_none() || !st.inside(es, support, o)
            })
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
    /// order: the minimum of (squared distance, grid index) over the free candidates, which is
    /// what choosing over every free candidate would pick. Rows lie along x in ascending
    /// order, so within a row the distance only grows away from `p.x`: each row is walked
    /// outwards from there and left as soon as the distance exceeds the best so far, and a row
    /// whose y-distance alone exceeds it is skipped (floating-point sums of non-negative terms
    /// are monotone, so no skipped candidate could have won). Only the candidates that would
    /// win are tested for collisions.
    fn nearest_free(&self, p: Vec3) -> Option<Pose> {
        if !(p.x.is_finite() && p.y.is_finite()) {
            return self.nearest_free_scan(p);
        }
        let nx = self.xs.len();
        let split = self.xs.partition_point(|&x| x < p.x);
        let mut best: Option<(f32, usize, Pose)> = None;
        for (j, &y) in self.ys.iter().enumerate() {
            let dy = y - p.y;
            if best.is_some_and(|(b, _, _)| dy * dy > b) {
                continue;
            }
            let mut visit = |i: usize| -> bool {
                let pose = Pose::at(self.xs[i], y, self.z);
                let d = (pose.pos.xy() - p.xy()).norm_squared();
                let idx = j * nx + i;
                if let Some((b, bi, _)) = best {
                    if d > b {
                        return false; // farther along this direction of the row
                    }
                    if d == b && idx > bi {
                        return true;
                    }
                }
                if self.free(&pose) {
                    best = Some((d, idx, pose));
                }
                true
            };
            for i in split..nx {
                if !visit(i) {
                    break;
                }
            }
            for i in (0..split).rev() {
                if !visit(i) {
                    break;
                }
            }
        }
        best.map(|(_, _, pose)| pose)
    }

    /// [`Grid::nearest_free`] by scanning every candidate in grid order (non-finite `p`).
    fn nearest_free_scan(&self, p: Vec3) -> Option<Pose> {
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
    nested: bool,
) -> Vec<Pose> {
    let g = Grid::new(st, es, region, floor_z, support, obj, nested);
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
    choose(
        Grid::new(st, es, &a, a.max.z, support, obj, false),
        prefer,
        rng,
    )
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
        Grid::new(st, es, &int, int.min.z, container, obj, false),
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
    spots(st, es, dest, obj, inside, false)
}

/// [`free_spots`] for grounding: a container that `dest` itself stands in (eggs in a bowl in
/// the fridge) is not in the way.
pub fn ground_spots(
    st: &SimState,
    es: &EpisodeStatic,
    dest: ObjId,
    obj: ObjId,
    inside: bool,
) -> Vec<Pose> {
    spots(st, es, dest, obj, inside, true)
}

fn spots(
    st: &SimState,
    es: &EpisodeStatic,
    dest: ObjId,
    obj: ObjId,
    inside: bool,
    nested: bool,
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
        candidates(st, es, &int, int.min.z, dest, obj, nested)
    } else {
        let a = st.aabb(es, dest);
        candidates(st, es, &a, a.max.z, dest, obj, nested)
    }
}

/// What the packing fallback gives a movable that `:init` loads ([`packed`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Packed {
    /// Full size (x, y, z) in metres.
    pub size: (f32, f32, f32),
    /// It has a cavity (it did, or `:init` puts something inside it); open at the top unless
    /// it is openable.
    pub cavity: bool,
}

/// Whether items of footprints `items` (x, y), placed in order each at the first free spot of
/// the placement grid (the corner-first order grounding fills a grown object in), all fit on a
/// `w` × `h` region.
pub fn fits_corner_first(items: &[(f32, f32)], w: f32, h: f32) -> bool {
    let axis = |len: f32, half: f32| -> Vec<f32> {
        let (a, b) = (half + MARGIN, len - half - MARGIN);
        if b < a {
            vec![len / 2.0]
        } else {
            let n = ((b - a) / STEP).floor() as usize;
            (0..=n).map(|i| a + i as f32 * STEP).collect()
        }
    };
    let mut placed: Vec<(f32, f32, f32, f32)> = vec![];
    for &(sx, sy) in items {
        let (hx, hy) = (sx / 2.0 - 0.002, sy / 2.0 - 0.002);
        let (xs, ys) = (axis(w, sx / 2.0), axis(h, sy / 2.0));
        let spot = ys.iter().find_map(|&y| {
            xs.iter()
                .copied()
                .find(|&x| {
                    !placed.iter().any(|&(px, py, phx, phy)| {
                        (x - px).abs() < hx + phx && (y - py).abs() < hy + phy
                    })
                })
                .map(|x| (x, y))
        });
        let Some((x, y)) = spot else { return false };
        placed.push((x, y, hx, hy));
    }
    true
}

/// Per problem object index: whether grounding places it as a movable (not bound to a room
/// with `inroom`, not the agent or a floor, not a substance).
pub fn problem_movables(c: &dynaplan_bddl::Compiled, kb: &crate::kb::KnowledgeBase) -> Vec<bool> {
    let objs = c.objects();
    let fixed: std::collections::BTreeSet<usize> = c
        .init_literals()
        .iter()
        .filter(|l| l.predicate == "inroom" && l.positive)
        .filter_map(|l| match l.arg(0) {
            dynaplan_bddl::Arg::Obj(o) => Some(o),
            _ => None,
        })
        .collect();
    (0..objs.len())
        .map(|i| {
            !fixed.contains(&i)
                && objs[i].category != "agent.n.01"
                && objs[i].category != "floor.n.01"
                && kb.get(&objs[i].category).is_ok_and(|a| !a.substance)
        })
        .collect()
}

/// The outer footprint `(x, y)` (walls of `wall` included) that holds `feet` side by side
/// ([`fits_corner_first`]): grown evenly from `(x, y)` in 8 % steps, centimetre-rounded.
/// `None` when the items fit already.
pub fn grown_to_fit(feet: &[(f32, f32)], x: f32, y: f32, wall: f32) -> Option<(f32, f32)> {
    let (rx, ry) = ((x - wall).max(0.01), (y - wall).max(0.01));
    if fits_corner_first(feet, rx, ry) {
        return None;
    }
    let round = |v: f32| (v * 100.0).ceil() / 100.0;
    let mut s = 1.0f32;
    for _ in 0..80 {
        s *= 1.08;
        if fits_corner_first(feet, round(rx * s), round(ry * s)) {
            break;
        }
    }
    Some((round(rx * s) + wall, round(ry * s) + wall))
}

/// The height of a container of height `z` whose cavity holds items up to `tall` high: a
/// closed (openable) cavity is made tall enough for them, an open top half as high plus 3 cm.
pub fn cavity_height(z: f32, tall: f32, wall: f32, openable: bool) -> f32 {
    if openable {
        z.max(tall + wall + 0.01)
    } else {
        z.max(tall / 2.0 + 0.03)
    }
}

/// The grounding fallback for movables too small for what `:init` puts on or in them (a dozen
/// items in one bowl, a cart or a basket sized by `kb/objects.ron`): per problem object index,
/// a geometry that holds them. The cavity of a movable `:init` puts something `inside`
/// (or `attached` in, when it has one) must hold the items side by side on its floor, and a top
/// that carries two or more items must hold them side by side: grown evenly in x and y from the
/// authored size, in 8 % steps, until the items, placed in `:init` order each at the first
/// free spot of the placement grid, all fit ([`fits_corner_first`]); a closed cavity is made
/// tall enough for its tallest item.
/// A movable `:init` puts something inside without a cavity gets an open-top one. Items are
/// sized first, so nested loads (eggs in a bowl in a box) add up. Only objects whose geometry
/// changes are listed; same problem, same result.
pub fn packed(
    c: &dynaplan_bddl::Compiled,
    geoms: &crate::spec::ObjectGeomTable,
    kb: &crate::kb::KnowledgeBase,
) -> std::collections::BTreeMap<usize, Packed> {
    use dynaplan_bddl::Arg;
    use std::collections::BTreeMap;
    let objs = c.objects();
    let movables = problem_movables(c, kb);
    let movable = |i: usize| movables[i];
    let authored_cavity = |i: usize| {
        geoms.get(&objs[i].category).open_top || kb.get(&objs[i].category).is_ok_and(|a| a.openable)
    };
    // (support, item, inside)
    let mut loads: Vec<(usize, usize, bool)> = vec![];
    for l in c.init_literals() {
        if !l.positive || l.args.len() != 2 {
            continue;
        }
        let (Arg::Obj(a), Arg::Obj(b)) = (l.arg(0), l.arg(1)) else {
            continue;
        };
        if !movable(a) || !movable(b) || a == b {
            continue;
        }
        let inside = match l.predicate.as_str() {
            "inside" => true,
            "attached" => authored_cavity(b) || kb.get(&objs[b].category).is_ok_and(|a| a.fillable),
            "ontop" | "draped" | "overlaid" => false,
            _ => continue,
        };
        loads.push((b, a, inside));
    }
    fn size_of(
        i: usize,
        depth: usize,
        base: &dyn Fn(usize) -> (f32, f32, f32),
        authored_cavity: &dyn Fn(usize) -> bool,
        openable: &dyn Fn(usize) -> bool,
        loads: &[(usize, usize, bool)],
        memo: &mut BTreeMap<usize, Packed>,
    ) -> Packed {
        if let Some(p) = memo.get(&i) {
            return *p;
        }
        let (mut x, mut y, mut z) = base(i);
        let mut cavity = authored_cavity(i);
        if depth < 8 {
            for inside in [true, false] {
                let items: Vec<Packed> = loads
                    .iter()
                    .filter(|l| l.0 == i && l.2 == inside)
                    .map(|l| size_of(l.1, depth + 1, base, authored_cavity, openable, loads, memo))
                    .collect();
                if items.is_empty() || (!inside && items.len() < 2) {
                    continue;
                }
                let wall = if inside { 2.0 * 0.01 } else { 0.0 };
                let feet: Vec<(f32, f32)> = items.iter().map(|p| (p.size.0, p.size.1)).collect();
                // One item always has the middle of the cavity; only its height matters.
                let single = inside && items.len() == 1;
                if !single && let Some((gx, gy)) = grown_to_fit(&feet, x, y, wall) {
                    (x, y) = (gx, gy);
                }
                if inside {
                    cavity = true;
                    let tall = items.iter().map(|p| p.size.2).fold(0.0f32, f32::max);
                    z = cavity_height(z, tall, wall, openable(i));
                }
            }
        }
        let p = Packed {
            size: (x, y, z),
            cavity,
        };
        memo.insert(i, p);
        p
    }
    let base = |i: usize| geoms.get(&objs[i].category).size;
    let openable = |i: usize| kb.get(&objs[i].category).is_ok_and(|a| a.openable);
    let mut memo = BTreeMap::new();
    let supports: std::collections::BTreeSet<usize> = loads.iter().map(|l| l.0).collect();
    for &i in &supports {
        size_of(i, 0, &base, &authored_cavity, &openable, &loads, &mut memo);
    }
    memo.into_iter()
        .filter(|(i, p)| p.size != base(*i) || p.cavity != authored_cavity(*i))
        .collect()
}

/// Problem objects `:init` puts something `inside`, or `attached` to when they are fillable (a
/// hanger in a wardrobe): fixtures among them get a cavity in the packing fallback (a
/// bookcase or a grocery shelf holds things in it).
pub fn holds_inside(
    c: &dynaplan_bddl::Compiled,
    kb: &crate::kb::KnowledgeBase,
) -> std::collections::BTreeSet<usize> {
    use dynaplan_bddl::Arg;
    c.init_literals()
        .iter()
        .filter(|l| l.positive && l.args.len() == 2)
        .filter_map(|l| match l.arg(1) {
            Arg::Obj(b) => Some((l, b)),
            _ => None,
        })
        .filter(|(l, b)| {
            l.predicate == "inside"
                || (l.predicate == "attached"
                    && kb.get(&c.objects()[*b].category).is_ok_and(|a| a.fillable))
        })
        .map(|(_, b)| b)
        .collect()
}
