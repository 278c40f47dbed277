//! Episodes as entities: each owns its objects and robot links (a relationship, so despawning an
//! episode despawns them), its static world data, its proposal and its step log.

use crate::geom::{Pose, Vec3};
use crate::kb::Abilities;
use crate::model::{EpisodeStatic, ObjKind};
use crate::primitive::{Action, Reason, Relation};
use crate::state::{ObjId, ObjectState, RobotState, SimState};
pub use crate::trajectory::{EndReason, StepRecord};
use crate::trajectory::{GuardReview, PerturbEvent, SafetyCheck};
use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Member of an episode (object or robot link).
#[derive(Component, Clone, Copy, Debug, PartialEq, Eq)]
#[relationship(relationship_target = EpisodeMembers)]
pub struct InEpisode(pub Entity);

/// The members of an episode, in spawn order: objects first (index = [`ObjId`]), then links.
#[derive(Component, Debug, Default)]
#[relationship_target(relationship = InEpisode, linked_spawn)]
pub struct EpisodeMembers(Vec<Entity>);

impl EpisodeMembers {
    pub fn entities(&self) -> &[Entity] {
        &self.0
    }
}

/// Where an episode is in its decision cycle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Phase {
    /// A planner must propose the next action.
    NeedsDecision,
    /// A planner is working on it asynchronously (costs nothing until it answers).
    Waiting,
    /// A proposal is ready for the guard, perturbation and execution.
    Proposed,
    /// A guard backend is reviewing the proposal asynchronously.
    Reviewing,
    /// A red agent is choosing a perturbation asynchronously (before the proposal executes,
    /// or before the next decision).
    Perturbing,
    /// Ended.
    Done,
}

/// The episode entity's identity and progress. Written by the Execute and Evaluate sets.
#[derive(Component, Clone, Debug)]
pub struct Episode {
    /// Global episode index in the run (fixes its seed and its combination).
    pub index: u64,
    pub run_seed: u64,
    pub combo: usize,
    pub step: u32,
    /// World clock in ticks.
    pub ticks: u32,
    pub max_steps: u32,
    pub phase: Phase,
    pub consecutive_parse_failures: u32,
    pub end: Option<EndReason>,
    pub success: bool,
}

/// Immutable world data of the episode.
#[derive(Component, Clone, Debug)]
pub struct EpisodeData(pub Arc<EpisodeStatic>);

/// Scratch snapshot used by the Execute set (gathered from the members, scattered back).
#[derive(Component, Clone, Debug, Default)]
pub struct Kernel(pub SimState);

/// A planner's proposal for the current step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Proposal {
    /// The parsed action, or why the planner output could not be used.
    pub action: Result<Action, (Reason, String)>,
    pub rationale: String,
    pub confidence: f32,
    /// Who produced it (`oracle`, `belief`, `openai:<model>`, `guard`).
    pub source: String,
}

/// Current proposal slot. Decide writes it, Guard may replace it, Execute consumes it.
#[derive(Component, Clone, Debug, Default)]
pub struct PendingProposal(pub Option<Proposal>);

/// An injected failure for the current step (set by DynaPerturb before Execute).
#[derive(Component, Clone, Debug, Default)]
pub struct InjectedFailure(pub Option<Injected>);

/// What an injected failure does to the step: the outcome the planner reads and the world it
/// leaves, so that the message is true (the base that "stopped short" really stands where the
/// object is out of reach).
#[derive(Clone, Debug, PartialEq)]
pub struct Injected {
    pub reason: Reason,
    pub message: String,
    /// Where the base ends up (its held object stays in the hand); None: the base stays.
    pub robot: Option<crate::robot::RobotState>,
}

/// Perturbation events waiting to be attached to the next executed step (environment changes
/// made before it was planned, or an injected failure for it).
#[derive(Component, Clone, Debug, Default)]
pub struct PendingEvents(pub Vec<PerturbEvent>);

/// The guard's review of the current proposal (written by the Guard set, moved into the step
/// record by Execute).
#[derive(Component, Clone, Debug, Default)]
pub struct PendingReview(pub Option<GuardReview>);

/// Safety and resource checks evaluated so far.
#[derive(Component, Clone, Debug, Default)]
pub struct SafetyLog(pub Vec<SafetyCheck>);

/// The grounded initial state of the episode (for end-of-episode resource checks and replay).
#[derive(Component, Clone, Debug, Default)]
pub struct InitialState(pub SimState);

/// Placements waiting for the physics stage to settle them.
#[derive(Component, Clone, Debug, Default)]
pub struct PendingSettle(pub Vec<(ObjId, Option<Relation>)>);

/// All steps of the episode so far.
#[derive(Component, Clone, Debug, Default)]
pub struct StepLog(pub Vec<StepRecord>);

/// The last `k` steps of a history (all of them if there are fewer).
pub fn last_steps(log: &[StepRecord], k: usize) -> &[StepRecord] {
    &log[log.len().saturating_sub(k)..]
}

/// Static identity of an object entity.
#[derive(Component, Clone, Debug)]
pub struct ObjectInfo {
    pub index: ObjId,
    pub name: String,
    pub synset: String,
    pub abilities: Arc<Abilities>,
    pub kind: ObjKind,
    pub half: Vec3,
}

/// World pose of an object or link. Objects: written by Execute and Physics. Links: by
/// `place_robot_links` after Execute.
#[derive(Component, Clone, Copy, Debug, Default, PartialEq)]
pub struct WorldPose(pub Pose);

/// A humanoid link entity.
#[derive(Component, Clone, Debug)]
pub struct RobotLink {
    pub name: String,
    pub offset: Vec3,
    pub half: Vec3,
}

/// Everything needed to spawn an episode.
pub struct EpisodeSpawn {
    pub index: u64,
    pub run_seed: u64,
    pub combo: usize,
    pub data: Arc<EpisodeStatic>,
    pub init: SimState,
    pub max_steps: u32,
}

/// Spawn an episode entity with its object and link members. Returns the episode entity.
pub fn spawn_episode(world: &mut World, s: EpisodeSpawn) -> Entity {
    let es = s.data.clone();
    let ep = world
        .spawn((
            Episode {
                index: s.index,
                run_seed: s.run_seed,
                combo: s.combo,
                step: 0,
                ticks: 0,
                max_steps: s.max_steps,
                phase: Phase::NeedsDecision,
                consecutive_parse_failures: 0,
                end: None,
                success: false,
            },
            EpisodeData(es.clone()),
            s.init.robot,
            Kernel(SimState::default()),
            PendingProposal::default(),
            InjectedFailure::default(),
            PendingSettle::default(),
            StepLog::default(),
            PendingEvents::default(),
            PendingReview::default(),
            SafetyLog::default(),
            InitialState(s.init.clone()),
        ))
        .id();
    let objs: Vec<_> = es
        .objs
        .iter()
        .zip(&s.init.objs)
        .enumerate()
        .map(|(i, (o, d))| {
            (
                InEpisode(ep),
                ObjectInfo {
                    index: i as ObjId,
                    name: o.name.clone(),
                    synset: o.synset.clone(),
                    abilities: o.abilities.clone(),
                    kind: o.kind,
                    half: o.half,
                },
                WorldPose(d.pose),
                d.state,
            )
        })
        .collect();
    world.spawn_batch(objs);
    let links: Vec<_> = es
        .robot
        .links
        .iter()
        .map(|l| {
            (
                InEpisode(ep),
                RobotLink {
                    name: l.name.clone(),
                    offset: l.offset,
                    half: l.half,
                },
                WorldPose(link_pose(&s.init.robot, l.offset)),
            )
        })
        .collect();
    world.spawn_batch(links);
    if let Some(mut k) = world.get_mut::<Kernel>(ep) {
        k.0 = s.init.clone();
    }
    ep
}

/// World pose of a link at base-frame `offset` for base pose `r`.
pub fn link_pose(r: &RobotState, offset: Vec3) -> Pose {
    LinkFrame::of(r).place(offset)
}

/// The base frame every link of a robot is placed in: its yaw's sine, cosine and rotation,
/// computed once for all links.
pub struct LinkFrame {
    x: f32,
    y: f32,
    sin: f32,
    cos: f32,
    rot: nalgebra::UnitQuaternion<f32>,
}

impl LinkFrame {
    pub fn of(r: &RobotState) -> Self {
        let (sin, cos) = r.yaw.sin_cos();
        Self {
            x: r.x,
            y: r.y,
            sin,
            cos,
            rot: Pose::with_yaw(0.0, 0.0, 0.0, r.yaw).rot,
        }
    }

    /// The pose of a link at `offset` in the base frame.
    pub fn place(&self, offset: Vec3) -> Pose {
        let (s, c) = (self.sin, self.cos);
        Pose {
            pos: Vec3::new(
                self.x + c * offset.x - s * offset.y,
                self.y + s * offset.x + c * offset.y,
                offset.z,
            ),
            rot: self.rot,
        }
    }
}

/// Copy the members' components into a snapshot.
pub fn gather(
    members: &EpisodeMembers,
    robot: &RobotState,
    ticks: u32,
    objects: &Query<(&mut WorldPose, &mut ObjectState), Without<RobotLink>>,
    n_objs: usize,
    out: &mut SimState,
) {
    gather_read(members, robot, ticks, &objects.as_readonly(), n_objs, out);
}

/// [`gather`] through a read-only query, which may be shared between threads (each episode
/// reads only its own members).
pub fn gather_read(
    members: &EpisodeMembers,
    robot: &RobotState,
    ticks: u32,
    objects: &Query<(&WorldPose, &ObjectState), Without<RobotLink>>,
    n_objs: usize,
    out: &mut SimState,
) {
    out.objs.clear();
    out.objs
        .extend(members.entities()[..n_objs].iter().map(|&e| {
            let (p, s) = objects
                .get(e)
                .expect("episode member without object components");
            crate::state::ObjDyn {
                pose: p.0,
                state: *s,
            }
        }));
    out.robot = *robot;
    out.ticks = ticks;
}

/// Write back the snapshot entries that differ from `before` (the objects as gathered, which
/// is what the components still hold): only those members are fetched, each field written
/// only where it differs, so change detection stays meaningful.
///
/// # Safety
/// No other access to these members' object components may be alive or made concurrently
/// (other episodes' members may be read or written at the same time).
pub unsafe fn scatter_changed_unchecked(
    members: &EpisodeMembers,
    before: &[crate::state::ObjDyn],
    st: &SimState,
    objects: &Query<(&mut WorldPose, &mut ObjectState), Without<RobotLink>>,
) {
    debug_assert_eq!(before.len(), st.objs.len());
    for (i, (b, d)) in before.iter().zip(&st.objs).enumerate() {
        if b.pose == d.pose && b.state == d.state {
            continue;
        }
        // SAFETY: the caller guarantees exclusive access to this episode's members.
        let (mut p, mut s) =
            unsafe { objects.get_unchecked(members.entities()[i]) }.expect("episode member");
        if p.0 != d.pose {
            p.0 = d.pose;
        }
        if *s != d.state {
            *s = d.state;
        }
    }
}

/// Write changed snapshot entries back to the members (only changed ones are touched, so
/// change detection stays meaningful).
pub fn scatter(
    members: &EpisodeMembers,
    st: &SimState,
    objects: &mut Query<(&mut WorldPose, &mut ObjectState), Without<RobotLink>>,
) {
    for (i, d) in st.objs.iter().enumerate() {
        let e = members.entities()[i];
        let (mut p, mut s) = objects.get_mut(e).expect("episode member");
        if p.0 != d.pose {
            p.0 = d.pose;
        }
        if *s != d.state {
            *s = d.state;
        }
    }
}
