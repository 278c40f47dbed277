//! The public memory API on a real grounded episode.

use dynaplan_core::geom::Pose;
use dynaplan_core::state::{ObjId, SimState, flags, hand_point};
use dynaplan_core::world::{EpisodeStatic, ObjKind};
use dynaplan_memory::{
    MemoryOptions, MemoryView, build, egocentric_png, scene_graph, semantic_map_png,
};
use serde_json::Value;
use std::sync::Arc;

fn episode() -> (Arc<EpisodeStatic>, SimState) {
    let lib = dynaplan::load_library(&dynaplan::default_assets()).expect("assets");
    let s = dynaplan::runner::prepare_episode(&lib, &[0], 1, 0).expect("episode");
    (s.data, s.init)
}

fn decode(bytes: &[u8]) -> (u32, u32, Vec<u8>) {
    let mut r = png::Decoder::new(std::io::Cursor::new(bytes))
        .read_info()
        .expect("PNG header");
    let mut buf = vec![0; r.output_buffer_size().expect("size")];
    let info = r.next_frame(&mut buf).expect("PNG frame");
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

fn obj(es: &EpisodeStatic, synset: &str) -> ObjId {
    es.objs.iter().position(|o| o.synset == synset).unwrap() as ObjId
}

fn images(m: &MemoryView) -> (&[u8], &[u8]) {
    (
        m.semantic_map.as_deref().unwrap(),
        m.egocentric.as_deref().unwrap(),
    )
}

#[test]
fn images_decode_at_the_requested_sizes() {
    let (es, st) = episode();
    let m = build(&es, &st, &MemoryOptions::default());
    let (map, view) = images(&m);
    let (w, h, px) = decode(map);
    assert_eq!(w.max(h), 224);
    assert_eq!(px.len(), (w * h * 3) as usize);
    let (vw, vh, _) = decode(view);
    assert_eq!((vw, vh), (224, 224));
    for (w, h) in [(56, 56), (80, 120), (224, 160)] {
        let (dw, dh, _) = decode(&egocentric_png(&es, &st, w, h));
        assert_eq!((dw, dh), (w, h));
    }
    for s in [56, 150] {
        let (dw, dh, _) = decode(&semantic_map_png(&es, &st, s));
        assert_eq!(dw.max(dh), s);
    }
}

#[test]
fn same_state_gives_identical_bytes() {
    let (es, st) = episode();
    let a = build(&es, &st, &MemoryOptions::default());
    // A second grounding of the same episode, not just a second call.
    let (es2, st2) = episode();
    let b = build(&es2, &st2, &MemoryOptions::default());
    assert_eq!(a, b);
    assert_eq!(a.scene_graph.to_string(), b.scene_graph.to_string());
}

#[test]
fn moving_opening_and_switching_on_change_the_images() {
    let (es, mut st) = episode();
    // Unclutter: the robot alone in the middle of the first room looking along +x, the fridge
    // 1.3 m ahead of it, the stove 2 m behind it (other objects out of sight under the floor).
    for (o, s) in es.objs.iter().enumerate() {
        if s.kind != ObjKind::Floor {
            st.objs[o].pose.pos.z = -10.0;
        }
    }
    let room = &es.scene.rooms[0];
    let (x, y) = (
        (room.min.0 + room.max.0) / 2.0,
        (room.min.1 + room.max.1) / 2.0,
    );
    st.robot.x = x;
    st.robot.y = y;
    st.robot.yaw = 0.0;
    let fridge = obj(&es, "electric_refrigerator.n.01");
    let stove = obj(&es, "stove.n.01");
    let h = es.objs[fridge as usize].half.z;
    st.objs[fridge as usize].pose = Pose::at(x + 1.3, y, h);
    let h = es.objs[stove as usize].half.z;
    st.objs[stove as usize].pose = Pose::at(x - 2.0, y, h);
    let opts = MemoryOptions::default();
    let base = build(&es, &st, &opts);

    let mut moved = st.clone();
    moved.robot.x += 0.25;
    let mut opened = st.clone();
    opened.st_mut(fridge).set(flags::OPEN, true);
    let mut on = st.clone();
    on.st_mut(stove).set(flags::TOGGLED_ON, true);

    let (bm, bv) = images(&base);
    let m = build(&es, &moved, &opts);
    assert_ne!(images(&m).0, bm);
    assert_ne!(images(&m).1, bv);
    let o = build(&es, &opened, &opts);
    assert_ne!(images(&o).0, bm);
    assert_ne!(images(&o).1, bv, "the open fridge is in view");
    assert_ne!(o.scene_graph, base.scene_graph);
    let t = build(&es, &on, &opts);
    assert_ne!(images(&t).0, bm);
    assert_ne!(t.scene_graph, base.scene_graph);
    // The stove is behind the robot here: the view does not change, the map does.
    assert_eq!(images(&t).1, bv);
}

#[test]
fn scene_graph_lists_support_and_held_object() {
    let (es, mut st) = episode();
    let o = es
        .objs
        .iter()
        .position(|s| s.kind == ObjKind::Movable)
        .unwrap() as ObjId;
    let support = st.support_of(&es, o).expect("placed");
    let name = es.objs[o as usize].name.clone();
    let triple = Value::from(vec![
        name.clone(),
        "ontop".to_string(),
        es.objs[support as usize].name.clone(),
    ]);
    let g = scene_graph(&es, &st);
    assert!(g["relations"].as_array().unwrap().contains(&triple), "{g}");
    assert_eq!(g["agent"]["held"], Value::Null);
    assert!(g["agent"]["room"].is_string());
    assert_eq!(g["objects"].as_array().unwrap().len(), es.objs.len());

    st.robot.held = Some(o);
    let p = hand_point(&st.robot, &es.robot);
    st.objs[o as usize].pose = Pose::at(p.x, p.y, p.z);
    let g = scene_graph(&es, &st);
    assert_eq!(g["agent"]["held"], Value::String(name));
    assert!(!g["relations"].as_array().unwrap().contains(&triple));
}

#[test]
fn writes_example_pictures() {
    let (es, st) = episode();
    let m = build(&es, &st, &MemoryOptions::default());
    let (map, view) = images(&m);
    std::fs::write("/tmp/dynaplan_map.png", map).unwrap();
    std::fs::write("/tmp/dynaplan_view.png", view).unwrap();
}
