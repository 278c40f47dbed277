//! The command tree (`dynaplan --help`).

use crate::args::*;
use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "dynaplan",
    version,
    about = "Headless simulator and data engine for long-horizon embodied planning under a changing world"
)]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) cmd: Cmd,
}

#[derive(Subcommand)]
pub(crate) enum Cmd {
    /// Run the bundled default job offline (stage-1 synthesis and SFT, stage-2 synthesis and SFT,
    /// both models evaluated under DynaPerturb and compared) and print where the output went.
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
        // --guard (default none here; synthesize reviews with builtin).
        #[command(flatten)]
        guard: GuardArgs,
        #[command(flatten)]
        common: Common,
        #[command(flatten)]
        plugins: PluginArgs,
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
    /// Combine shard output folders into the output of one unsharded run. The folders must be
    /// the complete set of shards of one run: their logs' run descriptions (seed, stage,
    /// command, planner, flags) must agree apart from the episodes each ran, each must hold all
    /// of its episodes and together every episode; --out may not be or overlap an input.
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
    /// List tasks, scenes, primitives, perturbations, combos or the plugins of `--plugin`.
    List {
        #[arg(value_enum)]
        what: ListWhat,
        #[command(flatten)]
        common: Common,
        #[command(flatten)]
        plugins: PluginArgs,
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
        /// Wall-clock limit of each oracle search, in seconds ("unsolved: time"); the node
        /// budget is the deterministic limit.
        #[arg(long, value_name = "SECS", default_value_t = 30.0, value_parser = parse_timeout)]
        time_limit: f64,
        /// Worker threads: combinations are checked in parallel (1..=256; the report does not
        /// depend on it, except where a search hits --time-limit).
        #[arg(long, default_value_t = 2, value_parser = parse_threads)]
        threads: usize,
        #[command(flatten)]
        variation: VariantArgs,
        #[command(flatten)]
        common: Common,
        #[command(flatten)]
        plugins: PluginArgs,
    },
    /// Throughput figures.
    Bench {
        #[arg(long)]
        json: bool,
        /// World sizes (concurrent episodes).
        #[arg(long, value_delimiter = ',', default_value = "1,64,1024,4096")]
        sizes: Vec<usize>,
        /// Length of the core measurement, as symbolic steps of a 64-episode world: every size
        /// is timed for the same ticks, --steps / 64 (at least 10; physics a tenth of them,
        /// at least 10), after one untimed warm-up tick, so rows compare the same plan steps.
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
        #[command(flatten)]
        plugins: PluginArgs,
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
        /// Passes over the data (at least 1).
        #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u64).range(1..))]
        epochs: u64,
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
        #[command(flatten)]
        limits: ServeLimitArgs,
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
    /// SFT data tools.
    Sft {
        #[command(subcommand)]
        cmd: SftCmd,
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
pub(crate) enum BehaviorCmd {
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
        /// Oracle budget: search nodes per activity (of a small goal: the budget grows with
        /// the goal's estimated size, see --fixed-budget).
        #[arg(long, default_value_t = 20_000, value_parser = parse_max_nodes)]
        max_nodes: usize,
        /// Oracle budget: plan depth (of a small goal).
        #[arg(long, default_value_t = 24)]
        max_depth: usize,
        /// Give every activity the same budget. By default the oracle's estimate of the
        /// primitives a goal takes (e) scales it: depth max(--max-depth, min(1.5e + 4, 64)),
        /// nodes --max-nodes x ceil(e / 12), at most 5x.
        #[arg(long)]
        fixed_budget: bool,
        /// Oracle search strategy.
        #[arg(long, value_enum, default_value_t = OracleChoice::Focused)]
        oracle: OracleChoice,
        /// Keep the object sizes of kb/objects.ron for the containers a goal fills (by default
        /// they are grown to hold their goal load, as grounding grows them for `:init`).
        #[arg(long)]
        no_goal_sizes: bool,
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
pub(crate) enum ImportCmd {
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
        /// Replace files already in --out (a task of the same name, kb/, robots/, scenes/
        /// files with other content). Without it they are refused; identical files are left.
        #[arg(long)]
        force: bool,
        /// Oracle budget of each search the import runs where a golden step fails: search
        /// nodes ("unsolved: budget" in the task's notes).
        #[arg(long, default_value_t = 50_000, value_parser = parse_max_nodes)]
        max_nodes: usize,
        /// Wall-clock limit of each such search, in seconds ("unsolved: time").
        #[arg(long, value_name = "SECS", default_value_t = 10.0, value_parser = parse_timeout)]
        time_limit: f64,
        /// Worker threads: tasks and their combinations are processed in parallel (1..=256).
        #[arg(long, default_value_t = 2, value_parser = parse_threads)]
        threads: usize,
        /// Largest task or BDDL file read, in bytes (larger ones are refused).
        #[arg(long, value_name = "BYTES", default_value_t = dynaplan::isbench::files::MAX_INPUT_BYTES)]
        max_file_bytes: u64,
        /// Where scene templates, kb/ and robots/ come from (default: the bundled assets).
        #[command(flatten)]
        common: Common,
        #[command(flatten)]
        plugins: PluginArgs,
    },
}

#[derive(Subcommand)]
pub(crate) enum ExperimentCmd {
    /// The matched staged-SFT experiment of DynaPlanner-small: stage-1 synthesis (noisy belief,
    /// built-in guard, no perturbation) and training; three stage-2 variants from the stage-1
    /// checkpoint on the same number of SFT samples and epochs (nominal: guard without
    /// perturbation; DynaPerturb without guard; DynaPerturb with guard); a learning curve, a
    /// memory ablation, and the paired evaluation of base / belief / stage 1 / the variants on
    /// val and test with DynaPerturb on. Writes report.md, report.json (same seed, same bytes)
    /// and timing.json (wall times).
    StagedSft {
        #[arg(long)]
        out: PathBuf,
        /// Write into a non-empty --out folder: first delete what this command writes there
        /// (other files stay). Without it a non-empty folder is refused.
        #[arg(long)]
        force: bool,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// The smallest sizes that run every phase (6 episodes per synthesis, 2 combinations
        /// per evaluation split once, 3 epochs, 50 resamples); the size flags override them.
        #[arg(long)]
        quick: bool,
        /// Training epochs of every stage and variant (at least 1) [default: 20].
        #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
        epochs: Option<u64>,
        /// Episodes per synthesis run [default: one per train combination].
        #[arg(long, value_parser = parse_episodes)]
        episodes: Option<usize>,
        /// Evaluation episodes per val/test combination, each with its own seed [default: 3].
        #[arg(long)]
        eval_repeats: Option<usize>,
        /// Evaluate at most N combinations per split, evenly spread [default: all].
        #[arg(long)]
        eval_combos: Option<usize>,
        /// Bootstrap resamples [default: 2000].
        #[arg(long)]
        bootstrap: Option<usize>,
        /// Worker threads of the runs (1..=256; the results do not depend on it).
        #[arg(long, default_value_t = 2, value_parser = parse_threads)]
        threads: usize,
        #[command(flatten)]
        common: Common,
    },
}

/// The oracle strategy of `behavior solve`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum OracleChoice {
    /// For large scenes: the default strategy without its breadth-first pass (the whole budget
    /// goes to weighted A*).
    Focused,
    /// The strategy episodes use: breadth-first for 5,000 nodes, then weighted A*.
    Default,
}

impl OracleChoice {
    pub(crate) fn strategy(self) -> dynaplan_agents::oracle::Strategy {
        match self {
            Self::Focused => dynaplan_agents::oracle::Strategy::Focused { weight_tenths: 20 },
            Self::Default => dynaplan_agents::oracle::Strategy::default(),
        }
    }
}

/// What `dynaplan list` lists.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub(crate) enum ListWhat {
    /// Tasks: name, family, instruction.
    Tasks,
    /// Scenes: name, kind, rooms.
    Scenes,
    /// Task-scene combinations, by index.
    Combos,
    /// Primitives (with the --plugin ones): signature, description.
    Primitives,
    /// Perturbation types (with the --plugin ones): name, level, stage.
    Perturbations,
    /// The plugins --plugin accepts: name, what they add.
    Plugins,
    /// The kinds --planner, --guard and --perturber accept: flag, name, the plugin that
    /// registers it (- built in), what it does.
    Kinds,
}

#[derive(Subcommand)]
pub(crate) enum KbCmd {
    /// Import synset abilities from one or more `bddl` packages into the project's asset file:
    /// each package's annotated synsets, the synsets.csv rows its annotations lack, its
    /// object categories (category_mapping.csv) and the recipes of its transition map
    /// (mixing, machines, cooking in a container). A later package adds only what the earlier
    /// ones lack (e.g. IS-Bench's own bddl copy after bddl==3.6.0); what each added is printed.
    Import {
        /// A `bddl` package folder (contains generated_data/); repeatable, merged in order.
        #[arg(long, required = true)]
        bddl: Vec<PathBuf>,
        #[arg(long)]
        out: PathBuf,
    },
}

#[derive(Subcommand)]
pub(crate) enum SftCmd {
    /// Measure what a synthesis folder's SFT set teaches (docs/training.md, "sft check").
    ///
    /// Reads DIR/trajectories.jsonl and DIR/sft/messages.jsonl and reports: per failure kind
    /// (reason/primitive; genuine and injected apart) the count, retry-success rate and
    /// repeat-target share; the contradiction rate (samples whose canonical context has
    /// targets of different actions); rationales naming objects absent from their context;
    /// noise targets; model-printout rationales; targets whose step failed. Exits 0 whenever
    /// the folder is readable (see --strict).
    Check {
        /// A `dynaplan synthesize` (or `export`, `merge`) output folder.
        dir: PathBuf,
        /// Print the report as JSON (sorted keys) instead of tables.
        #[arg(long)]
        json: bool,
        /// Exit 1 if any rationale names an unseen object, any target is a noise target or a
        /// printout rationale, or the contradiction rate exceeds 2%.
        #[arg(long)]
        strict: bool,
    },
}

#[derive(Subcommand)]
pub(crate) enum BddlCmd {
    /// Parse and compile BDDL files or folders.
    Check { paths: Vec<PathBuf> },
}

/// The bounds `serve` keeps on every connection and request.
#[derive(clap::Args, Clone, Debug)]
pub struct ServeLimitArgs {
    /// Seconds a client has to send a request's headers; the connection is closed after.
    #[arg(long, default_value_t = 10.0, value_parser = positive_secs)]
    pub header_timeout: f64,
    /// Seconds a client has to send a request's body (408 after that).
    #[arg(long, default_value_t = 30.0, value_parser = positive_secs)]
    pub body_timeout: f64,
    /// Largest request body in bytes (413 above it).
    #[arg(long, default_value_t = 16 << 20, value_parser = clap::value_parser!(u64).range(1..))]
    pub max_body_bytes: u64,
    /// Connections open at once; one beyond it is closed on accept.
    #[arg(long, default_value_t = 256, value_parser = clap::value_parser!(u64).range(1..=65536))]
    pub max_connections: u64,
    /// Decisions computed at once (default: the number of cores); the rest wait.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=4096))]
    pub max_inflight: Option<u64>,
}

fn positive_secs(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 && v <= 86_400.0 => Ok(v),
        _ => Err(format!("`{s}`: expected seconds, a number in (0, 86400]")),
    }
}

impl From<ServeLimitArgs> for dynaplan_learn::serve::ServeLimits {
    fn from(a: ServeLimitArgs) -> Self {
        let d = Self::default();
        Self {
            header_timeout: std::time::Duration::from_secs_f64(a.header_timeout),
            body_timeout: std::time::Duration::from_secs_f64(a.body_timeout),
            max_body_bytes: usize::try_from(a.max_body_bytes).unwrap_or(usize::MAX),
            max_connections: a.max_connections as usize,
            max_inflight: a.max_inflight.map_or(d.max_inflight, |n| n as usize),
        }
    }
}
