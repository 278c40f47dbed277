//! Run assembly: the run's kinds put into its app, so the batch runner only spawns, ticks and
//! collects.
//!
//! [`plugins`] adds what a kind needs before the app is finished (the `model` planner's
//! `LearnPlugin`, the recorder); [`assemble`] inserts the backends of the run's planner, guard
//! and perturber (chat-model pools, a checkpoint, recorded replies), a plugin kind through its
//! registered `install` ([`crate::kinds`]), and an [`EpisodeKit`] whose observer gives every
//! episode its components as it is spawned (`On<Add<Episode>>`): the planner's, the guard's
//! state, the perturbation plan and the context log, sharing one oracle search memo.

use crate::kinds::{Kinds, Role};
use crate::run_config::{ExternalHook, GuardKind, PerturberKind, PlannerKind, RunConfig, RunError};
use bevy_app::App;
use bevy_ecs::prelude::*;
use dynaplan_agents::context::ContextLog;
use dynaplan_agents::openai::PlannerRole;
use dynaplan_agents::role::{ChatModel, LiveAgent, Replies, ReplyMap, Role as LlmRole};
use dynaplan_core::assets::Library;
use dynaplan_core::prelude::*;
use dynaplan_guard::llm::GuardRole;
use dynaplan_perturb::red::RedRole;
use std::sync::Arc;

/// The plugins the run's kinds and recording need, added before the app is finished.
pub(crate) fn plugins(app: &mut App, cfg: &RunConfig, model: bool) {
    if model {
        app.add_plugins(dynaplan_learn::LearnPlugin);
    }
    if let Some(path) = &cfg.record {
        app.add_plugins(dynaplan_record::RecordPlugin {
            path: path.clone(),
            meta: cfg.record_meta.clone(),
            carry: cfg.carry.clone(),
        });
    }
}

/// The `model` planner's checkpoint, loaded before the app is built.
pub(crate) fn policy(cfg: &RunConfig) -> Result<Option<Arc<dynaplan_learn::Policy>>, RunError> {
    match &cfg.planner {
        PlannerKind::Model { dir } => dynaplan_learn::Policy::load(dir)
            .map(|p| Some(Arc::new(p)))
            .map_err(|e| RunError::Agent(format!("--planner model:{}: {e}", dir.display()))),
        _ => Ok(None),
    }
}

/// Put the run's kinds into `app`: run labels and memory switches, the backends, the episode
/// kit and its observer, and the agent pools the runner waits on. Returns the `external`
/// planner's hook.
pub(crate) fn assemble(
    app: &mut App,
    lib: &Library,
    cfg: &RunConfig,
    policy: Option<Arc<dynaplan_learn::Policy>>,
) -> Result<Option<ExternalHook>, RunError> {
    app.insert_resource(cfg.memory.clone());
    app.insert_resource(RunLabels {
        planner: cfg.planner.name(),
        stage: cfg.stage,
        combos: cfg.labels.as_deref().cloned().unwrap_or_default(),
    });
    let hook = planner_backend(app, cfg, policy)?;
    perturber(app, cfg)?;
    guard_backend(app, cfg)?;
    let kit = EpisodeKit::of(app, lib, cfg);
    app.insert_resource(kit);
    app.add_observer(attach_kit);
    let pools = AgentPools::of(app.world());
    if cfg.record.is_some() {
        app.insert_resource(agent_models(app.world()));
    }
    app.insert_resource(pools);
    Ok(hook)
}

/// What every episode of a run gets when it is spawned.
#[derive(Resource)]
pub(crate) struct EpisodeKit {
    planner: PlannerKind,
    /// The built-in guard's state (the built-in and the chat-model review).
    guarded: bool,
    perturb: Option<dynaplan_perturb::PerturbConfig>,
    types: dynaplan_perturb::PerturbationRegistry,
    /// Reference plan length by combination (the perturbation budget's horizon).
    ref_len: Vec<usize>,
    contexts: bool,
}

impl EpisodeKit {
    fn of(app: &App, lib: &Library, cfg: &RunConfig) -> Self {
        Self {
            planner: cfg.planner.clone(),
            guarded: matches!(cfg.guard, Some(GuardKind::Builtin | GuardKind::OpenAi(_))),
            perturb: cfg.perturb.clone(),
            types: app
                .world()
                .get_resource::<dynaplan_perturb::PerturbationRegistry>()
                .cloned()
                .unwrap_or_default(),
            ref_len: lib
                .combos
                .iter()
                .map(|c| lib.tasks[c.task].sidecar.reference_plan.len())
                .collect(),
            contexts: cfg.save_contexts || cfg.record.is_some(),
        }
    }
}

/// Give a spawned episode the run's planner, guard state, perturbation plan and context log
/// (a plugin kind's components come from the observer its `install` added).
fn attach_kit(
    add: On<Add<Episode>>,
    kit: Res<EpisodeKit>,
    episodes: Query<&Episode>,
    mut commands: Commands,
) {
    let e = add.event().entity;
    let Ok(ep) = episodes.get(e) else { return };
    let mut em = commands.entity(e);
    // One search memo per episode, shared by the privileged searchers.
    let search = dynaplan_agents::oracle::SearchCache::default();
    if let Some(p) = &kit.perturb {
        let ref_len = kit.ref_len[ep.combo];
        let mut pp =
            dynaplan_perturb::PerturbPlan::new(p, &kit.types, ep.run_seed, ep.index, ref_len);
        pp.search = search.clone();
        em.insert(pp);
    }
    if kit.guarded {
        let mut g = dynaplan_guard::Guarded::default();
        g.search = search.clone();
        em.insert(g);
    }
    planner_component(&mut em, &kit.planner, search);
    if kit.contexts {
        em.insert(ContextLog::default());
    }
}

/// The built-in planner's component (planners that read a context require its components,
/// `#[require]`).
fn planner_component(
    em: &mut EntityCommands,
    planner: &PlannerKind,
    search: dynaplan_agents::oracle::SearchCache,
) {
    match planner {
        PlannerKind::Oracle => {
            em.insert(dynaplan_agents::OraclePlanner {
                cache: search,
                ..Default::default()
            });
        }
        PlannerKind::Belief { noise } => {
            em.insert(dynaplan_agents::belief::BeliefPlanner::new(*noise));
        }
        PlannerKind::OpenAi(_) => {
            em.insert(dynaplan_agents::openai::OpenAiPlanner::default());
        }
        PlannerKind::Model { .. } => {
            em.insert(dynaplan_learn::ModelPlanner::default());
        }
        PlannerKind::Replay { .. } => {
            em.insert(dynaplan_agents::replay::ReplayPlanner::default());
        }
        PlannerKind::External { .. } => {
            em.insert(dynaplan_agents::external::ExternalPlanner);
        }
        PlannerKind::Plugin(_) => {}
    }
}

/// The backend of the run's planner (a chat model's pool, a checkpoint, recorded replies, the
/// external planner's answers, a plugin kind's `install`); the external planner's hook.
fn planner_backend(
    app: &mut App,
    cfg: &RunConfig,
    policy: Option<Arc<dynaplan_learn::Policy>>,
) -> Result<Option<ExternalHook>, RunError> {
    if let Some(policy) = policy {
        app.insert_resource(dynaplan_learn::ModelBackend { policy });
    }
    match &cfg.planner {
        PlannerKind::OpenAi(c) => {
            let prompt = dynaplan_agents::openai::planner_system_prompt(
                app.world().resource::<PrimitiveRegistry>(),
            );
            live::<PlannerRole>(app, c, prompt)?;
        }
        PlannerKind::Replay { model, replies } => {
            replayed::<PlannerRole>(app, model, replies.clone());
        }
        PlannerKind::External { hook: Some(h), .. } => {
            app.init_resource::<dynaplan_agents::external::ExternalAnswers>();
            return Ok(Some(h.clone()));
        }
        PlannerKind::External { name, hook: None } => {
            return Err(RunError::Agent(format!(
                "the external planner `{name}` has no function to call"
            )));
        }
        PlannerKind::Plugin(spec) => {
            Kinds::install(app, Role::Planner, spec).map_err(RunError::Agent)?;
        }
        PlannerKind::Oracle | PlannerKind::Belief { .. } | PlannerKind::Model { .. } => {}
    }
    Ok(None)
}

/// The perturbation budget, and who chooses perturbations besides the sampler (the red
/// agent, live or replayed; a plugin kind's `install`).
fn perturber(app: &mut App, cfg: &RunConfig) -> Result<(), RunError> {
    let Some(p) = &cfg.perturb else {
        return Ok(());
    };
    app.insert_resource(p.clone());
    match (&cfg.perturber, &cfg.replayed) {
        (Some(PerturberKind::OpenAi(c)), Some(r)) => {
            replayed::<RedRole>(app, &c.model, r.red.clone());
        }
        (Some(PerturberKind::OpenAi(c)), None) => {
            live::<RedRole>(app, c, dynaplan_perturb::red::RED_SYSTEM_PROMPT.into())?;
        }
        (Some(PerturberKind::Plugin(spec)), _) => {
            Kinds::install(app, Role::Perturber, spec).map_err(RunError::Agent)?;
        }
        (None, _) => {}
    }
    Ok(())
}

/// The chat-model guard (live or replayed) or a plugin's backend; the built-in review needs
/// nothing.
fn guard_backend(app: &mut App, cfg: &RunConfig) -> Result<(), RunError> {
    match (&cfg.guard, &cfg.replayed) {
        (Some(GuardKind::OpenAi(c)), Some(r)) => {
            replayed::<GuardRole>(app, &c.model, r.guard.clone());
        }
        (Some(GuardKind::OpenAi(c)), None) => {
            let prompt = dynaplan_guard::llm::guard_system_prompt(
                app.world().resource::<PrimitiveRegistry>(),
            );
            live::<GuardRole>(app, c, prompt)?;
        }
        (Some(GuardKind::Plugin(spec)), _) => {
            Kinds::install(app, Role::Guard, spec).map_err(RunError::Agent)?;
        }
        (Some(GuardKind::Builtin) | None, _) => {}
    }
    Ok(())
}

/// Role `R` asks the chat model of `client` (a new pool), with `system_prompt`.
fn live<R: LlmRole>(
    app: &mut App,
    client: &dynaplan_llm::ClientConfig,
    system_prompt: String,
) -> Result<(), RunError> {
    let pool =
        dynaplan_llm::LlmPool::new(client.clone()).map_err(|e| RunError::Agent(e.to_string()))?;
    app.insert_resource(ChatModel::<R>::Live(LiveAgent::new(
        pool,
        client.model.clone(),
        system_prompt,
    )));
    Ok(())
}

/// Role `R`'s replies come from a log (no request is sent).
fn replayed<R: LlmRole>(app: &mut App, model: &str, replies: Arc<ReplyMap<R>>) {
    app.insert_resource(ChatModel::<R>::Replay(Replies::new(model, replies)));
}

/// The model of role `R`'s live chat model, if it has one.
fn live_model<R: LlmRole>(world: &World) -> Option<String> {
    world
        .get_resource::<ChatModel<R>>()
        .and_then(|m| m.live())
        .map(|l| l.model.clone())
}

/// The models the recorder names the live agents' exchanges by.
fn agent_models(world: &World) -> dynaplan_record::AgentModels {
    dynaplan_record::AgentModels {
        planner: live_model::<PlannerRole>(world),
        guard: live_model::<GuardRole>(world),
        red: live_model::<RedRole>(world),
    }
}

/// A chat-model pool of the run and the phase an episode waiting on it is in.
#[derive(Clone)]
pub struct AgentPool {
    /// `planner`, `guard` or `perturber` ([`LlmRole::NAME`]).
    pub role: &'static str,
    pub phase: Phase,
    pub pool: dynaplan_llm::LlmPool,
}

impl AgentPool {
    /// Role `R`'s pool, if it asks a live chat model.
    fn of<R: LlmRole>(world: &World) -> Option<Self> {
        let live = world.get_resource::<ChatModel<R>>()?.live()?;
        Some(Self {
            role: R::NAME,
            phase: R::WAITING,
            pool: live.pool.clone(),
        })
    }
}

/// The chat-model pools of a run (handles on the roles' pools), by role: what the runner
/// waits on when every live episode waits on a server.
#[derive(Resource, Clone, Default)]
pub struct AgentPools(pub Vec<AgentPool>);

impl AgentPools {
    fn of(world: &World) -> Self {
        let pools = [
            AgentPool::of::<PlannerRole>(world),
            AgentPool::of::<GuardRole>(world),
            AgentPool::of::<RedRole>(world),
        ];
        Self(pools.into_iter().flatten().collect())
    }
}
