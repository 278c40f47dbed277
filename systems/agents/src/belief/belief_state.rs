//! The believed world: observations parsed from the context, the prior over unseen objects, and edits of the believed state.

use super::*;

/// One object entry of the scene graph.
#[derive(Clone, Debug)]
pub(crate) struct ObjObs<'a> {
    pub(crate) id: ObjId,
    pub(crate) states: Option<&'a serde_json::Map<String, Value>>,
    pub(crate) last_seen: Option<u32>,
}

/// The scene graph as the planner reads it (unknown names and malformed entries are skipped).
#[derive(Clone, Debug, Default)]
pub(crate) struct GraphObs<'a> {
    pub(crate) objects: Vec<ObjObs<'a>>,
    /// `[a, rel, b]` with rel `ontop` or `inside`.
    pub(crate) relations: Vec<(ObjId, bool, ObjId)>,
    pub(crate) agent_room: Option<usize>,
    pub(crate) agent_pose: Option<(f32, f32, f32)>,
}

pub(crate) fn parse_graph<'a>(es: &EpisodeStatic, g: &'a Value) -> Option<GraphObs<'a>> {
    let g = g.as_object()?;
    let id = |v: &Value| v.as_str().and_then(|n| es.by_name.get(n).copied());
    let mut out = GraphObs::default();
    for o in g
        .get("objects")
        .and_then(Value::as_array)
        .into_iter()
        .flatten()
    {
        let Some(i) = o.get("name").and_then(id) else {
            continue;
        };
        out.objects.push(ObjObs {
            id: i,
            states: o.get("states").and_then(Value::as_object),
            last_seen: o
                .get("last_seen_step")
                .and_then(Value::as_u64)
                .map(|s| s as u32),
        });
    }
    for r in g
        .get("relations")
        .and_then(Value::as_array)
        .into_iter()
        .flatten()
    {
        let Some(t) = r.as_array().filter(|t| t.len() == 3) else {
            continue;
        };
        let inside = match t[1].as_str() {
            Some("inside") => true,
            Some("ontop") => false,
            _ => continue,
        };
        if let (Some(a), Some(b)) = (id(&t[0]), id(&t[2])) {
            out.relations.push((a, inside, b));
        }
    }
    if let Some(agent) = g.get("agent") {
        out.agent_room = agent
            .get("room")
            .and_then(Value::as_str)
            .and_then(|r| es.scene.rooms.iter().position(|x| x.name == r));
        let p = &agent["pose"];
        if let (Some(x), Some(y), Some(yaw)) = (p["x"].as_f64(), p["y"].as_f64(), p["yaw"].as_f64())
        {
            out.agent_pose = Some((x as f32, y as f32, yaw as f32));
        }
    }
    Some(out)
}

/// The outcome of one executed step, from the history tail.
#[derive(Clone, Debug)]
pub(crate) struct StepObs {
    pub(crate) action: String,
    pub(crate) status: String,
    pub(crate) reason: Option<String>,
    pub(crate) message: String,
}

pub(crate) fn history_entry(ctx: &Value, step: u32) -> Option<StepObs> {
    ctx["execution_history_tail"]
        .as_array()?
        .iter()
        .find(|e| e["step"].as_u64() == Some(step as u64))
        .map(|e| StepObs {
            action: e["action"].as_str().unwrap_or("").to_string(),
            status: e["status"].as_str().unwrap_or("").to_string(),
            reason: e["reason"].as_str().map(str::to_string),
            message: e["message"].as_str().unwrap_or("").to_string(),
        })
}

// ---------------------------------------------------------------------------------------------
// The belief's geometry.

pub(crate) fn name(es: &EpisodeStatic, o: ObjId) -> &str {
    &es.objs[o as usize].name
}

pub(crate) fn is_movable(es: &EpisodeStatic, o: ObjId) -> bool {
    es.objs[o as usize].kind == ObjKind::Movable
}

/// Where an unlocated movable waits: far outside every room and under the floor, each at its
/// own spot (so unlocated objects are in no relation with anything).
pub(crate) fn parked(o: ObjId) -> Pose {
    Pose::at(-1000.0 - 5.0 * o as f32, -1000.0, -10.0)
}

/// The prior: the floor plan's fixtures and floors, states unknown (ambient, closed, off),
/// movables parked, the robot on the first free cell of the main free-space component.
pub(crate) fn prior(es: &EpisodeStatic) -> (SimState, Vec<bool>) {
    let mut objs = Vec::with_capacity(es.objs.len());
    let mut located = Vec::with_capacity(es.objs.len());
    for (i, s) in es.objs.iter().enumerate() {
        let pose = match s.kind {
            ObjKind::Fixture if i < es.scene.fixtures.len() => {
                dynaplan_core::variant::fixture_pose(&es.scene, i)
            }
            ObjKind::Floor => {
                let r = &es.scene.rooms[s.room.unwrap_or(0)];
                Pose::at((r.min.0 + r.max.0) / 2.0, (r.min.1 + r.max.1) / 2.0, -0.025)
            }
            _ => parked(i as ObjId),
        };
        located.push(s.kind != ObjKind::Movable);
        objs.push(dynaplan_core::state::ObjDyn {
            pose,
            state: ObjectState::ambient(),
        });
    }
    let mut robot = RobotState::default();
    'rooms: for r in &es.scene.rooms {
        for c in es.nav.free_cells_in(r.min.0, r.min.1, r.max.0, r.max.1) {
            if es.nav.in_main(c) {
                let (x, y) = es.nav.center(c);
                robot.x = x;
                robot.y = y;
                break 'rooms;
            }
        }
    }
    (
        SimState {
            objs,
            robot,
            ticks: 0,
        },
        located,
    )
}

/// Put `o` on (or inside) `dest` in the belief: the first free spot that the robot can reach
/// from somewhere, else the first free spot, else the middle of the top or the cavity.
pub(crate) fn place_at(es: &EpisodeStatic, st: &mut SimState, o: ObjId, dest: ObjId, inside: bool) {
    st.objs[o as usize].pose = parked(o);
    if st.robot.held == Some(o) {
        st.robot.held = None;
    }
    let half = es.objs[o as usize].half;
    let spots = place::free_spots(st, es, dest, o, inside);
    let reachable = spots.iter().find(|p| {
        let top = Vec3::new(p.pos.x, p.pos.y, p.pos.z + half.z);
        let probe = Aabb {
            min: top - Vec3::new(0.02, 0.02, 0.02),
            max: top + Vec3::new(0.02, 0.02, 0.0),
        };
        es.nav.reachable_from_somewhere(&es.robot, &probe)
    });
    let pose = match reachable.or(spots.first()) {
        Some(p) => *p,
        None => {
            let g = st.geom(es, dest);
            let (region, floor) = match g.interior {
                Some(i) if inside => (i, i.min.z),
                _ => (g.aabb, g.aabb.max.z),
            };
            let c = region.center();
            Pose::at(c.x, c.y, floor + half.z + 0.001)
        }
    };
    st.objs[o as usize].pose = pose;
}

pub(crate) fn hold(es: &EpisodeStatic, st: &mut SimState, o: ObjId) {
    st.robot.held = Some(o);
    let p = hand_point(&st.robot, &es.robot);
    st.objs[o as usize].pose = Pose::at(p.x, p.y, p.z);
}

/// Where the belief has `o`: `Some((dest, inside))`, or None (held, unlocated or loose).
pub(crate) fn believed_place(
    es: &EpisodeStatic,
    st: &SimState,
    located: &[bool],
    o: ObjId,
) -> Option<(ObjId, bool)> {
    if !located[o as usize] || st.is_held(o) {
        return None;
    }
    st.container_of(es, o)
        .map(|c| (c, true))
        .or_else(|| st.support_of(es, o).map(|s| (s, false)))
}

pub(crate) fn place_text(es: &EpisodeStatic, p: (ObjId, bool)) -> String {
    format!("{} {}", if p.1 { "inside" } else { "on" }, name(es, p.0))
}

/// Set the states an entry lists; returns the changes worth telling (open, on/off).
pub(crate) fn apply_states(
    es: &EpisodeStatic,
    st: &mut SimState,
    o: ObjId,
    m: &serde_json::Map<String, Value>,
) -> Vec<String> {
    let mut changes = vec![];
    let sub_mask = |v: &Value| -> u16 {
        v.as_array()
            .into_iter()
            .flatten()
            .filter_map(Value::as_str)
            .filter_map(|n| {
                es.substance_names
                    .iter()
                    .position(|s| s == n)
                    .or_else(|| es.substances.iter().position(|s| s == n))
            })
            .fold(0u16, |m, i| m | (1 << i))
    };
    let s = st.st_mut(o);
    for (key, flag) in [
        ("open", flags::OPEN),
        ("toggled_on", flags::TOGGLED_ON),
        ("cooked", flags::COOKED),
        ("burnt", flags::BURNT),
        ("sliced", flags::SLICED),
        ("broken", flags::BROKEN),
    ] {
        if let Some(v) = m.get(key).and_then(Value::as_bool)
            && s.has(flag) != v
        {
            s.set(flag, v);
            let word = match (key, v) {
                ("open", true) => "open",
                ("open", false) => "closed",
                ("toggled_on", true) => "on",
                ("toggled_on", false) => "off",
                _ => "",
            };
            if !word.is_empty() {
                changes.push(format!("{} is {word}", name(es, o)));
            }
        }
    }
    if let Some(v) = m.get("frozen").and_then(Value::as_bool)
        && s.frozen() != v
    {
        s.temperature = if v { -18.0 } else { 5.0 };
    }
    if let Some(v) = m.get("hot").and_then(Value::as_bool)
        && s.hot() != v
    {
        s.temperature = if v { 70.0 } else { AMBIENT_C };
    }
    s.covered = m.get("covered").map_or(0, sub_mask);
    s.saturated = m.get("saturated").map_or(0, sub_mask);
    s.filled = m.get("filled").map_or(0, sub_mask);
    s.contains = m.get("contains").map_or(0, sub_mask);
    changes
}

// ---------------------------------------------------------------------------------------------
// The decision.
