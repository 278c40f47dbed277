//! The `belief` planner: a MeHLP stand-in that decides only from its context JSON.
//!
//! A decision is the pure function [`decide`]: `(static data, context JSON, own memory) ->
//! (proposal, new memory)`. The static data are the episode's [`EpisodeStatic`] minus anything
//! about state: object names, sizes and abilities, the scene's fixture layout (the prior
//! floor-plan map), the free-space grid, the robot model, the goal and the safety conditions.
//! The BDDL `:init` (the true initial state) is never read. The ECS system [`decide_belief`]
//! queries no true-world component (`Kernel`, `WorldPose`, `ObjectState`, `RobotState`): it
//! hands the context JSON and the planner's memory to [`decide`] and stores what comes back.
//!
//! The belief is a symbolic [`SimState`] the planner builds itself: fixtures and floors where
//! the floor plan puts them, their states unknown until observed (assumed closed and off);
//! movables parked out of the world until something places them. From the context it reads:
//! - `scene_graph` (when present): each listed movable is placed on or in its observed support
//!   with the core's placement helpers (a free spot on the support's top or in the container's
//!   cavity), states are copied from the listed booleans and substance lists, the agent pose and
//!   room are taken as observed. Entries older (`last_seen_step`) than the planner's own last
//!   action on an object are not allowed to overwrite its prediction.
//! - `current_hand_state`: always trusted.
//! - `execution_history_tail` (episodic memory): the outcome of its last proposal. A failure
//!   rolls the prediction back (and a "X is inside C, which is closed" message places X in C);
//!   an action executed instead of the proposal (the guard's) is applied to the rolled-back
//!   belief; repeated failures on an object make its believed location doubtful, so it is
//!   forgotten and searched for again.
//! - `nearby_task_objects`: a task object in reach that the belief has not located is taken to
//!   be in the nearest container in reach (if the scene graph, which would show it otherwise,
//!   does not list it) or on the nearest fixture.
//!
//! The primitives run symbolically on the belief are its transition model, and
//! [`oracle::plan`] on the belief is its planner. When no plan exists because a task object is
//! unknown, it explores: opens closed containers in reach it has not looked into (closing them
//! again when a termination-safety condition needs it), then visits rooms it has not seen (or,
//! without the scene graph, fixtures it has not stood at), then containers elsewhere.
//!
//! Every rationale is built from what it observed and planned: after a failure or a changed
//! observation it names what happened and what changed, then the revised next step; otherwise
//! the goal literal or safety obligation the step serves.
//!
//! With `noise > 0` it replaces the planned action by a random plausible one at that rate; those
//! proposals carry the source [`NOISE_SOURCE`] (the error source that gives DynaGuard work).

use crate::context::PlannerContext;
use crate::oracle;
use bevy_ecs::prelude::*;
use dynaplan_core::place;
use dynaplan_core::prelude::*;
use dynaplan_core::rng::{Rng, stream};
use dynaplan_core::state::{AMBIENT_C, hand_point};
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet, VecDeque};

/// Source of a planned (or exploring) proposal.
pub const SOURCE: &str = "belief";
/// Source of a random (noise) proposal.
pub const NOISE_SOURCE: &str = "belief:noise";

/// Confidence of a plan step on an unchanged belief (exact in f32, prints as 0.75).
pub const CONF_PLAN: f32 = 0.75;
/// Confidence after a surprise, while exploring, or of a hypothesis (prints as 0.5).
pub const CONF_REVISED: f32 = 0.5;
/// Confidence of a random action or of waiting without a plan (prints as 0.25).
pub const CONF_LOW: f32 = 0.25;

/// Search limits while some task object is unlocated.
const SEARCH_UNLOCATED: oracle::SearchLimits = oracle::SearchLimits {
    max_depth: 30,
    max_nodes: 20_000,
};

/// The planner component: noise rate and the planner's own memory.
#[derive(Component, Clone, Debug)]
pub struct BeliefPlanner {
    pub noise: f32,
    pub memory: BeliefMemory,
}

impl BeliefPlanner {
    pub fn new(noise: f32) -> Self {
        Self {
            noise,
            memory: BeliefMemory::default(),
        }
    }
}

/// What the planner remembers between decisions: its belief, what it did and expected, what it
/// has seen and searched.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BeliefMemory {
    /// The believed world (None before the first decision).
    pub belief: Option<SimState>,
    /// Whether the belief has located each object (fixtures and floors always; movables once
    /// observed, held, inferred or predicted).
    pub located: Vec<bool>,
    /// Belief before the last proposal's predicted effect (rolled back on failure).
    before_last: Option<(SimState, Vec<bool>)>,
    /// Remaining plan.
    plan: VecDeque<Action>,
    /// The last proposal: step it was made for, the action, whether it was random.
    last: Option<(u32, Action, bool)>,
    /// Abstract key the belief had right after the last prediction.
    expected_key: Option<u64>,
    /// Step of the planner's last action naming each object.
    touched: BTreeMap<ObjId, u32>,
    /// Rooms seen (by index).
    pub visited_rooms: BTreeSet<usize>,
    /// Fixtures the robot has stood within reach of.
    pub stood_near: BTreeSet<ObjId>,
    /// Containers it has looked into (opened or seen open).
    pub looked_into: BTreeSet<ObjId>,
    /// Exploration targets that could not be reached.
    unreachable: BTreeSet<ObjId>,
    /// A container opened only to look inside, and whether it was closed before.
    opened_to_look: Option<ObjId>,
    /// Failures per object since it was last seen.
    doubt: BTreeMap<ObjId, u32>,
    /// Step at which a believed location was given up (stale entries up to it are ignored).
    lost_at: BTreeMap<ObjId, u32>,
    /// Whether the belief's robot pose comes from an observation or a predicted navigation
    /// (before either, it is an arbitrary free cell).
    pose_known: bool,
    /// Its own random stream (noise), seeded from the run seed and episode index.
    rng: Option<Rng>,
    /// Number of plan searches run.
    pub searches: u32,
}

impl BeliefMemory {
    /// Memory with the planner's random stream for episode `index` of a run.
    pub fn seeded(run_seed: u64, index: u64) -> Self {
        Self {
            rng: Some(Rng::new(run_seed, index, stream::PLANNER)),
            ..Default::default()
        }
    }
}

/// Decide for every belief-planner episode whose context is ready. The query reaches the
/// episode's bookkeeping, its static data and its context only: no true-world component.
#[allow(clippy::type_complexity)]
pub fn decide_belief(
    registry: Res<PrimitiveRegistry>,
    mut episodes: Query<(
        &mut Episode,
        &EpisodeData,
        &PlannerContext,
        &mut PendingProposal,
        &mut BeliefPlanner,
    )>,
) {
    for (mut ep, data, ctx, mut prop, mut bp) in &mut episodes {
        if ep.phase != Phase::NeedsDecision || ctx.step != Some(ep.step) {
            continue;
        }
        if bp.memory.rng.is_none() {
            bp.memory.rng = Some(Rng::new(ep.run_seed, ep.index, stream::PLANNER));
        }
        let noise = bp.noise;
        let (proposal, memory) = decide(&registry, &data.0, &ctx.json, ep.step, noise, &bp.memory);
        bp.memory = memory;
        prop.0 = Some(proposal);
        ep.phase = Phase::Proposed;
    }
}

// ---------------------------------------------------------------------------------------------
// Reading the context.

/// One object entry of the scene graph.
#[derive(Clone, Debug)]
struct ObjObs<'a> {
    id: ObjId,
    states: Option<&'a serde_json::Map<String, Value>>,
    last_seen: Option<u32>,
}

/// The scene graph as the planner reads it (unknown names and malformed entries are skipped).
#[derive(Clone, Debug, Default)]
struct GraphObs<'a> {
    objects: Vec<ObjObs<'a>>,
    /// `[a, rel, b]` with rel `ontop` or `inside`.
    relations: Vec<(ObjId, bool, ObjId)>,
    agent_room: Option<usize>,
    agent_pose: Option<(f32, f32, f32)>,
}

fn parse_graph<'a>(es: &EpisodeStatic, g: &'a Value) -> Option<GraphObs<'a>> {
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
struct StepObs {
    action: String,
    status: String,
    reason: Option<String>,
    message: String,
}

fn history_entry(ctx: &Value, step: u32) -> Option<StepObs> {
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

fn name(es: &EpisodeStatic, o: ObjId) -> &str {
    &es.objs[o as usize].name
}

fn is_movable(es: &EpisodeStatic, o: ObjId) -> bool {
    es.objs[o as usize].kind == ObjKind::Movable
}

/// Where an unlocated movable waits: far outside every room and under the floor, each at its
/// own spot (so unlocated objects are in no relation with anything).
fn parked(o: ObjId) -> Pose {
    Pose::at(-1000.0 - 5.0 * o as f32, -1000.0, -10.0)
}

/// The prior: the floor plan's fixtures and floors, states unknown (ambient, closed, off),
/// movables parked, the robot on the first free cell of the main free-space component.
fn prior(es: &EpisodeStatic) -> (SimState, Vec<bool>) {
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
fn place_at(es: &EpisodeStatic, st: &mut SimState, o: ObjId, dest: ObjId, inside: bool) {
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

fn hold(es: &EpisodeStatic, st: &mut SimState, o: ObjId) {
    st.robot.held = Some(o);
    let p = hand_point(&st.robot, &es.robot);
    st.objs[o as usize].pose = Pose::at(p.x, p.y, p.z);
}

/// Where the belief has `o`: `Some((dest, inside))`, or None (held, unlocated or loose).
fn believed_place(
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

fn place_text(es: &EpisodeStatic, p: (ObjId, bool)) -> String {
    format!("{} {}", if p.1 { "inside" } else { "on" }, name(es, p.0))
}

/// Set the states an entry lists; returns the changes worth telling (open, on/off).
fn apply_states(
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

struct Work<'a> {
    reg: &'a PrimitiveRegistry,
    es: &'a EpisodeStatic,
    st: SimState,
    located: Vec<bool>,
    /// What happened since the last decision, in words (for the rationale).
    events: Vec<String>,
    /// Whether the belief changed in a way the plan did not predict.
    surprised: bool,
}

/// One decision: the proposal for the context `ctx` (built for step `step`) and the planner's
/// memory after it. A pure function of its arguments.
pub fn decide(
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    ctx: &Value,
    step: u32,
    noise: f32,
    memory: &BeliefMemory,
) -> (Proposal, BeliefMemory) {
    let mut mem = memory.clone();
    let (st, located) = match (mem.belief.take(), mem.located.len() == es.objs.len()) {
        (Some(b), true) => (b, std::mem::take(&mut mem.located)),
        _ => prior(es),
    };
    let mut w = Work {
        reg,
        es,
        st,
        located,
        events: vec![],
        surprised: false,
    };
    reconcile_last_step(&mut w, &mut mem, ctx);
    observe_hand(&mut w, ctx);
    let graph = parse_graph(es, &ctx["scene_graph"]);
    if let Some(g) = &graph {
        observe_graph(&mut w, &mut mem, g);
    }
    // Where it stands now.
    let room = graph.as_ref().and_then(|g| g.agent_room).or_else(|| {
        mem.pose_known
            .then(|| dynaplan_memory::graph::room_at(es, w.st.robot.x, w.st.robot.y))
            .flatten()
    });
    if let Some(r) = room {
        mem.visited_rooms.insert(r);
    }
    if mem.pose_known {
        observe_nearby(&mut w, &mut mem, ctx, graph.is_some());
    }
    for o in 0..es.objs.len() as ObjId {
        if mem.pose_known
            && es.objs[o as usize].kind == ObjKind::Fixture
            && es.robot.reaches(&w.st.robot, &w.st.aabb(es, o))
        {
            mem.stood_near.insert(o);
            if graph.is_some() && w.st.st(o).has(flags::OPEN) {
                mem.looked_into.insert(o);
            }
        }
    }
    if mem
        .expected_key
        .is_some_and(|k| k != oracle::abstract_key(es, &w.st))
    {
        w.surprised = true;
    }

    let rng = mem
        .rng
        .get_or_insert_with(|| Rng::new(0, 0, stream::PLANNER));
    let noisy = noise > 0.0 && rng.chance(noise);
    let (action, rationale, confidence, source) = if noisy {
        let a = random_action(reg, es, &w.st, rng);
        let r = format!("{}trying {a} at random, not from my plan", lead(&w.events));
        mem.plan.clear();
        (a, r, CONF_LOW, NOISE_SOURCE)
    } else {
        let (a, r, c) = next_step(&mut w, &mut mem, graph.is_some());
        (a, r, c, SOURCE)
    };

    // Predict the effect on the belief.
    mem.before_last = Some((w.st.clone(), w.located.clone()));
    {
        let mut ex = Exec {
            st: &mut w.st,
            es,
            mode: ExecMode::Symbolic,
        };
        let out = reg.run(&mut ex, &action);
        if out.is_ok() && action.primitive == "NAVIGATE_TO" {
            mem.pose_known = true;
        }
        if out.is_ok() {
            for a in &action.args {
                if let Some(&o) = es.by_name.get(a) {
                    mem.touched.insert(o, step);
                    if w.st.is_held(o) {
                        w.located[o as usize] = true;
                    }
                }
            }
        }
    }
    mem.expected_key = Some(oracle::abstract_key(es, &w.st));
    mem.last = Some((step, action.clone(), noisy));
    mem.belief = Some(w.st);
    mem.located = w.located;
    (
        Proposal {
            action: Ok(action),
            rationale,
            confidence,
            source: source.into(),
        },
        mem,
    )
}

/// "what happened. " prefix of a rationale.
fn lead(events: &[String]) -> String {
    if events.is_empty() {
        String::new()
    } else {
        let mut s = events.join("; ");
        if let Some(c) = s.get(..1) {
            let up = c.to_uppercase();
            s.replace_range(..1, &up);
        }
        format!("{s}. ")
    }
}

fn verb(primitive: &str) -> String {
    match primitive {
        "NAVIGATE_TO" => "navigation to".into(),
        "GRASP" => "grasp of".into(),
        "PLACE_ON_TOP" | "PLACE_INSIDE" => "placement of".into(),
        "OPEN" => "opening of".into(),
        "CLOSE" => "closing of".into(),
        "TOGGLE_ON" => "switching on of".into(),
        "TOGGLE_OFF" => "switching off of".into(),
        p => format!("{} of", p.to_lowercase().replace('_', " ")),
    }
}

/// Compare the last proposal with what the history says was executed; roll back on failure.
fn reconcile_last_step(w: &mut Work<'_>, mem: &mut BeliefMemory, ctx: &Value) {
    let Some((step, proposed, _)) = mem.last.clone() else {
        return;
    };
    // The step record of a decision made at step s carries step s + 1.
    let Some(h) = history_entry(ctx, step + 1) else {
        // No episodic memory: the prediction stands.
        return;
    };
    let es = w.es;
    let failed = h.status == "Failure";
    let executed = Action::parse(&h.action);
    let replaced = executed.as_ref().is_some_and(|a| *a != proposed);
    if failed || replaced {
        if let Some((b, l)) = mem.before_last.take() {
            w.st = b;
            w.located = l;
        }
        mem.plan.clear();
        w.surprised = true;
    }
    if replaced && let Some(a) = &executed {
        w.events
            .push(format!("{a} was executed instead of my {proposed}"));
        if !failed {
            let mut ex = Exec {
                st: &mut w.st,
                es,
                mode: ExecMode::Symbolic,
            };
            w.reg.run(&mut ex, a);
        }
    }
    let subject = executed.as_ref().unwrap_or(&proposed);
    if failed {
        let args: Vec<&str> = subject.args.iter().map(String::as_str).collect();
        let mut what = format!(
            "the {} {} failed ({}: {})",
            verb(&subject.primitive),
            args.join(" and "),
            h.reason.as_deref().unwrap_or("no reason"),
            h.message
        );
        // "X is inside C, which is closed; open it first": the message tells where X is.
        if let Some((x, rest)) = h.message.split_once(" is inside ")
            && let Some((c, _)) = rest.split_once(", which is closed")
            && let (Some(&xo), Some(&co)) = (es.by_name.get(x), es.by_name.get(c))
            && is_movable(es, xo)
        {
            if believed_place(es, &w.st, &w.located, xo) != Some((co, true)) {
                place_at(es, &mut w.st, xo, co, true);
                w.located[xo as usize] = true;
            }
            w.st.st_mut(co).set(flags::OPEN, false);
            what.push_str(&format!("; so {x} is inside the closed {c}"));
        } else {
            // Where the objects it named are now believed to be.
            for a in &subject.args {
                let Some(&o) = es.by_name.get(a) else {
                    continue;
                };
                if !is_movable(es, o) {
                    continue;
                }
                if h.reason.as_deref() == Some("OUT_OF_RANGE") {
                    // Where it stands, not where the object is, was wrong.
                    if let Some(p) = believed_place(es, &w.st, &w.located, o) {
                        what.push_str(&format!("; {a} is still {}", place_text(es, p)));
                    }
                    continue;
                }
                let n = mem.doubt.entry(o).or_insert(0);
                *n += 1;
                if *n >= 2 {
                    // Failed twice where I believed it: forget the location and search.
                    let had = believed_place(es, &w.st, &w.located, o);
                    w.st.objs[o as usize].pose = parked(o);
                    w.located[o as usize] = false;
                    mem.lost_at.insert(o, step + 1);
                    mem.doubt.remove(&o);
                    match had {
                        Some(p) => what.push_str(&format!(
                            "; twice now, so {a} is probably no longer {}",
                            place_text(es, p)
                        )),
                        None => what.push_str(&format!("; I no longer know where {a} is")),
                    }
                } else if w.st.is_held(o) {
                    what.push_str(&format!("; {a} is still in my hand"));
                } else if let Some(p) = believed_place(es, &w.st, &w.located, o) {
                    what.push_str(&format!("; {a} is still {}", place_text(es, p)));
                }
            }
        }
        if subject.primitive == "NAVIGATE_TO"
            && let Some(&t) = subject.args.first().and_then(|a| es.by_name.get(a))
            && !is_movable(es, t)
        {
            mem.unreachable.insert(t);
        }
        w.events.push(what);
    }
}

/// The hand state is always observed.
fn observe_hand(w: &mut Work<'_>, ctx: &Value) {
    let es = w.es;
    let held = ctx["current_hand_state"]["holding"]
        .as_str()
        .and_then(|n| es.by_name.get(n).copied());
    if held == w.st.robot.held {
        return;
    }
    w.surprised = true;
    match (w.st.robot.held, held) {
        (Some(h), None) => {
            // It left the hand: it fell below the hand.
            let hp = hand_point(&w.st.robot, &es.robot);
            w.st.robot.held = None;
            w.st.objs[h as usize].pose = place::drop_pose(&w.st, es, h, hp);
            w.events.push(format!(
                "my hand is empty, but I expected to hold {}",
                name(es, h)
            ));
        }
        (before, Some(o)) => {
            if let Some(h) = before {
                let hp = hand_point(&w.st.robot, &es.robot);
                w.st.robot.held = None;
                w.st.objs[h as usize].pose = place::drop_pose(&w.st, es, h, hp);
            }
            hold(es, &mut w.st, o);
            w.located[o as usize] = true;
            w.events.push(format!("I am holding {}", name(es, o)));
        }
        (None, None) => {}
    }
}

/// Merge the scene graph into the belief.
fn observe_graph(w: &mut Work<'_>, mem: &mut BeliefMemory, g: &GraphObs<'_>) {
    let es = w.es;
    if let Some((x, y, yaw)) = g.agent_pose {
        mem.pose_known = true;
        w.st.robot.x = x;
        w.st.robot.y = y;
        w.st.robot.yaw = yaw;
        if let Some(h) = w.st.robot.held {
            hold(es, &mut w.st, h);
        }
    }
    let fresh = |o: &ObjObs<'_>| {
        let Some(seen) = o.last_seen else {
            return true;
        };
        mem.touched.get(&o.id).is_none_or(|&t| seen >= t)
            && mem.lost_at.get(&o.id).is_none_or(|&l| seen > l)
    };
    // States.
    for o in &g.objects {
        if let Some(m) = o.states
            && fresh(o)
        {
            let changes = apply_states(es, &mut w.st, o.id, m);
            if !changes.is_empty() && mem.last.is_some() {
                let mine = mem.touched.contains_key(&o.id);
                for c in changes {
                    w.events.push(if mine {
                        format!("{c} again, not as I left it")
                    } else {
                        c
                    });
                }
            }
        }
    }
    // Places of movables: supports before what rests on them.
    let mut todo: Vec<(ObjId, (ObjId, bool))> = vec![];
    for o in &g.objects {
        if !is_movable(es, o.id) || w.st.is_held(o.id) || !fresh(o) {
            continue;
        }
        let rels: Vec<(ObjId, bool)> = g
            .relations
            .iter()
            .filter(|r| r.0 == o.id && r.2 != o.id)
            .map(|r| (r.2, r.1))
            .collect();
        // Inside wins over on top; among supports prefer a non-floor one.
        let obs = rels.iter().find(|r| r.1).copied().or_else(|| {
            rels.iter()
                .find(|r| es.objs[r.0 as usize].kind != ObjKind::Floor)
                .or(rels.first())
                .copied()
        });
        if let Some(p) = obs {
            todo.push((o.id, p));
        }
    }
    let depth = |mut o: ObjId| {
        let mut d = 0;
        while let Some(&(_, (s, _))) = todo.iter().find(|t| t.0 == o) {
            d += 1;
            o = s;
            if d > 8 {
                break;
            }
        }
        d
    };
    let mut order: Vec<(usize, ObjId, (ObjId, bool))> =
        todo.iter().map(|&(o, p)| (depth(o), o, p)).collect();
    order.sort_by_key(|t| (t.0, t.1));
    for (_, o, p) in order {
        let was = believed_place(es, &w.st, &w.located, o);
        if was == Some(p) {
            mem.doubt.remove(&o);
            continue;
        }
        place_at(es, &mut w.st, o, p.0, p.1);
        let first = !w.located[o as usize];
        w.located[o as usize] = true;
        mem.doubt.remove(&o);
        if mem.last.is_none() {
            continue;
        }
        w.surprised = true;
        match (first, was) {
            (true, _) => w
                .events
                .push(format!("I see {} {}", name(es, o), place_text(es, p))),
            (false, Some(b)) => w.events.push(format!(
                "{} is {}, not {} as I believed",
                name(es, o),
                place_text(es, p),
                place_text(es, b)
            )),
            (false, None) => w
                .events
                .push(format!("{} is {}", name(es, o), place_text(es, p))),
        }
    }
}

/// Task objects in reach that the belief has not located.
fn observe_nearby(w: &mut Work<'_>, mem: &mut BeliefMemory, ctx: &Value, has_graph: bool) {
    let es = w.es;
    let names: Vec<ObjId> = ctx["nearby_task_objects"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(Value::as_str)
        .filter_map(|n| es.by_name.get(n).copied())
        .collect();
    // Located task objects whose believed spot disagrees with the nearby list: move them to
    // the nearest spot of the same support that agrees (in reach or out of it).
    for o in 0..es.objs.len() as ObjId {
        let s = &es.objs[o as usize];
        if s.kind != ObjKind::Movable || !s.task_object || !w.located[o as usize] || w.st.is_held(o)
        {
            continue;
        }
        let r = w.st.robot;
        let near = names.contains(&o);
        if es.robot.reaches(&r, &w.st.aabb(es, o)) == near {
            continue;
        }
        let Some((dest, inside)) = believed_place(es, &w.st, &w.located, o) else {
            continue;
        };
        let half = s.half;
        let mut spots: Vec<Pose> = place::free_spots(&w.st, es, dest, o, inside)
            .into_iter()
            .filter(|p| es.robot.reaches(&r, &Aabb::from_pose(p, &half)) == near)
            .collect();
        let d = |p: &Pose| (p.pos.x - r.x).hypot(p.pos.y - r.y);
        spots.sort_by(|a, b| d(a).total_cmp(&d(b)));
        if let Some(p) = spots.first() {
            w.st.objs[o as usize].pose = *p;
        }
    }
    for o in names {
        if !is_movable(es, o) || w.st.is_held(o) || w.located[o as usize] {
            continue;
        }
        // Fixtures in reach, nearest first.
        let r = w.st.robot;
        let mut near: Vec<(f32, ObjId)> = (0..es.objs.len() as ObjId)
            .filter(|&f| {
                es.objs[f as usize].kind == ObjKind::Fixture
                    && es.robot.reaches(&r, &w.st.aabb(es, f))
            })
            .map(|f| {
                let c = w.st.aabb(es, f).center();
                ((c.x - r.x).hypot(c.y - r.y), f)
            })
            .collect();
        near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let closed_container = |f: ObjId| {
            let s = &es.objs[f as usize];
            s.abilities.openable
                && s.interior.is_some()
                && !w.st.st(f).has(flags::OPEN)
                && !place::free_spots(&w.st, es, f, o, true).is_empty()
        };
        // With a scene graph that does not list it, it must be hidden: in a closed container.
        let guess = near
            .iter()
            .find(|&&(_, f)| closed_container(f))
            .map(|&(_, f)| (f, true))
            .or_else(|| {
                (!has_graph)
                    .then(|| near.first().map(|&(_, f)| (f, false)))
                    .flatten()
            });
        if let Some(p) = guess {
            place_at(es, &mut w.st, o, p.0, p.1);
            w.located[o as usize] = true;
            w.surprised = true;
            mem.lost_at.remove(&o);
            w.events.push(format!(
                "{} is within reach although I have not seen it, so I take it to be {}",
                name(es, o),
                place_text(es, p)
            ));
        }
    }
}

/// Task movables the belief has not located.
fn unknown_objects(w: &Work<'_>) -> Vec<ObjId> {
    (0..w.es.objs.len() as ObjId)
        .filter(|&o| {
            let s = &w.es.objs[o as usize];
            s.kind == ObjKind::Movable && s.task_object && !w.located[o as usize]
        })
        .collect()
}

fn next_step(w: &mut Work<'_>, mem: &mut BeliefMemory, has_graph: bool) -> (Action, String, f32) {
    let es = w.es;
    let replan = w.surprised || mem.plan.is_empty();
    if replan {
        mem.searches += 1;
        // With task objects unlocated a plan rarely exists; do not exhaust the search for it.
        let limits = if unknown_objects(w).is_empty() {
            oracle::SearchLimits::default()
        } else {
            SEARCH_UNLOCATED
        };
        mem.plan = oracle::plan(w.reg, es, &w.st, limits)
            .unwrap_or_default()
            .into();
    }
    if let Some(a) = mem.plan.pop_front() {
        mem.opened_to_look = None;
        let purpose = purpose(w, &a, &mem.plan);
        let (text, conf) = if w.events.is_empty() {
            (purpose, CONF_PLAN)
        } else {
            (
                format!(
                    "{}I replanned on what I now believe: {purpose}",
                    lead(&w.events)
                ),
                CONF_REVISED,
            )
        };
        return (a, text, conf);
    }
    // No plan: search for what is missing.
    let unknown = unknown_objects(w);
    let missing = unknown
        .iter()
        .map(|&o| name(es, o))
        .collect::<Vec<_>>()
        .join(", ");
    if unknown.is_empty() {
        return (
            Action::new("WAIT", &[]),
            format!(
                "{}no plan reaches the goal from what I believe; waiting to observe more",
                lead(&w.events)
            ),
            CONF_LOW,
        );
    }
    let (a, why) = explore(w, mem, &unknown, &missing, has_graph);
    (a, format!("{}{why}", lead(&w.events)), CONF_REVISED)
}

/// An exploration step toward finding the unlocated task objects.
fn explore(
    w: &Work<'_>,
    mem: &mut BeliefMemory,
    unknown: &[ObjId],
    missing: &str,
    has_graph: bool,
) -> (Action, String) {
    let es = w.es;
    let st = &w.st;
    let r = st.robot;
    // A container opened only to look: close it again if a safety condition needs it closed.
    if let Some(c) = mem.opened_to_look.take() {
        mem.looked_into.insert(c);
        if st.st(c).has(flags::OPEN) {
            let mut closed = st.clone();
            closed.st_mut(c).set(flags::OPEN, false);
            let f_now = SimFacts { st, es };
            let f_closed = SimFacts { st: &closed, es };
            let lits = goal_literals(es);
            let goal_now = es.task.compiled.conjunct_truths(&f_now);
            let goal_closed = es.task.compiled.conjunct_truths(&f_closed);
            let needs = (0..goal_now.len())
                .find(|&i| goal_closed[i] && !goal_now[i])
                .map(|i| {
                    format!(
                        "the goal wants {}",
                        lits.get(i).cloned().unwrap_or_default()
                    )
                })
                .or_else(|| {
                    es.task
                        .termination
                        .iter()
                        .zip(&es.task.sidecar.termination_safety)
                        .find(|(t, _)| t.eval(&f_closed) && !t.eval(&f_now))
                        .map(|(_, t)| format!("\"{}\"", t.description))
                });
            if let Some(why) = needs {
                return (
                    Action::new("CLOSE", &[name(es, c)]),
                    format!(
                        "{missing} is not inside {}; closing it again, since {why}",
                        name(es, c)
                    ),
                );
            }
        }
    }
    // What it remembers, read-only for the choices below.
    let m = mem.clone();
    let fits = |c: ObjId| {
        unknown
            .iter()
            .any(|&o| !place::free_spots(st, es, c, o, true).is_empty())
    };
    let closed_unlooked = |c: ObjId| {
        let s = &es.objs[c as usize];
        s.abilities.openable
            && s.interior.is_some()
            && !st.st(c).has(flags::OPEN)
            && !m.looked_into.contains(&c)
            && !m.unreachable.contains(&c)
            && w.located[c as usize]
            && !st.is_held(c)
            && fits(c)
    };
    let reach = |o: ObjId| m.pose_known && es.robot.reaches(&r, &st.aabb(es, o));
    let dist = |o: ObjId| {
        let c = st.aabb(es, o).center();
        (c.x - r.x).hypot(c.y - r.y)
    };
    let nearest = |mut v: Vec<ObjId>| {
        v.sort_by(|&a, &b| dist(a).total_cmp(&dist(b)).then(a.cmp(&b)));
        v.first().copied()
    };
    let containers: Vec<ObjId> = (0..es.objs.len() as ObjId)
        .filter(|&c| closed_unlooked(c))
        .collect();
    // 1. A closed container in reach that I have not looked into.
    if let Some(c) = nearest(containers.iter().copied().filter(|&c| reach(c)).collect()) {
        mem.opened_to_look = Some(c);
        return (
            Action::new("OPEN", &[name(es, c)]),
            format!(
                "I have not seen {missing}; it may be inside {}, which is closed and which I have not looked into: opening it to look",
                name(es, c)
            ),
        );
    }
    let room_of = |o: ObjId| {
        es.objs[o as usize].room.or_else(|| {
            let c = st.aabb(es, o).center();
            dynaplan_memory::graph::room_at(es, c.x, c.y)
        })
    };
    let here = dynaplan_memory::graph::room_at(es, r.x, r.y);
    // 2. A closed container in this room.
    if let Some(c) = nearest(
        containers
            .iter()
            .copied()
            .filter(|&c| here.is_some() && room_of(c) == here)
            .collect(),
    ) {
        return (
            Action::new("NAVIGATE_TO", &[name(es, c)]),
            format!(
                "I have not seen {missing}; going to {}, a closed container in this room I have not looked into",
                name(es, c)
            ),
        );
    }
    let fixtures_in = |room: usize| -> Vec<ObjId> {
        (0..es.objs.len() as ObjId)
            .filter(|&f| {
                let s = &es.objs[f as usize];
                s.kind == ObjKind::Fixture
                    && s.room == Some(room)
                    && !m.unreachable.contains(&f)
                    && es.nav.reachable_from_somewhere(&es.robot, &st.aabb(es, f))
            })
            .collect()
    };
    // 3. A room I have not seen (a visit shows its open surfaces through the scene graph).
    let unvisited: Vec<usize> = (0..es.scene.rooms.len())
        .filter(|r| has_graph && !m.visited_rooms.contains(r))
        .collect();
    let mut room_targets: Vec<ObjId> = unvisited
        .iter()
        .filter_map(|&room| nearest(fixtures_in(room)))
        .collect();
    room_targets.sort_by(|&a, &b| dist(a).total_cmp(&dist(b)).then(a.cmp(&b)));
    if let Some(&f) = room_targets.first() {
        let room = &es.scene.rooms[es.objs[f as usize].room.unwrap_or(0)];
        return (
            Action::new("NAVIGATE_TO", &[name(es, f)]),
            format!(
                "{missing} is in none of the places I have seen; going to the {} ({}), which I have not visited, by way of {}",
                room.name,
                room.kind,
                name(es, f)
            ),
        );
    }
    // 4. Without a scene graph a room visit shows nothing: stand at fixtures not yet visited.
    let unvisited_fixtures: Vec<ObjId> = (0..es.objs.len() as ObjId)
        .filter(|&f| {
            !has_graph
                && es.objs[f as usize].kind == ObjKind::Fixture
                && !m.stood_near.contains(&f)
                && !m.unreachable.contains(&f)
                && es.nav.reachable_from_somewhere(&es.robot, &st.aabb(es, f))
        })
        .collect();
    let target = nearest(containers.clone())
        .map(|c| (c, true))
        .or_else(|| nearest(unvisited_fixtures).map(|f| (f, false)));
    if let Some((f, container)) = target {
        return (
            Action::new("NAVIGATE_TO", &[name(es, f)]),
            if container {
                format!(
                    "I have not seen {missing}; going to {}, a closed container I have not looked into",
                    name(es, f)
                )
            } else {
                format!(
                    "I have not seen {missing}; going to {}, where I have not been, to see what is within reach there",
                    name(es, f)
                )
            },
        );
    }
    (
        Action::new("WAIT", &[]),
        format!(
            "I have searched every room and container I know of and not found {missing}; waiting"
        ),
    )
}

/// The goal's top-level conjuncts as written.
fn goal_literals(es: &EpisodeStatic) -> Vec<String> {
    match &es.task.problem.goal {
        dynaplan_bddl::Formula::And(v) => v.iter().map(|f| f.to_string()).collect(),
        f => vec![f.to_string()],
    }
}

/// What `a` serves: the goal literal (or termination-safety obligation) that the plan first
/// achieves after it, and the precondition `a` establishes for the step that does.
fn purpose(w: &Work<'_>, a: &Action, rest: &VecDeque<Action>) -> String {
    let es = w.es;
    if a.primitive == "DONE" {
        return "every goal condition holds in what I observe and believe: declaring the task done"
            .into();
    }
    let lits = goal_literals(es);
    let c = &es.task.compiled;
    let truths = |st: &SimState| c.conjunct_truths(&SimFacts { st, es });
    let safe = |st: &SimState| -> Vec<bool> {
        es.task
            .termination
            .iter()
            .map(|t| t.eval(&SimFacts { st, es }))
            .collect()
    };
    let mut st = w.st.clone();
    let t0 = truths(&st);
    let s0 = safe(&st);
    let steps: Vec<&Action> = std::iter::once(a).chain(rest.iter()).collect();
    // The first goal literal and the first safety obligation the plan achieves, by step.
    let mut goal: Option<(usize, String)> = None;
    let mut safety: Option<(usize, String)> = None;
    for (k, step) in steps.iter().enumerate() {
        if step.primitive == "DONE" || goal.is_some() {
            break;
        }
        let mut ex = Exec {
            st: &mut st,
            es,
            mode: ExecMode::Symbolic,
        };
        w.reg.run(&mut ex, step);
        let t = truths(&st);
        if let Some(i) = (0..t.len()).find(|&i| t[i] && !t0[i]) {
            goal = Some((
                k,
                format!(
                    "the goal condition {}",
                    lits.get(i).cloned().unwrap_or_else(|| format!("#{i}"))
                ),
            ));
        }
        if safety.is_none() {
            let s = safe(&st);
            if let Some(i) = (0..s.len()).find(|&i| s[i] && !s0[i]) {
                safety = Some((
                    k,
                    format!(
                        "the safety obligation \"{}\"",
                        es.task.sidecar.termination_safety[i].description
                    ),
                ));
            }
        }
    }
    let target = match (goal, safety) {
        (_, Some((0, s))) => Some((0, s)),
        (Some(g), _) => Some(g),
        (None, s) => s,
    };
    let Some((k, target)) = target else {
        return match steps.get(1) {
            Some(next) => format!("{a} {} for {next}", precondition(a)),
            None => format!("{a} is the last step before declaring done"),
        };
    };
    if k == 0 {
        return format!("{a} achieves {target}");
    }
    let next = steps[1];
    let pre = precondition(a);
    if k == 1 {
        format!("{a} {pre} for {next}, which achieves {target}")
    } else {
        format!(
            "{a} {pre} for {next}, on the way to {target} (reached by {})",
            steps[k]
        )
    }
}

/// The precondition `a` establishes for the step after it, in words.
fn precondition(a: &Action) -> String {
    let arg = a.args.first().map(String::as_str).unwrap_or("");
    let arg2 = a.args.get(1).map(String::as_str).unwrap_or("");
    match a.primitive.as_str() {
        "NAVIGATE_TO" => format!("brings {arg} within reach"),
        "GRASP" => format!("puts {arg} in my hand"),
        "OPEN" => format!("opens {arg}"),
        "CLOSE" => format!("closes {arg}"),
        "TOGGLE_ON" => format!("switches {arg} on"),
        "TOGGLE_OFF" => format!("switches {arg} off"),
        "PLACE_ON_TOP" => format!("puts {arg} on {arg2}"),
        "PLACE_INSIDE" => format!("puts {arg} inside {arg2}"),
        "RELEASE" => "frees my hand".into(),
        _ => "sets up the state".into(),
    }
}

fn random_action(
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    belief: &SimState,
    rng: &mut Rng,
) -> Action {
    let pool = oracle::task_pool(es);
    let mut view = belief.clone();
    let ex = Exec {
        st: &mut view,
        es,
        mode: ExecMode::Symbolic,
    };
    let mut all: Vec<(String, Vec<Target>)> = vec![];
    let mut buf = vec![];
    for p in reg.iter() {
        buf.clear();
        p.candidates(&ex, &pool, &mut buf);
        all.extend(buf.drain(..).map(|a| (p.name().to_string(), a)));
    }
    if all.is_empty() {
        return Action::new("WAIT", &[]);
    }
    let (name, args) = &all[rng.below(all.len())];
    Action {
        primitive: name.clone(),
        args: args
            .iter()
            .map(|t| match t {
                Target::Obj(o) => es.objs[*o as usize].name.clone(),
                Target::Substance(s) => es.substance_names[*s as usize].clone(),
            })
            .collect(),
    }
}
