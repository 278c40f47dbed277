//! Argument groups shared by several commands, their value parsers and the run configuration
//! they build.

use crate::plugins::KindParser;
use anyhow::{Result, bail};
use dynaplan::default_assets;
use dynaplan::kinds::{KindSpec, Role};
use dynaplan::runner::{self, PlannerKind, RunConfig};
use dynaplan_core::prelude::ExecMode;
use dynaplan_core::variant::SceneVariation;
use std::path::PathBuf;

/// Most episodes one command runs (`--episodes`); larger runs are split with `--shard`.
pub(crate) const MAX_EPISODES: usize = 1_000_000;
/// Most worker threads (`--threads`).
pub(crate) const MAX_THREADS: usize = 256;
/// Longest per-attempt timeout of a model request (`--timeout`), in seconds (one day).
pub(crate) const MAX_TIMEOUT_S: f64 = 86_400.0;
/// Largest oracle node budget a command accepts (`--max-nodes`).
pub(crate) const MAX_SEARCH_NODES: usize = 50_000_000;
/// Most model requests in flight (`--max-in-flight`).
pub(crate) const MAX_IN_FLIGHT: usize = 65_536;

pub(crate) fn parse_bounded(s: &str, flag: &str, lo: usize, hi: usize) -> Result<usize, String> {
    let n: u128 = s
        .trim()
        .parse()
        .map_err(|_| format!("{flag} expects a whole number in {lo}..={hi}, got `{s}`"))?;
    if n < lo as u128 || n > hi as u128 {
        return Err(format!("{flag} must be within {lo}..={hi}, got {n}"));
    }
    Ok(n as usize)
}

pub(crate) fn parse_episodes(s: &str) -> Result<usize, String> {
    parse_bounded(s, "--episodes", 1, MAX_EPISODES)
}

pub(crate) fn parse_threads(s: &str) -> Result<usize, String> {
    parse_bounded(s, "--threads", 1, MAX_THREADS)
}

pub(crate) fn parse_in_flight(s: &str) -> Result<usize, String> {
    parse_bounded(s, "--max-in-flight", 1, MAX_IN_FLIGHT)
}

pub(crate) fn parse_max_nodes(s: &str) -> Result<usize, String> {
    parse_bounded(s, "--max-nodes", 2, MAX_SEARCH_NODES)
}

pub(crate) fn parse_timeout(s: &str) -> Result<f64, String> {
    let t: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("a timeout is seconds (a number), got `{s}`"))?;
    if !t.is_finite() || t <= 0.0 || t > MAX_TIMEOUT_S {
        return Err(format!(
            "a timeout must be a finite number of seconds in (0, {MAX_TIMEOUT_S}], got {s}"
        ));
    }
    Ok(t)
}

#[derive(clap::Args, Clone)]
pub(crate) struct Common {
    /// Assets folder (default: the bundled one).
    #[arg(long)]
    pub(crate) assets: Option<PathBuf>,
}

/// `--plugin`, on the commands that build the engine.
#[derive(clap::Args, Clone)]
pub(crate) struct PluginArgs {
    /// Extension plugins to add to the engine, by name (`dynaplan list plugins` shows them; a
    /// perturbation plugin's type is enabled with --perturb, e.g. `enabled_types: []`).
    /// Repeatable.
    #[arg(long = "plugin", value_name = "NAME")]
    pub(crate) plugins: Vec<String>,
}

impl PluginArgs {
    /// The app setup of the `--plugin`s.
    pub(crate) fn setup(&self) -> anyhow::Result<dynaplan::runner::AppSetup> {
        Ok(crate::plugins::catalogue().setup(&self.plugins)?)
    }
}

/// The flags of one agent server (the planner's, the red agent's, the guard's): the same eight
/// for each role, under the role's prefix (`--base-url`, `--perturber-base-url`,
/// `--guard-base-url`, ...), with the same defaults and bounds.
macro_rules! endpoint_args {
    ($name:ident, $prefix:literal, $id:literal, $who:literal) => {
        #[derive(clap::Args, Clone)]
        pub(crate) struct $name {
            #[arg(
                long = concat!($prefix, "base-url"),
                id = concat!($id, "base_url"),
                value_name = "URL",
                help = concat!($who, ": base URL of the OpenAI-compatible API, e.g. http://127.0.0.1:8000/v1")
            )]
            pub(crate) base_url: Option<String>,
            #[arg(
                long = concat!($prefix, "model"),
                id = concat!($id, "model"),
                value_name = "MODEL",
                help = concat!($who, ": model name")
            )]
            pub(crate) model: Option<String>,
            #[arg(
                long = concat!($prefix, "api-key-env"),
                id = concat!($id, "api_key_env"),
                value_name = "VAR",
                help = concat!($who, ": environment variable holding the API key (never logged). Default: OPENAI_API_KEY, sent if set; a variable named here must be set")
            )]
            pub(crate) api_key_env: Option<String>,
            #[arg(
                long = concat!($prefix, "cache"),
                id = concat!($id, "cache"),
                value_name = "FILE",
                help = concat!($who, ": persistent response cache (an embedded database file)")
            )]
            pub(crate) cache: Option<PathBuf>,
            #[arg(
                long = concat!($prefix, "timeout"),
                id = concat!($id, "timeout"),
                value_name = "SECONDS",
                default_value_t = dynaplan_llm::DEFAULT_TIMEOUT_SECS as f64,
                value_parser = parse_timeout,
                help = concat!($who, ": per-attempt timeout in seconds (the default suits a CPU server: a long prompt through llama.cpp on 2 cores takes minutes)")
            )]
            pub(crate) timeout: f64,
            #[arg(
                long = concat!($prefix, "retries"),
                id = concat!($id, "retries"),
                value_name = "N",
                default_value_t = 3,
                help = concat!($who, ": retries on 429/5xx/timeouts")
            )]
            pub(crate) retries: u32,
            #[arg(
                long = concat!($prefix, "max-in-flight"),
                id = concat!($id, "max_in_flight"),
                value_name = "N",
                default_value_t = 256,
                value_parser = parse_in_flight,
                help = concat!($who, ": requests in flight at most")
            )]
            pub(crate) max_in_flight: usize,
            #[arg(
                long = concat!($prefix, "max-reply-bytes"),
                id = concat!($id, "max_reply_bytes"),
                value_name = "BYTES",
                default_value_t = dynaplan_llm::DEFAULT_MAX_REPLY_BYTES as u64,
                value_parser = clap::value_parser!(u64).range(1024..),
                help = concat!($who, ": longest reply body read; a longer or endless one is cut there and counted as a ReplyTooLarge fault")
            )]
            pub(crate) max_reply_bytes: u64,
        }

        impl $name {
            /// The client configuration these flags give; `role` names the choice that needs
            /// them in the error when the URL or the model is missing.
            pub(crate) fn client(&self, role: &str) -> Result<dynaplan_llm::ClientConfig> {
                let (Some(url), Some(model)) = (&self.base_url, &self.model) else {
                    bail!(
                        "{role} needs --{}base-url and --{}model",
                        $prefix,
                        $prefix
                    );
                };
                let mut c = dynaplan_llm::ClientConfig::new(url.clone(), model.clone());
                c.api_key_env = Some(key_env(
                    concat!("--", $prefix, "api-key-env"),
                    self.api_key_env.as_deref(),
                )?);
                c.cache_path = self.cache.clone();
                c.timeout = std::time::Duration::from_secs_f64(self.timeout);
                c.max_retries = self.retries;
                c.max_in_flight = self.max_in_flight;
                c.max_reply_bytes = usize::try_from(self.max_reply_bytes).unwrap_or(usize::MAX);
                Ok(c)
            }
        }
    };
}

endpoint_args!(PlannerEndpoint, "", "", "openai");
endpoint_args!(PerturberEndpoint, "perturber-", "perturber_", "Red agent");
endpoint_args!(GuardEndpoint, "guard-", "guard_", "Guard model");

#[derive(clap::Args, Clone)]
pub(crate) struct PlannerArgs {
    /// Planner kind: oracle (privileged search), belief (context only), openai (chat model),
    /// model:DIR (a checkpoint of `dynaplan train`, in-process), or a kind a plugin registers
    /// (run with that --plugin). Default: oracle for run, belief for synthesize and eval.
    #[arg(long, value_parser = KindParser(Role::Planner))]
    pub(crate) planner: Option<KindSpec>,
    /// belief: rate of random actions (0..1). Default: 0 (synthesize: 0.3).
    #[arg(long)]
    pub(crate) noise: Option<f32>,
    #[command(flatten)]
    pub(crate) endpoint: PlannerEndpoint,
    /// openai: sampling temperature.
    #[arg(long, default_value_t = 0.0)]
    pub(crate) temperature: f64,
    /// openai: max output tokens.
    #[arg(long, default_value_t = 1024)]
    pub(crate) max_tokens: u32,
    /// openai: constrained decoding. schema: the answer's JSON schema (primitive one of the
    /// registered primitives, args from the episode's object list) as response_format
    /// json_schema (llama-cpp-python's json_object + schema form if the server rejects it);
    /// json: any JSON object (response_format json_object); none: no response_format.
    #[arg(long, default_value = "json", value_name = "schema|json|none")]
    pub(crate) constrain: dynaplan_llm::Constrain,
    /// openai: a reasoning model: max_completion_tokens instead of max_tokens, no
    /// temperature (also switched on by itself when the server rejects those fields).
    #[arg(long)]
    pub(crate) reasoning_model: bool,
    /// Images (semantic map, first-person view, episodic frames): on, off (text only, the
    /// request content a plain string), or auto (on; for openai, text only for the rest of
    /// the run, with a warning, once the server rejects image parts).
    #[arg(long, default_value = "auto", value_name = "auto|on|off")]
    pub(crate) images: dynaplan_llm::ImageMode,
    /// How the context JSON is written into model requests and SFT samples: compact (empty
    /// fields left out, numbers to 2 decimals, history steps the tail shows dropped from the
    /// full history, and the scene-graph entries of what is in view now listed in in_view_now
    /// instead of carrying last_seen_step) or full (as built).
    #[arg(long, default_value = "compact", value_name = "compact|full")]
    pub(crate) context: dynaplan_agents::context::ContextEncoding,
    /// Memory ablation: no semantic map image.
    #[arg(long)]
    pub(crate) no_semantic_map: bool,
    /// Memory ablation: no scene graph.
    #[arg(long)]
    pub(crate) no_scene_graph: bool,
    /// Memory ablation: no episodic memory (execution history and the first-person frames of
    /// the last K steps).
    #[arg(long)]
    pub(crate) no_episodic_memory: bool,
    /// No images (semantic map, first-person view and episodic frames): --images off.
    #[arg(long)]
    pub(crate) no_images: bool,
    /// Episodic memory window K (steps of history and first-person frames).
    #[arg(long, default_value_t = 5)]
    pub(crate) memory_k: usize,
    /// Which steps execution_history_tail shows in detail: stepped (at least the last K and
    /// at most 2K-1; the window moves K steps at a time, so consecutive requests share a long
    /// prefix a model server can reuse) or sliding (the last K, the paper's window).
    #[arg(long, default_value = "stepped", value_name = "stepped|sliding")]
    pub(crate) history_window: dynaplan_agents::context::HistoryWindow,
    /// What the scene graph and semantic map show: observed (what the robot's head camera has
    /// seen, as last seen: an object counts as seen with at least --min-visible-pixels visible
    /// pixels in the first-person view, or, without images, by ray casts over the same
    /// frustum), room (the same memory with the room rule: every object of the robot's room
    /// not shut in a closed container, as `observed` was until 2026-12-25) or full (the true
    /// world, omniscient; for comparison).
    #[arg(long, default_value = "observed", value_parser = ["observed", "room", "full"])]
    pub(crate) observability: String,
    /// observed: visible pixels of the first-person view (at its resolution, 224x224) an
    /// object needs to count as seen (without images: ray hits, each standing for 2x2
    /// pixels).
    #[arg(long, default_value_t = dynaplan_agents::context::DEFAULT_MIN_VISIBLE_PIXELS,
          value_name = "N", value_parser = clap::value_parser!(u32).range(1..))]
    pub(crate) min_visible_pixels: u32,
}

impl PlannerArgs {
    pub(crate) fn planner(&self) -> Result<PlannerKind> {
        self.planner_or("oracle", 0.0)
    }

    pub(crate) fn planner_or(&self, default: &str, default_noise: f32) -> Result<PlannerKind> {
        let spec = self
            .planner
            .clone()
            .unwrap_or_else(|| KindSpec::new(default, serde_json::Value::Null));
        Ok(match spec.name.as_str() {
            "belief" => {
                let noise = self.noise.unwrap_or(default_noise);
                if !(0.0..=1.0).contains(&noise) {
                    bail!("--noise must be within 0..1, got {noise}");
                }
                PlannerKind::Belief { noise }
            }
            "openai" => {
                let mut c = self.endpoint.client("--planner openai")?;
                c.temperature = self.temperature;
                c.max_tokens = self.max_tokens;
                c.constrain = self.constrain;
                c.reasoning_model = self.reasoning_model;
                c.images = self.image_mode();
                PlannerKind::OpenAi(Box::new(c))
            }
            "model" => {
                let PlannerKind::Model { dir } =
                    PlannerKind::from_spec(&spec).map_err(anyhow::Error::msg)?
                else {
                    unreachable!("the model kind reads as a model planner")
                };
                if !dir.join("model.safetensors").is_file() {
                    bail!(
                        "--planner model:{}: {} has no model.safetensors (train one with `dynaplan train`)",
                        dir.display(),
                        dir.display()
                    );
                }
                PlannerKind::Model { dir }
            }
            // The value parser let through only registered names; the rest need no flags
            // (oracle, plugins' kinds): their spec is their configuration.
            _ => PlannerKind::from_spec(&spec).map_err(anyhow::Error::msg)?,
        })
    }

    pub(crate) fn image_mode(&self) -> dynaplan_llm::ImageMode {
        if self.no_images {
            dynaplan_llm::ImageMode::Off
        } else {
            self.images
        }
    }

    pub(crate) fn memory(&self) -> dynaplan_agents::context::MemoryConfig {
        dynaplan_agents::context::MemoryConfig {
            semantic_map: !self.no_semantic_map,
            scene_graph: !self.no_scene_graph,
            episodic: !self.no_episodic_memory,
            images: self.image_mode() != dynaplan_llm::ImageMode::Off,
            context_encoding: self.context,
            k: self.memory_k,
            history_window: self.history_window,
            observability: dynaplan_agents::context::Observability::parse(&self.observability)
                .expect("clap checked the value"),
            min_visible_pixels: self.min_visible_pixels,
            ..Default::default()
        }
    }
}

/// The API key variable of an agent: the one named by `flag` must be set (naming a variable
/// and leaving it empty is a mistake); without the flag, OPENAI_API_KEY, sent only if set (a
/// local server needs no key).
pub(crate) fn key_env(flag: &str, named: Option<&str>) -> Result<String> {
    match named {
        Some(name) => {
            if std::env::var(name).map_or(true, |v| v.trim().is_empty()) {
                bail!("{flag} {name}: the variable ${name} is unset or empty");
            }
            Ok(name.to_string())
        }
        None => Ok(dynaplan_llm::DEFAULT_API_KEY_ENV.to_string()),
    }
}

/// Episode selection, sharding and perturbation flags shared by the data jobs.
#[derive(clap::Args, Clone)]
pub(crate) struct JobArgs {
    /// Episodes to run (default: one per selected combination). Episode i runs combination
    /// i mod (number selected).
    #[arg(long, value_parser = parse_episodes)]
    pub(crate) episodes: Option<usize>,
    #[arg(long, default_value_t = 0)]
    pub(crate) seed: u64,
    /// Split file from `dynaplan splits` (default: the seed-0 split computed on the fly).
    #[arg(long)]
    pub(crate) splits: Option<PathBuf>,
    /// train | val | test | all (default: train for synthesize, test for eval).
    #[arg(long)]
    pub(crate) split: Option<String>,
    /// Run a deterministic slice I/N of the episodes (index mod N == I).
    #[arg(long, value_name = "I/N")]
    pub(crate) shard: Option<String>,
    /// Continue an interrupted run in the same --out folder: finished episodes are taken from
    /// its episodes.mcap, the others run again.
    #[arg(long, conflicts_with = "force")]
    pub(crate) resume: bool,
    /// Write into a non-empty --out folder: first delete what this command writes there
    /// (other files stay). Without it a non-empty folder is refused.
    #[arg(long)]
    pub(crate) force: bool,
    /// Perturbation budget and types (RON, SPEC §4 fields; default: exactly 2 per episode,
    /// at most 1 environment- and 1 execution-level, of the paper's default types: open/closed
    /// flip, toggle flip, action failure; assets/perturb/broad.ron enables all six).
    #[arg(long, value_name = "FILE.ron")]
    pub(crate) perturb: Option<PathBuf>,
    /// No perturbations.
    #[arg(long)]
    pub(crate) no_perturb: bool,
    /// Most episodes alive in the world at once (default: all).
    #[arg(long, default_value_t = 0)]
    pub(crate) batch: usize,
    /// Worker threads for parallel stages (1..=256).
    #[arg(long, default_value_t = 2, value_parser = parse_threads)]
    pub(crate) threads: usize,
    /// Skip physics settling (symbolic execution).
    #[arg(long)]
    pub(crate) symbolic: bool,
    #[arg(long)]
    pub(crate) out: PathBuf,
    #[command(flatten)]
    pub(crate) variants: VariantArgs,
    #[command(flatten)]
    pub(crate) perturber: PerturberArgs,
    #[command(flatten)]
    pub(crate) common: Common,
    #[command(flatten)]
    pub(crate) plugins: PluginArgs,
}

/// Who chooses the perturbations at each budget slot.
#[derive(clap::Args, Clone)]
pub(crate) struct PerturberArgs {
    /// Perturber kind: sampler (budgeted, seeded), openai (a chat model picks from the
    /// applicable candidates; the sampler is its fallback), or a kind a plugin registers.
    #[arg(long, value_parser = KindParser(Role::Perturber), default_value = "sampler")]
    pub(crate) perturber: KindSpec,
    #[command(flatten)]
    pub(crate) endpoint: PerturberEndpoint,
}

impl PerturberArgs {
    pub(crate) fn perturber(&self) -> Result<Option<runner::PerturberKind>> {
        Ok(match self.perturber.name.as_str() {
            "sampler" => None,
            "openai" => {
                let mut c = self.endpoint.client("--perturber openai")?;
                c.constrain = dynaplan_llm::Constrain::Json;
                Some(runner::PerturberKind::OpenAi(Box::new(c)))
            }
            _ => Some(runner::PerturberKind::Plugin(self.perturber.clone())),
        })
    }
}

/// Seeded scene variants: every episode gets its own variant of its scene template.
#[derive(clap::Args, Clone, Default)]
pub(crate) struct VariantArgs {
    /// Layout jitter: furniture moves up to this many metres (groups together, along walls,
    /// keeping every room and fixture reachable). Default: 0.3 for synthesize, 0 otherwise.
    #[arg(long, value_name = "METRES")]
    pub(crate) jitter: Option<f32>,
    /// Distractor objects added on furniture surfaces per episode.
    /// Default: 4 for synthesize, 0 otherwise.
    #[arg(long, value_name = "N")]
    pub(crate) clutter: Option<u32>,
    /// Run the scene templates as authored (same as --jitter 0 --clutter 0).
    #[arg(long, conflicts_with_all = ["jitter", "clutter"])]
    pub(crate) no_variants: bool,
}

impl VariantArgs {
    pub(crate) fn variation(&self, default: SceneVariation) -> Result<SceneVariation> {
        if self.no_variants {
            return Ok(SceneVariation::default());
        }
        let v = SceneVariation {
            jitter: self.jitter.unwrap_or(default.jitter),
            clutter: self.clutter.unwrap_or(default.clutter),
        };
        if !(0.0..=2.0).contains(&v.jitter) {
            bail!("--jitter must be within 0..2 metres, got {}", v.jitter);
        }
        if v.clutter > 64 {
            bail!("--clutter must be at most 64, got {}", v.clutter);
        }
        Ok(v)
    }
}

/// Guard flags of `synthesize`.
#[derive(clap::Args, Clone)]
pub(crate) struct GuardArgs {
    /// Guard backend: builtin (privileged review), openai (chat model; built-in fallback),
    /// none (no review: the planner's own proposals are the targets; the component ablation),
    /// or a backend a plugin registers. Default: builtin for synthesize, none for run.
    #[arg(long, value_parser = KindParser(Role::Guard))]
    pub(crate) guard: Option<KindSpec>,
    #[command(flatten)]
    pub(crate) endpoint: GuardEndpoint,
}

impl GuardArgs {
    /// The guard `--guard` names (`default` without the flag).
    pub(crate) fn guard_or(&self, default: &str) -> Result<Option<runner::GuardKind>> {
        let spec = self
            .guard
            .clone()
            .unwrap_or_else(|| KindSpec::new(default, serde_json::Value::Null));
        Ok(Some(match spec.name.as_str() {
            "none" => return Ok(None),
            "builtin" => runner::GuardKind::Builtin,
            "openai" => {
                let mut c = self.endpoint.client("--guard openai")?;
                c.constrain = dynaplan_llm::Constrain::Json;
                runner::GuardKind::OpenAi(Box::new(c))
            }
            _ => runner::GuardKind::Plugin(spec),
        }))
    }
}

/// The run configuration of a data job (without planner specifics).
pub(crate) fn job_config(
    lib: &dynaplan_core::assets::Library,
    job: &JobArgs,
    default_split: &str,
    perturb_default: bool,
) -> Result<RunConfig> {
    let split = job
        .split
        .clone()
        .unwrap_or_else(|| default_split.to_string());
    let sel = dynaplan::jobs::select(lib, job.splits.as_deref(), &split)?;
    let episodes = job.episodes.unwrap_or(sel.combos.len());
    if episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    let shard = job
        .shard
        .as_deref()
        .map(dynaplan::jobs::parse_shard)
        .transpose()?;
    let perturb = if job.no_perturb || !perturb_default {
        if job.perturb.is_some() && job.no_perturb {
            bail!("--perturb and --no-perturb exclude each other");
        }
        job.perturb
            .as_deref()
            .map(dynaplan_perturb::PerturbConfig::load)
            .transpose()?
    } else {
        Some(match &job.perturb {
            Some(p) => dynaplan_perturb::PerturbConfig::load(p)?,
            None => dynaplan_perturb::PerturbConfig::default(),
        })
    };
    let setup = job.plugins.setup()?;
    if let Some(p) = &perturb {
        let app = setup.build_app(ExecMode::Symbolic);
        let names = app
            .world()
            .resource::<dynaplan_perturb::PerturbationRegistry>()
            .names();
        let file = job
            .perturb
            .as_deref()
            .map_or("default perturbation config".into(), |f| {
                f.display().to_string()
            });
        p.check_types(&names, &file)?;
    }
    Ok(RunConfig {
        episodes,
        seed: job.seed,
        batch: job.batch,
        threads: job.threads,
        mode: if job.symbolic {
            ExecMode::Symbolic
        } else {
            ExecMode::Physical
        },
        combos: Some(sel.combos),
        labels: Some(sel.labels),
        only: dynaplan::jobs::shard_indices(episodes, shard),
        perturber: match &perturb {
            Some(_) => job.perturber.perturber()?,
            None if job.perturber.perturber.name != "sampler" => {
                bail!("--perturber needs perturbations (not --no-perturb / stage 1)")
            }
            None => None,
        },
        perturb,
        setup,
        ..Default::default()
    })
}

pub(crate) fn assets(c: &Common) -> PathBuf {
    c.assets.clone().unwrap_or_else(default_assets)
}
