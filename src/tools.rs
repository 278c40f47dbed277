//! The commands that inspect and prepare assets and measure the engine: list, scene,
//! behavior, validate, bench, import, splits, kb, sft, bddl.

use anyhow::{Context, Result, bail};
use dynaplan::load_library;
use dynaplan_core::prelude::ExecMode;

use crate::args::*;
use crate::cli::*;
use crate::runs::progress;

/// Runs the commands of this module; `main` sends only those here.
pub(crate) fn dispatch(cmd: Cmd) -> Result<()> {
    match cmd {
        Cmd::List {
            what,
            common,
            plugins,
        } => list(what, common, plugins),
        Cmd::Scene {
            name,
            synthesize,
            variant,
            episode,
            seed,
            variation,
            common,
        } => scene(name, synthesize, variant, episode, seed, variation, common),
        Cmd::Behavior { cmd } => behavior(cmd),
        Cmd::Validate {
            json,
            variants,
            max_nodes,
            time_limit,
            threads,
            variation,
            common,
            plugins,
        } => validate(
            json,
            variants,
            (max_nodes, time_limit, threads),
            variation,
            common,
            plugins,
        ),
        Cmd::Bench {
            json,
            sizes,
            steps,
            e2e,
            threads,
            common,
            plugins,
        } => bench(json, sizes, steps, e2e, threads, common, plugins),
        Cmd::Import { cmd } => import(cmd),
        Cmd::Splits {
            seed,
            out,
            task_axis,
            common,
        } => splits(seed, out, task_axis, common),
        Cmd::Kb {
            cmd: KbCmd::Import { bddl, out },
        } => {
            let dirs: Vec<_> = bddl.iter().map(|b| b.join("generated_data")).collect();
            let (file, reports) = dynaplan_core::kb::import_bddl_kbs(&dirs)?;
            std::fs::write(&out, serde_json::to_string(&file)? + "\n")
                .with_context(|| format!("writing {}", out.display()))?;
            for r in &reports {
                println!("{}", r.line());
            }
            println!(
                "imported {} synsets, {} object categories and {} recipes into {}",
                file.synsets.len(),
                file.categories.len(),
                file.recipes.len(),
                out.display()
            );
            Ok(())
        }
        Cmd::Sft { cmd } => sft(cmd),
        Cmd::Bddl { cmd } => bddl(cmd),
        _ => unreachable!("main dispatches the other commands to runs"),
    }
}

/// `import isbench`: IS-Bench task files as an assets folder; exit status 1 if one fails.
fn import(cmd: ImportCmd) -> Result<()> {
    let ImportCmd::Isbench {
        tasks,
        bddl,
        out,
        map,
        stand_ins,
        strict,
        json,
        force,
        max_nodes,
        time_limit,
        threads,
        max_file_bytes,
        common,
        plugins,
    } = cmd;
    let scene_map = dynaplan::isbench::SceneMap::builtin(assets(&common))
        .with_pins(map.iter().map(String::as_str))
        .map_err(anyhow::Error::msg)?
        .stand_ins(stand_ins);
    let opts = dynaplan::isbench::ImportOptions {
        scene_map,
        strict,
        setup: plugins.setup()?,
        force,
        limits: dynaplan_agents::oracle::SearchLimits {
            max_nodes,
            ..dynaplan::isbench::IMPORT_LIMITS
        },
        time_limit: Some(std::time::Duration::from_secs_f64(time_limit)),
        max_file_bytes,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let report = pool.install(|| dynaplan::isbench::import(&tasks, &bddl, &out, &opts))?;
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
    Ok(())
}

/// `list`: one line per task, scene, combination, primitive, perturbation type or plugin.
fn list(what: ListWhat, common: Common, plugins: PluginArgs) -> Result<()> {
    let setup = plugins.setup()?;
    let build = || setup.build_app(ExecMode::Symbolic);
    let lib = load_library(&assets(&common))?;
    match what {
        ListWhat::Tasks => {
            for t in &lib.tasks {
                println!(
                    "{}\t{}\t{}",
                    t.name, t.sidecar.family, t.sidecar.instruction
                );
            }
        }
        ListWhat::Scenes => {
            for s in &lib.scenes {
                let rooms: Vec<&str> = s.rooms.iter().map(|r| r.kind.as_str()).collect();
                println!("{}\t{}\t{}", s.name, s.kind, rooms.join(","));
            }
        }
        ListWhat::Combos => {
            for (i, c) in lib.combos.iter().enumerate() {
                println!(
                    "{i}\t{}\t{}",
                    lib.tasks[c.task].name, lib.scenes[c.scene].name
                );
            }
        }
        ListWhat::Primitives => {
            let app = build();
            let reg = app
                .world()
                .resource::<dynaplan_core::prelude::PrimitiveRegistry>();
            for p in reg.iter() {
                println!("{}\t{}", p.signature(), p.description());
            }
        }
        ListWhat::Perturbations => {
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
        ListWhat::Plugins => {
            for e in crate::plugins::catalogue().entries() {
                println!("{}\t{}", e.name, e.about);
            }
        }
        ListWhat::Kinds => list_kinds(),
    }
    Ok(())
}

/// `list kinds`: role, name, the plugin that registers it (`-` built in), what it does.
fn list_kinds() {
    use dynaplan::kinds::Role;
    let cat = crate::plugins::catalogue();
    for role in [Role::Planner, Role::Guard, Role::Perturber] {
        for k in cat.kinds(role) {
            let from = cat.kind_plugin(role, k.name).map_or("-", |e| e.name);
            println!("{}\t{}\t{from}\t{}", role.flag(), k.usage(), k.about);
        }
    }
}

/// `scene`: a template, one of its seeded variants, or a scene synthesized from a BDDL
/// problem, as RON.
fn scene(
    name: Option<String>,
    synthesize: Option<std::path::PathBuf>,
    variant: Option<u32>,
    episode: Option<u64>,
    seed: u64,
    variation: VariantArgs,
    common: Common,
) -> Result<()> {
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
    Ok(())
}

/// `behavior solve`: ground and solve the BEHAVIOR-1K activities, one line each, and a
/// summary by failure class.
fn behavior(cmd: BehaviorCmd) -> Result<()> {
    let BehaviorCmd::Solve {
        activities,
        limit,
        only,
        every,
        max_nodes,
        max_depth,
        fixed_budget,
        oracle,
        no_goal_sizes,
        seed,
        threads,
        json,
        common,
    } = cmd;
    let lib = load_library(&assets(&common))?;
    let dir = match activities {
        Some(d) => d,
        None => dynaplan::behavior::installed_activities(&dynaplan::behavior::default_python())
            .map_err(anyhow::Error::msg)?,
    };
    let opts = dynaplan::behavior::SolveOptions {
        limit,
        every,
        only,
        limits: dynaplan_agents::oracle::SearchLimits {
            max_depth,
            max_nodes,
        },
        strategy: oracle.strategy(),
        goal_sizes: !no_goal_sizes,
        seed,
        scale_budget: !fixed_budget,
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
        "{} activities: {} parsed, {} grounded ({:.1}%), {} solved ({:.1}%) within {} nodes / depth {}{}",
        s.activities,
        s.parsed,
        s.grounded,
        100.0 * s.grounded_share,
        s.solved,
        100.0 * s.solved_share,
        s.max_nodes,
        s.max_depth,
        if opts.scale_budget {
            " (a small goal's budget; larger goals get more)"
        } else {
            ""
        }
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
    Ok(())
}

/// `validate`: every task, scene and combination (and seeded variants) checked; exit status
/// 1 if one fails.
fn validate(
    json: bool,
    variants: usize,
    (max_nodes, time_limit, threads): (usize, f64, usize),
    variation: VariantArgs,
    common: Common,
    plugins: PluginArgs,
) -> Result<()> {
    let root = assets(&common);
    let (lib, skipped) = dynaplan::load_library_lenient(&root)
        .with_context(|| format!("loading {}", root.display()))?;
    let variation = variation.variation(dynaplan::jobs::SYNTHESIS_VARIATION)?;
    let budget = dynaplan::validate::Budget {
        limits: dynaplan_agents::oracle::SearchLimits {
            max_nodes,
            ..Default::default()
        },
        time_limit: Some(std::time::Duration::from_secs_f64(time_limit)),
    };
    let setup = plugins.setup()?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let report = pool.install(|| {
        dynaplan::validate::validate_budget(&lib, &skipped, variants, &variation, &budget, &setup)
    });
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
    Ok(())
}

/// `bench`: the throughput table (or its JSON).
fn bench(
    json: bool,
    sizes: Vec<usize>,
    steps: usize,
    e2e: Option<usize>,
    threads: usize,
    common: Common,
    plugins: PluginArgs,
) -> Result<()> {
    let lib = load_library(&assets(&common))?;
    let e2e = e2e.unwrap_or((steps / 625).max(2));
    let report = dynaplan::bench::run_report(&lib, &sizes, steps, e2e, threads, &plugins.setup()?);
    if json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        if let Some([a, b, c]) = report.load_average {
            println!("load average at start: {a:.2} {b:.2} {c:.2}");
        }
        println!(
            "episodes  symbolic_steps/s  cpu_us/step  physics_steps/s  cpu_us/step  reset_ms/ep  bytes/ep"
        );
        let us = |x: Option<f64>| x.map(|v| format!("{v:.1}")).unwrap_or("-".into());
        for r in &report.core {
            println!(
                "{:>8}  {:>16.0}  {:>11}  {:>15.0}  {:>11}  {:>11.3}  {:>8}",
                r.episodes,
                r.symbolic_steps_per_s,
                us(r.symbolic_cpu_us_per_step),
                r.physics_steps_per_s,
                us(r.physics_cpu_us_per_step),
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
                "end to end ({} episodes, {} threads): eval {:.2} episodes/s, synthesize stage 2 {:.2} episodes/s, context {:.3} ms/call (room rule {:.3}; without images: ray casts {:.3}, room rule {:.3})",
                e.episodes,
                e.threads,
                e.eval_episodes_per_s,
                e.synth_episodes_per_s,
                e.context_ms_per_call,
                e.context_room_ms_per_call,
                e.context_rays_ms_per_call,
                e.context_room_json_ms_per_call
            );
            println!(
                "prompt-cache reuse over {} consecutive request pairs (system prompt and context text): {:.1}% of each request is a common prefix with the one before ({:.1}% with full observability; {:.1}% with the sliding history window; the alphabetical layout: {:.1}%)",
                e.prefix_share.pairs,
                100.0 * e.prefix_share.observed,
                100.0 * e.prefix_share.full,
                100.0 * e.prefix_share.sliding,
                100.0 * e.prefix_share.alphabetical
            );
        }
    }
    Ok(())
}

/// `splits`: train / val / test with held-out regimes, written to `out`.
fn splits(seed: u64, out: std::path::PathBuf, task_axis: String, common: Common) -> Result<()> {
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
    Ok(())
}

/// `sft check`: the SFT folder's report; exit status 1 on a strict failure with --strict.
fn sft(cmd: SftCmd) -> Result<()> {
    let SftCmd::Check { dir, json, strict } = cmd;
    let r = dynaplan::sft_check::check(&dir)?;
    if json {
        print!("{}", r.to_json());
    } else {
        print!("{}", r.text());
    }
    let bad = r.strict_failures();
    if strict && !bad.is_empty() {
        for b in &bad {
            eprintln!("strict: {b}");
        }
        std::process::exit(1);
    }
    Ok(())
}

/// `bddl check`: parse BDDL files; exit status 1 if one fails.
fn bddl(cmd: BddlCmd) -> Result<()> {
    let BddlCmd::Check { paths } = cmd;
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
    Ok(())
}
