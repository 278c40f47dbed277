//! Geometry: poses, boxes, and the kinematic predicates derived from them.
//!
//! OnTop, Inside, NextTo, Under and Touching are never stored: they are computed here from the
//! poses and extents of the physics world (or of a symbolic snapshot of it).

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

pub type Vec3 = Vector3<f32>;

/// A rigid pose: position of the box centre and orientation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub pos: Vec3,
    pub rot: UnitQuaternion<f32>,
}

impl Default for Pose {
    fn default() -> Self {
        Self {
            pos: Vec3::zeros(),
            rot: UnitQuaternion::identity(),
        }
    }
}

impl Pose {
    pub fn at(x: f32, y: f32, z: f32) -> Self {
        Self {
            pos: Vec3::new(x, y, z),
            rot: UnitQuaternion::identity(),
        }
    }

    pub fn with_yaw(x: f32, y: f32, z: f32, yaw: f32) -> Self {
        Self {
            pos: Vec3::new(x, y, z),
            rot: UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
        }
    }

    /// Angle in radians between the body's up axis and the world's up axis.
    pub fn tilt(&self) -> f32 {
        let up = self.rot * Vec3::z();
        up.z.clamp(-1.0, 1.0).acos()
    }
}

/// Axis-aligned box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    pub min: Vec3,
    pub max: Vec3,
}

impl Aabb {
    pub fn from_pose(pose: &Pose, half: &Vec3) -> Self {
        // Unrotated (most movables): the matrix below is exactly the identity, so the extent
        // is exactly `half` (|1|·h + |0|·h' + |0|·h'' = h for finite h).
        let q = &pose.rot.coords;
        if q.w == 1.0 && q.x == 0.0 && q.y == 0.0 && q.z == 0.0 {
            return Self {
                min: pose.pos - half,
                max: pose.pos + half,
            };
        }
        let m = pose.rot.to_rotation_matrix();
        let m = m.matrix();
        let ext = Vec3::new(
            m[(0, 0)].abs() * half.x + m[(0, 1)].abs() * half.y + m[(0, 2)].abs() * half.z,
            m[(1, 0)].abs() * half.x + m[(1, 1)].abs() * half.y + m[(1, 2)].abs() * half.z,
            m[(2, 0)].abs() * half.x + m[(2, 1)].abs() * half.y + m[(2, 2)].abs() * half.z,
        );
        Self {
            min: pose.pos - ext,
            max: pose.pos + ext,
        }
    }

    pub fn center(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }

    pub fn contains_point(&self, p: &Vec3) -> bool {
        (0..3).all(|i| p[i] >= self.min[i] && p[i] <= self.max[i])
    }

    pub fn contains_xy(&self, p: &Vec3) -> bool {
        p.x >= self.min.x && p.x <= self.max.x && p.y >= self.min.y && p.y <= self.max.y
    }

    /// Closest point of the box to `p`.
    pub fn closest(&self, p: &Vec3) -> Vec3 {
        Vec3::new(
            p.x.clamp(self.min.x, self.max.x),
            p.y.clamp(self.min.y, self.max.y),
            p.z.clamp(self.min.z, self.max.z),
        )
    }

    /// Euclidean gap between two boxes (0 when they overlap).
    pub fn gap(&self, o: &Aabb) -> f32 {
        let mut d2 = 0.0;
        for i in 0..3 {
            let d = (o.min[i] - self.max[i])
                .max(self.min[i] - o.max[i])
                .max(0.0);
            d2 += d * d;
        }
        d2.sqrt()
    }

    /// Horizontal gap (x/y only).
    pub fn gap_xy(&self, o: &Aabb) -> f32 {
        let dx = (o.min.x - self.max.x).max(self.min.x - o.max.x).max(0.0);
        let dy = (o.min.y - self.max.y).max(self.min.y - o.max.y).max(0.0);
        (dx * dx + dy * dy).sqrt()
    }

    pub fn overlaps_xy(&self, o: &Aabb) -> bool {
        self.min.x < o.max.x && o.min.x < self.max.x && self.min.y < o.max.y && o.min.y < self.max.y
    }

    pub fn overlaps_z(&self, o: &Aabb) -> bool {
        self.min.z < o.max.z && o.min.z < self.max.z
    }

    pub fn overlaps(&self, o: &Aabb) -> bool {
        self.overlaps_xy(o) && self.overlaps_z(o)
    }

    pub fn shrink(&self, by: f32) -> Aabb {
        let d = Vec3::repeat(by);
        Aabb {
            min: self.min + d,
            max: self.max - d,
        }
    }
}

/// Tolerances of the derived predicates (metres).
pub mod tol {
    /// Bottom of the object within this distance above the support's top.
    pub const ONTOP_ABOVE: f32 = 0.03;
    /// ... or this far below it (penetration from settling).
    pub const ONTOP_BELOW: f32 = 0.02;
    /// NextTo: horizontal gap at most this.
    pub const NEXTTO_GAP: f32 = 0.12;
    /// Touching: gap at most this.
    pub const TOUCH_GAP: f32 = 0.005;
}

/// What a body offers to others resting on or in it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyGeom {
    pub aabb: Aabb,
    /// Interior cavity (containers), if any.
    pub interior: Option<Aabb>,
    /// The cavity is open at the top (pans, bowls, bins): resting in it counts as on it.
    pub open_top: bool,
}

/// The five boxes of an open-top vessel of half extents `h` and wall thickness `wall` (capped
/// at the smallest half extent): floor and four walls, as (centre, half extents) in the
/// vessel's own frame. The physics colliders and the camera's visibility test both use them.
pub fn vessel_shell(h: Vec3, wall: f32) -> [(Vec3, Vec3); 5] {
    let t = wall.min(h.x).min(h.y).min(h.z);
    [
        (
            Vec3::new(0.0, 0.0, -h.z + t / 2.0),
            Vec3::new(h.x, h.y, t / 2.0),
        ),
        (
            Vec3::new(-h.x + t / 2.0, 0.0, 0.0),
            Vec3::new(t / 2.0, h.y, h.z),
        ),
        (
            Vec3::new(h.x - t / 2.0, 0.0, 0.0),
            Vec3::new(t / 2.0, h.y, h.z),
        ),
        (
            Vec3::new(0.0, -h.y + t / 2.0, 0.0),
            Vec3::new(h.x, t / 2.0, h.z),
        ),
        (
            Vec3::new(0.0, h.y - t / 2.0, 0.0),
            Vec3::new(h.x, t / 2.0, h.z),
        ),
    ]
}

/// `a` rests on top of `b`: its bottom is at `b`'s top surface and its centre is over `b`.
pub fn on_top(a: &BodyGeom, b: &BodyGeom) -> bool {
    let c = a.aabb.center();
    if let Some(int) = b.interior
        && int.contains_point(&c)
    {
        // In an open vessel, resting on its floor is being on it (food in a pan).
        return b.open_top && (a.aabb.min.z - int.min.z).abs() <= tol::ONTOP_ABOVE;
    }
    let dz = a.aabb.min.z - b.aabb.max.z;
    (-tol::ONTOP_BELOW..=tol::ONTOP_ABOVE).contains(&dz) && b.aabb.contains_xy(&c)
}

/// `a` is inside `b`'s cavity.
pub fn inside(a: &BodyGeom, b: &BodyGeom) -> bool {
    match b.interior {
        Some(int) => int.contains_point(&a.aabb.center()),
        None => false,
    }
}

/// `a` is beside `b`: close horizontally, overlapping in height, neither supporting the other.
pub fn next_to(a: &BodyGeom, b: &BodyGeom) -> bool {
    a.aabb.gap_xy(&b.aabb) <= tol::NEXTTO_GAP
        && a.aabb.overlaps_z(&b.aabb)
        && !on_top(a, b)
        && !on_top(b, a)
        && !inside(a, b)
        && !inside(b, a)
}

/// `a` is below `b`: overlapping footprints, `a`'s top not above `b`'s bottom.
pub fn under(a: &BodyGeom, b: &BodyGeom) -> bool {
    a.aabb.overlaps_xy(&b.aabb) && a.aabb.max.z <= b.aabb.min.z + tol::ONTOP_BELOW
}

/// `a` and `b` are in contact.
pub fn touching(a: &BodyGeom, b: &BodyGeom) -> bool {
    a.aabb.gap(&b.aabb) <= tol::TOUCH_GAP
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unrotated_boxes_take_the_shortcut_with_the_same_bits() {
        for (i, h) in [[0.1, 0.2, 0.3], [1e-7, 3.3, 0.05], [0.012_345, 7.5, 1e4]]
            .iter()
            .enumerate()
        {
            let half = Vec3::new(h[0], h[1], h[2]);
            let pose = Pose::at(0.3 * i as f32 - 1.7, 2.9, 0.123_456_7);
            let m = pose.rot.to_rotation_matrix();
            let m = m.matrix();
            let ext = Vec3::new(
                m[(0, 0)].abs() * half.x + m[(0, 1)].abs() * half.y + m[(0, 2)].abs() * half.z,
                m[(1, 0)].abs() * half.x + m[(1, 1)].abs() * half.y + m[(1, 2)].abs() * half.z,
                m[(2, 0)].abs() * half.x + m[(2, 1)].abs() * half.y + m[(2, 2)].abs() * half.z,
            );
            let a = Aabb::from_pose(&pose, &half);
            let bits = |v: Vec3| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()];
            assert_eq!(bits(a.min), bits(pose.pos - ext));
            assert_eq!(bits(a.max), bits(pose.pos + ext));
        }
    }

    fn body(x: f32, y: f32, z: f32, h: [f32; 3]) -> BodyGeom {
        BodyGeom {
            aabb: Aabb::from_pose(&Pose::at(x, y, z), &Vec3::new(h[0], h[1], h[2])),
            interior: None,
            open_top: false,
        }
    }

    #[test]
    fn on_top_needs_contact_height_and_footprint() {
        let table = body(0.0, 0.0, 0.4, [0.5, 0.5, 0.4]);
        let cup = body(0.1, 0.0, 0.85, [0.05, 0.05, 0.05]);
        assert!(on_top(&cup, &table));
        assert!(touching(&cup, &table));
        assert!(!on_top(&table, &cup));
        let floating = body(0.1, 0.0, 1.0, [0.05, 0.05, 0.05]);
        assert!(!on_top(&floating, &table));
        let beside = body(0.6, 0.0, 0.4, [0.05, 0.05, 0.05]);
        assert!(!on_top(&beside, &table));
        assert!(next_to(&beside, &table));
        let below = body(0.0, 0.0, 0.02, [0.05, 0.05, 0.02]);
        let top = body(0.0, 0.0, 1.0, [0.5, 0.5, 0.02]);
        assert!(under(&below, &top));
    }

    #[test]
    fn inside_uses_the_cavity() {
        let mut fridge = body(0.0, 0.0, 0.9, [0.4, 0.35, 0.9]);
        fridge.interior = Some(fridge.aabb.shrink(0.05));
        let milk = body(0.0, 0.0, 0.5, [0.05, 0.05, 0.1]);
        assert!(inside(&milk, &fridge));
        assert!(!on_top(&milk, &fridge));
        let on = body(0.0, 0.0, 1.85, [0.05, 0.05, 0.05]);
        assert!(on_top(&on, &fridge) && !inside(&on, &fridge));
    }

    #[test]
    fn tilt_of_rotated_pose() {
        let p = Pose {
            pos: Vec3::zeros(),
            rot: UnitQuaternion::from_euler_angles(0.5, 0.0, 1.0),
        };
        assert!((p.tilt() - 0.5).abs() < 1e-4);
    }
}
