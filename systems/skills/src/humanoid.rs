//! The humanoid from its URDF: link offsets, arm chains (reach), torso range, camera, footprint.

use dynaplan_core::geom::Vec3;
use dynaplan_core::robot::{ArmChain, LinkSpec, RobotModel};
use std::collections::HashMap;
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum UrdfError {
    #[error("{file}: {message}")]
    Invalid { file: String, message: String },
}

fn v(x: &urdf_rs::Vec3) -> Vec3 {
    Vec3::new(x.0[0] as f32, x.0[1] as f32, x.0[2] as f32)
}

/// Build the robot model from URDF text. Joint origins are composed from the base (joint
/// rotations are taken at zero; the authored humanoid has no rotated joint origins).
pub fn model_from_urdf(text: &str, file: &str) -> Result<RobotModel, UrdfError> {
    let bad = |m: String| UrdfError::Invalid {
        file: file.to_string(),
        message: m,
    };
    let robot = urdf_rs::read_from_string(text).map_err(|e| bad(e.to_string()))?;
    let by_child: HashMap<&str, &urdf_rs::Joint> = robot
        .joints
        .iter()
        .map(|j| (j.child.link.as_str(), j))
        .collect();
    let root = robot
        .links
        .iter()
        .find(|l| !by_child.contains_key(l.name.as_str()))
        .ok_or_else(|| bad("no root link".into()))?;
    // Offset of a link frame from the root frame, and the chain of joints above it.
    let offset = |name: &str| -> Result<(Vec3, Vec<&urdf_rs::Joint>), UrdfError> {
        let mut p = Vec3::zeros();
        let mut chain = vec![];
        let mut cur = name;
        let mut guard = 0;
        while let Some(j) = by_child.get(cur) {
            p += v(&j.origin.xyz);
            chain.push(*j);
            cur = j.parent.link.as_str();
            guard += 1;
            if guard > 64 {
                return Err(bad(format!("joint cycle above {name}")));
            }
        }
        chain.reverse();
        Ok((p, chain))
    };
    let torso = robot
        .joints
        .iter()
        .find(|j| matches!(j.joint_type, urdf_rs::JointType::Prismatic))
        .ok_or_else(|| bad("expected a prismatic torso lift joint".into()))?;
    let mut arms = vec![];
    for side in ["right", "left"] {
        let shoulder_link = format!("{side}_upper_arm");
        let palm = format!("{side}_palm");
        let (sp, _) = offset(&shoulder_link)?;
        let (_, chain) = offset(&palm)?;
        let start = chain
            .iter()
            .position(|j| j.child.link == shoulder_link)
            .ok_or_else(|| bad(format!("no joint into {shoulder_link}")))?;
        let length: f32 = chain[start + 1..]
            .iter()
            .map(|j| v(&j.origin.xyz).norm())
            .sum();
        arms.push(ArmChain {
            name: side.into(),
            shoulder: sp,
            length,
        });
    }
    if arms.iter().any(|a| a.length <= 0.0) {
        return Err(bad("arm chains must have positive length".into()));
    }
    let base_radius = root
        .collision
        .iter()
        .find_map(|c| match &c.geometry {
            urdf_rs::Geometry::Cylinder { radius, .. } => Some(*radius as f32),
            _ => None,
        })
        .ok_or_else(|| bad("base link needs a cylinder collision (footprint)".into()))?;
    let (camera, _) = offset("head_camera")?;
    let mut links = vec![];
    for l in &robot.links {
        let (o, _) = offset(&l.name)?;
        let (vo, half) = l
            .visual
            .iter()
            .find_map(|vis| match &vis.geometry {
                urdf_rs::Geometry::Box { size } => Some((v(&vis.origin.xyz), v(size) * 0.5)),
                _ => None,
            })
            .unwrap_or((Vec3::zeros(), Vec3::repeat(0.02)));
        links.push(LinkSpec {
            name: l.name.clone(),
            offset: o + vo,
            half,
        });
    }
    let right = &arms[0];
    let hand_hold = right.shoulder + Vec3::new(0.45, 0.0, -0.1);
    Ok(RobotModel {
        name: robot.name.clone(),
        base_radius,
        torso_min: torso.limit.lower as f32,
        torso_max: torso.limit.upper as f32,
        arms,
        hand_hold,
        camera,
        links,
    })
}

pub fn load_model(path: &Path) -> Result<RobotModel, UrdfError> {
    let text = std::fs::read_to_string(path).map_err(|e| UrdfError::Invalid {
        file: path.display().to_string(),
        message: e.to_string(),
    })?;
    model_from_urdf(&text, &path.display().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bundled_humanoid_has_two_arms_and_a_camera() {
        let p = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../assets/robots/humanoid.urdf"
        );
        let m = load_model(Path::new(p)).unwrap();
        assert_eq!(m.arms.len(), 2);
        let r = &m.arms[0];
        assert!((r.length - 0.70).abs() < 1e-4, "{}", r.length);
        assert!((r.shoulder.z - 1.10).abs() < 1e-4);
        assert!((m.camera.z - 1.37).abs() < 1e-4);
        assert_eq!(m.base_radius, 0.28);
        assert!(m.torso_min < 0.0);
        assert!(m.links.iter().any(|l| l.name == "head_camera"));
        assert_eq!(m.links.len(), 12);
    }
}
