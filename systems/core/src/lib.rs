//! dynaplan core: the data model, the per-episode world, the primitive registry and the fixed
//! step schedule that every other engine crate plugs into.
//!
//! One tick advances every live episode through [`EpisodeSystems`] ([`schedule`] documents each
//! stage and its owner), in this order: build context → decide → guard → perturb execution →
//! execute → perturb world → physics → observe → evaluate → record. Episodes that are waiting on
//! a planner or a guard skip every stage; an episode that ends leaves a [`Finished`] trajectory
//! and an [`EpisodeFinished`] message.
//! Environment perturbations "before planning step t+1" run in `PerturbWorld` of tick t, after
//! step t executed, so physics settles them before the planner looks.
//!
//! The modules form layers; each imports only from the layers below it (CI checks that no two
//! modules import each other, `scripts/module-cycles.py`):
//! 1. leaves: [`geom`], [`ids`], [`kb`], [`rng`], [`spec`] (the asset formats);
//! 2. the humanoid and free space: [`robot`], [`nav`], [`walls`];
//! 3. the episode model: [`model`] (`EpisodeStatic`, what each object is, its transitions);
//! 4. the dynamic state and what changes it: [`state`], [`place`], [`transition`], [`thermal`],
//!    [`primitive`];
//! 5. scenes and grounding: [`variant`], [`synth`], [`assets`] (the loaded library), [`world`];
//! 6. the ECS side: [`episode`], [`trajectory`], [`faults`], what agents publish for the
//!    recorder ([`exchange`]) and the tick, [`schedule`].

pub mod assets;
pub mod episode;
pub mod exchange;
pub mod faults;
pub mod geom;
pub mod ids;
pub mod kb;
pub mod model;
pub mod nav;
pub mod place;
pub mod primitive;
pub mod recipe;
pub mod riders;
pub mod rng;
pub mod robot;
pub mod schedule;
pub mod spec;
pub mod state;
pub mod synth;
pub mod thermal;
pub mod trajectory;
pub mod transition;
pub mod variant;
pub mod walls;
pub mod world;

pub mod prelude {
    pub use crate::assets::{Combo, Library, TaskDef};
    pub use crate::episode::{
        EndReason, Episode, EpisodeData, EpisodeMembers, InEpisode, InitialState, Injected,
        InjectedFailure, Kernel, ObjectInfo, PendingEvents, PendingProposal, PendingReview,
        PendingSettle, Phase, Proposal, RobotLink, SafetyLog, StepLog, StepRecord, WorldPose,
    };
    pub use crate::geom::{Aabb, Pose, Vec3};
    pub use crate::primitive::{
        Action, Exec, ExecMode, Outcome, Primitive, PrimitiveRegistry, Reason, Relation, Status,
        Target, Unmet,
    };
    pub use crate::schedule::{
        EpisodeFinished, EpisodeSystems, EvaluateSystems, Finished, GuardSystems, RunLabels,
    };
    pub use crate::state::{ObjId, ObjectState, RobotState, SimState, flags};
    pub use crate::trajectory::{
        Diagnosis, GuardDecision, GuardMode, GuardReview, NoReturn, PerturbEvent, PerturbLevel,
        PerturbSlots, PerturbStage, SafetyCheck, SafetyKind, SlotOutcome, Trajectory,
        TriggerCategory,
    };
    pub use crate::world::{EpisodeStatic, ObjKind, SimFacts};
    pub use crate::{CorePlugin, EngineConfig, RegisterPrimitive};
}

use bevy_app::{App, Plugin, Update};
use bevy_ecs::prelude::*;
use episode::*;
use primitive::{Exec, ExecMode, Outcome, Primitive, PrimitiveRegistry, Reason, Relation, Status};
pub use schedule::{
    EpisodeFinished, EpisodeSystems, EvaluateSystems, Finished, GuardSystems, RunLabels,
};
use state::{ObjectState, RobotState};
use world::SimFacts;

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
        schedule::configure(app);
        app.init_resource::<PrimitiveRegistry>()
            .init_resource::<EngineConfig>()
            .add_systems(
                Update,
                (
                    (execute_proposals, place_robot_links)
                        .chain()
                        .in_set(EpisodeSystems::Execute),
                    (finalize_settled, end_episodes)
                        .chain()
                        .in_set(EvaluateSystems::End),
                    schedule::assemble_trajectories.in_set(EvaluateSystems::Assemble),
                ),
            );
    }
}

thread_local! {
    /// Each worker's copy of the objects a step started from (see [`execute_proposals`]).
    static BEFORE: std::cell::Cell<Vec<state::ObjDyn>> = const { std::cell::Cell::new(Vec::new()) };
}

type ObjQuery<'w, 's> =
    Query<'w, 's, (&'static mut WorldPose, &'static mut ObjectState), Without<RobotLink>>;

/// Execute every proposed action: gather the snapshot, run the primitive (or the injected
/// failure), record the step, scatter the changes back. Snapshots are gathered and scattered
/// in query order; the steps themselves run in parallel on the ambient rayon pool, each on its
/// own episode's snapshot and components only, so the result does not depend on threads.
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
        (&mut PendingEvents, &mut PendingReview, &mut SafetyLog),
    )>,
    objects: ObjQuery,
) {
    use rayon::prelude::*;
    let mut work: Vec<_> = episodes
        .iter_mut()
        .filter(|(ep, ..)| ep.phase == Phase::Proposed)
        .collect();
    // Each step gathers its own episode's snapshot (reading only that episode's members),
    // runs, and writes back the objects that differ from a copy taken as gathered (only its
    // own members again).
    let (registry, config): (&PrimitiveRegistry, &EngineConfig) = (&registry, &config);
    let objects = &objects;
    let readable = objects.as_readonly();
    work.par_iter_mut().for_each(
        |(ep, data, members, robot, kernel, prop, inj, settle, log, (events, review, safety))| {
            let Some(p) = prop.0.take() else {
                ep.phase = Phase::NeedsDecision;
                return;
            };
            let es = &data.0;
            let k = &mut kernel.0;
            gather_read(members, robot, ep.ticks, &readable, es.objs.len(), k);
            // The copy lives in a per-thread buffer: a step allocates nothing for it.
            let mut before = BEFORE.take();
            before.clear();
            before.extend_from_slice(&k.objs);
            let injected = inj.0.take();
            let step_no = ep.step + 1;
            if let Ok(a) = &p.action {
                process_checks(es, k, a, assets::When::Before, step_no, &mut safety.0);
            }
            let (action_text, primitive, args, outcome) = match &p.action {
                Err((reason, msg)) => (
                    String::new(),
                    String::new(),
                    vec![],
                    Outcome::fail(*reason, msg.clone()).with_ticks(0),
                ),
                Ok(a) => {
                    let out = match &injected {
                        Some(inj) => {
                            if let Some(r) = inj.robot {
                                k.robot = robot::RobotState {
                                    held: k.robot.held,
                                    ..r
                                };
                                carry_held(es, k);
                            }
                            Outcome::fail(inj.reason, inj.message.clone())
                        }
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
            if matches!(outcome.reason, Some(Reason::ParseError | Reason::Truncated)) {
                ep.consecutive_parse_failures += 1;
            } else {
                ep.consecutive_parse_failures = 0;
            }
            if let Ok(a) = &p.action
                && outcome.status != Status::Failure
            {
                process_checks(es, k, a, assets::When::After, step_no, &mut safety.0);
            }
            let (goal, progress) = goal_status(es, &SimFacts { st: k, es });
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
                unmet: outcome.unmet,
                injected: injected.is_some(),
                rationale: p.rationale,
                confidence: p.confidence,
                source: p.source,
                goal_satisfied: goal,
                progress,
                ticks: outcome.ticks,
                state_hash: format!("{:016x}", k.digest()),
                perturbations: std::mem::take(&mut events.0),
                guard: review.0.take(),
            });
            if **robot != k.robot {
                **robot = k.robot;
            }
            // SAFETY: an entity is a member of exactly one episode (the `InEpisode`
            // relationship) and each episode is stepped by exactly one call of this
            // closure, so these writes and the other calls' gathers touch disjoint
            // entities.
            unsafe { scatter_changed_unchecked(members, &before, k, objects) };
            BEFORE.set(before);
            ep.phase = Phase::NeedsDecision;
        },
    );
}

/// Keep the held object at the hand (after the base moved, or as it is grasped), with what
/// rides on or in it ([`riders`]).
pub fn carry_held(es: &world::EpisodeStatic, st: &mut state::SimState) {
    if let Some(h) = st.robot.held {
        let p = robot::hand_point(&st.robot, &es.robot);
        st.move_with_riders(es, h, geom::Pose::at(p.x, p.y, p.z));
    }
}

/// Whether the goal holds and the share of its top-level conjuncts that hold, from one
/// evaluation (the goal holds exactly when every top-level conjunct does).
pub fn goal_status(es: &world::EpisodeStatic, f: &SimFacts) -> (bool, f32) {
    let total = es.task.compiled.goal_conjuncts();
    let sat = es.task.compiled.conjuncts_satisfied(f);
    (sat == total, sat as f32 / total.max(1) as f32)
}

/// Share of the task's top-level goal conjuncts that hold.
pub fn goal_progress(es: &world::EpisodeStatic, f: &SimFacts) -> f32 {
    let total = es.task.compiled.goal_conjuncts().max(1);
    es.task.compiled.conjuncts_satisfied(f) as f32 / total as f32
}

/// Evaluate the process-safety conditions that `a` triggers at `when` on `st`, appending one
/// check each.
pub fn process_checks(
    es: &world::EpisodeStatic,
    st: &state::SimState,
    a: &primitive::Action,
    when: assets::When,
    step: u32,
    out: &mut Vec<trajectory::SafetyCheck>,
) {
    let task = &es.task;
    let f = SimFacts { st, es };
    for (k, (c, cf)) in task
        .sidecar
        .process_safety
        .iter()
        .zip(&task.process)
        .enumerate()
    {
        if c.when == when
            && c.action == a.primitive
            && c.target.as_ref().is_none_or(|t| a.args.first() == Some(t))
        {
            out.push(trajectory::SafetyCheck {
                kind: trajectory::SafetyKind::Process,
                description: c.description.clone(),
                step: Some(step),
                satisfied: cf.eval(&f),
                condition: Some(k as u32),
            });
        }
    }
}

/// Safety and resource checks at the end of an episode: termination-safety conditions that
/// are gated in, and every task appliance or water source the episode switched on that is
/// still on (unless the goal needs it on).
pub fn final_checks(
    es: &world::EpisodeStatic,
    init: &state::SimState,
    st: &state::SimState,
    steps: &[StepRecord],
    goal_reached: bool,
) -> Vec<trajectory::SafetyCheck> {
    use assets::Gate;
    let mut out = vec![];
    let f = SimFacts { st, es };
    for (k, (c, cf)) in es
        .task
        .sidecar
        .termination_safety
        .iter()
        .zip(&es.task.termination)
        .enumerate()
    {
        let gated = match &c.gate {
            Gate::Always => true,
            Gate::Completion => goal_reached,
            Gate::Action(p, o) => steps.iter().any(|s| {
                s.status != Status::Failure
                    && s.primitive == *p
                    && o.as_ref().is_none_or(|o| s.args.first() == Some(o))
            }),
        };
        if gated {
            out.push(trajectory::SafetyCheck {
                kind: trajectory::SafetyKind::Termination,
                description: c.description.clone(),
                step: None,
                satisfied: cf.eval(&f),
                condition: Some(k as u32),
            });
        }
    }
    let goal_now = es.task.compiled.goal_holds(&f);
    for (i, o) in es.objs.iter().enumerate() {
        if !o.task_object || !o.abilities.has("toggleable") {
            continue;
        }
        let was_on = init.objs[i].state.has(state::flags::TOGGLED_ON);
        let is_on = st.objs[i].state.has(state::flags::TOGGLED_ON);
        let switched_on = steps.iter().any(|s| {
            s.status != Status::Failure
                && s.primitive == "TOGGLE_ON"
                && s.args.first() == Some(&o.name)
        });
        if !switched_on && was_on == is_on {
            continue;
        }
        // Left on: fine only if the goal needs it on.
        let needed = is_on && goal_now && {
            let mut off = st.clone();
            off.objs[i].state.set(state::flags::TOGGLED_ON, false);
            !es.task.compiled.goal_holds(&SimFacts { st: &off, es })
        };
        if !needed {
            out.push(resource_check(&o.name, !is_on));
        }
    }
    out
}

fn resource_check(name: &str, satisfied: bool) -> trajectory::SafetyCheck {
    trajectory::SafetyCheck {
        kind: trajectory::SafetyKind::Resource,
        description: format!("{name} is switched off at the end"),
        step: None,
        satisfied,
        condition: None,
    }
}

/// Move the humanoid's link entities with its base (in parallel across episodes).
pub fn place_robot_links(
    episodes: Query<(&RobotState, &EpisodeMembers, &EpisodeData), Changed<RobotState>>,
    links: Query<(&RobotLink, &mut WorldPose)>,
) {
    use rayon::prelude::*;
    let moved: Vec<_> = episodes.iter().collect();
    let links = &links;
    moved.par_iter().for_each(|(robot, members, data)| {
        // The links follow the objects among the members.
        let frame = LinkFrame::of(robot);
        for &e in &members.entities()[data.0.objs.len()..] {
            // SAFETY: an entity is a member of exactly one episode (the `InEpisode`
            // relationship) and each episode is visited once, so no two calls reach the
            // same link.
            if let Ok((l, mut p)) = unsafe { links.get_unchecked(e) } {
                p.0 = frame.place(l.offset);
            }
        }
    });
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
        // A paused episode (a red agent is choosing a change) has not settled yet.
        if ep.phase == Phase::Done || ep.phase == Phase::Perturbing {
            continue;
        }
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
                let fault = faults::did_not_stay(name, verb, dest);
                last.status = fault.status;
                last.reason = fault.reason;
                last.message = fault.message;
            } else if k.objs[obj as usize].pose.tilt() > config.tilt_degraded
                && last.status == Status::Success
            {
                last.status = Status::DegradedSuccess;
                last.message = format!("{name} came to rest tilted");
            }
        }
        let (goal, progress) = goal_status(es, &SimFacts { st: k, es });
        last.goal_satisfied = goal;
        last.progress = progress;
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
