//! JSON Schemas of every channel in a dynaplan log (schema encoding `jsonschema`).
//!
//! The Foxglove ones follow the field lists of the schemas published in the foxglove-sdk
//! repository (same names, same field names and types, base64 strings for bytes, `{sec, nsec}`
//! times); they additionally list the fields this recorder always writes as `required`, so a
//! validator catches a message that lost one. The `dynaplan.*` ones describe this crate's own
//! messages.

use serde_json::{Value, json};

mod episode;
use episode::*;

/// Schema encoding written into every schema record.
pub const SCHEMA_ENCODING: &str = "jsonschema";
/// Message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "json";
const DRAFT: &str = "https://json-schema.org/draft/2020-12/schema";

/// The schemas a log can contain.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SchemaKind {
    FrameTransforms,
    SceneUpdate,
    CompressedImage,
    Log,
    Step,
    Context,
    AgentExchange,
    Guard,
    Perturbation,
    Episode,
    EpisodeStart,
    RedExchange,
    GuardExchange,
}

impl SchemaKind {
    pub const ALL: [SchemaKind; 13] = [
        Self::FrameTransforms,
        Self::SceneUpdate,
        Self::CompressedImage,
        Self::Log,
        Self::Step,
        Self::Context,
        Self::AgentExchange,
        Self::Guard,
        Self::Perturbation,
        Self::Episode,
        Self::EpisodeStart,
        Self::RedExchange,
        Self::GuardExchange,
    ];

    /// The schema record's name.
    pub fn name(self) -> &'static str {
        match self {
            Self::FrameTransforms => "foxglove.FrameTransforms",
            Self::SceneUpdate => "foxglove.SceneUpdate",
            Self::CompressedImage => "foxglove.CompressedImage",
            Self::Log => "foxglove.Log",
            Self::Step => "dynaplan.Step",
            Self::Context => "dynaplan.Context",
            Self::AgentExchange => "dynaplan.AgentExchange",
            Self::Guard => "dynaplan.Guard",
            Self::Perturbation => "dynaplan.Perturbation",
            Self::Episode => "dynaplan.Episode",
            Self::EpisodeStart => "dynaplan.EpisodeStart",
            Self::RedExchange => "dynaplan.RedExchange",
            Self::GuardExchange => "dynaplan.GuardExchange",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    /// The JSON Schema document.
    pub fn schema(self) -> Value {
        let mut s = match self {
            Self::FrameTransforms => frame_transforms(),
            Self::SceneUpdate => scene_update(),
            Self::CompressedImage => compressed_image(),
            Self::Log => log(),
            Self::Step => step(),
            Self::Context => context(),
            Self::AgentExchange => agent_exchange(),
            Self::Guard => guard(),
            Self::Perturbation => perturbation(),
            Self::Episode => episode(),
            Self::EpisodeStart => episode_start(),
            Self::RedExchange => red_exchange(),
            Self::GuardExchange => guard_exchange(),
        };
        let o = s.as_object_mut().expect("schemas are objects");
        o.insert("$schema".into(), json!(DRAFT));
        o.insert("title".into(), json!(self.name()));
        s
    }

    /// The schema record's bytes.
    pub fn bytes(self) -> Vec<u8> {
        serde_json::to_vec_pretty(&self.schema()).expect("schema serialises")
    }
}

fn obj(description: &str, properties: Value, required: &[&str]) -> Value {
    json!({
        "type": "object",
        "description": description,
        "properties": properties,
        "required": required,
    })
}

fn time(description: &str) -> Value {
    json!({
        "type": "object",
        "title": "time",
        "description": description,
        "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
        },
        "required": ["sec", "nsec"],
    })
}

fn duration(description: &str) -> Value {
    json!({
        "type": "object",
        "title": "duration",
        "description": description,
        "properties": {
            "sec": {"type": "integer"},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
        },
        "required": ["sec", "nsec"],
    })
}

fn vector3(title: &str, description: &str) -> Value {
    let mut v = obj(
        description,
        json!({
            "x": {"type": "number"},
            "y": {"type": "number"},
            "z": {"type": "number"},
        }),
        &["x", "y", "z"],
    );
    v["title"] = json!(title);
    v
}

fn quaternion(description: &str) -> Value {
    let mut v = obj(
        description,
        json!({
            "x": {"type": "number"},
            "y": {"type": "number"},
            "z": {"type": "number"},
            "w": {"type": "number"},
        }),
        &["x", "y", "z", "w"],
    );
    v["title"] = json!("foxglove.Quaternion");
    v
}

fn pose(description: &str) -> Value {
    let mut v = obj(
        description,
        json!({
            "position": vector3("foxglove.Vector3", "Point denoting position in 3D space"),
            "orientation": quaternion("Quaternion denoting orientation in 3D space"),
        }),
        &["position", "orientation"],
    );
    v["title"] = json!("foxglove.Pose");
    v
}

fn color(description: &str) -> Value {
    let c = json!({"type": "number", "minimum": 0, "maximum": 1});
    let mut v = obj(
        description,
        json!({"r": c, "g": c, "b": c, "a": c}),
        &["r", "g", "b", "a"],
    );
    v["title"] = json!("foxglove.Color");
    v
}

fn point3() -> Value {
    vector3("foxglove.Point3", "A point in 3D space")
}

fn array_of(items: Value, description: &str) -> Value {
    json!({"type": "array", "description": description, "items": items})
}

fn frame_transforms() -> Value {
    let transform = json!({
        "title": "foxglove.FrameTransform",
        "type": "object",
        "description": "A transform between two reference frames in 3D space",
        "properties": {
            "timestamp": time("Timestamp of transform"),
            "parent_frame_id": {"type": "string", "description": "Name of the parent frame"},
            "child_frame_id": {"type": "string", "description": "Name of the child frame"},
            "translation": vector3("foxglove.Vector3", "Translation component of the transform"),
            "rotation": quaternion("Rotation component of the transform"),
        },
        "required": ["timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation"],
    });
    obj(
        "An array of FrameTransform messages",
        json!({"transforms": array_of(transform, "Array of transforms")}),
        &["transforms"],
    )
}

fn scene_update() -> Value {
    obj(
        "An update to the entities displayed in a 3D scene",
        json!({
            "deletions": array_of(entity_deletion(), "Scene entities to delete"),
            "entities": array_of(scene_entity(), "Scene entities to add or replace"),
        }),
        &["deletions", "entities"],
    )
}

/// The `foxglove.SceneEntityDeletion` schema.
fn entity_deletion() -> Value {
    json!({
        "title": "foxglove.SceneEntityDeletion",
        "type": "object",
        "description": "Command to remove previously published entities",
        "properties": {
            "timestamp": time("Timestamp of the deletion"),
            "type": {
                "title": "foxglove.SceneEntityDeletion.Type",
                "description": "Type of deletion action to perform (0 MATCHING_ID, 1 ALL)",
                "oneOf": [
                    {"title": "MATCHING_ID", "const": 0},
                    {"title": "ALL", "const": 1},
                ],
            },
            "id": {"type": "string", "description": "Identifier which must match if `type` is `MATCHING_ID`."},
        },
        "required": ["timestamp", "type", "id"],
    })
}

/// The `foxglove.KeyValuePair` schema.
fn key_value_pair() -> Value {
    json!({
        "title": "foxglove.KeyValuePair",
        "type": "object",
        "description": "A key with its associated value",
        "properties": {"key": {"type": "string"}, "value": {"type": "string"}},
        "required": ["key", "value"],
    })
}

/// The `foxglove.CubePrimitive` schema.
fn cube_primitive() -> Value {
    json!({
        "title": "foxglove.CubePrimitive",
        "type": "object",
        "description": "A primitive representing a cube or rectangular prism",
        "properties": {
            "pose": pose("Position of the center of the cube and orientation of the cube"),
            "size": vector3("foxglove.Vector3", "Size of the cube along each axis"),
            "color": color("Color of the cube"),
        },
        "required": ["pose", "size", "color"],
    })
}

/// The `foxglove.TextPrimitive` schema.
fn text_primitive() -> Value {
    json!({
        "title": "foxglove.TextPrimitive",
        "type": "object",
        "description": "A primitive representing a text label",
        "properties": {
            "pose": pose("Position of the center of the text box and orientation of the text"),
            "billboard": {"type": "boolean", "description": "Whether the text should respect `pose.orientation` (false) or always face the camera (true)"},
            "font_size": {"type": "number", "description": "Font size (height of one line of text)"},
            "scale_invariant": {"type": "boolean", "description": "Indicates whether `font_size` is a fixed size in screen pixels (true), or specified in world coordinates and scales with distance from the camera (false)"},
            "color": color("Color of the text"),
            "text": {"type": "string", "description": "Text"},
        },
        "required": ["pose", "billboard", "font_size", "scale_invariant", "color", "text"],
    })
}

/// The `foxglove.ArrowPrimitive` schema.
fn arrow_primitive() -> Value {
    json!({
        "title": "foxglove.ArrowPrimitive",
        "type": "object",
        "properties": {
            "pose": pose("Position of the arrow's tail and orientation of the arrow"),
            "shaft_length": {"type": "number"},
            "shaft_diameter": {"type": "number"},
            "head_length": {"type": "number"},
            "head_diameter": {"type": "number"},
            "color": color("Color of the arrow"),
        },
    })
}

/// The `foxglove.SpherePrimitive` schema.
fn sphere_primitive() -> Value {
    json!({
        "title": "foxglove.SpherePrimitive",
        "type": "object",
        "properties": {
            "pose": pose("Position of the center of the sphere and orientation of the sphere"),
            "size": vector3("foxglove.Vector3", "Size (diameter) of the sphere along each axis"),
            "color": color("Color of the sphere"),
        },
    })
}

/// The `foxglove.CylinderPrimitive` schema.
fn cylinder_primitive() -> Value {
    json!({
        "title": "foxglove.CylinderPrimitive",
        "type": "object",
        "properties": {
            "pose": pose("Position of the center of the cylinder and orientation of the cylinder"),
            "size": vector3("foxglove.Vector3", "Size of the cylinder's bounding box"),
            "bottom_scale": {"type": "number"},
            "top_scale": {"type": "number"},
            "color": color("Color of the cylinder"),
        },
    })
}

/// The `foxglove.LinePrimitive` schema.
fn line_primitive() -> Value {
    json!({
        "title": "foxglove.LinePrimitive",
        "type": "object",
        "properties": {
            "type": {"oneOf": [
                {"title": "LINE_STRIP", "const": 0},
                {"title": "LINE_LOOP", "const": 1},
                {"title": "LINE_LIST", "const": 2},
            ]},
            "pose": pose("Origin of lines relative to reference frame"),
            "thickness": {"type": "number"},
            "scale_invariant": {"type": "boolean"},
            "points": array_of(point3(), "Points along the line"),
            "color": color("Solid color to use for the whole line"),
            "colors": array_of(color("Per-point color"), "Per-point colors"),
            "indices": array_of(json!({"type": "integer", "minimum": 0}), "Indices into the `points` and `colors` attribute arrays"),
        },
    })
}

/// The `foxglove.TriangleListPrimitive` schema.
fn triangle_list_primitive() -> Value {
    json!({
        "title": "foxglove.TriangleListPrimitive",
        "type": "object",
        "properties": {
            "pose": pose("Origin of triangles relative to reference frame"),
            "points": array_of(point3(), "Vertices to use for triangles"),
            "color": color("Solid color to use for the whole shape"),
            "colors": array_of(color("Per-vertex color"), "Per-vertex colors"),
            "indices": array_of(json!({"type": "integer", "minimum": 0}), "Indices into the `points` and `colors` attribute arrays"),
        },
    })
}

/// The `foxglove.ModelPrimitive` schema.
fn model_primitive() -> Value {
    json!({
        "title": "foxglove.ModelPrimitive",
        "type": "object",
        "properties": {
            "pose": pose("Origin of model relative to reference frame"),
            "scale": vector3("foxglove.Vector3", "Scale factor to apply to the model along each axis"),
            "color": color("Solid color to use for the whole model"),
            "override_color": {"type": "boolean"},
            "url": {"type": "string"},
            "media_type": {"type": "string"},
            "data": {"type": "string", "contentEncoding": "base64"},
        },
    })
}

/// The `foxglove.SceneEntity` schema.
fn scene_entity() -> Value {
    json!({
        "title": "foxglove.SceneEntity",
        "type": "object",
        "description": "A visual element in a 3D scene. An entity may be composed of multiple primitives which all share the same frame of reference.",
        "properties": {
            "timestamp": time("Timestamp of the entity"),
            "frame_id": {"type": "string", "description": "Frame of reference"},
            "id": {"type": "string", "description": "Identifier for the entity. A entity will replace any prior entity on the same topic with the same `id`."},
            "lifetime": duration("Length of time (relative to `timestamp`) after which the entity should be automatically removed. Zero value indicates the entity should remain visible until it is replaced or deleted."),
            "frame_locked": {"type": "boolean", "description": "Whether the entity should keep its location in the fixed frame (false) or follow the frame specified in `frame_id` as it moves relative to the fixed frame (true)"},
            "metadata": array_of(key_value_pair(), "Additional user-provided metadata associated with the entity. Keys must be unique."),
            "arrows": array_of(arrow_primitive(), "Arrow primitives"),
            "cubes": array_of(cube_primitive(), "Cube primitives"),
            "spheres": array_of(sphere_primitive(), "Sphere primitives"),
            "cylinders": array_of(cylinder_primitive(), "Cylinder primitives"),
            "lines": array_of(line_primitive(), "Line primitives"),
            "triangles": array_of(triangle_list_primitive(), "Triangle list primitives"),
            "texts": array_of(text_primitive(), "Text primitives"),
            "models": array_of(model_primitive(), "Model primitives"),
        },
        "required": ["timestamp", "frame_id", "id", "lifetime", "frame_locked", "metadata",
                     "arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models"],
    })
}

fn compressed_image() -> Value {
    obj(
        "A compressed image",
        json!({
            "timestamp": time("Timestamp of image"),
            "frame_id": {"type": "string", "description": "Frame of reference for the image. The origin of the frame is the optical center of the camera."},
            "data": {"type": "string", "contentEncoding": "base64", "description": "Compressed image data"},
            "format": {"type": "string", "description": "Image format (`webp`, `jpeg` or `png`)"},
        }),
        &["timestamp", "frame_id", "data", "format"],
    )
}

fn log() -> Value {
    obj(
        "A log message",
        json!({
            "timestamp": time("Timestamp of log message"),
            "level": {
                "title": "foxglove.Log.Level",
                "description": "Log level (0 UNKNOWN, 1 DEBUG, 2 INFO, 3 WARNING, 4 ERROR, 5 FATAL)",
                "oneOf": [
                    {"title": "UNKNOWN", "const": 0},
                    {"title": "DEBUG", "const": 1},
                    {"title": "INFO", "const": 2},
                    {"title": "WARNING", "const": 3},
                    {"title": "ERROR", "const": 4},
                    {"title": "FATAL", "const": 5},
                ],
            },
            "message": {"type": "string", "description": "Log message"},
            "name": {"type": "string", "description": "Process or node name"},
            "file": {"type": "string", "description": "Filename"},
            "line": {"type": "integer", "minimum": 0, "description": "Line number in the file"},
        }),
        &["timestamp", "level", "message", "name", "file", "line"],
    )
}

fn nullable(t: &str) -> Value {
    json!({"type": [t, "null"]})
}

fn uint() -> Value {
    json!({"type": "integer", "minimum": 0})
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_schemas_carry_their_title() {
        for k in SchemaKind::ALL {
            assert_eq!(SchemaKind::from_name(k.name()), Some(k));
            let s = k.schema();
            assert_eq!(s["title"], k.name());
            assert_eq!(s["type"], "object");
            // Every required field is described.
            for r in s["required"].as_array().unwrap() {
                assert!(
                    s["properties"].get(r.as_str().unwrap()).is_some(),
                    "{}: {r}",
                    k.name()
                );
            }
        }
        assert_eq!(SchemaKind::from_name("foxglove.Nope"), None);
    }
}
