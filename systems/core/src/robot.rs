//! The humanoid's kinematic summary used for reach and navigation.
//!
//! Built from the URDF by `dynaplan_skills::humanoid`; core only needs the numbers.

use crate::geom::{Aabb, Vec3};
use crate::ids::ObjId;
use bevy_ecs::prelude::Component;
use serde::{Deserialize, Serialize};

/// One arm chain, in the base frame (x forward, y left, z up).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArmChain {
    pub name: String,
    /// Shoulder position in the base frame with the torso lift at zero.
    pub shoulder: Vec3,
    /// Sum of the link lengths from shoulder to palm.
    pub length: f32,
}

/// Kinematic link of the humanoid (a child entity of the episode), with its fixed offset from
/// the base at zero torso lift.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LinkSpec {
    pub name: String,
    pub offset: Vec3,
    pub half: Vec3,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobotModel {
    pub name: String,
    /// Footprint radius used to inflate obstacles for navigation.
    pub base_radius: f32,
    /// Torso lift range (prismatic joint): the shoulders move by this much vertically.
    pub torso_min: f32,
    pub torso_max: f32,
    pub arms: Vec<ArmChain>,
    /// Where a held object sits, in the base frame.
    pub hand_hold: Vec3,
    /// Head camera position in the base frame.
    pub camera: Vec3,
    pub links: Vec<LinkSpec>,
}

impl RobotModel {
    /// Whether any arm can reach a point of `target` from base pose `robot`.
    pub fn reaches(&self, robot: &RobotState, target: &Aabb) -> bool {
        self.reach_margin(robot, target) >= 0.0
    }

    /// Arm length minus the distance to `target` for the best arm and torso height (negative:
    /// out of range by that much).
    pub fn reach_margin(&self, robot: &RobotState, target: &Aabb) -> f32 {
        let (s, c) = robot.yaw.sin_cos();
        let mut best = f32::NEG_INFINITY;
        for arm in &self.arms {
            let sx = robot.x + c * arm.shoulder.x - s * arm.shoulder.y;
            let sy = robot.y + s * arm.shoulder.x + c * arm.shoulder.y;
            let z_lo = arm.shoulder.z + self.torso_min;
            let z_hi = arm.shoulder.z + self.torso_max;
            let px = sx.clamp(target.min.x, target.max.x);
            let py = sy.clamp(target.min.y, target.max.y);
            let dz = if target.max.z < z_lo {
                z_lo - target.max.z
            } else if target.min.z > z_hi {
                target.min.z - z_hi
            } else {
                0.0
            };
            let d = ((sx - px).powi(2) + (sy - py).powi(2) + dz * dz).sqrt();
            best = best.max(arm.length - d);
        }
        best
    }

    /// Longest horizontal distance from the base centre at which something can be reached.
    pub fn max_horizontal_reach(&self) -> f32 {
        self.arms
            .iter()
            .map(|a| a.shoulder.xy().norm() + a.length)
            .fold(0.0, f32::max)
    }
}

/// The humanoid's base pose and hand. Lives on the episode entity; written by Execute.
#[derive(Component, Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RobotState {
    pub x: f32,
    pub y: f32,
    pub yaw: f32,
    pub held: Option<ObjId>,
}

/// The centre of mass position of a held object: in front of the right hand.
pub fn hand_point(robot: &RobotState, model: &RobotModel) -> Vec3 {
    let (s, c) = robot.yaw.sin_cos();
    let h = model.hand_hold;
    Vec3::new(
        robot.x + c * h.x - s * h.y,
        robot.y + s * h.x + c * h.y,
        h.z,
    )
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub fn model() -> RobotModel {
        RobotModel {
            name: "t".into(),
            base_radius: 0.3,
            torso_min: -0.7,
            torso_max: 0.0,
            arms: vec![ArmChain {
                name: "right".into(),
                shoulder: Vec3::new(0.0, -0.2, 1.35),
                length: 0.7,
            }],
            hand_hold: Vec3::new(0.4, -0.2, 1.0),
            camera: Vec3::new(0.05, 0.0, 1.6),
            links: vec![],
        }
    }

    #[test]
    fn reach_depends_on_distance_and_height() {
        let m = model();
        let r = RobotState::default();
        let near = Aabb {
            min: Vec3::new(0.5, -0.3, 0.8),
            max: Vec3::new(0.6, -0.1, 0.9),
        };
        assert!(m.reaches(&r, &near));
        let far = Aabb {
            min: Vec3::new(1.5, -0.3, 0.8),
            max: Vec3::new(1.6, -0.1, 0.9),
        };
        assert!(!m.reaches(&r, &far));
        // Low objects are reached by lowering the torso, but not through the floor.
        let low = Aabb {
            min: Vec3::new(0.3, -0.3, 0.0),
            max: Vec3::new(0.4, -0.1, 0.05),
        };
        assert!(m.reaches(&r, &low));
    }
}
