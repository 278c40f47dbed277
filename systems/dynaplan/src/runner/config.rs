//! What a run is: planner, guard and plugin choices, the run configuration and the spec a log records, episode results and errors.

use super::*;
use serde::Deserialize;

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
    /// Decisions made outside the engine ([`dynaplan_agents::external`]): `hook` answers the
    /// episodes waiting for a decision, all of them at once. A log records only the name and
    /// the answers, and replays from those.
    External {
        name: String,
        #[serde(skip)]
        hook: Option<ExternalHook>,
    },
}

impl PlannerKind {
    pub fn name(&self) -> String {
        match self {
            Self::Oracle => "oracle".into(),
            Self::Belief { .. } => "belief".into(),
            Self::OpenAi(c) => format!("openai:{}", c.model),
            Self::Replay { model, .. } => format!("openai:{model}"),
            Self::Model { dir } => format!("model:{}", dir.display()),
            Self::External { name, .. } => format!("external:{name}"),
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
    pub(crate) add: Option<Arc<SetupFn>>,
    /// Catalogue names of the plugins (recorded in the run spec, so replay can add them).
    pub(crate) names: Vec<String>,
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
    pub reasoning: ReasoningMode,
    /// Saved context images go to `on_done` only: the returned results keep each context's
    /// JSON but not its images, so a caller that writes the images as episodes finish (the
    /// SFT export) does not hold every image until the run ends.
    pub stream_images: bool,
    /// Synthesis: how `messages.jsonl` points at its images.
    pub image_urls: ImageUrls,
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
            reasoning: ReasoningMode::Field,
            stream_images: false,
            image_urls: ImageUrls::File,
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
    #[serde(default, skip_serializing_if = "ReasoningMode::is_field")]
    pub reasoning: ReasoningMode,
    /// Synthesis: how `messages.jsonl` points at its images (`export` uses it).
    #[serde(default, skip_serializing_if = "ImageUrls::is_file")]
    pub image_urls: ImageUrls,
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

/// Where a target carries its reasoning.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReasoningMode {
    /// Inside the JSON answer, as its `rationale` field (the planner prompt's contract).
    #[default]
    Field,
    /// As a `<think>...</think>` block before the JSON answer (which then has no `rationale`),
    /// the layout reasoning ("Thinking") chat templates train on.
    Think,
}

impl ReasoningMode {
    pub fn is_field(&self) -> bool {
        *self == Self::Field
    }
}

impl std::str::FromStr for ReasoningMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "field" => Ok(Self::Field),
            "think" => Ok(Self::Think),
            other => Err(format!(
                "unknown reasoning mode `{other}` (expected think or field)"
            )),
        }
    }
}

/// How `messages.jsonl` points at its images.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ImageUrls {
    /// `file://` URLs of the files in `sft/images/` (absolute: the folder's place at writing
    /// time), and their absolute paths in the `images` column.
    #[default]
    File,
    /// `data:image/png;base64,...` URLs: the file stands alone (the `images` column and
    /// sharegpt.jsonl still name the files, relative to `sft/`).
    Data,
}

impl ImageUrls {
    pub fn is_file(&self) -> bool {
        *self == Self::File
    }
}

impl std::str::FromStr for ImageUrls {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "file" => Ok(Self::File),
            "data" => Ok(Self::Data),
            other => Err(format!(
                "unknown image URL kind `{other}` (expected file or data)"
            )),
        }
    }
}
