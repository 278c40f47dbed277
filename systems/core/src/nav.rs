//! Occupancy grid over a scene's free space and base navigation on it.

use crate::geom::{Aabb, Vec3};
use crate::robot::RobotModel;
use crate::robot::RobotState;
use std::cmp::Reverse;
use std::collections::{BinaryHeap, VecDeque};

/// Grid cell size in metres.
pub const CELL: f32 = 0.1;

/// Free-space grid of one episode's scene: a cell is free when it lies inside a room and the
/// robot footprint centred there hits no collider (fixture or wall).
#[derive(Clone, Debug, PartialEq)]
pub struct NavGrid {
    pub origin: (f32, f32),
    pub w: usize,
    pub h: usize,
    pub free: Vec<bool>,
    /// Connected-component label per free cell (u32::MAX for blocked cells).
    pub comp: Vec<u32>,
    /// The largest component (ties: the lowest label), where the robot lives; u32::MAX when
    /// nothing is free. Pockets cut off from it (behind furniture) are never used for starts
    /// or placements.
    pub main: u32,
}

/// A planned base motion.
#[derive(Clone, Debug, PartialEq)]
pub struct NavPlan {
    pub goal: RobotState,
    /// Number of grid cells on the path (0 when already there).
    pub path_cells: usize,
    /// True when the best pose near the target was unreachable and a fallback pose was used.
    pub fallback: bool,
}

impl NavGrid {
    /// Build from room rectangles `(x0, y0, x1, y1)` and obstacle boxes (their x/y footprint is
    /// inflated by the robot's base radius). Obstacles lower than 5 cm (floors) are ignored.
    pub fn build(rooms: &[(f32, f32, f32, f32)], obstacles: &[Aabb], base_radius: f32) -> Self {
        let minx = rooms.iter().map(|r| r.0).fold(f32::INFINITY, f32::min);
        let miny = rooms.iter().map(|r| r.1).fold(f32::INFINITY, f32::min);
        let maxx = rooms.iter().map(|r| r.2).fold(f32::NEG_INFINITY, f32::max);
        let maxy = rooms.iter().map(|r| r.3).fold(f32::NEG_INFINITY, f32::max);
        let w = ((maxx - minx) / CELL).ceil() as usize;
        let h = ((maxy - miny) / CELL).ceil() as usize;
        let mut free = vec![false; w * h];
        for j in 0..h {
            for i in 0..w {
                let x = minx + (i as f32 + 0.5) * CELL;
                let y = miny + (j as f32 + 0.5) * CELL;
                // Walls are obstacles (see `world`), so the centre test suffices: the
                // inflated walls keep the footprint inside, door gaps let it through.
                let in_union = rooms
                    .iter()
                    .any(|r| x >= r.0 && x <= r.2 && y >= r.1 && y <= r.3);
                if !in_union {
                    continue;
                }
                let blocked = obstacles.iter().any(|o| {
                    o.max.z - o.min.z > 0.05 && {
                        let dx = (o.min.x - x).max(x - o.max.x).max(0.0);
                        let dy = (o.min.y - y).max(y - o.max.y).max(0.0);
                        dx * dx + dy * dy < base_radius * base_radius
                    }
                });
                free[j * w + i] = !blocked;
            }
        }
        let mut g = Self {
            origin: (minx, miny),
            w,
            h,
            free,
            comp: vec![],
            main: u32::MAX,
        };
        g.label();
        g
    }

    fn label(&mut self) {
        let n = self.w * self.h;
        self.comp = vec![u32::MAX; n];
        let mut next = 0;
        let mut q = VecDeque::new();
        for start in 0..n {
            if !self.free[start] || self.comp[start] != u32::MAX {
                continue;
            }
            self.comp[start] = next;
            q.push_back(start);
            while let Some(c) = q.pop_front() {
                let nbs: Vec<usize> = self.neighbours(c).collect();
                for nb in nbs {
                    if self.free[nb] && self.comp[nb] == u32::MAX {
                        self.comp[nb] = next;
                        q.push_back(nb);
                    }
                }
            }
            next += 1;
        }
        let mut sizes = vec![0usize; next as usize];
        for &c in self.comp.iter().filter(|&&c| c != u32::MAX) {
            sizes[c as usize] += 1;
        }
        // max_by_key keeps the last maximum: scan labels in reverse for the lowest.
        self.main = (0..next)
            .rev()
            .max_by_key(|&c| sizes[c as usize])
            .unwrap_or(u32::MAX);
    }

    /// Whether cell `c` belongs to the main component.
    pub fn in_main(&self, c: usize) -> bool {
        self.comp[c] == self.main && self.main != u32::MAX
    }

    fn neighbours(&self, c: usize) -> impl Iterator<Item = usize> + '_ {
        let (i, j) = ((c % self.w) as isize, (c / self.w) as isize);
        [(1, 0), (-1, 0), (0, 1), (0, -1)]
            .into_iter()
            .filter_map(move |(di, dj)| {
                let (ni, nj) = (i + di, j + dj);
                (ni >= 0 && nj >= 0 && (ni as usize) < self.w && (nj as usize) < self.h)
                    .then(|| nj as usize * self.w + ni as usize)
            })
    }

    pub fn cell_of(&self, x: f32, y: f32) -> Option<usize> {
        let i = ((x - self.origin.0) / CELL).floor();
        let j = ((y - self.origin.1) / CELL).floor();
        (i >= 0.0 && j >= 0.0 && (i as usize) < self.w && (j as usize) < self.h)
            .then(|| j as usize * self.w + i as usize)
    }

    pub fn center(&self, c: usize) -> (f32, f32) {
        (
            self.origin.0 + ((c % self.w) as f32 + 0.5) * CELL,
            self.origin.1 + ((c / self.w) as f32 + 0.5) * CELL,
        )
    }

    pub fn is_free(&self, c: usize) -> bool {
        self.free[c]
    }

    /// Free cells inside a rectangle, in index order.
    pub fn free_cells_in(&self, x0: f32, y0: f32, x1: f32, y1: f32) -> Vec<usize> {
        let mut out = vec![];
        for c in 0..self.w * self.h {
            if self.free[c] {
                let (x, y) = self.center(c);
                if x >= x0 && x <= x1 && y >= y0 && y <= y1 {
                    out.push(c);
                }
            }
        }
        out
    }

    /// Shortest 4-connected path length in cells between two cells (BFS), None if disconnected.
    pub fn path_len(&self, from: usize, to: usize) -> Option<usize> {
        if self.comp[from] != self.comp[to] || self.comp[from] == u32::MAX {
            return None;
        }
        let mut dist = vec![u32::MAX; self.w * self.h];
        let mut q = VecDeque::new();
        dist[from] = 0;
        q.push_back(from);
        while let Some(c) = q.pop_front() {
            if c == to {
                return Some(dist[c] as usize);
            }
            let d = dist[c];
            for nb in self.neighbours(c) {
                if self.free[nb] && dist[nb] == u32::MAX {
                    dist[nb] = d + 1;
                    q.push_back(nb);
                }
            }
        }
        None
    }

    /// Plan a base pose from which `target` is in reach, reachable from `from` over free space.
    /// Candidates are free cells near the target ordered by distance to it; the first connected
    /// one wins (a fallback when closer candidates exist but are cut off). `plan_path` also runs
    /// the path search (for logs); connectivity alone decides success.
    pub fn plan_to(
        &self,
        model: &RobotModel,
        from: &RobotState,
        target: &Aabb,
        plan_path: bool,
    ) -> Option<NavPlan> {
        let start = self.cell_of(from.x, from.y)?;
        let start_comp = self.comp[start];
        let r = model.max_horizontal_reach();
        let (x0, y0) = (target.min.x - r, target.min.y - r);
        let (x1, y1) = (target.max.x + r, target.max.y + r);
        let tc: Vec3 = target.center();
        // Every free cell near the target, ordered as the planner prefers them: standing a
        // comfortable distance away (not hugging), then closeness, then cell index. The
        // distance does not depend on the heading, so the heading and the reach test are
        // computed lazily, in that order, only until the answer is known: the first cell in
        // reach overall (for `fallback`) and the first in reach that is connected to the start.
        // The preference key |d - 0.35| is non-negative, so its bit pattern orders like the
        // number (`total_cmp`); packed above the cell index it makes one integer per cell, and
        // a min-heap hands the cells out in order without sorting all of them.
        let (i0, j0) = self.clamp_cell(x0, y0);
        let (i1, j1) = self.clamp_cell(x1, y1);
        let mut cands: Vec<Reverse<u64>> = Vec::with_capacity((i1 + 1 - i0) * (j1 + 1 - j0));
        for j in j0..=j1 {
            for i in i0..=i1 {
                let c = j * self.w + i;
                if !self.free[c] {
                    continue;
                }
                let (x, y) = self.center(c);
                let dx = (target.min.x - x).max(x - target.max.x).max(0.0);
                let dy = (target.min.y - y).max(y - target.max.y).max(0.0);
                let key = ((dx * dx + dy * dy).sqrt() - 0.35).abs();
                cands.push(Reverse(((key.to_bits() as u64) << 32) | c as u64));
            }
        }
        let mut order = BinaryHeap::from(cands);
        let mut first_any = None;
        let mut hit: Option<(usize, RobotState)> = None;
        while let Some(Reverse(packed)) = order.pop() {
            let c = (packed & u32::MAX as u64) as usize;
            let connected = self.comp[c] == start_comp;
            if first_any.is_some() && !connected {
                continue;
            }
            let (x, y) = self.center(c);
            let pose = RobotState {
                x,
                y,
                yaw: (tc.y - y).atan2(tc.x - x),
                held: from.held,
            };
            if !model.reaches(&pose, target) {
                continue;
            }
            first_any.get_or_insert(c);
            if connected {
                hit = Some((c, pose));
                break;
            }
        }
        let hit = hit?;
        let path_cells = if plan_path {
            self.path_len(start, hit.0).unwrap_or(0)
        } else {
            0
        };
        Some(NavPlan {
            goal: hit.1,
            path_cells,
            fallback: first_any != Some(hit.0),
        })
    }

    /// The nearest pose (by path length over free cells, then cell index) from which `target`
    /// is out of the arm's reach by more than `margin` metres even facing it, at least
    /// `min_dist` metres from `from` and at most `max_cells` cells of path away: where a base
    /// that slipped back or stopped short of `target` stands. It is connected to `from`, so a
    /// navigation back to `target` works. None if no such cell is near.
    pub fn retreat(
        &self,
        model: &RobotModel,
        from: &RobotState,
        target: &Aabb,
        margin: f32,
        min_dist: f32,
        max_cells: usize,
    ) -> Option<RobotState> {
        let start = self.cell_of(from.x, from.y)?;
        let tc = target.center();
        let mut dist = vec![u32::MAX; self.w * self.h];
        let mut q = VecDeque::new();
        dist[start] = 0;
        q.push_back(start);
        while let Some(c) = q.pop_front() {
            let (x, y) = self.center(c);
            let pose = RobotState {
                x,
                y,
                yaw: (tc.y - y).atan2(tc.x - x),
                held: from.held,
            };
            let far = ((x - from.x).powi(2) + (y - from.y).powi(2)).sqrt() >= min_dist;
            if far && model.reach_margin(&pose, target) < -margin {
                return Some(pose);
            }
            let d = dist[c];
            if d as usize >= max_cells {
                continue;
            }
            for nb in self.neighbours(c) {
                if self.free[nb] && dist[nb] == u32::MAX {
                    dist[nb] = d + 1;
                    q.push_back(nb);
                }
            }
        }
        None
    }

    /// Whether some free cell of the main component has `target` within reach (facing it).
    pub fn reachable_from_somewhere(&self, model: &RobotModel, target: &Aabb) -> bool {
        let r = model.max_horizontal_reach();
        let (i0, j0) = self.clamp_cell(target.min.x - r, target.min.y - r);
        let (i1, j1) = self.clamp_cell(target.max.x + r, target.max.y + r);
        let tc = target.center();
        for j in j0..=j1 {
            for i in i0..=i1 {
                let c = j * self.w + i;
                if !self.in_main(c) {
                    continue;
                }
                let (x, y) = self.center(c);
                let pose = RobotState {
                    x,
                    y,
                    yaw: (tc.y - y).atan2(tc.x - x),
                    held: None,
                };
                if model.reaches(&pose, target) {
                    return true;
                }
            }
        }
        false
    }

    fn clamp_cell(&self, x: f32, y: f32) -> (usize, usize) {
        let i = ((x - self.origin.0) / CELL)
            .floor()
            .clamp(0.0, (self.w - 1) as f32) as usize;
        let j = ((y - self.origin.1) / CELL)
            .floor()
            .clamp(0.0, (self.h - 1) as f32) as usize;
        (i, j)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wall_splits_components_and_blocks_navigation() {
        let rooms = [(0.0, 0.0, 4.0, 3.0)];
        let wall = Aabb {
            min: Vec3::new(2.0, 0.0, 0.0),
            max: Vec3::new(2.1, 3.0, 2.5),
        };
        let g = NavGrid::build(&rooms, &[wall], 0.25);
        let a = g.cell_of(0.5, 1.5).unwrap();
        let b = g.cell_of(3.5, 1.5).unwrap();
        assert!(g.is_free(a) && g.is_free(b));
        assert_ne!(g.comp[a], g.comp[b]);
        assert!(g.path_len(a, b).is_none());
        let open = NavGrid::build(&rooms, &[], 0.25);
        assert_eq!(open.comp[a], open.comp[b]);
        assert_eq!(open.path_len(a, b), Some(30));
    }

    /// `plan_to` as first written: every candidate's heading and reach computed, then a
    /// stable sort of all of them.
    fn plan_to_by_sort(
        g: &NavGrid,
        model: &RobotModel,
        from: &RobotState,
        target: &Aabb,
    ) -> Option<NavPlan> {
        let start = g.cell_of(from.x, from.y)?;
        let start_comp = g.comp[start];
        let r = model.max_horizontal_reach();
        let tc = target.center();
        let mut cands: Vec<(f32, usize, RobotState)> = vec![];
        let (i0, j0) = g.clamp_cell(target.min.x - r, target.min.y - r);
        let (i1, j1) = g.clamp_cell(target.max.x + r, target.max.y + r);
        for j in j0..=j1 {
            for i in i0..=i1 {
                let c = j * g.w + i;
                if !g.free[c] {
                    continue;
                }
                let (x, y) = g.center(c);
                let pose = RobotState {
                    x,
                    y,
                    yaw: (tc.y - y).atan2(tc.x - x),
                    held: from.held,
                };
                if !model.reaches(&pose, target) {
                    continue;
                }
                let dx = (target.min.x - x).max(x - target.max.x).max(0.0);
                let dy = (target.min.y - y).max(y - target.max.y).max(0.0);
                cands.push(((dx * dx + dy * dy).sqrt(), c, pose));
            }
        }
        cands.sort_by(|a, b| {
            ((a.0 - 0.35).abs())
                .total_cmp(&(b.0 - 0.35).abs())
                .then(a.1.cmp(&b.1))
        });
        let first_any = cands.first().map(|c| c.1);
        let hit = cands.iter().find(|c| g.comp[c.1] == start_comp)?;
        Some(NavPlan {
            goal: hit.2,
            path_cells: 0,
            fallback: first_any != Some(hit.1),
        })
    }

    #[test]
    fn lazy_candidate_order_matches_sorting_every_candidate() {
        // Two rooms split by a wall with a door, a table and a shelf: cut-off pockets make
        // fallbacks, low and high targets make unreachable cells.
        let rooms = [(0.0, 0.0, 4.0, 3.0), (4.0, 0.0, 7.0, 3.0)];
        let b = |x0: f32, y0: f32, z0: f32, x1: f32, y1: f32, z1: f32| Aabb {
            min: Vec3::new(x0, y0, z0),
            max: Vec3::new(x1, y1, z1),
        };
        let obstacles = [
            b(3.95, 0.0, 0.0, 4.05, 1.2, 2.5),
            b(3.95, 2.0, 0.0, 4.05, 3.0, 2.5),
            b(1.0, 1.0, 0.0, 1.8, 1.6, 0.75),
            b(5.5, 0.0, 0.0, 5.7, 1.4, 1.8),
            b(0.0, 2.2, 0.0, 0.6, 2.4, 1.0),
            b(0.6, 2.2, 0.0, 0.7, 3.0, 1.0),
        ];
        let g = NavGrid::build(&rooms, &obstacles, 0.3);
        let model = crate::robot::tests::model();
        let mut checked = 0;
        let mut fallbacks = 0;
        for (sx, sy) in [(0.5, 0.5), (6.5, 2.5), (0.3, 2.7), (3.0, 2.5)] {
            let from = RobotState {
                x: sx,
                y: sy,
                yaw: 0.3,
                held: Some(2),
            };
            for k in 0..140 {
                let (x, y) = (0.05 + (k % 14) as f32 * 0.5, 0.1 + (k / 14) as f32 * 0.3);
                let z = [0.0, 0.4, 0.8, 1.6][k % 4];
                let t = b(x, y, z, x + 0.2, y + 0.15, z + 0.1);
                let lazy = g.plan_to(&model, &from, &t, false);
                assert_eq!(
                    lazy,
                    plan_to_by_sort(&g, &model, &from, &t),
                    "{t:?} from {from:?}"
                );
                checked += lazy.is_some() as usize;
                fallbacks += lazy.is_some_and(|p| p.fallback) as usize;
            }
        }
        assert!(checked > 100, "{checked} plans");
        assert!(fallbacks > 0, "no fallback exercised");
    }
}
