//! The tick: every stage an episode goes through in one `Update`, who owns it, and the end of
//! an episode as part of the schedule.
//!
//! [`EpisodeSystems`] is a chain; each stage names the crate and the systems that run in it.
//! Stages a crate refines have their own sub-sets ([`GuardSystems`], [`EvaluateSystems`];
//! `dynaplan_physics::PhysicsSystems` for `Physics`). Episodes that wait on an agent server
//! (phase `Waiting`, `Reviewing`, `Perturbing`) skip every stage until the reply is in.
//!
//! An episode ends inside the schedule: `Evaluate` decides it is over
//! ([`EvaluateSystems::End`]), assembles its [`Trajectory`] into a [`Finished`] component and
//! writes an [`EpisodeFinished`] message ([`EvaluateSystems::Assemble`]); crates with
//! per-episode counters add them to the trajectory ([`EvaluateSystems::Annotate`]); `Record`
//! writes the episode's summary from the message, and the runner takes the trajectory and
//! despawns the episode after the tick.

use crate::episode::{Episode, EpisodeData, InitialState, Kernel, Phase, SafetyLog, StepLog};
use crate::trajectory::{Trajectory, horizon_length};
use bevy_app::{App, Update};
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::{LogLevel, ScheduleBuildSettings};
use std::collections::BTreeMap;

/// The ordered stages of one tick.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum EpisodeSystems {
    /// Planner contexts (scene graph, map, first-person view) for episodes whose planner reads
    /// one: `dynaplan_agents::context::build_contexts`.
    BuildContext,
    /// One proposal per episode that needs a decision, chained by planner kind: agents'
    /// `decide_oracle`, `decide_belief`, `decide_openai`, `decide_replay`, learn's
    /// `decide_model`.
    Decide,
    /// The guard's review of the proposal ([`GuardSystems`]).
    Guard,
    /// Execution-level perturbations of the step about to run (injected failures): perturb's
    /// `collect_red`, `perturb_execution`.
    PerturbExecution,
    /// The proposal runs on the episode's snapshot: core's `execute_proposals`,
    /// `place_robot_links`.
    Execute,
    /// Placement regression of the step that ran, and environment changes before the next
    /// decision: perturb's `perturb_world`.
    PerturbWorld,
    /// Rigid-body settling of each episode's own rapier world (`dynaplan_physics`; symbolic
    /// apps leave the plugin out, so the stage is empty there).
    Physics,
    /// The robot looks at the settled world (observation memory of context-based planners):
    /// agents' `observe_episodes`.
    Observe,
    /// Settled placements are graded, ended episodes become trajectories ([`EvaluateSystems`]).
    Evaluate,
    /// The MCAP log (`dynaplan_record`): the tick's steps, then the summaries of the episodes
    /// that ended in it.
    Record,
}

/// Sub-stages of [`EpisodeSystems::Guard`].
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum GuardSystems {
    /// The planner's context is saved with the proposal it led to, before the guard may replace
    /// the proposal: agents' `save_contexts`.
    SaveContext,
    /// The review itself: guard's `review_proposals`, `collect_reviews`.
    Review,
}

/// Sub-stages of [`EpisodeSystems::Evaluate`].
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum EvaluateSystems {
    /// Settled placements are graded and episodes that are over are marked `Done`: core's
    /// `finalize_settled`, `end_episodes`.
    End,
    /// Every episode that just ended gets its [`Finished`] trajectory and an
    /// [`EpisodeFinished`] message: core's [`assemble_trajectories`].
    Assemble,
    /// Crates that keep per-episode counters write them into the trajectory (agents: the
    /// planner's server faults; guard: the LLM guard's; perturb: the red agent's). Each writes
    /// its own field, so these systems are declared ambiguous with one another.
    Annotate,
}

/// Labels a run writes into every trajectory (set by the runner; empty by default).
#[derive(Resource, Clone, Debug, Default)]
pub struct RunLabels {
    /// The planner's name (`oracle`, `belief`, `openai:<model>`, ...).
    pub planner: String,
    /// Training stage of a synthesis run.
    pub stage: Option<u8>,
    /// Split and regime of each combination, by combination index.
    pub combos: BTreeMap<usize, (String, Option<String>)>,
}

/// The trajectory of an episode that ended (inserted in [`EvaluateSystems::Assemble`]).
#[derive(Component, Clone, Debug)]
pub struct Finished(pub Trajectory);

/// An episode ended in this tick; its trajectory is the entity's [`Finished`] component.
/// Written in episode order.
#[derive(Message, Clone, Copy, Debug, PartialEq, Eq)]
pub struct EpisodeFinished {
    pub entity: Entity,
    pub episode: u64,
}

/// Configure the stages and their sub-sets on `app`. Ambiguity detection is an error: two systems of one stage that touch the same data must be
/// ordered, so that no run depends on the order the executor happens to pick.
pub fn configure(app: &mut App) {
    app.edit_schedule(Update, |s| {
        s.set_build_settings(ScheduleBuildSettings {
            ambiguity_detection: LogLevel::Error,
            ..Default::default()
        });
    });
    app.add_message::<EpisodeFinished>()
        .init_resource::<RunLabels>()
        .configure_sets(
            Update,
            (
                EpisodeSystems::BuildContext,
                EpisodeSystems::Decide,
                EpisodeSystems::Guard,
                EpisodeSystems::PerturbExecution,
                EpisodeSystems::Execute,
                EpisodeSystems::PerturbWorld,
                EpisodeSystems::Physics,
                EpisodeSystems::Observe,
                EpisodeSystems::Evaluate,
                EpisodeSystems::Record,
            )
                .chain(),
        )
        .configure_sets(
            Update,
            (GuardSystems::SaveContext, GuardSystems::Review)
                .chain()
                .in_set(EpisodeSystems::Guard),
        )
        .configure_sets(
            Update,
            (
                EvaluateSystems::End,
                EvaluateSystems::Assemble,
                EvaluateSystems::Annotate,
            )
                .chain()
                .in_set(EpisodeSystems::Evaluate),
        );
}

/// Assemble the trajectory of every episode that ended and has none yet, and announce it.
#[allow(clippy::type_complexity)]
pub fn assemble_trajectories(
    mut commands: Commands,
    labels: Res<RunLabels>,
    episodes: Query<
        (
            Entity,
            &Episode,
            &EpisodeData,
            &StepLog,
            &Kernel,
            &SafetyLog,
            &InitialState,
        ),
        Without<Finished>,
    >,
    mut out: MessageWriter<EpisodeFinished>,
) {
    let mut ended = vec![];
    for (e, ep, data, log, kernel, safety, init) in &episodes {
        if ep.phase != Phase::Done {
            continue;
        }
        let es = &data.0;
        let task = &es.task;
        let facts = crate::world::SimFacts { st: &kernel.0, es };
        let total = task.compiled.goal_conjuncts().max(1);
        let sat = task.compiled.conjuncts_satisfied(&facts);
        let label = labels.combos.get(&ep.combo);
        let mut checks = safety.0.clone();
        checks.extend(crate::final_checks(
            es, &init.0, &kernel.0, &log.0, ep.success,
        ));
        let traj = Trajectory {
            episode: ep.index,
            seed: ep.run_seed,
            task: task.name.clone(),
            family: task.sidecar.family.clone(),
            scene: es.scene.name.clone(),
            scene_variant: es.scene.variant,
            combo: ep.combo,
            split: label.map(|l| l.0.clone()),
            regime: label.and_then(|l| l.1.clone()),
            planner: labels.planner.clone(),
            stage: labels.stage,
            success: ep.success,
            end: ep.end,
            num_steps: ep.step,
            reference_length: task.sidecar.reference_plan.len(),
            horizon_length: horizon_length(&task.sidecar.reference_plan),
            goal_progress: sat as f64 / total as f64,
            safety: checks,
            agent: None,
            guard_agent: None,
            red_agent: None,
            perturb_slots: None,
            ground_error: None,
            diagnosis: None,
            steps: log.0.clone(),
        };
        ended.push((ep.index, e, traj));
    }
    ended.sort_by_key(|(i, _, _)| *i);
    for (episode, entity, traj) in ended {
        commands.entity(entity).insert(Finished(traj));
        out.write(EpisodeFinished { entity, episode });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn touch(mut q: Query<&mut Episode>) {
        for mut e in &mut q {
            e.ticks += 1;
        }
    }

    fn touch_too(mut q: Query<&mut Episode>) {
        for mut e in &mut q {
            e.ticks += 2;
        }
    }

    fn app_with(f: impl FnOnce(&mut App)) -> App {
        let mut app = App::new();
        app.add_plugins(crate::CorePlugin);
        f(&mut app);
        app
    }

    #[test]
    fn unordered_systems_on_the_same_data_fail_the_schedule() {
        let mut app = app_with(|app| {
            app.add_systems(Update, (touch, touch_too).in_set(EpisodeSystems::Decide));
        });
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| app.update()));
        assert!(r.is_err(), "an ambiguity must not pass");
        let mut app = app_with(|app| {
            app.add_systems(
                Update,
                (touch, touch_too).chain().in_set(EpisodeSystems::Decide),
            );
        });
        app.update();
    }
}
