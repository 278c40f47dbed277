//! The scene graph: rooms, objects with their symbolic states, live relations, the agent.

use crate::observe::ObservationMemory;
pub use crate::spatial::{object_room, relation_ids, relations, room_at};
use crate::style::{Category, category_of};
use dynaplan_core::state::{ObjId, SimState, flags};
use dynaplan_core::world::{EpisodeStatic, ObjKind};
use serde_json::{Map, Value, json};

fn round2(v: f32) -> Value {
    json!(((v as f64) * 100.0).round() / 100.0)
}

fn substance_list(es: &EpisodeStatic, mask: u16) -> Value {
    Value::Array(
        (0..16)
            .filter(|i| mask & (1 << i) != 0)
            .map(|i| {
                let name = es
                    .substance_names
                    .get(i)
                    .or_else(|| es.substances.get(i))
                    .cloned()
                    .unwrap_or_else(|| format!("substance_{i}"));
                Value::String(name)
            })
            .collect(),
    )
}

fn kind_name(es: &EpisodeStatic, o: ObjId) -> &'static str {
    match category_of(&es.objs[o as usize]) {
        Category::Floor => "floor",
        Category::Furniture => "furniture",
        Category::Container => "container",
        Category::Appliance => "appliance",
        Category::Movable => "movable",
        Category::MovableContainer => "movable_container",
    }
}

/// The symbolic states of `o` that apply to it: booleans for the states its abilities allow
/// (or that currently hold), substance name lists when non-empty.
pub fn object_states(es: &EpisodeStatic, st: &SimState, o: ObjId) -> Map<String, Value> {
    let s = &es.objs[o as usize];
    let ab = &s.abilities;
    let x = st.st(o);
    let mut m = Map::new();
    if s.kind == ObjKind::Floor {
        if x.covered != 0 {
            m.insert("covered".into(), substance_list(es, x.covered));
        }
        return m;
    }
    let mut b = |key: &str, applies: bool, value: bool| {
        if applies || value {
            m.insert(key.into(), Value::Bool(value));
        }
    };
    b("open", ab.openable, x.has(flags::OPEN));
    b("toggled_on", ab.toggleable, x.has(flags::TOGGLED_ON));
    b("cooked", ab.cookable, x.has(flags::COOKED));
    b("burnt", ab.cookable, x.has(flags::BURNT));
    b("frozen", ab.freezable, x.frozen());
    b("hot", ab.heatable, x.hot());
    b("sliced", ab.sliceable, x.has(flags::SLICED));
    b("broken", false, x.has(flags::BROKEN));
    for (key, mask) in [
        ("covered", x.covered),
        ("saturated", x.saturated),
        ("filled", x.filled),
        ("contains", x.contains),
    ] {
        if mask != 0 {
            m.insert(key.into(), substance_list(es, mask));
        }
    }
    m
}

/// The scene graph of a snapshot:
/// `{"agent": {"room", "held", "pose": {"x", "y", "yaw"}}, "objects": [{"name", "category",
/// "kind", "room", "states"}], "relations": [[a, rel, b]], "rooms": [{"name", "kind"}]}`.
/// Objects are in episode order, relations as in [`relations`]; the output is a pure function
/// of the inputs.
pub fn scene_graph(es: &EpisodeStatic, st: &SimState) -> Value {
    let objects: Vec<Value> = (0..es.objs.len() as ObjId)
        .map(|o| {
            object_entry(
                es,
                o,
                object_room(es, st, o),
                object_states(es, st, o),
                None,
            )
        })
        .collect();
    let relations: Vec<[String; 3]> = relations(es, st);
    graph_json(es, st, objects, relations)
}

/// The scene graph built from what the robot has seen ([`ObservationMemory`]), not from the
/// world: the same shape as [`scene_graph`], each object entry with a `last_seen_step` (null for
/// a fixture or floor never seen, whose `states` are then empty). Never-seen movables are left
/// out; a movable found missing from where it was seen has `room: null`. Rooms, fixtures and
/// floors come from the prior map; relations are those last seen; the agent entry is the robot's
/// own (true) pose and hand.
pub fn observed_scene_graph(es: &EpisodeStatic, st: &SimState, mem: &ObservationMemory) -> Value {
    let snap = mem.snapshot(st);
    let listed: Vec<bool> = mem
        .objs
        .iter()
        .zip(&es.objs)
        .map(|(e, s)| s.kind != ObjKind::Movable || e.last_seen_step.is_some())
        .collect();
    let name = |o: ObjId| es.objs[o as usize].name.clone();
    let mut objects = vec![];
    let mut rels = vec![];
    for (o, e) in mem.objs.iter().enumerate() {
        if !listed[o] {
            continue;
        }
        let id = o as ObjId;
        let states = if e.last_seen_step.is_some() {
            object_states(es, &snap, id)
        } else {
            Map::new()
        };
        objects.push(object_entry(es, id, e.room, states, Some(e.last_seen_step)));
        for &(r, b) in &e.relations {
            if listed[b as usize] {
                rels.push([name(id), r.to_string(), name(b)]);
            }
        }
    }
    graph_json(es, st, objects, rels)
}

fn room_name(es: &EpisodeStatic, r: Option<usize>) -> Value {
    r.and_then(|r| es.scene.rooms.get(r))
        .map_or(Value::Null, |r| Value::String(r.name.clone()))
}

/// One object entry; `last_seen` adds the `last_seen_step` key (observed graphs).
fn object_entry(
    es: &EpisodeStatic,
    o: ObjId,
    room: Option<usize>,
    states: Map<String, Value>,
    last_seen: Option<Option<u32>>,
) -> Value {
    let s = &es.objs[o as usize];
    let mut m = Map::new();
    m.insert("name".into(), Value::String(s.name.clone()));
    m.insert("category".into(), Value::String(s.synset.clone()));
    m.insert("kind".into(), Value::String(kind_name(es, o).into()));
    m.insert("room".into(), room_name(es, room));
    m.insert("states".into(), Value::Object(states));
    if let Some(seen) = last_seen {
        m.insert(
            "last_seen_step".into(),
            seen.map_or(Value::Null, Value::from),
        );
    }
    Value::Object(m)
}

/// The graph's top level around its objects and relations; rooms and agent from the floor plan
/// and the robot's own state.
fn graph_json(
    es: &EpisodeStatic,
    st: &SimState,
    objects: Vec<Value>,
    relations: Vec<[String; 3]>,
) -> Value {
    let rooms: Vec<Value> = es
        .scene
        .rooms
        .iter()
        .map(|r| json!({"name": r.name, "kind": r.kind}))
        .collect();
    let relations: Vec<Value> = relations
        .into_iter()
        .map(|t| Value::Array(t.into_iter().map(Value::String).collect()))
        .collect();
    let r = &st.robot;
    let held = r
        .held
        .and_then(|h| es.objs.get(h as usize))
        .map_or(Value::Null, |s| Value::String(s.name.clone()));
    let mut agent = Map::new();
    agent.insert("room".into(), room_name(es, room_at(es, r.x, r.y)));
    agent.insert("held".into(), held);
    agent.insert(
        "pose".into(),
        json!({"x": round2(r.x), "y": round2(r.y), "yaw": round2(r.yaw)}),
    );
    let mut top = Map::new();
    top.insert("rooms".into(), Value::Array(rooms));
    top.insert("objects".into(), Value::Array(objects));
    top.insert("relations".into(), Value::Array(relations));
    top.insert("agent".into(), Value::Object(agent));
    Value::Object(top)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixture;
    use dynaplan_core::geom::Pose;
    use dynaplan_core::state::hand_point;

    fn has(rels: &[[String; 3]], a: &str, r: &str, b: &str) -> bool {
        rels.iter().any(|t| t[0] == a && t[1] == r && t[2] == b)
    }

    #[test]
    fn placed_object_is_ontop_its_support_and_fixtures_not_on_floors() {
        let (es, st) = fixture::episode();
        let o = fixture::movable(&es);
        let s = st.support_of(&es, o).expect("placed on something");
        let rels = relations(&es, &st);
        let name = |i: ObjId| es.objs[i as usize].name.as_str();
        assert!(has(&rels, name(o), "ontop", name(s)), "{rels:?}");
        assert!(
            !rels
                .iter()
                .any(|t| t[1] == "ontop" && t[2].starts_with("floor.n.01")),
            "no fixture-on-floor noise: {rels:?}"
        );
        // Every listed triple holds.
        for t in &rels {
            let a = es.by_name[&t[0]];
            let b = es.by_name[&t[2]];
            let holds = match t[1].as_str() {
                "ontop" => st.on_top(&es, a, b),
                "inside" => st.inside(&es, a, b),
                "nextto" => st.next_to(&es, a, b),
                r => panic!("unknown relation {r}"),
            };
            assert!(holds, "{t:?}");
        }
    }

    #[test]
    fn movable_on_the_floor_is_listed_with_the_floor() {
        let (es, mut st) = fixture::episode();
        let o = fixture::movable(&es);
        let floor = fixture::find(&es, |s| s.kind == ObjKind::Floor && s.room == Some(0));
        let r = &es.scene.rooms[0];
        let (x, y) = ((r.min.0 + r.max.0) / 2.0, (r.min.1 + r.max.1) / 2.0);
        st.objs[o as usize].pose = Pose::at(x, y, es.objs[o as usize].half.z);
        let rels = relations(&es, &st);
        assert!(
            has(
                &rels,
                &es.objs[o as usize].name,
                "ontop",
                &es.objs[floor as usize].name
            ),
            "{rels:?}"
        );
    }

    #[test]
    fn held_object_is_the_agents_and_in_no_relation() {
        let (es, mut st) = fixture::episode();
        let o = fixture::movable(&es);
        let name = es.objs[o as usize].name.clone();
        st.robot.held = Some(o);
        let p = hand_point(&st.robot, &es.robot);
        st.objs[o as usize].pose = Pose::at(p.x, p.y, p.z);
        let g = scene_graph(&es, &st);
        assert_eq!(g["agent"]["held"], Value::String(name.clone()));
        assert_eq!(g["agent"]["room"], g["objects"][o as usize]["room"]);
        assert!(
            !relations(&es, &st)
                .iter()
                .any(|t| t[0] == name || t[2] == name)
        );
    }

    #[test]
    fn states_follow_flags_and_substances() {
        let (es, mut st) = fixture::episode();
        let fridge = fixture::synset(&es, "electric_refrigerator.n.01");
        let g = scene_graph(&es, &st);
        assert_eq!(g["objects"][fridge as usize]["states"]["open"], false);
        st.st_mut(fridge).set(flags::OPEN, true);
        st.st_mut(fridge).covered = 1;
        let g = scene_graph(&es, &st);
        let states = &g["objects"][fridge as usize]["states"];
        assert_eq!(states["open"], true);
        assert_eq!(
            states["covered"][0],
            Value::String(es.substance_names[0].clone())
        );
        assert_eq!(g["objects"][fridge as usize]["kind"], "appliance");
        assert_eq!(g["rooms"].as_array().unwrap().len(), es.scene.rooms.len());
    }

    #[test]
    fn observed_graph_lists_what_was_seen_and_the_prior_map() {
        use crate::observe::{ObservationMemory, visible};
        let (es, mut st) = fixture::episode();
        let r = &es.scene.rooms[0];
        st.robot.x = (r.min.0 + r.max.0) / 2.0;
        st.robot.y = (r.min.1 + r.max.1) / 2.0;
        let mem = ObservationMemory::observed(&es, &st, 0);
        let g = observed_scene_graph(&es, &st, &mem);
        let truth = scene_graph(&es, &st);
        assert_eq!(g["rooms"], truth["rooms"]);
        assert_eq!(g["agent"], truth["agent"]);
        let vis = visible(&es, &st);
        let listed: Vec<&str> = g["objects"]
            .as_array()
            .unwrap()
            .iter()
            .map(|o| o["name"].as_str().unwrap())
            .collect();
        for (o, s) in es.objs.iter().enumerate() {
            let e = g["objects"]
                .as_array()
                .unwrap()
                .iter()
                .find(|e| e["name"] == s.name.as_str());
            match (s.kind, vis[o]) {
                (_, true) => {
                    let e = e.expect("seen objects are listed");
                    assert_eq!(e["last_seen_step"], 0);
                    assert_eq!(*e, {
                        let mut t = truth["objects"][o].clone();
                        t["last_seen_step"] = 0.into();
                        t
                    });
                }
                (ObjKind::Movable, false) => assert!(e.is_none(), "{} unseen", s.name),
                (_, false) => {
                    let e = e.expect("prior map");
                    assert_eq!(e["last_seen_step"], Value::Null);
                    assert_eq!(e["states"], json!({}));
                    assert_eq!(e["room"], truth["objects"][o]["room"]);
                }
            }
        }
        // Only relations between listed objects, each of them true now.
        for t in g["relations"].as_array().unwrap() {
            assert!(listed.contains(&t[0].as_str().unwrap()));
            assert!(listed.contains(&t[2].as_str().unwrap()));
            assert!(truth["relations"].as_array().unwrap().contains(t), "{t}");
        }
    }

    #[test]
    fn graph_is_a_pure_function_of_the_state() {
        let (es, st) = fixture::episode();
        let a = scene_graph(&es, &st).to_string();
        let b = scene_graph(&es, &st.clone()).to_string();
        assert_eq!(a, b);
        let g = scene_graph(&es, &st);
        let mut keys: Vec<&str> = g.as_object().unwrap().keys().map(|k| k.as_str()).collect();
        keys.sort_unstable();
        assert_eq!(keys, ["agent", "objects", "relations", "rooms"]);
    }
}
