//! The commands that run episodes and work on their outputs: demo, run, synthesize, eval,
//! train, serve, experiment, compare, replay, export, merge.

use anyhow::{Context, Result, bail};
use dynaplan::load_library;
use dynaplan::runner::{self, RunConfig};
use dynaplan_core::prelude::ExecMode;
use dynaplan_core::variant::SceneVariation;
use std::path::{Path, PathBuf};

use crate::args::*;
use crate::cli::*;
use crate::summaries::SynthesisSummary;
use indicatif::{ProgressBar, ProgressStyle};

pub(crate) fn write_run(
    out: &Path,
    results: &[runner::EpisodeResult],
    cfg: &RunConfig,
) -> Result<()> {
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
pub(crate) fn write_contexts(out: &Path, results: &[runner::EpisodeResult]) -> Result<()> {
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
pub(crate) fn headline(m: &dynaplan_metrics::Metrics) -> String {
    // Not finite: no value (as `-`, the way metrics.json writes it as null).
    let f = |x: Option<f64>| {
        x.filter(|v| v.is_finite())
            .map_or("-".to_string(), |v| format!("{v:.3}"))
    };
    let o = &m.overall;
    format!(
        "episodes {} | SR {} | Steps {} | Recovery {} | RIAR {} | SRS {} | ACS {} | goal progress {}",
        o.episodes,
        f(Some(o.sr)),
        f(o.steps),
        f(o.recovery),
        f(o.riar),
        f(Some(o.srs)),
        f(o.acs),
        f(Some(o.goal_progress))
    )
}

pub(crate) fn progress(n: usize) -> ProgressBar {
    let pb = ProgressBar::new(n as u64);
    pb.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} episodes {elapsed_precise}")
            .expect("template"),
    );
    pb
}

pub(crate) fn run_with_progress(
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

/// Runs the commands of this module; `main` sends only those here.
pub(crate) fn dispatch(cmd: Cmd) -> Result<()> {
    match cmd {
        Cmd::Demo { out, force, common } => demo(out, force, common),
        c @ Cmd::Run { .. } => run(c),
        Cmd::Synthesize {
            stage,
            reasoning,
            image_urls,
            planner,
            guard,
            job,
        } => synthesize(stage, reasoning, image_urls, planner, guard, job),
        Cmd::Eval {
            planner,
            window,
            bootstrap,
            job,
        } => eval(planner, window, bootstrap, job),
        Cmd::Train {
            data,
            out,
            init,
            seed,
            epochs,
            batch,
            lr,
        } => train(data, out, init, seed, epochs, batch, lr),
        Cmd::Serve {
            model,
            port,
            host,
            limits,
        } => {
            let policy = std::sync::Arc::new(dynaplan_learn::Policy::load(&model)?);
            let name = policy.name.clone();
            dynaplan_learn::serve::serve_blocking(policy, &host, port, limits.into(), |addr| {
                println!("serving model `{name}` on http://{addr}/v1");
            })
            .with_context(|| format!("serving on {host}:{port}"))?;
            Ok(())
        }
        Cmd::Experiment { cmd } => experiment(cmd),
        Cmd::Compare {
            dirs,
            window,
            bootstrap,
            markdown,
        } => compare(dirs, window, bootstrap, markdown),
        Cmd::Replay {
            file,
            verify,
            out,
            force,
            assets,
        } => replay(file, verify, out, force, assets),
        Cmd::Export {
            from,
            out,
            force,
            reasoning,
        } => export(from, out, force, reasoning),
        Cmd::Merge { dirs, out, force } => {
            // Before --force deletes anything: the inputs are one run's shards, --out none of them.
            dynaplan::jobs::check_merge_inputs(&dirs, &out)?;
            dynaplan::jobs::prepare_out(&out, dynaplan::jobs::outputs::EXPORT, force, false)?;
            let summary = dynaplan::jobs::merge(&dirs, &out)?;
            println!(
                "merged {} folders: {} episodes; wrote {}",
                dirs.len(),
                summary["episodes"],
                out.display()
            );
            Ok(())
        }
        _ => unreachable!("main dispatches the other commands to tools"),
    }
}

/// `demo`: the bundled default job, and where its outputs went.
fn demo(out: PathBuf, force: bool, common: Common) -> Result<()> {
    let lib = load_library(&assets(&common))?;
    dynaplan::jobs::prepare_out(&out, dynaplan::jobs::outputs::DEMO, force, false)?;
    let t0 = std::time::Instant::now();
    let d = dynaplan::demo::run(&lib, &out, |phase| eprintln!("demo: {phase}..."))?;
    for (i, s) in d.stage_summaries.iter().enumerate() {
        let dir = if i == 0 { &d.stage1 } else { &d.stage2 };
        let s = SynthesisSummary::of(s, dir)?;
        println!(
            "stage {}: {} episodes, kept {}, {} SFT samples, {} perturbations, {} guard corrections, {} recovery steps in kept data -> {}",
            i + 1,
            s.episodes,
            s.kept,
            s.sft_samples,
            s.perturbation_count(),
            s.guard.corrections,
            s.kept_recovery_steps,
            dir.display()
        );
    }
    println!();
    print!("{}", d.comparison);
    println!();
    println!(
        "models: {} (stage 1), {} (stage 2)",
        d.models[0].display(),
        d.models[1].display()
    );
    println!("report: {}", d.report.display());
    for e in &d.evals {
        println!("eval folder: {}", e.display());
    }
    println!(
        "comparison: {}/comparison.md (demo took {:.0} s)",
        out.display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

/// `run`: episodes in closed loop, their trajectories and summary.
fn run(cmd: Cmd) -> Result<()> {
    let Cmd::Run {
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
        guard,
        common,
        plugins,
    } = cmd
    else {
        unreachable!("dispatch sends only `run` here")
    };
    let memory = planner.memory();
    let variation = variants.variation(SceneVariation::default())?;
    let planner = planner.planner()?;
    let guard = guard.guard_or("none")?;
    let lib = load_library(&assets(&common))?;
    let cfg = RunConfig {
        planner,
        guard,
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
        setup: plugins.setup()?,
        ..Default::default()
    };
    let cfg = cfg.with_spec("run", common.assets.as_deref());
    dynaplan::jobs::prepare_out(&out, dynaplan::jobs::outputs::RUN, force, false)?;
    let results = run_with_progress(&lib, &cfg)?;
    write_run(&out, &results, &cfg)?;
    if save_contexts {
        write_contexts(&out, &results)?;
    }
    let sr = results.iter().filter(|r| r.success).count() as f64 / results.len().max(1) as f64;
    println!(
        "{} episodes, success rate {:.3}, wrote {}",
        results.len(),
        sr,
        out.display()
    );
    Ok(())
}

/// `synthesize`: a closed-loop synthesis stage, its SFT files and their check.
fn synthesize(
    stage: u8,
    reasoning: dynaplan::sft::ReasoningMode,
    image_urls: dynaplan::sft::ImageUrls,
    planner: PlannerArgs,
    guard: GuardArgs,
    job: JobArgs,
) -> Result<()> {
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
    let guard = guard.guard_or("builtin")?;
    let mut cfg = dynaplan::jobs::synthesis_config(
        base,
        stage,
        guard.clone().unwrap_or(runner::GuardKind::Builtin),
    );
    cfg.guard = guard;
    let spec = runner::RunSpec::of(&cfg, "synthesize", job.common.assets.as_deref());
    let cfg = RunConfig {
        record_meta: serde_json::to_value(spec)?,
        ..cfg
    };
    let pb = progress(cfg.only.as_ref().map_or(cfg.episodes, Vec::len));
    let (_, summary) =
        dynaplan::jobs::synthesize_resumable(&lib, &cfg, &job.out, job.resume, |_| pb.inc(1))?;
    pb.finish_and_clear();
    let s = SynthesisSummary::of(&summary, &job.out)?;
    println!(
        "stage {stage}: {} episodes, kept {} (filtered {}), {} SFT samples, {} guard corrections; wrote {}",
        s.episodes,
        s.kept,
        s.filtered,
        s.sft_samples,
        s.guard.corrections,
        job.out.display()
    );
    if let Some(line) = s.budget_line() {
        println!("{line}");
    }
    for l in dynaplan::sft_check::check(&job.out)?.summary_lines() {
        println!("{l}");
    }
    Ok(())
}

/// `eval`: a planner under DynaPerturb on a split, with metrics and reports.
fn eval(planner: PlannerArgs, window: u32, bootstrap: usize, job: JobArgs) -> Result<()> {
    let lib = load_library(&assets(&job.common))?;
    let mut cfg = job_config(&lib, &job, "test", true)?;
    cfg.memory = planner.memory();
    cfg.planner = planner.planner_or("belief", 0.0)?;
    cfg.variation = job.variants.variation(SceneVariation::default())?;
    cfg.record = Some(job.out.join("episodes.mcap"));
    let spec = runner::RunSpec::of(&cfg, "eval", job.common.assets.as_deref());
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
    println!("{}", m.isbench.line());
    println!(
        "wrote {}/metrics.json, report.md, report.html",
        job.out.display()
    );
    Ok(())
}

/// `train`: DynaPlanner-small on SFT samples.
fn train(
    data: Vec<PathBuf>,
    out: PathBuf,
    init: Option<PathBuf>,
    seed: u64,
    epochs: u64,
    batch: usize,
    lr: f64,
) -> Result<()> {
    let opts = dynaplan_learn::TrainOptions {
        data,
        out: out.clone(),
        init,
        seed,
        epochs: epochs as usize,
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
    Ok(())
}

/// `experiment staged-sft`: synthesize, train, evaluate and report in one command.
fn experiment(cmd: ExperimentCmd) -> Result<()> {
    let ExperimentCmd::StagedSft {
        out,
        force,
        seed,
        quick,
        epochs,
        episodes,
        eval_repeats,
        eval_combos,
        bootstrap,
        threads,
        common,
    } = cmd;
    let lib = load_library(&assets(&common))?;
    dynaplan::jobs::prepare_out(&out, dynaplan::jobs::outputs::EXPERIMENT, force, false)?;
    let d = if quick {
        dynaplan::experiment::StagedSftOptions::quick()
    } else {
        dynaplan::experiment::StagedSftOptions::default()
    };
    let opts = dynaplan::experiment::StagedSftOptions {
        seed,
        epochs: epochs.map_or(d.epochs, |e| e as usize),
        episodes: episodes.or(d.episodes),
        eval_repeats: eval_repeats.unwrap_or(d.eval_repeats),
        eval_combos: eval_combos.or(d.eval_combos),
        bootstrap: bootstrap.unwrap_or(d.bootstrap),
        threads,
        ..d
    };
    let r = dynaplan::experiment::staged_sft(&lib, &out, &opts, |phase| {
        eprintln!("staged-sft: {phase}")
    })?;
    print!("{}", r.table);
    println!(
        "wrote {}/report.md, report.json, timing.json (took {:.0} s)",
        out.display(),
        r.seconds
    );
    Ok(())
}

/// `compare`: paired comparison tables of eval folders.
fn compare(
    dirs: Vec<PathBuf>,
    window: u32,
    bootstrap: usize,
    markdown: Option<PathBuf>,
) -> Result<()> {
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
    Ok(())
}

/// `replay`: re-simulate a log's finished episodes (and with `verify`, check its hashes).
fn replay(
    file: PathBuf,
    verify: bool,
    out: Option<PathBuf>,
    force: bool,
    assets: Option<PathBuf>,
) -> Result<()> {
    if let Some(out) = &out {
        dynaplan::jobs::prepare_out(out, dynaplan::jobs::outputs::REPLAY, force, false)?;
    }
    let r = dynaplan::jobs::replay_file(
        &file,
        assets.as_deref(),
        verify,
        &crate::plugins::catalogue(),
    )?;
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
        if let Some(d) = r.damage {
            bail!(
                "{} is damaged ({d}): the {} episodes finished before the damage replay and \
                 their {} step state hashes match; the rest of the log cannot be checked \
                 (`export` keeps the complete episodes, `--resume` re-runs the rest)",
                file.display(),
                r.episodes,
                r.steps_checked
            );
        }
        println!(
            "replayed {} episodes{note}; all {} step state hashes match the log",
            r.episodes, r.steps_checked
        );
    } else {
        println!("replayed {} episodes{note}", r.episodes);
    }
    Ok(())
}

/// `export`: a run's outputs rebuilt from its log.
fn export(
    from: PathBuf,
    out: PathBuf,
    force: bool,
    reasoning: Option<dynaplan::sft::ReasoningMode>,
) -> Result<()> {
    dynaplan::jobs::prepare_out(&out, dynaplan::jobs::outputs::EXPORT, force, false)?;
    let what = dynaplan::jobs::export_with(&from, &out, reasoning, &crate::plugins::catalogue())?;
    println!(
        "exported {what} from {} to {}",
        from.display(),
        out.display()
    );
    Ok(())
}
