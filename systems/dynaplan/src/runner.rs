//! Batch runner: spawns episodes into one world (at most `batch` alive at once), ticks the
//! schedule until all end, and collects their trajectories in episode order.

use crate::DynaplanPlugins;
use bevy_app::App;
use bevy_ecs::prelude::*;
use dynaplan_agents::OraclePlanner;
use dynaplan_agents::belief::BeliefPlanner;
use dynaplan_agents::context::{
    ContextLog, MemoryConfig, NeedsContext, PlannerContext, SavedContext,
};
use dynaplan_agents::openai::{OpenAiBackend, OpenAiPlanner, planner_system_prompt};
use dynaplan_core::assets::Library;
use dynaplan_core::episode::{EpisodeSpawn, spawn_episode};
use dynaplan_core::prelude::*;
use dynaplan_core::rng::{Rng, stream};
use dynaplan_core::variant::SceneVariation;
use dynaplan_core::world::{GroundError, ground, ground_in};
use serde::Serialize;
use std::sync::Arc;

/// Planner choice.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlannerKind {
    /// Privileged search.
    Oracle,
    /// Context-only planner with its own belief; `noise` is its error rate.
    Belief { noise: f32 },
    /// An OpenAI-compatible chat model.
    OpenAi(Box<dynaplan_llm::ClientConfig>),
    /// Replies recorded in a log, keyed by (episode, step), fed back through the `openai`
    /// planner's parser (replay; no server).
    #[serde(skip)]
    Replay {
        model: String,
        replies: Arc<dynaplan_agents::replay::Replies>,
    },
    /// A trained `dynaplan_learn` checkpoint folder, run in-process (`--planner model:DIR`).
    Model { dir: std::path::PathBuf },
}

impl PlannerKind {
    pub fn name(&self) -> String {
        match self {
            Self::Oracle => "oracle".into(),
            Self::Belief { .. } => "belief".into(),
            Self::OpenAi(c) => format!("openai:{}", c.model),
            Self::Replay { model, .. } => format!("openai:{model}"),
            Self::Model { dir } => format!("model:{}", dir.display()),
        }
    }
}

/// Guard choice for synthesis runs.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GuardKind {
    /// Built-in privileged review.
    Builtin,
    /// A chat model (falls back to the built-in review on unusable answers).
    OpenAi(Box<dynaplan_llm::ClientConfig>),
}

/// Extra app setup of a run (add plugins: primitives, perturbation types...), applied before the
/// app is finished.
#[derive(Clone, Default)]
pub struct AppSetup {
    add: Option<Arc<SetupFn>>,
    /// Catalogue names of the plugins (recorded in the run spec, so replay can add them).
    names: Vec<String>,
}

/// A function that adds plugins to the engine app.
pub type SetupFn = dyn Fn(&mut App) + Send + Sync;

impl AppSetup {
    /// A setup from code (its plugins have no catalogue names: a log it records replays only
    /// through a catalogue, with `jobs::replay_with`, if it is given names with
    /// [`AppSetup::named`]).
    pub fn new(f: impl Fn(&mut App) + Send + Sync + 'static) -> Self {
        Self {
            add: Some(Arc::new(f)),
            names: vec![],
        }
    }

    /// This setup, recorded under the catalogue names `names`.
    pub fn named(self, names: Vec<String>) -> Self {
        Self { names, ..self }
    }

    /// The catalogue names of the plugins.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Whether the setup adds nothing.
    pub fn is_empty(&self) -> bool {
        self.add.is_none()
    }

    /// Add the plugins to `app` (nothing for the default setup).
    pub fn apply(&self, app: &mut App) {
        if let Some(f) = &self.add {
            f(app);
        }
    }

    /// The engine app with these plugins added (see [`build_app`]).
    pub fn build_app(&self, mode: ExecMode) -> App {
        build_app_with(mode, |app| self.apply(app))
    }

    /// The primitive registry of the engine with these plugins: the built-in primitives, then
    /// the plugins' (what validate, import and bench search and replay with).
    pub fn registry(&self) -> PrimitiveRegistry {
        self.build_app(ExecMode::Symbolic)
            .world_mut()
            .remove_resource::<PrimitiveRegistry>()
            .expect("SkillsPlugin inserts the registry")
    }
}

impl std::fmt::Debug for AppSetup {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(if self.add.is_some() {
            "AppSetup(..)"
        } else {
            "AppSetup(none)"
        })
    }
}

/// Split and regime of each combination (by combination index).
pub type ComboLabels = std::collections::BTreeMap<usize, (String, Option<String>)>;

#[derive(Clone, Debug)]
pub struct RunConfig {
    pub planner: PlannerKind,
    pub episodes: usize,
    pub seed: u64,
    /// Most episodes alive in the world at once (0 = all).
    pub batch: usize,
    pub threads: usize,
    pub mode: ExecMode,
    /// Restrict to these combination indices (None = all).
    pub combos: Option<Vec<usize>>,
    /// Memory switches for context-based planners.
    pub memory: MemoryConfig,
    /// Keep every step's planner context and images in the results.
    pub save_contexts: bool,
    /// Record every episode to this MCAP file.
    pub record: Option<std::path::PathBuf>,
    /// Run metadata written into the log (the CLI's run description).
    pub record_meta: serde_json::Value,
    /// DynaGuard reviews every proposal.
    pub guard: Option<GuardKind>,
    /// DynaPerturb budget (None: no perturbations).
    pub perturb: Option<dynaplan_perturb::PerturbConfig>,
    /// Synthesis stage written into the trajectories.
    pub stage: Option<u8>,
    /// Split/regime labels written into the trajectories.
    pub labels: Option<Arc<ComboLabels>>,
    /// Run only these episode indices (shards, resume). Results come back in this order.
    pub only: Option<Vec<u64>>,
    /// Plugins to add to the engine (extension crates).
    pub setup: AppSetup,
    /// Resume: finished episodes copied from an interrupted log into the new one.
    pub carry: Option<dynaplan_record::CarryOver>,
    /// Seeded scene variants (layout jitter, clutter); the default runs the templates.
    pub variation: SceneVariation,
    /// Red agent choosing perturbations (None: the budgeted sampler chooses).
    pub perturber: Option<Box<dynaplan_llm::ClientConfig>>,
    /// Replay: the red agent's recorded replies stand in for its server (no request is sent).
    pub perturber_replay: Option<Arc<dynaplan_perturb::red::RedReplies>>,
    /// Replay: the LLM guard's recorded replies, by (episode, step reviewed).
    pub guard_replay: Option<Arc<dynaplan_guard::llm::GuardReplies>>,
    /// Synthesis: where the SFT targets carry their reasoning.
    pub reasoning: crate::sft::ReasoningMode,
    /// Saved context images go to `on_done` only: the returned results keep each context's
    /// JSON but not its images, so a caller that writes the images as episodes finish (the
    /// SFT export) does not hold every image until the run ends.
    pub stream_images: bool,
    /// Synthesis: how `messages.jsonl` points at its images.
    pub image_urls: crate::sft::ImageUrls,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            planner: PlannerKind::Oracle,
            episodes: 1,
            seed: 0,
            batch: 0,
            threads: 1,
            mode: ExecMode::Physical,
            combos: None,
            memory: MemoryConfig::default(),
            save_contexts: false,
            record: None,
            record_meta: serde_json::Value::Null,
            guard: None,
            perturb: None,
            stage: None,
            labels: None,
            only: None,
            setup: AppSetup::default(),
            carry: None,
            variation: SceneVariation::default(),
            perturber: None,
            perturber_replay: None,
            guard_replay: None,
            reasoning: crate::sft::ReasoningMode::Field,
            stream_images: false,
            image_urls: crate::sft::ImageUrls::File,
        }
    }
}

/// Everything needed to re-run a run exactly, as written into its MCAP log (`dynaplan.run`).
#[derive(Clone, Debug, Serialize, serde::Deserialize)]
pub struct RunSpec {
    /// The command that produced the run (`run`, `synthesize`, `eval`, `demo`).
    pub command: String,
    pub planner: PlannerKind,
    pub episodes: usize,
    pub seed: u64,
    pub mode: ExecMode,
    pub combos: Option<Vec<usize>>,
    pub memory: MemoryConfig,
    pub perturb: Option<dynaplan_perturb::PerturbConfig>,
    pub guard: Option<GuardKind>,
    pub stage: Option<u8>,
    pub labels: Option<ComboLabels>,
    pub only: Option<Vec<u64>>,
    pub assets: Option<String>,
    /// Example plugins the run added (`stir`, `knock`).
    #[serde(default)]
    pub plugins: Vec<String>,
    /// Seeded scene variants.
    #[serde(default, skip_serializing_if = "SceneVariation::is_none")]
    pub variation: SceneVariation,
    /// Red agent backend, if perturbations were chosen by a model.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub perturber: Option<Box<dynaplan_llm::ClientConfig>>,
    /// Synthesis: where the SFT targets carry their reasoning (`export` uses it by default).
    #[serde(default, skip_serializing_if = "crate::sft::ReasoningMode::is_field")]
    pub reasoning: crate::sft::ReasoningMode,
    /// Synthesis: how `messages.jsonl` points at its images (`export` uses it).
    #[serde(default, skip_serializing_if = "crate::sft::ImageUrls::is_file")]
    pub image_urls: crate::sft::ImageUrls,
}

impl RunConfig {
    /// The config with its run spec (`RunSpec::of`) recorded as the log's `record_meta`.
    pub fn with_spec(self, command: &str, assets: Option<&std::path::Path>) -> Self {
        let record_meta =
            serde_json::to_value(RunSpec::of(&self, command, assets)).expect("a run spec is JSON");
        Self {
            record_meta,
            ..self
        }
    }
}

impl RunSpec {
    pub fn of(cfg: &RunConfig, command: &str, assets: Option<&std::path::Path>) -> Self {
        Self {
            command: command.into(),
            planner: cfg.planner.clone(),
            episodes: cfg.episodes,
            seed: cfg.seed,
            mode: cfg.mode,
            combos: cfg.combos.clone(),
            memory: cfg.memory.clone(),
            perturb: cfg.perturb.clone(),
            guard: cfg.guard.clone(),
            stage: cfg.stage,
            labels: cfg.labels.as_ref().map(|l| (**l).clone()),
            only: cfg.only.clone(),
            assets: assets.map(|p| p.display().to_string()),
            plugins: cfg.setup.names().to_vec(),
            variation: cfg.variation.clone(),
            perturber: cfg.perturber.clone(),
            reasoning: cfg.reasoning,
            image_urls: cfg.image_urls,
        }
    }

    /// The run configuration (plugins and recording are the caller's business).
    pub fn config(&self) -> RunConfig {
        RunConfig {
            planner: self.planner.clone(),
            episodes: self.episodes,
            seed: self.seed,
            mode: self.mode,
            combos: self.combos.clone(),
            memory: self.memory.clone(),
            perturb: self.perturb.clone(),
            guard: self.guard.clone(),
            stage: self.stage,
            labels: self.labels.clone().map(Arc::new),
            only: self.only.clone(),
            save_contexts: self.stage.is_some(),
            variation: self.variation.clone(),
            perturber: self.perturber.clone(),
            reasoning: self.reasoning,
            image_urls: self.image_urls,
            ..Default::default()
        }
    }
}

/// One episode's trajectory (the `trajectories.jsonl` line) plus, when asked for, every
/// step's planner context. Derefs to the [`Trajectory`].
#[derive(Clone, Debug, Serialize)]
pub struct EpisodeResult {
    #[serde(flatten)]
    pub traj: Trajectory,
    /// Per-step planner contexts (when `save_contexts`).
    #[serde(skip)]
    pub contexts: Vec<SavedContext>,
}

impl std::ops::Deref for EpisodeResult {
    type Target = Trajectory;
    fn deref(&self) -> &Trajectory {
        &self.traj
    }
}

impl std::ops::DerefMut for EpisodeResult {
    fn deref_mut(&mut self) -> &mut Trajectory {
        &mut self.traj
    }
}

pub use dynaplan_core::trajectory::AgentCounts;

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Ground(#[from] GroundError),
    #[error("no task-scene combinations to run")]
    NoCombos,
    #[error("agent backend: {0}")]
    Agent(String),
    #[error(transparent)]
    Perturb(#[from] dynaplan_perturb::ConfigError),
}

/// The engine app with the default plugins, ready to be updated by hand.
pub fn build_app(mode: ExecMode) -> App {
    build_app_with(mode, |_| {})
}

/// Like [`build_app`], with `extra` adding plugins before the app is finished.
pub fn build_app_with(mode: ExecMode, extra: impl FnOnce(&mut App)) -> App {
    let mut app = App::new();
    app.add_plugins(DynaplanPlugins);
    // The stages are a chain, so the multi-threaded executor has nothing to overlap; parallel
    // work happens inside systems (rayon), per episode.
    app.edit_schedule(bevy_app::Update, |s| {
        s.set_executor(bevy_ecs::schedule::SingleThreadedExecutor::new());
    });
    app.insert_resource(EngineConfig {
        mode,
        ..Default::default()
    });
    extra(&mut app);
    app.finish();
    app.cleanup();
    app
}

/// Episode `i` of a run: which combination and the grounded world (scene templates as
/// authored).
pub fn prepare_episode(
    lib: &Library,
    combos: &[usize],
    seed: u64,
    i: u64,
) -> Result<EpisodeSpawn, GroundError> {
    prepare_episode_with(lib, combos, seed, i, &SceneVariation::default())
}

/// Like [`prepare_episode`], in the episode's seeded scene variant
/// ([`dynaplan_core::variant`]). A variant the task cannot be grounded in falls back to the
/// template (the trajectory then has no `scene_variant`).
pub fn prepare_episode_with(
    lib: &Library,
    combos: &[usize],
    seed: u64,
    i: u64,
    variation: &SceneVariation,
) -> Result<EpisodeSpawn, GroundError> {
    let ci = combos[(i as usize) % combos.len()];
    let c = &lib.combos[ci];
    let grounded = if variation.is_none() {
        None
    } else {
        ground_variant(lib, ci, seed, i, variation).ok()
    };
    let (es, init) = match grounded {
        Some(g) => g,
        None => ground(lib, c.task, c.scene, &mut Rng::new(seed, i, stream::GROUND))?,
    };
    let max_steps = lib.tasks[c.task].sidecar.reference_plan.len() as u32 + 10;
    Ok(EpisodeSpawn {
        index: i,
        run_seed: seed,
        combo: ci,
        data: Arc::new(es),
        init,
        max_steps,
    })
}

/// Ground combination `ci` in the seeded scene variant of episode `i` (no fallback).
pub fn ground_variant(
    lib: &Library,
    ci: usize,
    seed: u64,
    i: u64,
    variation: &SceneVariation,
) -> Result<(EpisodeStatic, SimState), GroundError> {
    let c = &lib.combos[ci];
    let id = dynaplan_core::variant::variant_id(seed, i);
    let (scene, nav) = lib.scene_variant(c.scene, variation, id);
    let mut rng = Rng::new(seed, i, stream::GROUND);
    ground_in(lib, c.task, Arc::new(scene), nav, &mut rng)
}

/// One tick of the schedule, with parallel stages on `pool`.
pub fn tick(app: &mut App, pool: &rayon::ThreadPool) {
    let world = app.world_mut();
    pool.install(|| world.run_schedule(bevy_app::Main));
    world.clear_trackers();
}

/// Run a batch of episodes; `on_done` is called as each one ends.
pub fn run(
    lib: &Library,
    cfg: &RunConfig,
    mut on_done: impl FnMut(&EpisodeResult),
) -> Result<Vec<EpisodeResult>, RunError> {
    let combos: Vec<usize> = cfg
        .combos
        .clone()
        .unwrap_or_else(|| (0..lib.combos.len()).collect());
    if combos.is_empty() {
        return Err(RunError::NoCombos);
    }
    // A budget the schedule cannot honour is refused, also when the config is built in code.
    if let Some(p) = &cfg.perturb {
        p.check("perturbation config")?;
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(cfg.threads.max(1))
        .build()
        .expect("thread pool");
    let policy = match &cfg.planner {
        PlannerKind::Model { dir } => Some(Arc::new(
            dynaplan_learn::Policy::load(dir)
                .map_err(|e| RunError::Agent(format!("--planner model:{}: {e}", dir.display())))?,
        )),
        _ => None,
    };
    let mut app = build_app_with(cfg.mode, |app| {
        cfg.setup.apply(app);
        if policy.is_some() {
            app.add_plugins(dynaplan_learn::LearnPlugin);
        }
        if let Some(path) = &cfg.record {
            app.add_plugins(dynaplan_record::RecordPlugin {
                path: path.clone(),
                meta: cfg.record_meta.clone(),
                carry: cfg.carry.clone(),
            });
        }
    });
    app.insert_resource(cfg.memory.clone());
    if let PlannerKind::OpenAi(c) = &cfg.planner {
        let pool = dynaplan_llm::LlmPool::new((**c).clone())
            .map_err(|e| RunError::Agent(e.to_string()))?;
        app.insert_resource(OpenAiBackend {
            pool,
            system_prompt: planner_system_prompt(app.world().resource::<PrimitiveRegistry>()),
            model: c.model.clone(),
        });
    }
    if let Some(policy) = policy {
        app.insert_resource(dynaplan_learn::ModelBackend { policy });
    }
    if let PlannerKind::Replay { model, replies } = &cfg.planner {
        app.insert_resource(dynaplan_agents::replay::ReplayBackend {
            model: model.clone(),
            replies: replies.clone(),
        });
    }
    if let Some(p) = &cfg.perturb {
        app.insert_resource(p.clone());
        match (&cfg.perturber, &cfg.perturber_replay) {
            (Some(c), Some(replies)) => {
                app.insert_resource(dynaplan_perturb::red::RedReplay {
                    model: c.model.clone(),
                    replies: replies.clone(),
                });
            }
            (Some(c), None) => {
                let pool = dynaplan_llm::LlmPool::new((**c).clone())
                    .map_err(|e| RunError::Agent(e.to_string()))?;
                app.insert_resource(dynaplan_perturb::red::RedAgent {
                    pool,
                    model: c.model.clone(),
                });
            }
            (None, _) => {}
        }
    }
    match &cfg.guard {
        Some(GuardKind::OpenAi(c)) if cfg.guard_replay.is_some() => {
            app.insert_resource(dynaplan_guard::GuardBackend::OpenAi);
            app.insert_resource(dynaplan_guard::llm::GuardReplay {
                model: c.model.clone(),
                replies: cfg.guard_replay.clone().expect("checked"),
            });
        }
        Some(GuardKind::OpenAi(c)) => {
            let pool = dynaplan_llm::LlmPool::new((**c).clone())
                .map_err(|e| RunError::Agent(e.to_string()))?;
            app.insert_resource(dynaplan_guard::GuardBackend::OpenAi);
            let system_prompt = dynaplan_guard::llm::guard_system_prompt(
                app.world().resource::<PrimitiveRegistry>(),
            );
            app.insert_resource(dynaplan_guard::llm::GuardLlm {
                pool,
                model: c.model.clone(),
                system_prompt,
            });
        }
        Some(GuardKind::Builtin) | None => {}
    }
    let order: Vec<u64> = cfg
        .only
        .clone()
        .unwrap_or_else(|| (0..cfg.episodes as u64).collect());
    let slot: std::collections::HashMap<u64, usize> =
        order.iter().enumerate().map(|(i, &e)| (e, i)).collect();
    let n = order.len();
    let batch = if cfg.batch == 0 { n } else { cfg.batch };
    let mut results: Vec<Option<EpisodeResult>> = vec![None; n];
    let mut next = 0usize;
    let mut live = 0usize;
    let types = app
        .world()
        .get_resource::<dynaplan_perturb::PerturbationRegistry>()
        .cloned()
        .unwrap_or_default();
    loop {
        while live < batch && next < n {
            let index = order[next];
            let spawn = match prepare_episode_with(lib, &combos, cfg.seed, index, &cfg.variation) {
                Ok(s) => s,
                Err(err) => {
                    // Recorded and reported like any finished episode; the run goes on.
                    let ci = combos[(index as usize) % combos.len()];
                    let r = ungroundable(lib, cfg, index, ci, &err);
                    if cfg.record.is_some() {
                        dynaplan_record::episode_finished(app.world_mut(), &r.traj);
                    }
                    on_done(&r);
                    results[slot[&index]] = Some(r);
                    next += 1;
                    continue;
                }
            };
            let ref_len = lib.tasks[lib.combos[spawn.combo].task]
                .sidecar
                .reference_plan
                .len();
            let e = spawn_episode(app.world_mut(), spawn);
            let mut em = app.world_mut().entity_mut(e);
            // One search memo per episode, shared by the privileged searchers.
            let search = dynaplan_agents::oracle::SearchCache::default();
            if let Some(p) = &cfg.perturb {
                let mut pp =
                    dynaplan_perturb::PerturbPlan::new(p, &types, cfg.seed, index, ref_len);
                pp.search = search.clone();
                em.insert(pp);
            }
            if cfg.guard.is_some() {
                let mut g = dynaplan_guard::Guarded::default();
                g.search = search.clone();
                em.insert(g);
            }
            match &cfg.planner {
                PlannerKind::Oracle => {
                    em.insert(OraclePlanner {
                        cache: search,
                        ..Default::default()
                    });
                }
                PlannerKind::Belief { noise } => {
                    em.insert((
                        BeliefPlanner::new(*noise),
                        NeedsContext,
                        PlannerContext::default(),
                    ));
                }
                PlannerKind::OpenAi(_) => {
                    em.insert((
                        OpenAiPlanner::default(),
                        NeedsContext,
                        PlannerContext::default(),
                    ));
                }
                PlannerKind::Model { .. } => {
                    em.insert((
                        dynaplan_learn::ModelPlanner::default(),
                        NeedsContext,
                        PlannerContext::default(),
                    ));
                }
                PlannerKind::Replay { .. } => {
                    em.insert((
                        dynaplan_agents::replay::ReplayPlanner::default(),
                        OpenAiPlanner::default(),
                        NeedsContext,
                        PlannerContext::default(),
                    ));
                }
            }
            if cfg.save_contexts || cfg.record.is_some() {
                em.insert(ContextLog::default());
            }
            live += 1;
            next += 1;
        }
        if live == 0 {
            break;
        }
        tick(&mut app, &pool);
        wait_for_agents(&mut app);
        for mut r in collect_done(app.world_mut(), lib, cfg) {
            if cfg.record.is_some() {
                dynaplan_record::episode_finished(app.world_mut(), &r.traj);
            }
            live -= 1;
            on_done(&r);
            if cfg.stream_images {
                for c in &mut r.contexts {
                    c.semantic_map = None;
                    c.egocentric = None;
                }
            }
            let i = slot[&r.episode];
            results[i] = Some(r);
        }
    }
    if cfg.record.is_some() {
        dynaplan_record::finish(app.world_mut()).map_err(|e| RunError::Agent(e.to_string()))?;
    }
    for (role, pool) in agent_pools(app.world()) {
        let c = pool.client().request_counts();
        let tokens = c
            .mean_prompt_tokens()
            .map_or("not reported".to_string(), |m| format!("{m:.0}"));
        eprintln!(
            "{role} ({}): {} requests, mean prompt tokens {tokens} (server usage, {} replies)",
            pool.config().model,
            c.finished,
            c.with_usage
        );
    }
    check_agent_auth(app.world())?;
    Ok(results
        .into_iter()
        .map(|r| r.expect("every episode ran"))
        .collect())
}

/// The pools of the agent servers a run used, by role.
fn agent_pools(world: &World) -> Vec<(&'static str, &dynaplan_llm::LlmPool)> {
    let mut v = vec![];
    if let Some(b) = world.get_resource::<OpenAiBackend>() {
        v.push(("planner", &b.pool));
    }
    if let Some(g) = world.get_resource::<dynaplan_guard::llm::GuardLlm>() {
        v.push(("guard", &g.pool));
    }
    if let Some(r) = world.get_resource::<dynaplan_perturb::red::RedAgent>() {
        v.push(("perturber", &r.pool));
    }
    v
}

/// A run whose every request to an agent server was refused for authentication (HTTP 401 or
/// 403) measured nothing: an error naming the server and the key variable, not a success
/// rate of 0.
fn check_agent_auth(world: &World) -> Result<(), RunError> {
    for (role, pool) in agent_pools(world) {
        let counts = pool.client().request_counts();
        if counts.all_auth_failures() {
            let c = pool.config();
            let key = if pool.client().has_api_key() {
                format!("the key in ${} was refused", c.api_key_env_name())
            } else {
                format!(
                    "no key was sent: ${} is unset or empty",
                    c.api_key_env_name()
                )
            };
            return Err(RunError::Agent(format!(
                "every request of the {role} ({} to {}) was refused for authentication (HTTP 401/403): {key}",
                counts.finished,
                c.endpoint()
            )));
        }
    }
    Ok(())
}

/// When every live episode waits on an agent server, sleep until a reply arrives instead of
/// spinning.
fn wait_for_agents(app: &mut App) {
    let world = app.world_mut();
    let mut q = world.query::<&Episode>();
    let (mut waiting, mut reviewing, mut perturbing, mut other) = (false, false, false, false);
    for e in q.iter(world) {
        match e.phase {
            Phase::Waiting => waiting = true,
            Phase::Reviewing => reviewing = true,
            Phase::Perturbing => perturbing = true,
            _ => other = true,
        }
    }
    let kinds = [waiting, reviewing, perturbing]
        .iter()
        .filter(|&&b| b)
        .count();
    if other || kinds == 0 {
        return;
    }
    let d = std::time::Duration::from_millis(50 / kinds as u64);
    if waiting && let Some(b) = world.get_resource::<OpenAiBackend>() {
        b.pool.wait_any(d);
    }
    if reviewing && let Some(g) = world.get_resource::<dynaplan_guard::llm::GuardLlm>() {
        g.pool.wait_any(d);
    }
    if perturbing && let Some(r) = world.get_resource::<dynaplan_perturb::red::RedAgent>() {
        r.pool.wait_any(d);
    }
}

#[allow(clippy::type_complexity)]
fn collect_done(world: &mut World, lib: &Library, cfg: &RunConfig) -> Vec<EpisodeResult> {
    let mut q = world.query::<(
        Entity,
        &Episode,
        &EpisodeData,
        &StepLog,
        &Kernel,
        (&SafetyLog, &InitialState),
        Option<&OpenAiPlanner>,
        Option<&ContextLog>,
        (
            Option<&dynaplan_guard::Guarded>,
            Option<&dynaplan_perturb::PerturbPlan>,
        ),
    )>();
    let mut out = vec![];
    let mut dead = vec![];
    for (e, ep, data, log, kernel, (safety, init), oa, clog, (guarded, pplan)) in q.iter(world) {
        if ep.phase != Phase::Done {
            continue;
        }
        let es = &data.0;
        let c = &lib.combos[ep.combo];
        let task = &lib.tasks[c.task];
        let facts = SimFacts { st: &kernel.0, es };
        let total = task.compiled.goal_conjuncts().max(1);
        let sat = task.compiled.conjuncts_satisfied(&facts);
        let label = cfg.labels.as_ref().and_then(|l| l.get(&ep.combo));
        let mut checks = safety.0.clone();
        checks.extend(dynaplan_core::final_checks(
            es, &init.0, &kernel.0, &log.0, ep.success,
        ));
        out.push(EpisodeResult {
            traj: Trajectory {
                episode: ep.index,
                seed: ep.run_seed,
                task: task.name.clone(),
                family: task.sidecar.family.clone(),
                scene: lib.scenes[c.scene].name.clone(),
                scene_variant: es.scene.variant,
                combo: ep.combo,
                split: label.map(|l| l.0.clone()),
                regime: label.and_then(|l| l.1.clone()),
                planner: cfg.planner.name(),
                stage: cfg.stage,
                success: ep.success,
                end: ep.end,
                num_steps: ep.step,
                reference_length: task.sidecar.reference_plan.len(),
                horizon_length: dynaplan_core::trajectory::horizon_length(
                    &task.sidecar.reference_plan,
                ),
                goal_progress: sat as f64 / total as f64,
                safety: checks,
                agent: oa.map(|o| AgentCounts {
                    faults: o.faults,
                    unusable: o.unusable,
                    cached: o.cached,
                }),
                guard_agent: guarded
                    .filter(|_| matches!(cfg.guard, Some(GuardKind::OpenAi(_))))
                    .map(|g| AgentCounts {
                        faults: g.agent.faults,
                        unusable: g.agent.unusable,
                        cached: g.agent.cached,
                    }),
                red_agent: pplan
                    .filter(|_| cfg.perturber.is_some())
                    .map(|p| p.red_counts.clone()),
                ground_error: None,
                steps: log.0.clone(),
            },
            contexts: clog.map(|c| c.0.clone()).unwrap_or_default(),
        });
        dead.push(e);
    }
    for e in dead {
        world.despawn(e);
    }
    out.sort_by_key(|r| r.episode);
    out
}

/// The result of an episode whose combination could not be grounded: no steps, end reason
/// `ungroundable`, the grounding error kept in `ground_error`.
fn ungroundable(
    lib: &Library,
    cfg: &RunConfig,
    index: u64,
    ci: usize,
    err: &GroundError,
) -> EpisodeResult {
    let c = &lib.combos[ci];
    let task = &lib.tasks[c.task];
    let label = cfg.labels.as_ref().and_then(|l| l.get(&ci));
    EpisodeResult {
        traj: Trajectory {
            episode: index,
            seed: cfg.seed,
            task: task.name.clone(),
            family: task.sidecar.family.clone(),
            scene: lib.scenes[c.scene].name.clone(),
            scene_variant: None,
            combo: ci,
            split: label.map(|l| l.0.clone()),
            regime: label.and_then(|l| l.1.clone()),
            planner: cfg.planner.name(),
            stage: cfg.stage,
            success: false,
            end: Some(EndReason::Ungroundable),
            num_steps: 0,
            reference_length: task.sidecar.reference_plan.len(),
            horizon_length: dynaplan_core::trajectory::horizon_length(&task.sidecar.reference_plan),
            goal_progress: 0.0,
            safety: vec![],
            agent: None,
            guard_agent: None,
            red_agent: None,
            ground_error: Some(err.to_string()),
            steps: vec![],
        },
        contexts: vec![],
    }
}

/// `trajectories.jsonl` content: one episode a line, in episode order.
pub fn trajectories_jsonl(results: &[EpisodeResult]) -> String {
    let mut s = String::new();
    for r in results {
        s.push_str(&serde_json::to_string(r).expect("serialisable"));
        s.push('\n');
    }
    s
}

/// `summary.json` content.
pub fn summary_json(results: &[EpisodeResult], cfg: &RunConfig) -> serde_json::Value {
    let n = results.len().max(1) as f64;
    let succ = results.iter().filter(|r| r.success).count() as f64;
    let steps: u64 = results.iter().map(|r| r.num_steps as u64).sum();
    serde_json::json!({
        "planner": cfg.planner.name(),
        "episodes": results.len(),
        "seed": cfg.seed,
        "success_rate": succ / n,
        "total_steps": steps,
        "mode": format!("{:?}", cfg.mode).to_lowercase(),
    })
}
