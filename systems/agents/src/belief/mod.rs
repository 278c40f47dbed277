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
//! The primitives run symbolically on the belief are its transition model, and the oracle's
//! search on the belief is its planner, with the goal-relevant objects taken from the goal and
//! the belief ([`oracle::SearchOptions::believed`]), never from `:init`. When no plan exists
//! because a task object is unknown, it explores: opens closed containers in reach it has not
//! looked into (closing them again when a termination-safety condition needs it), then visits
//! rooms it has not seen (or, without the scene graph, fixtures it has not stood at), then
//! containers elsewhere. A container is looked into once the belief has it open within reach;
//! an OPEN that failed leaves it unsearched, to be tried again (after going to it, when the
//! failure said out of reach).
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
use rayon::prelude::*;
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet, VecDeque};

mod belief_state;
mod choose;
mod update;
use belief_state::*;
use choose::*;
use update::*;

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

/// Failed exploratory steps on one target (navigating to it, opening it to look) before the
/// planner gives the target up.
pub const EXPLORE_TRIES: u32 = 2;

/// Search limits while some task object is unlocated.
const SEARCH_UNLOCATED: oracle::SearchLimits = oracle::SearchLimits {
    max_depth: 30,
    max_nodes: 20_000,
};

/// The planner component: noise rate and the planner's own memory (the episode then gets a
/// context built each step).
#[derive(Component, Clone, Debug)]
#[require(crate::context::NeedsContext, crate::context::PlannerContext)]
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
    /// Containers it has looked into: seen open within reach (its own OPEN succeeded, or the
    /// scene graph listed it open). A failed OPEN does not count.
    pub looked_into: BTreeSet<ObjId>,
    /// Exploration targets given up on: navigation to them or opening them failed
    /// [`EXPLORE_TRIES`] times.
    unreachable: BTreeSet<ObjId>,
    /// Failed exploratory steps (navigation to, opening) per target.
    explore_failures: BTreeMap<ObjId, u32>,
    /// Targets an action failed to reach from where the robot stands (OUT_OF_RANGE): it goes
    /// to them before trying again. Cleared when it has navigated.
    out_of_reach: BTreeSet<ObjId>,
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
/// Decisions run in parallel on the ambient rayon pool; each is a pure function of its own
/// episode's context and memory ([`decide`]), so the result does not depend on threads.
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
    let mut work: Vec<_> = episodes
        .iter_mut()
        .filter(|(ep, _, ctx, ..)| ep.phase == Phase::NeedsDecision && ctx.step == Some(ep.step))
        .collect();
    let registry: &PrimitiveRegistry = &registry;
    work.par_iter_mut().for_each(|(ep, data, ctx, prop, bp)| {
        if bp.memory.rng.is_none() {
            bp.memory.rng = Some(Rng::new(ep.run_seed, ep.index, stream::PLANNER));
        }
        let noise = bp.noise;
        let (proposal, memory) = decide(registry, &data.0, &ctx.json, ep.step, noise, &bp.memory);
        bp.memory = memory;
        prop.0 = Some(proposal);
        ep.phase = Phase::Proposed;
    });
}

// ---------------------------------------------------------------------------------------------
// Reading the context.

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
    note_in_reach(&w, &mut mem);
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
    predict(&mut w, &mut mem, &action, step);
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

/// Fixtures stood near and containers looked into: what is within reach as the belief has
/// it (after the last step's outcome, a failed OPEN rolled back, and the scene graph).
fn note_in_reach(w: &Work<'_>, mem: &mut BeliefMemory) {
    let es = w.es;
    for o in 0..es.objs.len() as ObjId {
        let s = &es.objs[o as usize];
        if !mem.pose_known
            || !w.located[o as usize]
            || !es.robot.reaches(&w.st.robot, &w.st.aabb(es, o))
        {
            continue;
        }
        if s.kind == ObjKind::Fixture {
            mem.stood_near.insert(o);
        }
        // Its inside is in view while it is open within reach.
        if s.interior.is_some() && w.st.st(o).has(flags::OPEN) {
            mem.looked_into.insert(o);
        }
    }
}

/// Run `action` on the belief (symbolically) as the prediction of its effect: a navigation
/// makes the pose known, and the objects it names were touched at `step`.
fn predict(w: &mut Work<'_>, mem: &mut BeliefMemory, action: &Action, step: u32) {
    let (reg, es) = (w.reg, w.es);
    let mut ex = Exec {
        st: &mut w.st,
        es,
        mode: ExecMode::Symbolic,
    };
    let out = reg.run(&mut ex, action);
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
