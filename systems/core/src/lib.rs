//! dynaplan core: the data model, the per-episode world, the primitive registry and the fixed
//! step schedule that every other engine crate plugs into.
//!
//! One tick advances every live episode through [`EpisodeSystems`], in this order:
//! build context → decide → guard → perturb before → execute → physics → perturb after →
//! evaluate → record. Episodes that are waiting on a planner skip every stage.

pub mod assets;
pub mod episode;
pub mod geom;
pub mod kb;
pub mod nav;
pub mod place;
pub mod primitive;
pub mod rng;
pub mod robot;
pub mod state;
pub mod thermal;
pub mod world;

pub mod prelude {
    pub use crate::assets::{Combo, Library, TaskDef};
    pub use crate::episode::{
        EndReason, Episode, EpisodeData, EpisodeMembers, InEpisode, InjectedFailure, Kernel,
        ObjectInfo, PendingProposal, PendingSettle, Phase, Proposal, RobotLink, StepLog,
        StepRecord, WorldPose,
    };
    pub use crate::geom::{Aabb, Pose, Vec3};
    pub use crate::primitive::{
        Action, Exec, ExecMode, Outcome, Primitive, PrimitiveRegistry, Reason, Relation, Status,
        Target,
    };
    pub use crate::state::{ObjId, ObjectState, RobotState, SimState, flags};
    pub use crate::world::{EpisodeStatic, ObjKind, SimFacts};
    pub use crate::{CorePlugin, EngineConfig, EpisodeSystems, RegisterPrimitive};
}

use bevy_app::{App, Plugin, Update};
use bevy_ecs::prelude::*;
use episode::*;
use primitive::{Exec, ExecMode, Outcome, Primitive, PrimitiveRegistry, Reason, Relation, Status};
use state::{ObjectState, RobotState};
use world::SimFacts;

/// The ordered stages of one tick.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum EpisodeSystems {
    BuildContext,
    Decide,
    Guard,
    PerturbBefore,
    Execute,
    Physics,
    PerturbAfter,
    Evaluate,
    Record,
}

/// Run-wide engine settings.
#[derive(Resource, Clone, Debug)]
pub struct EngineConfig {
    pub mode: ExecMode,
    /// Settled placements tilted more than this (radians) are DegradedSuccess.
    pub tilt_degraded: f32,
}

impl Default for EngineConfig {
    fn default() -> Self {
        Self {
            mode: ExecMode::Physical,
            tilt_degraded: 0.35,
        }
    }
}

/// Register primitives on an [`App`].
pub trait RegisterPrimitive {
    fn register_primitive(&mut self, p: impl Primitive) -> &mut Self;
}

impl RegisterPrimitive for App {
    fn register_primitive(&mut self, p: impl Primitive) -> &mut Self {
        self.init_resource::<PrimitiveRegistry>();
        self.world_mut()
            .resource_mut::<PrimitiveRegistry>()
            .register(p);
        self
    }
}

/// Sets up the schedule and the execute/evaluate systems.
#[derive(Default)]
pub struct CorePlugin;

impl Plugin for CorePlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<PrimitiveRegistry>()
            .init_resource::<EngineConfig>()
            .configure_sets(
                Update,
                (
                    EpisodeSystems::BuildContext,
                    EpisodeSystems::Decide,
                    EpisodeSystems::Guard,
                    EpisodeSystems::PerturbBefore,
                    EpisodeSystems::Execute,
                    EpisodeSystems::Physics,
                    EpisodeSystems::PerturbAfter,
                    EpisodeSystems::Evaluate,
                    EpisodeSystems::Record,
                )
                    .chain(),
            )
            .add_systems(
                Update,
                (
                    (execute_proposals, place_robot_links)
                        .chain()
                        .in_set(EpisodeSystems::Execute),
                    (finalize_settled, end_episodes)
                        .chain()
                        .in_set(EpisodeSystems::Evaluate),
                ),
            );
    }
}

type ObjQuery<'w, 's> =
    Query<'w, 's, (&'static mut WorldPose, &'static mut ObjectState), Without<RobotLink>>;

/// Execute every proposed action: gather the snapshot, run the primitive (or the injected
/// failure), record the step, scatter the changes back.
#[allow(clippy::type_complexity)]
pub fn execute_proposals(
    registry: Res<PrimitiveRegistry>,
    config: Res<EngineConfig>,
    mut episodes: Query<(
        &mut Episode,
        &EpisodeData,
        &EpisodeMembers,
        &mut RobotState,
        &mut Kernel,
        &mut PendingProposal,
        &mut InjectedFailure,
        &mut PendingSettle,
        &mut StepLog,
    )>,
    mut objects: ObjQuery,
) {
    for (mut ep, data, members, mut robot, mut kernel, mut prop, mut inj, mut settle, mut log) in
        &mut episodes
    {
        if ep.phase != Phase::Proposed {
            continue;
        }
        let Some(p) = prop.0.take() else {
            ep.phase = Phase::NeedsDecision;
            continue;
        };
        let es = &data.0;
        let k = &mut kernel.0;
        gather(members, &robot, ep.ticks, &objects, es.objs.len(), k);
        let injected = inj.0.take();
        let (action_text, primitive, args, outcome) = match &p.action {
            Err((reason, msg)) => (
                String::new(),
                String::new(),
                vec![],
                Outcome::fail(*reason, msg.clone()).with_ticks(0),
            ),
            Ok(a) => {
                let out = match &injected {
                    Some((reason, msg)) => Outcome::fail(*reason, msg.clone()),
                    None => {
                        let mut ex = Exec {
                            st: k,
                            es,
                            mode: config.mode,
                        };
                        registry.run(&mut ex, a)
                    }
                };
                (a.to_string(), a.primitive.clone(), a.args.clone(), out)
            }
        };
        if matches!(outcome.reason, Some(Reason::ParseError)) {
            ep.consecutive_parse_failures += 1;
        } else {
            ep.consecutive_parse_failures = 0;
        }
        let goal = es.task.compiled.goal_holds(&SimFacts { st: k, es });
        ep.step += 1;
        ep.ticks = k.ticks;
        if outcome.done {
            ep.end = Some(EndReason::Done);
            ep.success = goal;
        }
        if config.mode == ExecMode::Physical {
            settle.0.extend(outcome.settle.iter().copied());
        }
        log.0.push(StepRecord {
            step: ep.step,
            action: action_text,
            primitive,
            args,
            status: outcome.status,
            reason: outcome.reason,
            message: outcome.message,
            injected: injected.is_some(),
            rationale: p.rationale,
            source: p.source,
            goal_satisfied: goal,
            ticks: outcome.ticks,
            state_hash: format!("{:016x}", k.digest()),
        });
        if *robot != k.robot {
            *robot = k.robot;
        }
        scatter(members, k, &mut objects);
        ep.phase = Phase::NeedsDecision;
    }
}

/// Move the humanoid's link entities with its base.
pub fn place_robot_links(
    episodes: Query<(&RobotState, &EpisodeMembers), Changed<RobotState>>,
    mut links: Query<(&RobotLink, &mut WorldPose)>,
) {
    for (robot, members) in &episodes {
        for &e in members.entities() {
            if let Ok((l, mut p)) = links.get_mut(e) {
                p.0 = link_pose(robot, l.offset);
            }
        }
    }
}

/// After physics settled placements: demote the step to DegradedSuccess if the object came to
/// rest tilted, or to EXECUTION_FAILED if the intended relation no longer holds.
pub fn finalize_settled(
    config: Res<EngineConfig>,
    mut episodes: Query<(
        &mut Episode,
        &EpisodeData,
        &EpisodeMembers,
        &RobotState,
        &mut Kernel,
        &mut PendingSettle,
        &mut StepLog,
    )>,
    objects: ObjQuery,
) {
    for (mut ep, data, members, robot, mut kernel, mut settle, mut log) in &mut episodes {
        if settle.0.is_empty() {
            continue;
        }
        let es = &data.0;
        let k = &mut kernel.0;
        gather(members, robot, ep.ticks, &objects, es.objs.len(), k);
        let Some(last) = log.0.last_mut() else {
            settle.0.clear();
            continue;
        };
        for (obj, rel) in settle.0.drain(..) {
            let name = &es.objs[obj as usize].name;
            let holds = match rel {
                Some(Relation::OnTop(a, b)) => k.on_top(es, a, b),
                Some(Relation::Inside(a, b)) => k.inside(es, a, b),
                None => true,
            };
            if !holds && last.status != Status::Failure {
                let (verb, dest) = match rel {
                    Some(Relation::OnTop(_, b)) => ("on", &es.objs[b as usize].name),
                    Some(Relation::Inside(_, b)) => ("inside", &es.objs[b as usize].name),
                    None => ("at", name),
                };
                last.status = Status::Failure;
                last.reason = Some(Reason::ExecutionFailed);
                last.message = format!("{name} did not stay {verb} {dest} after settling");
            } else if k.objs[obj as usize].pose.tilt() > config.tilt_degraded
                && last.status == Status::Success
            {
                last.status = Status::DegradedSuccess;
                last.message = format!("{name} came to rest tilted");
            }
        }
        let goal = es.task.compiled.goal_holds(&SimFacts { st: k, es });
        last.goal_satisfied = goal;
        last.state_hash = format!("{:016x}", k.digest());
        if ep.end == Some(EndReason::Done) {
            ep.success = goal;
        }
    }
}

/// End episodes on accepted DONE, on the step cap, or after 3 consecutive unusable outputs.
pub fn end_episodes(mut episodes: Query<&mut Episode>) {
    for mut ep in &mut episodes {
        if ep.phase == Phase::Done {
            continue;
        }
        if ep.end.is_none() {
            if ep.consecutive_parse_failures >= 3 {
                ep.end = Some(EndReason::ParseFailures);
            } else if ep.step >= ep.max_steps {
                ep.end = Some(EndReason::MaxSteps);
            }
        }
        if ep.end.is_some() {
            ep.phase = Phase::Done;
        }
    }
}
