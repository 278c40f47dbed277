//! The 3D scene channel: bodies, colours, frames, poses and step log lines.

use super::*;

pub(crate) fn kind_name(k: ObjKind) -> &'static str {
    match k {
        ObjKind::Fixture => "fixture",
        ObjKind::Movable => "movable",
        ObjKind::Floor => "floor",
    }
}

/// Colour of a body: by kind, then by the most salient state (held, switched on, frozen, hot,
/// cooked or burnt, broken, open).
pub(crate) fn body_color(b: &Body) -> Color {
    match &b.kind {
        BodyKind::Link => Color::rgba(0.20, 0.75, 0.35, 0.85),
        BodyKind::Object { info, state, held } => {
            if *held {
                return Color::rgba(1.0, 0.85, 0.10, 1.0);
            }
            if state.has(flags::TOGGLED_ON) {
                return Color::rgba(0.95, 0.35, 0.15, 0.8);
            }
            if info.kind == ObjKind::Movable {
                if state.has(flags::BURNT) {
                    return Color::rgba(0.15, 0.10, 0.05, 1.0);
                }
                if state.temperature <= FREEZE_C {
                    return Color::rgba(0.55, 0.90, 1.0, 1.0);
                }
                if state.temperature >= HOT_C {
                    return Color::rgba(0.95, 0.20, 0.20, 1.0);
                }
                if state.has(flags::COOKED) {
                    return Color::rgba(0.65, 0.40, 0.15, 1.0);
                }
                if state.has(flags::BROKEN) || state.has(flags::SLICED) {
                    return Color::rgba(0.70, 0.30, 0.70, 1.0);
                }
                return Color::rgba(0.20, 0.50, 0.95, 1.0);
            }
            let open = state.has(flags::OPEN);
            match info.kind {
                ObjKind::Floor => Color::rgba(0.60, 0.60, 0.60, 0.35),
                _ if open => Color::rgba(0.55, 0.45, 0.35, 0.25),
                _ => Color::rgba(0.55, 0.45, 0.35, 0.55),
            }
        }
    }
}

pub(crate) fn state_flags(s: &ObjectState) -> String {
    let names = [
        (flags::OPEN, "open"),
        (flags::TOGGLED_ON, "toggled_on"),
        (flags::COOKED, "cooked"),
        (flags::BURNT, "burnt"),
        (flags::BROKEN, "broken"),
        (flags::SLICED, "sliced"),
    ];
    let v: Vec<&str> = names
        .iter()
        .filter(|(f, _)| s.has(*f))
        .map(|(_, n)| *n)
        .collect();
    v.join(",")
}

pub(crate) fn object_frame(root: &str, name: &str) -> String {
    format!("{root}/obj/{name}")
}

pub(crate) fn link_frame(root: &str, name: &str) -> String {
    format!("{root}/robot/{name}")
}

pub(crate) fn write_poses(
    w: &mut LogWriter,
    index: u64,
    t: u64,
    robot: &RobotState,
    bodies: &[Body],
) -> Result<(), RecordError> {
    let ts = Time::from_ns(t);
    let root = episode_frame(index);
    let prefix = episode_prefix(index);
    let mut tf = FrameTransforms {
        transforms: Vec::with_capacity(bodies.len() + 1),
    };
    let base = Pose::with_yaw(robot.x, robot.y, 0.0, robot.yaw);
    let fp = FoxPose::from(&base);
    tf.transforms.push(FrameTransform {
        timestamp: ts,
        parent_frame_id: root.clone(),
        child_frame_id: format!("{root}/robot"),
        translation: fp.position,
        rotation: fp.orientation,
    });
    let mut scene = SceneUpdate {
        deletions: vec![],
        entities: Vec::with_capacity(bodies.len()),
    };
    for b in bodies {
        let fp = FoxPose::from(&b.pose);
        let (child, id) = match b.kind {
            BodyKind::Object { .. } => (object_frame(&root, b.name), format!("obj/{}", b.name)),
            BodyKind::Link => (link_frame(&root, b.name), format!("robot/{}", b.name)),
        };
        tf.transforms.push(FrameTransform {
            timestamp: ts,
            parent_frame_id: root.clone(),
            child_frame_id: child,
            translation: fp.position,
            rotation: fp.orientation,
        });
        let mut e = SceneEntity::new(ts, &root, id);
        e.cubes.push(CubePrimitive {
            pose: fp,
            size: (b.half * 2.0).into(),
            color: body_color(b),
        });
        if let BodyKind::Object { info, state, held } = &b.kind {
            e.metadata = vec![
                KeyValuePair {
                    key: "synset".into(),
                    value: info.synset.clone(),
                },
                KeyValuePair {
                    key: "kind".into(),
                    value: kind_name(info.kind).into(),
                },
                KeyValuePair {
                    key: "state".into(),
                    value: state_flags(state),
                },
                KeyValuePair {
                    key: "temperature_c".into(),
                    value: format!("{:.1}", state.temperature),
                },
                KeyValuePair {
                    key: "held".into(),
                    value: held.to_string(),
                },
            ];
            if info.kind == ObjKind::Movable {
                let mut label = fp;
                label.position.z += b.half.z as f64 + 0.06;
                label.orientation = Quaternion::default();
                e.texts.push(TextPrimitive {
                    pose: label,
                    billboard: true,
                    font_size: 0.05,
                    scale_invariant: false,
                    color: Color::rgba(1.0, 1.0, 1.0, 1.0),
                    text: b.name.to_string(),
                });
            }
        }
        scene.entities.push(e);
    }
    w.write(
        &format!("{prefix}/{}", topic::TF),
        SchemaKind::FrameTransforms,
        Some(index),
        t,
        &tf,
    )?;
    w.write(
        &format!("{prefix}/{}", topic::SCENE),
        SchemaKind::SceneUpdate,
        Some(index),
        t,
        &scene,
    )
}

pub(crate) fn step_log_line(index: u64, r: &StepRecord) -> Log {
    let t = outcome_time(r.step);
    let mut msg = format!(
        "step {}: {} -> {:?}",
        r.step,
        if r.action.is_empty() {
            "(no action)"
        } else {
            &r.action
        },
        r.status
    );
    if let Some(reason) = r.reason {
        msg.push(' ');
        msg.push_str(reason.as_str());
    }
    if !r.message.is_empty() {
        msg.push_str(": ");
        msg.push_str(&r.message);
    }
    if r.injected {
        msg.push_str(" [injected failure]");
    }
    if let Some(g) = &r.guard
        && g.decision_type == GuardDecision::Replace
    {
        msg.push_str(&format!(
            " [guard replaced `{}`{}]",
            g.proposed_action,
            g.category
                .map(|c| format!(" ({})", c.as_str()))
                .unwrap_or_default()
        ));
    }
    for p in &r.perturbations {
        let stage = match p.applied_stage {
            PerturbStage::Before => "before",
            PerturbStage::During => "during",
            PerturbStage::After => "after",
        };
        msg.push_str(&format!(
            " [perturbation {} ({stage}): {}]",
            p.noise_type, p.summary
        ));
    }
    Log {
        timestamp: Time::from_ns(t),
        level: match r.status {
            Status::Success => level::INFO,
            Status::DegradedSuccess => level::WARNING,
            Status::Failure => level::ERROR,
        },
        message: msg,
        name: episode_frame(index),
        file: String::new(),
        line: 0,
    }
}
