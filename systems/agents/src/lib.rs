//! dynaplan agents: planners that decide in the [`EpisodeSystems::Decide`] set.
//!
//! `oracle` is privileged and search-based ([`oracle`]); `belief` sees only its context and
//! plans on its own belief ([`belief`]); `openai` asks any OpenAI-compatible model
//! ([`openai`]). Planners attach to episodes by component, so one world can run different
//! planners side by side. Contexts (SPEC §4) are built in BuildContext ([`context`]).

pub mod belief;
pub mod context;
pub mod external;
pub mod openai;
pub mod oracle;
pub mod replay;
pub mod role;

use bevy_app::{App, Plugin, Update};
use bevy_ecs::prelude::*;
use dynaplan_core::episode::gather;
use dynaplan_core::prelude::*;
use rayon::prelude::*;
use std::collections::VecDeque;

/// Marks an episode as driven by the oracle; holds its cached plan.
#[derive(Component, Clone, Debug, Default)]
pub struct OraclePlanner {
    /// Remaining plan with the predicted abstract state after each action.
    pub plan: VecDeque<(Action, u64)>,
    /// Abstract key the world should have now (after the last executed step).
    pub expect: Option<u64>,
    /// Number of searches run for this episode.
    pub searches: u32,
    /// The episode's search memo (shared with the guard and the perturber by the runner);
    /// used for a fresh plan, bypassed when the world surprised the current one.
    pub cache: oracle::SearchCache,
}

/// Adds the oracle's decide system.
#[derive(Default)]
pub struct AgentsPlugin;

impl Plugin for AgentsPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<context::MemoryConfig>()
            .init_resource::<external::ExternalAnswers>()
            .add_plugins(role::LlmRolePlugin::<openai::PlannerRole>::default())
            .add_systems(
                Update,
                context::build_contexts.in_set(EpisodeSystems::BuildContext),
            )
            .add_systems(
                Update,
                (
                    decide_oracle,
                    belief::decide_belief,
                    // A chat-model planner's systems run in a run that has its backend.
                    openai::decide_openai.run_if(role::ChatModel::<openai::PlannerRole>::is_live),
                    replay::decide_replay.run_if(role::ChatModel::<openai::PlannerRole>::is_replay),
                    external::decide_external,
                )
                    .chain()
                    .in_set(EpisodeSystems::Decide),
            )
            .add_systems(
                Update,
                context::observe_episodes.in_set(EpisodeSystems::Observe),
            )
            .add_systems(
                Update,
                context::save_contexts.in_set(GuardSystems::SaveContext),
            );
    }
}

type ObjRead<'w, 's> =
    Query<'w, 's, (&'static mut WorldPose, &'static mut ObjectState), Without<RobotLink>>;

/// Propose the next oracle action for every episode that needs one, replanning when the world
/// differs from the plan's prediction. The snapshots are gathered in query order, then the
/// episodes decide in parallel on the ambient rayon pool: each decision reads only its own
/// episode (its snapshot, plan and search memo), so the result does not depend on threads.
#[allow(clippy::type_complexity)]
pub fn decide_oracle(
    registry: Res<PrimitiveRegistry>,
    mut episodes: Query<(
        &mut Episode,
        &EpisodeData,
        &EpisodeMembers,
        &RobotState,
        &mut Kernel,
        &mut PendingProposal,
        &mut OraclePlanner,
    )>,
    objects: ObjRead,
) {
    let mut work: Vec<_> = episodes
        .iter_mut()
        .filter(|(ep, ..)| ep.phase == Phase::NeedsDecision)
        .map(|(ep, data, members, robot, mut kernel, prop, oracle)| {
            let es = &data.0;
            gather(
                members,
                robot,
                ep.ticks,
                &objects,
                es.objs.len(),
                &mut kernel.0,
            );
            (ep, es, kernel, prop, oracle)
        })
        .collect();
    let registry: &PrimitiveRegistry = &registry;
    work.par_iter_mut()
        .for_each(|(ep, es, kernel, prop, oracle)| {
            decide_one(registry, es, &kernel.0, oracle, prop);
            ep.phase = Phase::Proposed;
        });
}

/// One oracle decision from the gathered snapshot `k`.
fn decide_one(
    registry: &PrimitiveRegistry,
    es: &EpisodeStatic,
    k: &SimState,
    oracle: &mut OraclePlanner,
    prop: &mut PendingProposal,
) {
    let now = oracle::abstract_key(es, k);
    let surprised = oracle.expect.is_some_and(|e| e != now);
    if surprised || oracle.plan.is_empty() {
        oracle.searches += 1;
        oracle.plan.clear();
        let limits = oracle::SearchLimits::default();
        // After a surprise the world left the plan's prediction: search from the state
        // as it is (a memoised plan for the same abstract state may be what just failed).
        let found = if surprised {
            oracle::plan(registry, es, k, limits)
        } else {
            oracle.cache.plan(registry, es, k, limits)
        };
        if let Some(p) = found {
            let keys = oracle::predict(registry, es, k, &p);
            oracle.plan = p.into_iter().zip(keys).collect();
        }
    }
    let (action, rationale) = match oracle.plan.pop_front() {
        Some((a, key)) => {
            oracle.expect = Some(key);
            let left = oracle.plan.len();
            (
                a,
                format!("shortest safe plan: {left} step(s) after this one"),
            )
        }
        None => {
            oracle.expect = None;
            (
                Action::new("WAIT", &[]),
                "no plan found from this state; waiting".to_string(),
            )
        }
    };
    prop.0 = Some(Proposal {
        action: Ok(action),
        rationale,
        confidence: 1.0,
        source: "oracle".into(),
    });
}
