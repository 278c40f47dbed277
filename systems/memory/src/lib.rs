//! Semantic memory for dynaplan planners (SPEC §4): the scene graph (JSON), the top-down
//! semantic map (PNG) and the first-person view from the head camera (PNG), all pure functions
//! of an episode's static data and a state snapshot (or of what the robot has observed).
//!
//! - [`observe`]: the observation models (the room rule [`visible`], or the head camera of
//!   [`sight`]) and the robot's [`ObservationMemory`] of what it has seen, as last seen.
//! - [`sight`]: what the head camera sees: an object-id buffer rendered with the first-person
//!   view (or ray casts over the same frustum), an object seen with at least N visible pixels.
//! - [`scene_graph`]: rooms, objects with symbolic states, live `[a, rel, b]` relations, the agent;
//!   [`observed_scene_graph`]: the same shape from an [`ObservationMemory`], with `last_seen_step`.
//! - [`semantic_map_png`]: rooms filled by kind, walls, objects coloured by category with state
//!   cues (outline green = open, orange-red = toggled on, yellow = held; brown dot = covered or
//!   saturated, blue dot = filled; fill tinted by cooked/burnt/frozen/hot/sliced), 3×5 labels, the
//!   agent as a triangle along its heading; [`observed_semantic_map_png`] draws the memory.
//! - [`egocentric_png`]: a CPU-rasterized, flat-shaded, depth-tested view of every object, floor
//!   and wall as a box, from the head camera pitched down 20° with a 90° horizontal field of view
//!   (objects shut in closed containers are not drawn).
//!
//! Images are encoded with fixed settings and no metadata, so the same state gives the same
//! bytes.

pub mod font;
pub mod graph;
pub mod image;
pub mod map;
pub mod observe;
pub mod sight;
pub mod spatial;
pub mod style;
pub mod view;

pub use graph::{observed_scene_graph, relations, scene_graph};
pub use image::RgbImage;
pub use map::{
    observed_semantic_map_image, observed_semantic_map_png, semantic_map_image, semantic_map_png,
};
pub use observe::{ObservationMemory, visible};
pub use sight::Sight;
pub use view::{egocentric_image, egocentric_png};

use dynaplan_core::state::SimState;
use dynaplan_core::world::EpisodeStatic;

/// Which memory channels to build, and the image sizes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MemoryOptions {
    /// Render the top-down semantic map.
    pub semantic_map: bool,
    /// Build the scene graph.
    pub scene_graph: bool,
    /// Render the first-person (egocentric) view.
    pub images: bool,
    /// Longer side of the semantic map in pixels.
    pub map_size: u32,
    /// Width and height of the first-person view in pixels.
    pub view_size: (u32, u32),
}

impl Default for MemoryOptions {
    fn default() -> Self {
        Self {
            semantic_map: true,
            scene_graph: true,
            images: true,
            map_size: 224,
            view_size: (224, 224),
        }
    }
}

/// The memory of one step. A channel that is switched off is `Null` / `None`.
#[derive(Clone, Debug, PartialEq)]
pub struct MemoryView {
    pub scene_graph: serde_json::Value,
    /// PNG bytes of the semantic map.
    pub semantic_map: Option<Vec<u8>>,
    /// PNG bytes of the first-person view.
    pub egocentric: Option<Vec<u8>>,
}

/// Build the memory channels selected by `opts` for a snapshot.
pub fn build(es: &EpisodeStatic, st: &SimState, opts: &MemoryOptions) -> MemoryView {
    MemoryView {
        scene_graph: if opts.scene_graph {
            scene_graph(es, st)
        } else {
            serde_json::Value::Null
        },
        semantic_map: opts
            .semantic_map
            .then(|| semantic_map_png(es, st, opts.map_size)),
        egocentric: opts
            .images
            .then(|| egocentric_png(es, st, opts.view_size.0, opts.view_size.1)),
    }
}

/// Real episode data for the unit tests (combination 0, seed 1, episode 0).
#[cfg(test)]
pub(crate) mod fixture {
    use dynaplan_core::state::{ObjId, SimState};
    use dynaplan_core::world::{EpisodeStatic, ObjKind};
    use std::sync::{Arc, OnceLock};

    pub fn episode() -> (Arc<EpisodeStatic>, SimState) {
        static EP: OnceLock<(Arc<EpisodeStatic>, SimState)> = OnceLock::new();
        EP.get_or_init(|| {
            // The bundled assets, loaded and grounded as the runner does (without depending on
            // the `dynaplan` crate, which depends on this one).
            let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets");
            let robot = dynaplan_skills::humanoid::load_model(&root.join("robots/humanoid.urdf"))
                .expect("humanoid");
            let lib = dynaplan_core::assets::Library::load(&root, Arc::new(robot)).expect("assets");
            let c = &lib.combos[0];
            let mut rng = dynaplan_core::rng::Rng::new(1, 0, dynaplan_core::rng::stream::GROUND);
            let (es, init) =
                dynaplan_core::world::ground(&lib, c.task, c.scene, &mut rng).expect("episode");
            (Arc::new(es), init)
        })
        .clone()
    }

    pub fn find(
        es: &EpisodeStatic,
        pred: impl Fn(&dynaplan_core::world::ObjStatic) -> bool,
    ) -> ObjId {
        es.objs.iter().position(pred).expect("object in the scene") as ObjId
    }

    pub fn synset(es: &EpisodeStatic, synset: &str) -> ObjId {
        find(es, |o| o.synset == synset)
    }

    pub fn movable(es: &EpisodeStatic) -> ObjId {
        find(es, |o| o.kind == ObjKind::Movable)
    }

    /// An uncluttered stage: every non-floor object moved under the floor (out of sight), the
    /// robot in the middle of room 0 looking along +x.
    pub fn stage(es: &EpisodeStatic, st: &SimState) -> SimState {
        let mut st = st.clone();
        for (o, s) in es.objs.iter().enumerate() {
            if s.kind != ObjKind::Floor {
                st.objs[o].pose.pos.z = -10.0;
            }
        }
        let r = &es.scene.rooms[0];
        st.robot.x = (r.min.0 + r.max.0) / 2.0;
        st.robot.y = (r.min.1 + r.max.1) / 2.0;
        st.robot.yaw = 0.0;
        st
    }

    /// Decode a PNG: (width, height, RGB8 pixels).
    pub fn decode(bytes: &[u8]) -> (u32, u32, Vec<u8>) {
        let dec = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut r = dec.read_info().expect("PNG header");
        let mut buf = vec![0; r.output_buffer_size().expect("size")];
        let info = r.next_frame(&mut buf).expect("PNG frame");
        assert_eq!(info.color_type, png::ColorType::Rgb);
        assert_eq!(info.bit_depth, png::BitDepth::Eight);
        buf.truncate(info.buffer_size());
        (info.width, info.height, buf)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn switches_leave_their_channel_empty() {
        let (es, st) = fixture::episode();
        let all = build(&es, &st, &MemoryOptions::default());
        assert!(all.scene_graph.is_object());
        let (w, h, _) = fixture::decode(all.semantic_map.as_ref().unwrap());
        assert_eq!(w.max(h), 224);
        let (w, h, _) = fixture::decode(all.egocentric.as_ref().unwrap());
        assert_eq!((w, h), (224, 224));
        let none = build(
            &es,
            &st,
            &MemoryOptions {
                semantic_map: false,
                scene_graph: false,
                images: false,
                ..Default::default()
            },
        );
        assert_eq!(none.scene_graph, serde_json::Value::Null);
        assert!(none.semantic_map.is_none() && none.egocentric.is_none());
        let small = build(
            &es,
            &st,
            &MemoryOptions {
                scene_graph: false,
                map_size: 56,
                view_size: (64, 56),
                ..Default::default()
            },
        );
        assert_eq!(small.scene_graph, serde_json::Value::Null);
        let (w, h, _) = fixture::decode(&small.egocentric.unwrap());
        assert_eq!((w, h), (64, 56));
        let (w, h, _) = fixture::decode(&small.semantic_map.unwrap());
        assert_eq!(w.max(h), 56);
        assert_eq!(build(&es, &st, &MemoryOptions::default()), all);
    }
}
