//! `dynaplan`: the command line.

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use dynaplan::runner::{self, PlannerKind, RunConfig};
use dynaplan::{default_assets, load_library};
use dynaplan_core::prelude::ExecMode;
use dynaplan_core::variant::SceneVariation;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};

#[global_allocator]
static GLOBAL: dynaplan::alloc::Counting = dynaplan::alloc::Counting;

#[derive(Parser)]
#[command(
    name = "dynaplan",
    version,
    about = "Headless simulator and data engine for long-horizon embodied planning under a changing world"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

/// Most episodes one command runs (`--episodes`); larger runs are split with `--shard`.
const MAX_EPISODES: usize = 1_000_000;
/// Most worker threads (`--threads`).
const MAX_THREADS: usize = 256;
/// Longest per-attempt timeout of a model request (`--timeout`), in seconds (one day).
const MAX_TIMEOUT_S: f64 = 86_400.0;
/// Largest oracle node budget a command accepts (`--max-nodes`).
const MAX_SEARCH_NODES: usize = 50_000_000;
/// Most model requests in flight (`--max-in-flight`).
const MAX_IN_FLIGHT: usize = 65_536;

fn parse_bounded(s: &str, flag: &str, lo: usize, hi: usize) -> Result<usize, String> {
    let n: u128 = s
        .trim()
        .parse()
        .map_err(|_| format!("{flag} expects a whole number in {lo}..={hi}, got `{s}`"))?;
    if n < lo as u128 || n > hi as u128 {
        return Err(format!("{flag} must be within {lo}..={hi}, got {n}"));
    }
    Ok(n as usize)
}

fn parse_episodes(s: &str) -> Result<usize, String> {
    parse_bounded(s, "--episodes", 1, MAX_EPISODES)
}

fn parse_threads(s: &str) -> Result<usize, String> {
    parse_bounded(s, "--threads", 1, MAX_THREADS)
}

fn parse_in_flight(s: &str) -> Result<usize, String> {
    parse_bounded(s, "--max-in-flight", 1, MAX_IN_FLIGHT)
}

fn parse_max_nodes(s: &str) -> Result<usize, String> {
    parse_bounded(s, "--max-nodes", 2, MAX_SEARCH_NODES)
}

fn parse_timeout(s: &str) -> Result<f64, String> {
    let t: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("--timeout expects seconds (a number), got `{s}`"))?;
    if !t.is_finite() || t <= 0.0 || t > MAX_TIMEOUT_S {
        return Err(format!(
            "--timeout must be a finite number of seconds in (0, {MAX_TIMEOUT_S}], got {s}"
        ));
    }
    Ok(t)
}

#[derive(clap::Args, Clone)]
struct Common {
    /// Assets folder (default: the bundled one).
    #[arg(long)]
    assets: Option<PathBuf>,
}

#[derive(clap::Args, Clone)]
struct PlannerArgs {
    /// Planner: oracle (privileged search), belief (context only), openai (chat model),
    /// model:DIR (a checkpoint of `dynaplan train`, in-process). Default: oracle for run, belief for synthesize and eval.
    #[arg(long)]
    planner: Option<String>,
    /// belief: rate of random actions (0..1). Default: 0 (synthesize: 0.3).
    #[arg(long)]
    noise: Option<f32>,
    /// openai: base URL of the OpenAI-compatible API, e.g. http://127.0.0.1:8000/v1.
    #[arg(long)]
    base_url: Option<String>,
    /// openai: model name.
    #[arg(long)]
    model: Option<String>,
    /// openai: environment variable holding the API key (never logged). Default:
    /// OPENAI_API_KEY, sent if set; a variable named here must be set.
    #[arg(long)]
    api_key_env: Option<String>,
    /// openai: per-attempt timeout in seconds (the default suits a CPU server: a long prompt
    /// through llama.cpp on 2 cores takes minutes).
    #[arg(long, default_value_t = dynaplan_llm::DEFAULT_TIMEOUT_SECS as f64, value_parser = parse_timeout)]
    timeout: f64,
    /// openai: retries on 429/5xx/timeouts.
    #[arg(long, default_value_t = 3)]
    retries: u32,
    /// openai: requests in flight at most.
    #[arg(long, default_value_t = 256, value_parser = parse_in_flight)]
    max_in_flight: usize,
    /// openai: persistent response cache (an embedded database file).
    #[arg(long)]
    cache: Option<PathBuf>,
    /// openai: sampling temperature.
    #[arg(long, default_value_t = 0.0)]
    temperature: f64,
    /// openai: max output tokens.
    #[arg(long, default_value_t = 1024)]
    max_tokens: u32,
    /// openai: constrained decoding. schema: the answer's JSON schema (primitive one of the
    /// registered primitives, args from the episode's object list) as response_format
    /// json_schema (llama-cpp-python's json_object + schema form if the server rejects it);
    /// json: any JSON object (response_format json_object); none: no response_format.
    #[arg(long, default_value = "json", value_name = "schema|json|none")]
    constrain: dynaplan_llm::Constrain,
    /// openai: a reasoning model: max_completion_tokens instead of max_tokens, no
    /// temperature (also switched on by itself when the server rejects those fields).
    #[arg(long)]
    reasoning_model: bool,
    /// Images (semantic map, first-person view, episodic frames): on, off (text only, the
    /// request content a plain string), or auto (on; for openai, text only for the rest of
    /// the run, with a warning, once the server rejects image parts).
    #[arg(long, default_value = "auto", value_name = "auto|on|off")]
    images: dynaplan_llm::ImageMode,
    /// How the context JSON is written into model requests and SFT samples: compact (empty
    /// fields left out, numbers to 2 decimals, history steps the tail shows dropped from the
    /// full history) or full (as built).
    #[arg(long, default_value = "compact", value_name = "compact|full")]
    context: dynaplan_agents::context::ContextEncoding,
    /// Memory ablation: no semantic map image.
    #[arg(long)]
    no_semantic_map: bool,
    /// Memory ablation: no scene graph.
    #[arg(long)]
    no_scene_graph: bool,
    /// Memory ablation: no episodic memory (execution history and the first-person frames of
    /// the last K steps).
    #[arg(long)]
    no_episodic_memory: bool,
    /// No images (semantic map, first-person view and episodic frames): --images off.
    #[arg(long)]
    no_images: bool,
    /// Episodic memory window K (steps of history and first-person frames).
    #[arg(long, default_value_t = 5)]
    memory_k: usize,
    /// What the scene graph and semantic map show: observed (what the robot has seen, as last
    /// seen) or full (the true world, omniscient; for comparison).
    #[arg(long, default_value = "observed", value_parser = ["observed", "full"])]
    observability: String,
}

impl PlannerArgs {
    fn planner(&self) -> Result<PlannerKind> {
        self.planner_or("oracle", 0.0)
    }

    fn planner_or(&self, default: &str, default_noise: f32) -> Result<PlannerKind> {
        let name = self.planner.as_deref().unwrap_or(default);
        Ok(match name {
            "oracle" => PlannerKind::Oracle,
            "belief" => {
                let noise = self.noise.unwrap_or(default_noise);
                if !(0.0..=1.0).contains(&noise) {
                    bail!("--noise must be within 0..1, got {noise}");
                }
                PlannerKind::Belief { noise }
            }
            "openai" => {
                let (Some(url), Some(model)) = (&self.base_url, &self.model) else {
                    bail!("--planner openai needs --base-url and --model");
                };
                let mut c = dynaplan_llm::ClientConfig::new(url.clone(), model.clone());
                c.api_key_env = Some(key_env("--api-key-env", self.api_key_env.as_deref())?);
                c.timeout = std::time::Duration::from_secs_f64(self.timeout);
                c.max_retries = self.retries;
                c.max_in_flight = self.max_in_flight;
                c.cache_path = self.cache.clone();
                c.temperature = self.temperature;
                c.max_tokens = self.max_tokens;
                c.constrain = self.constrain;
                c.reasoning_model = self.reasoning_model;
                c.images = self.image_mode();
                PlannerKind::OpenAi(Box::new(c))
            }
            m if m.starts_with("model:") => {
                let dir = PathBuf::from(&m["model:".len()..]);
                if !dir.join("model.safetensors").is_file() {
                    bail!(
                        "--planner {m}: {} has no model.safetensors (train one with `dynaplan train`)",
                        dir.display()
                    );
                }
                PlannerKind::Model { dir }
            }
            other => {
                bail!("unknown planner `{other}` (available: oracle, belief, openai, model:DIR)")
            }
        })
    }

    fn image_mode(&self) -> dynaplan_llm::ImageMode {
        if self.no_images {
            dynaplan_llm::ImageMode::Off
        } else {
            self.images
        }
    }

    fn memory(&self) -> dynaplan_agents::context::MemoryConfig {
        dynaplan_agents::context::MemoryConfig {
            semantic_map: !self.no_semantic_map,
            scene_graph: !self.no_scene_graph,
            episodic: !self.no_episodic_memory,
            images: self.image_mode() != dynaplan_llm::ImageMode::Off,
            context_encoding: self.context,
            k: self.memory_k,
            observability: dynaplan_agents::context::Observability::parse(&self.observability)
                .expect("clap checked the value"),
            ..Default::default()
        }
    }
}

/// The API key variable of an agent: the one named by `flag` must be set (naming a variable
/// and leaving it empty is a mistake); without the flag, OPENAI_API_KEY, sent only if set (a
/// local server needs no key).
fn key_env(flag: &str, named: Option<&str>) -> Result<String> {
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
struct JobArgs {
    /// Episodes to run (default: one per selected combination). Episode i runs combination
    /// i mod (number selected).
    #[arg(long, value_parser = parse_episodes)]
    episodes: Option<usize>,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Split file from `dynaplan splits` (default: the seed-0 split computed on the fly).
    #[arg(long)]
    splits: Option<PathBuf>,
    /// train | val | test | all (default: train for synthesize, test for eval).
    #[arg(long)]
    split: Option<String>,
    /// Run a deterministic slice I/N of the episodes (index mod N == I).
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Continue an interrupted run in the same --out folder: finished episodes are taken from
    /// its episodes.mcap, the others run again.
    #[arg(long, conflicts_with = "force")]
    resume: bool,
    /// Write into a non-empty --out folder: first delete what this command writes there
    /// (other files stay). Without it a non-empty folder is refused.
    #[arg(long)]
    force: bool,
    /// Perturbation budget and types (RON, SPEC §4 fields; default: exactly 2 per episode,
    /// at most 1 environment- and 1 execution-level, of the paper's default types: open/closed
    /// flip, toggle flip, action failure; assets/perturb/broad.ron enables all six).
    #[arg(long, value_name = "FILE.ron")]
    perturb: Option<PathBuf>,
    /// No perturbations.
    #[arg(long)]
    no_perturb: bool,
    /// Most episodes alive in the world at once (default: all).
    #[arg(long, default_value_t = 0)]
    batch: usize,
    /// Worker threads for parallel stages (1..=256).
    #[arg(long, default_value_t = 2, value_parser = parse_threads)]
    threads: usize,
    /// Skip physics settling (symbolic execution).
    #[arg(long)]
    symbolic: bool,
    #[arg(long)]
    out: PathBuf,
    /// Extension plugins to add: stir (a STIR primitive), knock (a knock_to_floor
    /// perturbation; enable it with --perturb, e.g. enabled_types: []). Repeatable.
    #[arg(long = "plugin", value_name = "NAME")]
    plugins: Vec<String>,
    #[command(flatten)]
    variants: VariantArgs,
    #[command(flatten)]
    perturber: PerturberArgs,
    #[command(flatten)]
    common: Common,
}

/// Who chooses the perturbations at each budget slot.
#[derive(clap::Args, Clone)]
struct PerturberArgs {
    /// sampler (budgeted, seeded) or openai (a chat model picks from the applicable
    /// candidates; the sampler is its fallback).
    #[arg(long, default_value = "sampler")]
    perturber: String,
    #[arg(long)]
    perturber_base_url: Option<String>,
    #[arg(long)]
    perturber_model: Option<String>,
    /// Environment variable holding the red agent's API key (default: OPENAI_API_KEY, sent
    /// if set; a variable named here must be set).
    #[arg(long)]
    perturber_api_key_env: Option<String>,
    /// Response cache of the red agent.
    #[arg(long)]
    perturber_cache: Option<PathBuf>,
}

impl PerturberArgs {
    fn perturber(&self) -> Result<Option<Box<dynaplan_llm::ClientConfig>>> {
        Ok(match self.perturber.as_str() {
            "sampler" => None,
            "openai" => {
                let (Some(url), Some(model)) = (&self.perturber_base_url, &self.perturber_model)
                else {
                    bail!("--perturber openai needs --perturber-base-url and --perturber-model");
                };
                let mut c = dynaplan_llm::ClientConfig::new(url.clone(), model.clone());
                c.api_key_env = Some(key_env(
                    "--perturber-api-key-env",
                    self.perturber_api_key_env.as_deref(),
                )?);
                c.cache_path = self.perturber_cache.clone();
                c.constrain = dynaplan_llm::Constrain::Json;
                Some(Box::new(c))
            }
            other => bail!("unknown perturber `{other}` (available: sampler, openai)"),
        })
    }
}

/// Seeded scene variants: every episode gets its own variant of its scene template.
#[derive(clap::Args, Clone, Default)]
struct VariantArgs {
    /// Layout jitter: furniture moves up to this many metres (groups together, along walls,
    /// keeping every room and fixture reachable). Default: 0.3 for synthesize, 0 otherwise.
    #[arg(long, value_name = "METRES")]
    jitter: Option<f32>,
    /// Distractor objects added on furniture surfaces per episode.
    /// Default: 4 for synthesize, 0 otherwise.
    #[arg(long, value_name = "N")]
    clutter: Option<u32>,
    /// Run the scene templates as authored (same as --jitter 0 --clutter 0).
    #[arg(long, conflicts_with_all = ["jitter", "clutter"])]
    no_variants: bool,
}

impl VariantArgs {
    fn variation(&self, default: SceneVariation) -> Result<SceneVariation> {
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
struct GuardArgs {
    /// Guard backend: builtin (privileged review), openai (chat model; built-in fallback) or
    /// none (no review: the planner's own proposals are the targets; the component ablation).
    #[arg(long, default_value = "builtin")]
    guard: String,
    #[arg(long)]
    guard_base_url: Option<String>,
    #[arg(long)]
    guard_model: Option<String>,
    /// Environment variable holding the guard's API key (default: OPENAI_API_KEY, sent if
    /// set; a variable named here must be set).
    #[arg(long)]
    guard_api_key_env: Option<String>,
    /// Response cache of the guard model.
    #[arg(long)]
    guard_cache: Option<PathBuf>,
}

impl GuardArgs {
    fn guard(&self) -> Result<Option<runner::GuardKind>> {
        Ok(Some(match self.guard.as_str() {
            "none" => return Ok(None),
            "builtin" => runner::GuardKind::Builtin,
            "openai" => {
                let (Some(url), Some(model)) = (&self.guard_base_url, &self.guard_model) else {
                    bail!("--guard openai needs --guard-base-url and --guard-model");
                };
                let mut c = dynaplan_llm::ClientConfig::new(url.clone(), model.clone());
                c.api_key_env = Some(key_env(
                    "--guard-api-key-env",
                    self.guard_api_key_env.as_deref(),
                )?);
                c.cache_path = self.guard_cache.clone();
                c.constrain = dynaplan_llm::Constrain::Json;
                runner::GuardKind::OpenAi(Box::new(c))
            }
            other => bail!("unknown guard `{other}` (available: builtin, openai, none)"),
        }))
    }
}

/// The run configuration of a data job (without planner specifics).
fn job_config(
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
    let setup = dynaplan::jobs::plugin_setup(&job.plugins)?;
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
            None if job.perturber.perturber != "sampler" => {
                bail!("--perturber needs perturbations (not --no-perturb / stage 1)")
            }
            None => None,
        },
        perturb,
        setup,
        ..Default::default()
    })
}

#[derive(Subcommand)]
enum Cmd {
    /// Run the bundled default job offline and print where the output went.
    Demo {
        #[arg(long, default_value = "out/demo")]
        out: PathBuf,
        /// Write into a non-empty --out folder: first delete what this command writes there
        /// (other files stay). Without it a non-empty folder is refused.
        #[arg(long)]
        force: bool,
        #[command(flatten)]
        common: Common,
    },
    /// Run episodes in closed loop and write trajectories.jsonl and summary.json.
    Run {
        #[command(flatten)]
        planner: PlannerArgs,
        /// Also write every step's planner context and images under DIR/steps/.
        #[arg(long)]
        save_contexts: bool,
        #[arg(long, default_value_t = 1, value_parser = parse_episodes)]
        episodes: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Most episodes alive in the world at once (default: all).
        #[arg(long, default_value_t = 0)]
        batch: usize,
        /// Worker threads for parallel stages (1..=256).
        #[arg(long, default_value_t = 2, value_parser = parse_threads)]
        threads: usize,
        /// Skip physics settling (symbolic execution).
        #[arg(long)]
        symbolic: bool,
        #[arg(long)]
        out: PathBuf,
        /// Write into a non-empty --out folder: first delete what this command writes there
        /// (other files stay). Without it a non-empty folder is refused.
        #[arg(long)]
        force: bool,
        #[command(flatten)]
        variants: VariantArgs,
        #[command(flatten)]
        common: Common,
    },
    /// Closed-loop data synthesis: planner proposals reviewed by DynaGuard; stage 2 adds
    /// DynaPerturb. Writes trajectories.jsonl, sft/ (messages.jsonl, sharegpt.jsonl,
    /// dataset_info.json, images/), episodes.mcap and summary.json.
    Synthesize {
        /// 1: nominal traces; 2: perturbed recovery traces (only successful ones are kept).
        #[arg(long)]
        stage: u8,
        /// Where SFT targets carry their reasoning: field (the JSON's "rationale") or think
        /// (a <think>...</think> block before the JSON, for reasoning chat templates).
        #[arg(long, default_value = "field", value_name = "think|field")]
        reasoning: dynaplan::sft::ReasoningMode,
        /// How sft/messages.jsonl points at its images: file (file:// URLs of sft/images/, by
        /// absolute path, and those paths in its `images` column) or data (base64 data URLs:
        /// the file stands alone).
        #[arg(long, default_value = "file", value_name = "file|data")]
        image_urls: dynaplan::sft::ImageUrls,
        #[command(flatten)]
        planner: PlannerArgs,
        #[command(flatten)]
        guard: GuardArgs,
        #[command(flatten)]
        job: JobArgs,
    },
    /// Evaluate a planner under the DynaPerturb protocol (no guard) on a split: writes
    /// trajectories.jsonl, summary.json, metrics.json, report.md, report.html, episodes.mcap.
    Eval {
        #[command(flatten)]
        planner: PlannerArgs,
        /// Recovery window W (decisions).
        #[arg(long, default_value_t = 3)]
        window: u32,
        /// Bootstrap resamples for the confidence intervals.
        #[arg(long, default_value_t = 2000)]
        bootstrap: usize,
        #[command(flatten)]
        job: JobArgs,
    },
    /// Paired comparison of eval folders (same episodes): tables with bootstrap 95% CIs and
    /// per-episode wins/losses against the first folder.
    Compare {
        /// Eval folders; the first is the baseline.
        dirs: Vec<PathBuf>,
        #[arg(long, default_value_t = 3)]
        window: u32,
        #[arg(long, default_value_t = 2000)]
        bootstrap: usize,
        /// Also write the tables as Markdown to this file.
        #[arg(long)]
        markdown: Option<PathBuf>,
    },
    /// Re-simulate the finished episodes of a log from their seeds and the recorded agent
    /// replies (no agent server needed).
    Replay {
        /// The episodes.mcap of a run, synthesis or eval.
        file: PathBuf,
        /// Compare every step's state hash with the log; name the first divergence.
        #[arg(long)]
        verify: bool,
        /// Also write the replayed trajectories.jsonl here.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Write into a non-empty --out folder: first delete what this command writes there
        /// (other files stay). Without it a non-empty folder is refused.
        #[arg(long, requires = "out")]
        force: bool,
        /// Assets folder (default: the one recorded in the log, else the bundled one).
        #[arg(long)]
        assets: Option<PathBuf>,
    },
    /// Rebuild trajectories, summary and SFT files (synthesis) or metrics and reports (eval)
    /// from a log alone.
    Export {
        #[arg(long = "from")]
        from: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Write into a non-empty --out folder: first delete what this command writes there
        /// (other files stay). Without it a non-empty folder is refused.
        #[arg(long)]
        force: bool,
        /// Where SFT targets carry their reasoning (think | field; default: as synthesized).
        #[arg(long, value_name = "think|field")]
        reasoning: Option<dynaplan::sft::ReasoningMode>,
    },
    /// Combine shard output folders into the output of one unsharded run.
    Merge {
        /// Shard folders.
        dirs: Vec<PathBuf>,
        #[arg(long)]
        out: PathBuf,
        /// Write into a non-empty --out folder: first delete what this command writes there
        /// (other files stay). Without it a non-empty folder is refused.
        #[arg(long)]
        force: bool,
    },
    /// List tasks, scenes, primitives, perturbations or combos.
    List {
        /// tasks | scenes | primitives | perturbations | combos
        what: String,
        /// Include extension plugins (stir, knock).
        #[arg(long = "plugin", value_name = "NAME")]
        plugins: Vec<String>,
        #[command(flatten)]
        common: Common,
    },
    /// Print a scene template, or one of its seeded variants, as RON (the format of
    /// assets/scenes/; a printed variant can be saved there as a template of its own).
    Scene {
        /// Template name (see `dynaplan list scenes`); with --synthesize, the new scene's name
        /// (default: synth_<file stem>).
        #[arg(required_unless_present = "synthesize")]
        name: Option<String>,
        /// Instead, synthesize a scene from this BDDL problem's `:init` (rooms, fixtures and a
        /// connected floor plan; seeded by --seed) and print it.
        #[arg(long, value_name = "TASKFILE", conflicts_with_all = ["variant", "episode"])]
        synthesize: Option<PathBuf>,
        /// Variant id: a trajectory's `scene_variant`.
        #[arg(long)]
        variant: Option<u32>,
        /// The variant episode I of a run with --seed uses (instead of --variant).
        #[arg(long, value_name = "I", conflicts_with = "variant")]
        episode: Option<u64>,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[command(flatten)]
        variation: VariantArgs,
        #[command(flatten)]
        common: Common,
    },
    /// Check every task, scene and combination.
    Validate {
        /// Print one JSON object with a `combos` list.
        #[arg(long)]
        json: bool,
        /// Also check this many seeded scene variants of every combination (with --jitter and
        /// --clutter, default: synthesize's variation).
        #[arg(long, default_value_t = 0)]
        variants: usize,
        /// Oracle budget per combination (and per variant): search nodes. A combination the
        /// oracle cannot solve within it is reported as "unsolved: budget".
        #[arg(long, default_value_t = 400_000, value_parser = parse_max_nodes)]
        max_nodes: usize,
        #[command(flatten)]
        variation: VariantArgs,
        #[command(flatten)]
        common: Common,
    },
    /// Throughput figures.
    Bench {
        #[arg(long)]
        json: bool,
        /// World sizes (concurrent episodes).
        #[arg(long, value_delimiter = ',', default_value = "1,64,1024,4096")]
        sizes: Vec<usize>,
        /// Symbolic steps to measure per size (physics measures a tenth of it).
        #[arg(long, default_value_t = 20000)]
        steps: usize,
        /// Episodes of each end-to-end measurement (an oracle `eval` and a stage-2
        /// `synthesize`, both as shipped); 0 skips them. Default: --steps / 625, at least 2
        /// (32 at the default --steps).
        #[arg(long)]
        e2e: Option<usize>,
        /// Worker threads of the end-to-end runs.
        #[arg(long, default_value_t = 2)]
        threads: usize,
        #[command(flatten)]
        common: Common,
    },
    /// Import tasks from another benchmark into an assets folder.
    Import {
        #[command(subcommand)]
        cmd: ImportCmd,
    },
    /// Split the task-scene combinations into train / val / test with held-out regimes
    /// (IID, CG-Scene, CG-Task, OOD) and write splits.json.
    Splits {
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output file.
        #[arg(long, default_value = "splits.json")]
        out: PathBuf,
        /// What "task seen in training" means: auto | family | task.
        #[arg(long, default_value = "auto")]
        task_axis: String,
        #[command(flatten)]
        common: Common,
    },
    /// Train DynaPlanner-small (a compact transformer policy, CPU) on SFT samples of
    /// `synthesize`; writes MODEL/{model.safetensors, config.json, vocab.json}.
    Train {
        /// Synthesis folders (or their sft/ folders, or .jsonl files); repeatable.
        #[arg(long, num_args = 1.., required = true)]
        data: Vec<PathBuf>,
        /// Checkpoint folder to write.
        #[arg(long)]
        out: PathBuf,
        /// Start from this checkpoint (staged SFT: stage 2 from stage 1).
        #[arg(long)]
        init: Option<PathBuf>,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long, default_value_t = 20)]
        epochs: usize,
        /// Mini-batch size.
        #[arg(long, default_value_t = 32)]
        batch: usize,
        /// AdamW learning rate.
        #[arg(long, default_value_t = 2e-3)]
        lr: f64,
    },
    /// Serve a checkpoint as an OpenAI-compatible API (/v1/chat/completions, /v1/models).
    Serve {
        /// Checkpoint folder of `dynaplan train`.
        #[arg(long)]
        model: PathBuf,
        #[arg(long, default_value_t = 8000)]
        port: u16,
        #[arg(long, default_value = "127.0.0.1")]
        host: String,
    },
    /// Experiments as one offline command (staged SFT: synthesize, train, evaluate, report).
    Experiment {
        #[command(subcommand)]
        cmd: ExperimentCmd,
    },
    /// Knowledge base tools.
    Kb {
        #[command(subcommand)]
        cmd: KbCmd,
    },
    /// BDDL tools.
    Bddl {
        #[command(subcommand)]
        cmd: BddlCmd,
    },
    /// BEHAVIOR-1K coverage.
    Behavior {
        #[command(subcommand)]
        cmd: BehaviorCmd,
    },
}

#[derive(Subcommand)]
enum BehaviorCmd {
    /// Ground every BEHAVIOR-1K activity (DIR/<activity>/problem0.bddl) in a scene synthesized
    /// from its :init and run the oracle under a search budget: per activity parsed / grounded /
    /// solved / plan length / ms, and a summary by failure class.
    Solve {
        /// Activity definitions folder (default: `activity_definitions/` of the `bddl` package
        /// that $DYNAPLAN_PYTHON, else .venv/bin/python, else python3 imports).
        #[arg(long, value_name = "DIR")]
        activities: Option<PathBuf>,
        /// At most N activities (in name order).
        #[arg(long, value_name = "N")]
        limit: Option<usize>,
        /// Only activities whose name contains this (repeatable).
        #[arg(long, value_name = "NAME")]
        only: Vec<String>,
        /// Every K-th activity only (in name order): a deterministic sample.
        #[arg(long, value_name = "K", default_value_t = 1)]
        every: usize,
        /// Oracle budget: search nodes per activity.
        #[arg(long, default_value_t = 20_000, value_parser = parse_max_nodes)]
        max_nodes: usize,
        /// Oracle budget: plan depth.
        #[arg(long, default_value_t = 24)]
        max_depth: usize,
        /// Seed of scene synthesis and grounding.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Worker threads (1..=256).
        #[arg(long, default_value_t = 2, value_parser = parse_threads)]
        threads: usize,
        /// Print the full report (every activity and the summary) as JSON.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        common: Common,
    },
}

#[derive(Subcommand)]
enum ImportCmd {
    /// Convert IS-Bench task files (JSON + <task>/problem0.bddl) into an assets folder that
    /// `validate --assets` and `run --assets` accept.
    Isbench {
        /// Folder of IS-Bench task files (*.json).
        #[arg(long)]
        tasks: PathBuf,
        /// Folder holding <task>/problem0.bddl for each task.
        #[arg(long)]
        bddl: PathBuf,
        /// Assets folder to write (kb/, robots/, scenes/, tasks/).
        #[arg(long)]
        out: PathBuf,
        /// Pin an IS-Bench scene to a scene template, NAME=TEMPLATE (repeatable). Scenes not
        /// pinned keep their IS-Bench names (not in the library until synthesized).
        #[arg(long = "map", value_name = "NAME=TEMPLATE")]
        map: Vec<String>,
        /// Stand a template of a matching kind in for every IS-Bench scene not pinned (the
        /// built-in table: Rs_int → apartment or house, restaurant_diner → restaurant, ...).
        #[arg(long)]
        stand_ins: bool,
        /// Stop at the first task that cannot be imported (nothing is written); by default
        /// every such task is reported (file, field, reason) and the others are imported.
        #[arg(long)]
        strict: bool,
        /// Print the full import report as JSON.
        #[arg(long)]
        json: bool,
        /// Where scene templates, kb/ and robots/ come from (default: the bundled assets).
        #[command(flatten)]
        common: Common,
    },
}

#[derive(Subcommand)]
enum ExperimentCmd {
    /// Staged SFT of DynaPlanner-small: stage-1 synthesis on the train split, training, stage-2
    /// synthesis with the stage-1 model under guard and DynaPerturb, training from stage 1, the
    /// guard ablation, and the paired evaluation of base / stage 1 / stage 2 on val and test.
    StagedSft {
        #[arg(long)]
        out: PathBuf,
        /// Write into a non-empty --out folder: first delete what this command writes there
        /// (other files stay). Without it a non-empty folder is refused.
        #[arg(long)]
        force: bool,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Training epochs per stage.
        #[arg(long, default_value_t = 20)]
        epochs: usize,
        /// Episodes per synthesis stage (default: one per train combination).
        #[arg(long, value_parser = parse_episodes)]
        episodes: Option<usize>,
        /// Evaluation episodes per combination of val and test.
        #[arg(long, default_value_t = 1)]
        eval_repeats: usize,
        /// Bootstrap resamples.
        #[arg(long, default_value_t = 2000)]
        bootstrap: usize,
        #[command(flatten)]
        common: Common,
    },
}

#[derive(Subcommand)]
enum KbCmd {
    /// Import synset abilities from the `bddl` package into the project's asset file.
    Import {
        /// The installed `bddl` package folder (contains generated_data/).
        #[arg(long)]
        bddl: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
}

#[derive(Subcommand)]
enum BddlCmd {
    /// Parse and compile BDDL files or folders.
    Check { paths: Vec<PathBuf> },
}

fn assets(c: &Common) -> PathBuf {
    c.assets.clone().unwrap_or_else(default_assets)
}

fn main() {
    let cli = Cli::parse();
    if let Err(e) = real_main(cli) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn write_run(out: &Path, results: &[runner::EpisodeResult], cfg: &RunConfig) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    std::fs::write(
        out.join("trajectories.jsonl"),
        runner::trajectories_jsonl(results),
    )?;
    let summary = runner::summary_json(results, cfg);
    std::fs::write(
        out.join("summary.json"),
        serde_json::to_string_pretty(&summary)? + "\n",
    )?;
    Ok(())
}

/// `DIR/steps/ep00000/step001.json` (+ `_map.png`, `_view.png`) for every planner context.
fn write_contexts(out: &Path, results: &[runner::EpisodeResult]) -> Result<()> {
    for r in results {
        let dir = out.join("steps").join(format!("ep{:05}", r.episode));
        std::fs::create_dir_all(&dir)?;
        for c in &r.contexts {
            let stem = dir.join(format!("step{:03}", c.step));
            std::fs::write(
                stem.with_extension("json"),
                serde_json::to_string_pretty(&c.json)? + "\n",
            )?;
            if let Some(m) = &c.semantic_map {
                std::fs::write(dir.join(format!("step{:03}_map.png", c.step)), m)?;
            }
            if let Some(v) = &c.egocentric {
                std::fs::write(dir.join(format!("step{:03}_view.png", c.step)), v)?;
            }
        }
    }
    Ok(())
}

/// One line with the main metrics.
fn headline(m: &dynaplan_metrics::Metrics) -> String {
    let f = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.3}"));
    let v = serde_json::to_value(m).unwrap_or_default();
    let g = |k: &str| v[k].as_f64();
    format!(
        "episodes {} | SR {} | Steps {} | Recovery {} | RIAR {} | SRS {} | ACS {} | goal progress {}",
        v["episodes"],
        f(g("sr")),
        f(g("steps")),
        f(g("recovery")),
        f(g("riar")),
        f(g("srs")),
        f(g("acs")),
        f(g("goal_progress"))
    )
}

fn progress(n: usize) -> ProgressBar {
    let pb = ProgressBar::new(n as u64);
    pb.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} episodes {elapsed_precise}")
            .expect("template"),
    );
    pb
}

fn run_with_progress(
    lib: &dynaplan_core::assets::Library,
    cfg: &RunConfig,
) -> Result<Vec<runner::EpisodeResult>> {
    let pb = ProgressBar::new(cfg.episodes as u64);
    pb.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} episodes {elapsed_precise} {msg}")
            .expect("template"),
    );
    let mut ok = 0;
    let r = runner::run(lib, cfg, |r| {
        ok += r.success as usize;
        pb.inc(1);
        pb.set_message(format!("{ok} succeeded"));
    })?;
    pb.finish_and_clear();
    Ok(r)
}

fn real_main(cli: Cli) -> Result<()> {
    match cli.cmd {
        Cmd::Demo { out, force, common } => {
            let lib = load_library(&assets(&common))?;
            dynaplan::jobs::prepare_out(&out, dynaplan::jobs::outputs::DEMO, force, false)?;
            let t0 = std::time::Instant::now();
            let d = dynaplan::demo::run(&lib, &out, |phase| eprintln!("demo: {phase}..."))?;
            for (i, s) in d.stage_summaries.iter().enumerate() {
                println!(
                    "stage {}: {} episodes, kept {}, {} SFT samples, {} perturbations, {} guard corrections, {} recovery steps in kept data -> {}",
                    i + 1,
                    s["episodes"],
                    s["kept"],
                    s["sft_samples"],
                    s["perturbations"]
                        .as_object()
                        .map_or(0, |m| m.values().filter_map(|v| v.as_u64()).sum::<u64>()),
                    s["guard"]["corrections"],
                    s["kept_recovery_steps"],
                    if i == 0 {
                        d.stage1.display()
                    } else {
                        d.stage2.display()
                    }
                );
            }
            println!();
            print!("{}", d.comparison);
            println!();
            println!("report: {}", d.report.display());
            for e in &d.evals {
                println!("eval folder: {}", e.display());
            }
            println!(
                "comparison: {}/comparison.md (demo took {:.0} s)",
                out.display(),
                t0.elapsed().as_secs_f64()
            );
        }
        Cmd::Run {
            planner,
            save_contexts,
            episodes,
            seed,
            batch,
            threads,
            symbolic,
            out,
            force,
            variants,
            common,
        } => {
            let memory = planner.memory();
            let variation = variants.variation(SceneVariation::default())?;
            let planner = planner.planner()?;
            let lib = load_library(&assets(&common))?;
            let cfg = RunConfig {
                planner,
                memory,
                save_contexts,
                episodes,
                seed,
                batch,
                threads,
                mode: if symbolic {
                    ExecMode::Symbolic
                } else {
                    ExecMode::Physical
                },
                combos: None,
                record: Some(out.join("episodes.mcap")),
                variation,
                ..Default::default()
            };
            let cfg = cfg.with_spec("run", common.assets.as_deref());
            dynaplan::jobs::prepare_out(&out, dynaplan::jobs::outputs::RUN, force, false)?;
            let results = run_with_progress(&lib, &cfg)?;
            write_run(&out, &results, &cfg)?;
            if save_contexts {
                write_contexts(&out, &results)?;
            }
            let sr =
                results.iter().filter(|r| r.success).count() as f64 / results.len().max(1) as f64;
            println!(
                "{} episodes, success rate {:.3}, wrote {}",
                results.len(),
                sr,
                out.display()
            );
        }
        Cmd::Synthesize {
            stage,
            reasoning,
            image_urls,
            planner,
            guard,
            job,
        } => {
            if stage != 1 && stage != 2 {
                bail!("--stage must be 1 or 2, got {stage}");
            }
            let lib = load_library(&assets(&job.common))?;
            let mut base = job_config(&lib, &job, "train", stage == 2)?;
            base.memory = planner.memory();
            base.planner = planner.planner_or("belief", 0.3)?;
            base.variation = job
                .variants
                .variation(dynaplan::jobs::SYNTHESIS_VARIATION)?;
            base.record = Some(job.out.join("episodes.mcap"));
            base.reasoning = reasoning;
            base.image_urls = image_urls;
            dynaplan::jobs::prepare_out(
                &job.out,
                dynaplan::jobs::outputs::SYNTHESIZE,
                job.force,
                job.resume,
            )?;
            let guard = guard.guard()?;
            let mut cfg = dynaplan::jobs::synthesis_config(
                base,
                stage,
                guard.clone().unwrap_or(runner::GuardKind::Builtin),
            );
            cfg.guard = guard;
            let mut spec = runner::RunSpec::of(&cfg, "synthesize", job.common.assets.as_deref());
            spec.plugins = job.plugins.clone();
            let cfg = RunConfig {
                record_meta: serde_json::to_value(spec)?,
                ..cfg
            };
            let pb = progress(cfg.only.as_ref().map_or(cfg.episodes, Vec::len));
            let (_, summary) =
                dynaplan::jobs::synthesize_resumable(&lib, &cfg, &job.out, job.resume, |_| {
                    pb.inc(1)
                })?;
            pb.finish_and_clear();
            println!(
                "stage {stage}: {} episodes, kept {} (filtered {}), {} SFT samples, {} guard corrections; wrote {}",
                summary["episodes"],
                summary["kept"],
                summary["filtered"],
                summary["sft_samples"],
                summary["guard"]["corrections"],
                job.out.display()
            );
        }
        Cmd::Eval {
            planner,
            window,
            bootstrap,
            job,
        } => {
            let lib = load_library(&assets(&job.common))?;
            let mut cfg = job_config(&lib, &job, "test", true)?;
            cfg.memory = planner.memory();
            cfg.planner = planner.planner_or("belief", 0.0)?;
            cfg.variation = job.variants.variation(SceneVariation::default())?;
            cfg.record = Some(job.out.join("episodes.mcap"));
            let mut spec = runner::RunSpec::of(&cfg, "eval", job.common.assets.as_deref());
            spec.plugins = job.plugins.clone();
            cfg.record_meta = serde_json::to_value(spec)?;
            dynaplan::jobs::prepare_out(
                &job.out,
                dynaplan::jobs::outputs::EVAL,
                job.force,
                job.resume,
            )?;
            let pb = progress(cfg.only.as_ref().map_or(cfg.episodes, Vec::len));
            let results = dynaplan::jobs::run_resumable(&lib, &cfg, job.resume, |_| pb.inc(1))?;
            pb.finish_and_clear();
            let mcfg = dynaplan_metrics::MetricsConfig {
                window,
                bootstrap,
                seed: job.seed,
            };
            let m = dynaplan::jobs::write_eval(&job.out, &results, &cfg, &mcfg)?;
            println!("{}", headline(&m));
            println!(
                "wrote {}/metrics.json, report.md, report.html",
                job.out.display()
            );
        }
        Cmd::Train {
            data,
            out,
            init,
            seed,
            epochs,
            batch,
            lr,
        } => {
            let opts = dynaplan_learn::TrainOptions {
                data,
                out: out.clone(),
                init,
                seed,
                epochs,
                batch,
                lr,
                ..Default::default()
            };
            let t0 = std::time::Instant::now();
            let r = dynaplan_learn::train(&opts, |e, loss| {
                eprintln!("epoch {:>3}: loss {loss:.4}", e + 1)
            })?;
            println!(
                "trained on {} samples for {} epochs in {:.1} s: train exact-match {:.3}, primitive {:.3}; wrote {}",
                r.samples,
                r.epochs,
                t0.elapsed().as_secs_f64(),
                r.train_exact,
                r.train_primitive,
                out.display()
            );
        }
        Cmd::Serve { model, port, host } => {
            let policy = std::sync::Arc::new(dynaplan_learn::Policy::load(&model)?);
            let name = policy.name.clone();
            dynaplan_learn::serve::serve_blocking(policy, &host, port, |addr| {
                println!("serving model `{name}` on http://{addr}/v1");
            })
            .with_context(|| format!("serving on {host}:{port}"))?;
        }
        Cmd::Experiment {
            cmd:
                ExperimentCmd::StagedSft {
                    out,
                    force,
                    seed,
                    epochs,
                    episodes,
                    eval_repeats,
                    bootstrap,
                    common,
                },
        } => {
            let lib = load_library(&assets(&common))?;
            dynaplan::jobs::prepare_out(&out, dynaplan::jobs::outputs::EXPERIMENT, force, false)?;
            let opts = dynaplan::experiment::StagedSftOptions {
                seed,
                epochs,
                episodes,
                eval_repeats,
                bootstrap,
                ..Default::default()
            };
            let r = dynaplan::experiment::staged_sft(&lib, &out, &opts, |phase| {
                eprintln!("staged-sft: {phase}")
            })?;
            print!("{}", r.table);
            println!(
                "wrote {}/report.md (took {:.0} s)",
                out.display(),
                r.seconds
            );
        }
        Cmd::Compare {
            dirs,
            window,
            bootstrap,
            markdown,
        } => {
            if dirs.len() < 2 {
                bail!("compare needs at least two eval folders");
            }
            let runs = dirs
                .iter()
                .map(|d| dynaplan::jobs::load_run(d))
                .collect::<Result<Vec<_>, _>>()?;
            let mcfg = dynaplan_metrics::MetricsConfig {
                window,
                bootstrap,
                seed: 0,
            };
            let c = dynaplan_metrics::compare(&runs, &mcfg)?;
            print!("{}", dynaplan_metrics::comparison_text(&c));
            if let Some(p) = markdown {
                std::fs::write(&p, dynaplan_metrics::comparison_markdown(&c))
                    .with_context(|| format!("writing {}", p.display()))?;
            }
        }
        Cmd::Replay {
            file,
            verify,
            out,
            force,
            assets,
        } => {
            if let Some(out) = &out {
                dynaplan::jobs::prepare_out(out, dynaplan::jobs::outputs::REPLAY, force, false)?;
            }
            let r = dynaplan::jobs::replay_file(&file, assets.as_deref(), verify)?;
            if let Some(out) = out {
                std::fs::write(
                    out.join("trajectories.jsonl"),
                    runner::trajectories_jsonl(&r.results),
                )?;
            }
            let note = if r.truncated {
                " (log cut short: finished episodes only)"
            } else {
                ""
            };
            if verify {
                if let Some(d) = r.divergence {
                    bail!("replay diverged: {d}");
                }
                println!(
                    "replayed {} episodes{note}; all {} step state hashes match the log",
                    r.episodes, r.steps_checked
                );
            } else {
                println!("replayed {} episodes{note}", r.episodes);
            }
        }
        Cmd::Export {
            from,
            out,
            force,
            reasoning,
        } => {
            dynaplan::jobs::prepare_out(&out, dynaplan::jobs::outputs::EXPORT, force, false)?;
            let what = dynaplan::jobs::export(&from, &out, reasoning)?;
            println!(
                "exported {what} from {} to {}",
                from.display(),
                out.display()
            );
        }
        Cmd::Merge { dirs, out, force } => {
            dynaplan::jobs::prepare_out(&out, dynaplan::jobs::outputs::EXPORT, force, false)?;
            let summary = dynaplan::jobs::merge(&dirs, &out)?;
            println!(
                "merged {} folders: {} episodes; wrote {}",
                dirs.len(),
                summary["episodes"],
                out.display()
            );
        }
        Cmd::List {
            what,
            plugins,
            common,
        } => {
            let setup = dynaplan::jobs::plugin_setup(&plugins)?;
            let build = || setup.build_app(ExecMode::Symbolic);
            let lib = load_library(&assets(&common))?;
            match what.as_str() {
                "tasks" => {
                    for t in &lib.tasks {
                        println!(
                            "{}\t{}\t{}",
                            t.name, t.sidecar.family, t.sidecar.instruction
                        );
                    }
                }
                "scenes" => {
                    for s in &lib.scenes {
                        let rooms: Vec<&str> = s.rooms.iter().map(|r| r.kind.as_str()).collect();
                        println!("{}\t{}\t{}", s.name, s.kind, rooms.join(","));
                    }
                }
                "combos" => {
                    for (i, c) in lib.combos.iter().enumerate() {
                        println!(
                            "{i}\t{}\t{}",
                            lib.tasks[c.task].name, lib.scenes[c.scene].name
                        );
                    }
                }
                "primitives" => {
                    let app = build();
                    let reg = app
                        .world()
                        .resource::<dynaplan_core::prelude::PrimitiveRegistry>();
                    for p in reg.iter() {
                        println!("{}\t{}", p.signature(), p.description());
                    }
                }
                "perturbations" => {
                    let app = build();
                    let reg = app
                        .world()
                        .resource::<dynaplan_perturb::PerturbationRegistry>();
                    for p in reg.iter() {
                        println!(
                            "{}\t{}\t{}",
                            p.name(),
                            serde_json::to_value(p.level())?.as_str().unwrap_or(""),
                            serde_json::to_value(p.stage())?.as_str().unwrap_or("")
                        );
                    }
                }
                other => bail!(
                    "cannot list `{other}`: expected tasks, scenes, primitives, perturbations or combos"
                ),
            }
        }
        Cmd::Scene {
            name,
            synthesize,
            variant,
            episode,
            seed,
            variation,
            common,
        } => {
            let lib = load_library(&assets(&common))?;
            let pretty = ron::ser::PrettyConfig::new().depth_limit(2);
            if let Some(file) = synthesize {
                let text = std::fs::read_to_string(&file)
                    .with_context(|| format!("reading {}", file.display()))?;
                // BEHAVIOR keeps problems as <activity>/problem0.bddl: name it after the folder.
                let mut stem = file.file_stem().unwrap_or_default().to_string_lossy();
                if stem.starts_with("problem")
                    && let Some(dir) = file.parent().and_then(|d| d.file_name())
                {
                    stem = dir.to_string_lossy();
                }
                let task = dynaplan_core::synth::bare_task(&stem, &file, &text, &lib.kb)?;
                let scene_name = name.unwrap_or_else(|| format!("synth_{stem}"));
                let scene = dynaplan_core::synth::synthesize(
                    &scene_name,
                    &[task.compiled.as_ref()],
                    lib.synth_assets(),
                    seed,
                )?;
                println!("{}", ron::ser::to_string_pretty(&scene, pretty)?);
                return Ok(());
            }
            let name = name.unwrap_or_default();
            let Some(si) = lib.scenes.iter().position(|s| s.name == name) else {
                let names: Vec<&str> = lib.scenes.iter().map(|s| s.name.as_str()).collect();
                bail!("unknown scene `{name}` (available: {})", names.join(", "));
            };
            let id = variant.or(episode.map(|i| dynaplan_core::variant::variant_id(seed, i)));
            let scene = match id {
                None => (*lib.scenes[si]).clone(),
                Some(id) => {
                    let v = variation.variation(dynaplan::jobs::SYNTHESIS_VARIATION)?;
                    lib.scene_variant(si, &v, id).0
                }
            };
            println!("{}", ron::ser::to_string_pretty(&scene, pretty)?);
        }
        Cmd::Behavior {
            cmd:
                BehaviorCmd::Solve {
                    activities,
                    limit,
                    only,
                    every,
                    max_nodes,
                    max_depth,
                    seed,
                    threads,
                    json,
                    common,
                },
        } => {
            let lib = load_library(&assets(&common))?;
            let dir = match activities {
                Some(d) => d,
                None => {
                    dynaplan::behavior::installed_activities(&dynaplan::behavior::default_python())
                        .map_err(anyhow::Error::msg)?
                }
            };
            let opts = dynaplan::behavior::SolveOptions {
                limit,
                every,
                only,
                limits: dynaplan_agents::oracle::SearchLimits {
                    max_depth,
                    max_nodes,
                },
                seed,
            };
            let reg = dynaplan::runner::build_app(ExecMode::Symbolic)
                .world()
                .resource::<dynaplan_core::prelude::PrimitiveRegistry>()
                .clone();
            let n = dynaplan::behavior::activities(&dir)
                .with_context(|| format!("reading {}", dir.display()))?
                .len();
            let n = n.div_ceil(every.max(1));
            let pb = progress(limit.map_or(n, |l| l.min(n)));
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads.max(1))
                .build()?;
            let report =
                pool.install(|| dynaplan::behavior::solve(&lib, &reg, &dir, &opts, |_| pb.inc(1)))?;
            pb.finish_and_clear();
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                for r in &report.activities {
                    let mark = if r.solved { "ok  " } else { "FAIL" };
                    println!(
                        "{mark} {} ({} objects, {:.0} ms){}",
                        r.activity,
                        r.objects,
                        r.ms,
                        r.error
                            .as_ref()
                            .map(|e| format!(": {e}"))
                            .or(r.plan_length.map(|l| format!(": plan of {l}")))
                            .unwrap_or_default()
                    );
                }
            }
            let s = &report.summary;
            eprintln!(
                "{} activities: {} parsed, {} grounded ({:.1}%), {} solved ({:.1}%) within {} nodes / depth {}",
                s.activities,
                s.parsed,
                s.grounded,
                100.0 * s.grounded_share,
                s.solved,
                100.0 * s.solved_share,
                s.max_nodes,
                s.max_depth
            );
            for (c, cs) in &s.by_class {
                let top: Vec<String> = cs
                    .blockers
                    .iter()
                    .take(6)
                    .map(|(b, k)| format!("{b} {k}"))
                    .collect();
                eprintln!("  {:?}: {} ({})", c, cs.activities, top.join(", "));
            }
        }
        Cmd::Validate {
            json,
            variants,
            max_nodes,
            variation,
            common,
        } => {
            let root = assets(&common);
            let (lib, skipped) = dynaplan::load_library_lenient(&root)
                .with_context(|| format!("loading {}", root.display()))?;
            let variation = variation.variation(dynaplan::jobs::SYNTHESIS_VARIATION)?;
            let limits = dynaplan_agents::oracle::SearchLimits {
                max_nodes,
                ..Default::default()
            };
            let report =
                dynaplan::validate::validate_limited(&lib, &skipped, variants, &variation, limits);
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                for c in &report.combos {
                    let mark = if c.error.is_none() { "ok  " } else { "FAIL" };
                    println!(
                        "{mark} {} in {}{}",
                        c.task,
                        c.scene,
                        c.error
                            .as_ref()
                            .map(|e| format!(": {e}"))
                            .unwrap_or_default()
                    );
                }
                println!(
                    "{} tasks, {} scenes, {} combinations: {} valid",
                    lib.tasks.len() + skipped.len(),
                    lib.scenes.len(),
                    report.combos.len(),
                    report.combos.iter().filter(|c| c.error.is_none()).count()
                );
                if variants > 0 && !variation.is_none() {
                    let checked: usize = report.combos.iter().map(|c| c.variants_checked).sum();
                    let ok: usize = report.combos.iter().map(|c| c.variants_ok).sum();
                    println!(
                        "scene variants (jitter {} m, clutter {}): {ok}/{checked} valid",
                        variation.jitter, variation.clutter
                    );
                }
            }
            if report.combos.iter().any(|c| c.error.is_some()) {
                std::process::exit(1);
            }
        }
        Cmd::Bench {
            json,
            sizes,
            steps,
            e2e,
            threads,
            common,
        } => {
            let lib = load_library(&assets(&common))?;
            let e2e = e2e.unwrap_or((steps / 625).max(2));
            let report = dynaplan::bench::run_report(&lib, &sizes, steps, e2e, threads);
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                if let Some([a, b, c]) = report.load_average {
                    println!("load average at start: {a:.2} {b:.2} {c:.2}");
                }
                println!("episodes  symbolic_steps/s  physics_steps/s  reset_ms/ep  bytes/ep");
                for r in &report.core {
                    println!(
                        "{:>8}  {:>16.0}  {:>15.0}  {:>11.3}  {:>8}",
                        r.episodes,
                        r.symbolic_steps_per_s,
                        r.physics_steps_per_s,
                        r.reset_ms_per_episode,
                        r.bytes_per_episode
                            .map(|b| format!("{b:.0}"))
                            .unwrap_or("-".into())
                    );
                }
                if let Some(x) = report.symbolic_cost_ratio_4096_vs_64 {
                    println!("per-episode step cost, 4096 vs 64 episodes: symbolic {x:.2}x");
                }
                if let Some(x) = report.physics_cost_ratio_4096_vs_64 {
                    println!("per-episode step cost, 4096 vs 64 episodes: physics {x:.2}x");
                }
                if let Some(e) = &report.end_to_end {
                    println!(
                        "end to end ({} episodes, {} threads): eval {:.2} episodes/s, synthesize stage 2 {:.2} episodes/s, context {:.3} ms/call",
                        e.episodes,
                        e.threads,
                        e.eval_episodes_per_s,
                        e.synth_episodes_per_s,
                        e.context_ms_per_call
                    );
                }
            }
        }
        Cmd::Import {
            cmd:
                ImportCmd::Isbench {
                    tasks,
                    bddl,
                    out,
                    map,
                    stand_ins,
                    strict,
                    json,
                    common,
                },
        } => {
            let scene_map = dynaplan::isbench::SceneMap::builtin(assets(&common))
                .with_pins(map.iter().map(String::as_str))
                .map_err(anyhow::Error::msg)?
                .stand_ins(stand_ins);
            let opts = dynaplan::isbench::ImportOptions { scene_map, strict };
            let report = dynaplan::isbench::import(&tasks, &bddl, &out, &opts)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                println!("{}", report.summary());
                println!(
                    "`dynaplan validate --assets {}` checks every task-scene combination",
                    out.display()
                );
            }
            if !report.failures.is_empty() {
                eprintln!(
                    "{} task file(s) could not be imported (see the report)",
                    report.failures.len()
                );
                std::process::exit(1);
            }
        }
        Cmd::Splits {
            seed,
            out,
            task_axis,
            common,
        } => {
            use dynaplan::splits::{SplitConfig, TaskAxis, make_splits, write_splits};
            let task_axis = match task_axis.as_str() {
                "auto" => TaskAxis::Auto,
                "family" => TaskAxis::Family,
                "task" => TaskAxis::Task,
                other => bail!("--task-axis must be auto, family or task, got `{other}`"),
            };
            let lib = load_library(&assets(&common))?;
            let cfg = SplitConfig {
                task_axis,
                ..Default::default()
            };
            let splits = make_splits(&lib, seed, &cfg);
            write_splits(&splits, &out).with_context(|| format!("writing {}", out.display()))?;
            println!("{}", splits.summary());
            println!("wrote {}", out.display());
        }
        Cmd::Kb {
            cmd: KbCmd::Import { bddl, out },
        } => {
            let file = dynaplan_core::kb::import_bddl_kb(&bddl.join("generated_data"))?;
            let n = file.synsets.len();
            std::fs::write(&out, serde_json::to_string(&file)? + "\n")?;
            println!("imported {n} synsets into {}", out.display());
        }
        Cmd::Bddl {
            cmd: BddlCmd::Check { paths },
        } => {
            if paths.is_empty() {
                bail!("give one or more BDDL files or folders");
            }
            let r = dynaplan_bddl::check_paths(&paths);
            for f in &r.failures {
                println!("{f}");
            }
            println!(
                "checked {} files: {} ok, {} with errors",
                r.checked,
                r.ok,
                r.failures.len()
            );
            if !r.failures.is_empty() {
                std::process::exit(1);
            }
        }
    }
    Ok(())
}
