//! What a run is (the types of [`crate::runner`]): planner, guard and plugin choices, the run configuration and the spec a log records, episode results and errors.

use crate::app::AppSetup;
use crate::kinds::{KindSpec, Role};
use dynaplan_agents::context::{MemoryConfig, PlannerContext, SavedContext};
use dynaplan_agents::external::Answer;
use dynaplan_core::prelude::*;
use dynaplan_core::variant::SceneVariation;
use dynaplan_core::world::GroundError;
use serde::{Deserialize, Serialize};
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
    /// Decisions made outside the engine ([`dynaplan_agents::external`]): `hook` answers the
    /// episodes waiting for a decision, all of them at once. A log records only the name and
    /// the answers, and replays from those.
    External {
        name: String,
        #[serde(skip)]
        hook: Option<ExternalHook>,
    },
    /// A kind a plugin registered ([`crate::kinds`]): its name and configuration.
    #[serde(skip)]
    Plugin(KindSpec),
}

impl PlannerKind {
    pub fn name(&self) -> String {
        match self {
            Self::Plugin(s) => s.name.clone(),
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
    /// A backend a plugin registered ([`crate::kinds`]): its name and configuration.
    #[serde(skip)]
    Plugin(KindSpec),
}

/// Who chooses the perturbations at the budget's slots besides the seeded sampler (which is
/// every chooser's fallback, and the chooser when there is none).
#[derive(Clone, Debug, PartialEq)]
pub enum PerturberKind {
    /// A chat model (the red agent).
    OpenAi(Box<dynaplan_llm::ClientConfig>),
    /// A chooser a plugin registered ([`crate::kinds`]): its name and configuration.
    Plugin(KindSpec),
}

/// A built-in kind enum as a kind spec: its serde form (`"NAME"` or `{"NAME": CONFIG}`) read
/// as one.
fn spec_of_enum<T: Serialize>(kind: &T) -> KindSpec {
    let v = serde_json::to_value(kind).expect("a kind is JSON");
    KindSpec::from_json(&v).expect("an enum variant is a kind spec")
}

/// A built-in kind enum from its spec (the variant named as serde names it).
fn enum_of_spec<T: serde::de::DeserializeOwned>(spec: &KindSpec) -> Result<T, String> {
    let name = if spec.name == "openai" {
        "open_ai"
    } else {
        &spec.name
    };
    serde_json::from_value(KindSpec::new(name, spec.config.clone()).to_json())
        .map_err(|e| format!("the kind `{}`: {e}", spec.name))
}

impl PlannerKind {
    /// The kind spec a run description stores.
    pub fn spec(&self) -> KindSpec {
        match self {
            Self::Plugin(s) => s.clone(),
            other => spec_of_enum(other),
        }
    }

    /// The planner a stored spec names (a name that is not built in is a plugin's kind).
    pub fn from_spec(spec: &KindSpec) -> Result<Self, String> {
        if crate::kinds::is_builtin(Role::Planner, &spec.name) || spec.name == "external" {
            enum_of_spec(spec)
        } else {
            Ok(Self::Plugin(spec.clone()))
        }
    }
}

impl GuardKind {
    /// The kind spec a run description stores.
    pub fn spec(&self) -> KindSpec {
        match self {
            Self::Plugin(s) => s.clone(),
            other => spec_of_enum(other),
        }
    }

    /// The guard a stored spec names (a name that is not built in is a plugin's backend).
    pub fn from_spec(spec: &KindSpec) -> Result<Self, String> {
        if crate::kinds::is_builtin(Role::Guard, &spec.name) {
            enum_of_spec(spec)
        } else {
            Ok(Self::Plugin(spec.clone()))
        }
    }
}

impl PerturberKind {
    /// The kind spec a run description stores.
    pub fn spec(&self) -> KindSpec {
        match self {
            Self::OpenAi(c) => KindSpec::new(
                "openai",
                serde_json::to_value(c).expect("a client config is JSON"),
            ),
            Self::Plugin(s) => s.clone(),
        }
    }

    /// The chooser a stored spec names (a name that is not built in is a plugin's).
    pub fn from_spec(spec: &KindSpec) -> Result<Self, String> {
        match spec.name.as_str() {
            "openai" => Ok(Self::OpenAi(spec.config_as()?)),
            _ => Ok(Self::Plugin(spec.clone())),
        }
    }

    /// The red agent's endpoint, if the chooser is the chat model.
    pub fn client(&self) -> Option<&dynaplan_llm::ClientConfig> {
        match self {
            Self::OpenAi(c) => Some(c),
            Self::Plugin(_) => None,
        }
    }
}

/// The `perturber` field of a run description: a kind spec, or (written before kinds were
/// registered) the red agent's client config itself.
mod perturber_field {
    use super::*;

    pub fn serialize<S: serde::Serializer>(v: &Option<KindSpec>, s: S) -> Result<S::Ok, S::Error> {
        v.serialize(s)
    }

    pub fn deserialize<'de, D: serde::Deserializer<'de>>(
        d: D,
    ) -> Result<Option<KindSpec>, D::Error> {
        let v = Option::<serde_json::Value>::deserialize(d)?;
        let Some(v) = v else { return Ok(None) };
        match &v {
            serde_json::Value::Object(m) if m.len() > 1 => Ok(Some(KindSpec::new("openai", v))),
            _ => KindSpec::from_json(&v)
                .map(Some)
                .map_err(serde::de::Error::custom),
        }
    }
}

/// The replies a log recorded for the chat-model guard and the red agent (the planner's go
/// with [`PlannerKind::Replay`]).
#[derive(Clone, Debug, Default)]
pub struct RecordedReplies {
    /// By (episode, step reviewed).
    pub guard: Arc<dynaplan_agents::role::ReplyMap<dynaplan_guard::llm::GuardRole>>,
    /// By (episode, step, level).
    pub red: Arc<dynaplan_agents::role::ReplyMap<dynaplan_perturb::red::RedRole>>,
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
    /// Who chooses perturbations (None: the budgeted sampler chooses).
    pub perturber: Option<PerturberKind>,
    /// Replay: the chat-model guard's and the red agent's recorded replies stand in for their
    /// servers (no request is sent).
    pub replayed: Option<RecordedReplies>,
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
            replayed: None,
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
    /// The planner kind (`"oracle"`, `{"belief": {"noise": N}}`, a plugin's `{"NAME": CONFIG}`).
    pub planner: KindSpec,
    pub episodes: usize,
    pub seed: u64,
    pub mode: ExecMode,
    pub combos: Option<Vec<usize>>,
    pub memory: MemoryConfig,
    pub perturb: Option<dynaplan_perturb::PerturbConfig>,
    /// The guard backend (`"builtin"`, `{"openai": CLIENT}`, a plugin's), None without review.
    pub guard: Option<KindSpec>,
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
    /// Who chose the perturbations besides the sampler (`{"openai": CLIENT}`, a plugin's);
    /// absent for the sampler.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        with = "perturber_field"
    )]
    pub perturber: Option<KindSpec>,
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
            planner: cfg.planner.spec(),
            episodes: cfg.episodes,
            seed: cfg.seed,
            mode: cfg.mode,
            combos: cfg.combos.clone(),
            memory: cfg.memory.clone(),
            perturb: cfg.perturb.clone(),
            guard: cfg.guard.as_ref().map(GuardKind::spec),
            stage: cfg.stage,
            labels: cfg.labels.as_ref().map(|l| (**l).clone()),
            only: cfg.only.clone(),
            assets: assets.map(|p| p.display().to_string()),
            plugins: cfg.setup.names().to_vec(),
            variation: cfg.variation.clone(),
            perturber: cfg.perturber.as_ref().map(PerturberKind::spec),
            reasoning: cfg.reasoning,
            image_urls: cfg.image_urls,
        }
    }

    /// The run configuration (plugins and recording are the caller's business); an error if a
    /// built-in kind's configuration does not read.
    pub fn config(&self) -> Result<RunConfig, String> {
        Ok(RunConfig {
            planner: PlannerKind::from_spec(&self.planner)?,
            episodes: self.episodes,
            seed: self.seed,
            mode: self.mode,
            combos: self.combos.clone(),
            memory: self.memory.clone(),
            perturb: self.perturb.clone(),
            guard: self.guard.as_ref().map(GuardKind::from_spec).transpose()?,
            stage: self.stage,
            labels: self.labels.clone().map(Arc::new),
            only: self.only.clone(),
            save_contexts: self.stage.is_some(),
            variation: self.variation.clone(),
            perturber: self
                .perturber
                .as_ref()
                .map(PerturberKind::from_spec)
                .transpose()?,
            reasoning: self.reasoning,
            image_urls: self.image_urls,
            ..Default::default()
        })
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A run description as written before kinds were registered: the planner and guard as
    /// the enums' serde forms, the red agent's client config as the bare `perturber`.
    fn legacy_spec(planner: serde_json::Value, guard: serde_json::Value) -> serde_json::Value {
        let client = dynaplan_llm::ClientConfig::new("http://127.0.0.1:9", "red");
        let mut v = serde_json::to_value(RunSpec::of(&RunConfig::default(), "eval", None)).unwrap();
        v["planner"] = planner;
        v["guard"] = guard;
        v["perturber"] = serde_json::to_value(&client).unwrap();
        v
    }

    #[test]
    fn run_descriptions_of_the_enum_format_read_and_configure_the_same_run() {
        let v = legacy_spec(
            serde_json::json!({"open_ai": dynaplan_llm::ClientConfig::new("http://h", "m")}),
            serde_json::json!("builtin"),
        );
        let spec: RunSpec = serde_json::from_value(v).unwrap();
        assert_eq!(spec.planner.name, "openai");
        let cfg = spec.config().unwrap();
        assert_eq!(
            cfg.planner,
            PlannerKind::OpenAi(Box::new(dynaplan_llm::ClientConfig::new("http://h", "m")))
        );
        assert_eq!(cfg.guard, Some(GuardKind::Builtin));
        assert_eq!(
            cfg.perturber,
            Some(PerturberKind::OpenAi(Box::new(
                dynaplan_llm::ClientConfig::new("http://127.0.0.1:9", "red")
            )))
        );
    }

    #[test]
    fn built_in_kinds_are_written_as_before_and_plugin_kinds_by_name() {
        let cfg = RunConfig {
            planner: PlannerKind::Belief { noise: 0.3 },
            guard: Some(GuardKind::Builtin),
            ..Default::default()
        };
        let v = serde_json::to_value(RunSpec::of(&cfg, "synthesize", None)).unwrap();
        assert_eq!(
            v["planner"],
            serde_json::json!({"belief": {"noise": 0.3f32}})
        );
        assert_eq!(v["guard"], serde_json::json!("builtin"));
        assert!(v.get("perturber").is_none());
        let back: RunSpec = serde_json::from_value(v).unwrap();
        assert_eq!(back.config().unwrap().planner, cfg.planner);

        let echo = KindSpec::new("echo", serde_json::json!({"plan": ["DONE()"]}));
        let cfg = RunConfig {
            planner: PlannerKind::Plugin(echo.clone()),
            guard: Some(GuardKind::Plugin(KindSpec::new(
                "allow_all",
                serde_json::Value::Null,
            ))),
            ..Default::default()
        };
        let v = serde_json::to_value(RunSpec::of(&cfg, "run", None)).unwrap();
        assert_eq!(
            v["planner"],
            serde_json::json!({"echo": {"plan": ["DONE()"]}})
        );
        assert_eq!(v["guard"], serde_json::json!("allow_all"));
        let back = serde_json::from_value::<RunSpec>(v)
            .unwrap()
            .config()
            .unwrap();
        assert_eq!(back.planner, PlannerKind::Plugin(echo));
        assert_eq!(back.planner.name(), "echo");
    }
}

/// One episode waiting for an external decision.
#[derive(Clone, Copy)]
pub struct ExternalRequest<'a> {
    pub episode: u64,
    /// Steps taken so far (the answer decides step `step + 1`).
    pub step: u32,
    /// The context the planner is given (JSON and PNG images, exactly as a chat model gets).
    pub context: &'a PlannerContext,
}

/// The function behind an `external` planner: one answer per request, in request order.
pub type ExternalFn = dyn Fn(&[ExternalRequest]) -> Vec<Answer> + Send + Sync;

/// A shareable [`ExternalFn`].
#[derive(Clone)]
pub struct ExternalHook(pub Arc<ExternalFn>);

impl ExternalHook {
    pub fn new(f: impl Fn(&[ExternalRequest]) -> Vec<Answer> + Send + Sync + 'static) -> Self {
        Self(Arc::new(f))
    }
}

impl std::fmt::Debug for ExternalHook {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("ExternalHook(..)")
    }
}

impl PartialEq for ExternalHook {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}
