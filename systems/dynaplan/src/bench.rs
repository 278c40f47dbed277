//! Throughput figures for `dynaplan bench` (also driven by `benches/engine.rs`).

use crate::runner::{AppSetup, prepare_episode};
use dynaplan_agents::context::Observability;
use dynaplan_core::assets::Library;
use dynaplan_core::episode::spawn_episode;
use dynaplan_core::prelude::*;
use serde::Serialize;
use serde_json::Value;
use std::time::Instant;

/// Figures for one world size.
#[derive(Clone, Debug, Serialize)]
pub struct BenchRow {
    pub episodes: usize,
    /// Primitives resolved per second with no physics (oracle plans replayed symbolically).
    pub symbolic_steps_per_s: f64,
    /// Process CPU time (all threads, user + system) per symbolic primitive, in microseconds:
    /// steadier than the rate on a shared machine (None where the OS does not report it).
    pub symbolic_cpu_us_per_step: Option<f64>,
    /// Primitives per second with physics settling every placement.
    pub physics_steps_per_s: f64,
    /// Process CPU time per physics primitive, in microseconds.
    pub physics_cpu_us_per_step: Option<f64>,
    /// Rapier simulation steps taken during the physics measurement (all episodes).
    pub rapier_steps: u64,
    /// Grounding plus spawning, per episode.
    pub reset_ms_per_episode: f64,
    /// Live heap bytes per episode after spawning and building physics (measured by the
    /// counting allocator of the `dynaplan` binary; None where it is not installed).
    pub bytes_per_episode: Option<f64>,
    /// Episodes of the reset measurement whose combination could not be grounded for their
    /// (seed, episode) (skipped, not a failure of the run).
    pub ungroundable: usize,
}

/// Oracle plans of every combination that grounds (seed 0, episode 0) and is solved, computed
/// once; the others are left out of the throughput measurement.
pub fn plans(lib: &Library, setup: &AppSetup) -> Vec<(usize, Vec<Action>)> {
    let reg = setup.registry();
    (0..lib.combos.len())
        .filter_map(|ci| {
            let s = prepare_episode(lib, &[ci], 0, 0).ok()?;
            let p = dynaplan_agents::oracle::plan(&reg, &s.data, &s.init, Default::default())?;
            Some((ci, p))
        })
        .collect()
}

/// Put an episode back to its initial snapshot (objects, robot, clock), as a reset would.
fn restore(app: &mut bevy_app::App, e: bevy_ecs::entity::Entity, init: &SimState) {
    let world = app.world_mut();
    let members: Vec<_> = world.get::<EpisodeMembers>(e).unwrap().entities().to_vec();
    for (i, d) in init.objs.iter().enumerate() {
        let mut em = world.entity_mut(members[i]);
        em.get_mut::<WorldPose>().unwrap().0 = d.pose;
        *em.get_mut::<ObjectState>().unwrap() = d.state;
    }
    let mut em = world.entity_mut(e);
    *em.get_mut::<RobotState>().unwrap() = init.robot;
    em.get_mut::<Episode>().unwrap().ticks = 0;
}

/// Which of `len` plans episode `i` of an `n`-episode world replays: every plan equally often
/// when there are at least as many episodes as plans, otherwise plans spread evenly over the
/// whole list (not just the first `n`), so that every world size runs a like mix of tasks.
pub fn plan_of(i: usize, n: usize, len: usize) -> usize {
    if n >= len { i % len } else { i * len / n }
}

/// `n` episodes in one world, each executing its combination's oracle plan step by step
/// (one primitive per episode per tick) and restarting from its initial state when the plan is
/// done: the core's tick without planners.
pub struct CoreWorld<'p> {
    pub app: bevy_app::App,
    plans: &'p [(usize, Vec<Action>)],
    eps: Vec<(bevy_ecs::entity::Entity, usize, SimState)>,
    cursor: Vec<usize>,
}

impl<'p> CoreWorld<'p> {
    /// Spawn `n` episodes (episode i replays plan [`plan_of`]`(i, n, plans)`) and build their
    /// physics worlds. `plans` must not be empty.
    pub fn new(
        lib: &Library,
        plans: &'p [(usize, Vec<Action>)],
        n: usize,
        mode: ExecMode,
        setup: &AppSetup,
    ) -> Self {
        assert!(!plans.is_empty(), "no plans to replay");
        let mut app = setup.build_app(mode);
        let mut eps = vec![];
        for i in 0..n {
            // Episode i of combination c uses the grounding the plan was made for.
            let k = plan_of(i, n, plans.len());
            let ci = plans[k].0;
            let s = prepare_episode(lib, &[ci], 0, 0).expect("grounded when planned");
            let init = s.init.clone();
            eps.push((spawn_episode(app.world_mut(), s), k, init));
        }
        app.update(); // builds physics worlds
        Self {
            app,
            plans,
            eps,
            cursor: vec![0; n],
        }
    }

    /// One tick: every episode executes its next primitive. Returns the primitives resolved.
    pub fn tick(&mut self) -> usize {
        for (k, (e, ci, init)) in self.eps.iter().enumerate() {
            let plan = &self.plans[*ci].1;
            if self.cursor[k] == plan.len() {
                self.cursor[k] = 0;
                restore(&mut self.app, *e, init);
            }
            let a = plan[self.cursor[k]].clone();
            self.cursor[k] += 1;
            let mut em = self.app.world_mut().entity_mut(*e);
            let mut ep = em.get_mut::<Episode>().unwrap();
            ep.phase = Phase::Proposed;
            ep.max_steps = u32::MAX;
            ep.end = None;
            em.get_mut::<PendingProposal>().unwrap().0 = Some(Proposal {
                action: Ok(a),
                rationale: String::new(),
                confidence: 1.0,
                source: "bench".into(),
            });
        }
        self.app.update();
        // Keep step logs from growing without bound (dropping the records in parallel, as
        // the steps were made).
        use rayon::prelude::*;
        let world = self.app.world_mut();
        let mut logs: Vec<_> = world.query::<&mut StepLog>().iter_mut(world).collect();
        logs.par_iter_mut().for_each(|l| l.0.clear());
        self.eps.len()
    }

    /// Rapier simulation steps taken so far (all episodes).
    pub fn rapier_steps(&mut self) -> u64 {
        let mut q = self
            .app
            .world_mut()
            .query::<&dynaplan_physics::EpisodePhysics>();
        q.iter(self.app.world()).map(|p| p.steps).sum()
    }
}

/// Ticks every core measurement times at least (after one untimed tick).
pub const MIN_TICKS: usize = 10;

/// The ticks each world size is timed for, symbolic and physics: the same for every size, so
/// that every row executes the same steps of the same plans (plans restart when they end) and
/// the per-episode costs compare like for like. `steps` is the symbolic step count of a
/// 64-episode world (physics takes a tenth of the ticks), at least [`MIN_TICKS`] each.
pub fn ticks_for(steps: usize) -> (usize, usize) {
    let sym = steps.div_ceil(64).max(MIN_TICKS);
    (sym, (sym / 10).max(MIN_TICKS))
}

/// CPU seconds this process has used so far (every thread, user + system), where the OS
/// reports it (`getrusage`).
pub fn process_cpu_s() -> Option<f64> {
    rusage_s(libc::RUSAGE_SELF)
}

/// CPU seconds the calling thread has used so far (user + system), where the OS reports it.
pub fn thread_cpu_s() -> Option<f64> {
    #[cfg(any(target_os = "linux", target_os = "android"))]
    return rusage_s(libc::RUSAGE_THREAD);
    #[cfg(not(any(target_os = "linux", target_os = "android")))]
    return None;
}

fn rusage_s(who: libc::c_int) -> Option<f64> {
    let mut ru = std::mem::MaybeUninit::<libc::rusage>::zeroed();
    // SAFETY: getrusage writes a `rusage` into the pointer it is given and nothing else.
    let rc = unsafe { libc::getrusage(who, ru.as_mut_ptr()) };
    if rc != 0 {
        return None;
    }
    // SAFETY: the call succeeded, so the struct is initialised (it was zeroed before, too).
    let ru = unsafe { ru.assume_init() };
    let s = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    Some(s(ru.ru_utime) + s(ru.ru_stime))
}

/// Run `n` episodes of [`CoreWorld`] for `ticks` ticks (every episode executes one primitive
/// per tick); returns primitives resolved per second, the rapier steps taken and the process
/// CPU microseconds per primitive.
fn throughput(
    lib: &Library,
    plans: &[(usize, Vec<Action>)],
    n: usize,
    mode: ExecMode,
    ticks: usize,
    setup: &AppSetup,
) -> (f64, u64, Option<f64>) {
    if plans.is_empty() {
        return (0.0, 0, None);
    }
    let mut w = CoreWorld::new(lib, plans, n, mode, setup);
    // One tick first, untimed: each episode's first step allocates its snapshot and logs.
    w.tick();
    let min_steps = n * ticks;
    let mut steps = 0usize;
    let cpu0 = process_cpu_s();
    let start = Instant::now();
    while steps < min_steps {
        steps += w.tick();
    }
    let rate = steps as f64 / start.elapsed().as_secs_f64();
    let cpu = cpu0
        .zip(process_cpu_s())
        .map(|(a, b)| (b - a) * 1e6 / steps as f64);
    (rate, w.rapier_steps(), cpu)
}

fn reset_and_bytes(lib: &Library, n: usize, setup: &AppSetup) -> (f64, Option<f64>, usize) {
    let combos: Vec<usize> = (0..lib.combos.len()).collect();
    let mut app = setup.build_app(ExecMode::Physical);
    app.update();
    let before = crate::alloc::live_bytes();
    let start = Instant::now();
    let mut ungroundable = 0;
    for i in 0..n {
        match prepare_episode(lib, &combos, 2, i as u64) {
            Ok(s) => {
                spawn_episode(app.world_mut(), s);
            }
            Err(_) => ungroundable += 1,
        }
    }
    let ms = start.elapsed().as_secs_f64() * 1000.0 / n as f64;
    app.update(); // builds the physics worlds and settles the initial placements
    let after = crate::alloc::live_bytes();
    let spawned = (n - ungroundable).max(1);
    let bytes = match (before, after) {
        (Some(b), Some(a)) => Some(a.saturating_sub(b) as f64 / spawned as f64),
        _ => None,
    };
    (ms, bytes, ungroundable)
}

/// Measure at each world size.
pub fn run_bench(
    lib: &Library,
    sizes: &[usize],
    min_steps: usize,
    setup: &AppSetup,
) -> Vec<BenchRow> {
    let plans = plans(lib, setup);
    sizes
        .iter()
        .map(|&n| {
            let (sym_ticks, phys_ticks) = ticks_for(min_steps);
            let (sym, _, sym_cpu) =
                throughput(lib, &plans, n, ExecMode::Symbolic, sym_ticks, setup);
            let (phys, rapier_steps, phys_cpu) =
                throughput(lib, &plans, n, ExecMode::Physical, phys_ticks, setup);
            let (reset, bytes, ungroundable) = reset_and_bytes(lib, n, setup);
            BenchRow {
                episodes: n,
                symbolic_steps_per_s: sym,
                symbolic_cpu_us_per_step: sym_cpu,
                physics_steps_per_s: phys,
                physics_cpu_us_per_step: phys_cpu,
                rapier_steps,
                reset_ms_per_episode: reset,
                bytes_per_episode: bytes,
                ungroundable,
            }
        })
        .collect()
}

/// End-to-end figures: whole episodes through the runner, as `eval` and `synthesize` run them.
#[derive(Clone, Debug, Serialize)]
pub struct EndToEnd {
    /// Episodes of each end-to-end measurement.
    pub episodes: usize,
    /// Worker threads of the runs.
    pub threads: usize,
    /// `eval` as shipped: oracle planner, default DynaPerturb, physics, MCAP recording.
    pub eval_episodes_per_s: f64,
    /// Primitives per second in that run (all episodes).
    pub eval_steps_per_s: f64,
    /// Stage-2 synthesis: belief planner (noise 0.3), built-in guard, default DynaPerturb,
    /// seeded variants, physics, MCAP recording and the SFT export.
    pub synth_episodes_per_s: f64,
    pub synth_steps_per_s: f64,
    /// CPU milliseconds to build one planner context (JSON, semantic map and first-person
    /// view PNGs), averaged over every combination: default memory (`observed`, what is seen
    /// from the camera's object-id buffer).
    pub context_ms_per_call: f64,
    /// The same with `--observability room` (the room rule, no id buffer: the cost of a
    /// context before the camera decided what is seen).
    pub context_room_ms_per_call: f64,
    /// The same with `observed` and no images (what is seen from ray casts; JSON only).
    pub context_rays_ms_per_call: f64,
    /// The same with `room` and no images (JSON only).
    pub context_room_json_ms_per_call: f64,
    /// Prompt-cache reuse: see [`PrefixShare`].
    pub prefix_share: PrefixShare,
}

/// Over consecutive planner requests of one episode (belief planner, the default compact
/// encoding; the text of a request: the system prompt, then the user text with the context;
/// the images that follow it are not counted), the mean share of a request's bytes that is a
/// common prefix with the request before it: what a model server's prefix cache can reuse.
/// `observed` / `full` are the two observabilities as sent
/// ([`dynaplan_agents::context::request_text`]); `sliding` is `observed` with the paper's
/// sliding history window (`--history-window sliding`) instead of the stepped one;
/// `alphabetical` is the observed context with its keys in alphabetical order and its lists
/// as built, not compacted (the layout before 2026-12-25).
#[derive(Clone, Debug, Serialize)]
pub struct PrefixShare {
    pub pairs: usize,
    pub observed: f64,
    pub full: f64,
    pub sliding: f64,
    pub alphabetical: f64,
}

/// [`PrefixShare`] over `episodes` episodes of a symbolic belief run (seed 0) per observability.
pub fn prefix_share(lib: &Library, episodes: usize, threads: usize) -> PrefixShare {
    use dynaplan_agents::context::{CONTEXT_HEADER, ContextEncoding, Observability, request_text};
    let mut reg = dynaplan_core::primitive::PrimitiveRegistry::default();
    dynaplan_skills::primitives::register_builtins(&mut reg);
    let system = dynaplan_agents::openai::planner_system_prompt(&reg);
    let run = |observability, history_window| {
        let cfg = crate::runner::RunConfig {
            planner: crate::runner::PlannerKind::Belief { noise: 0.0 },
            episodes,
            threads,
            mode: ExecMode::Symbolic,
            save_contexts: true,
            memory: dynaplan_agents::context::MemoryConfig {
                observability,
                history_window,
                ..Default::default()
            },
            ..Default::default()
        };
        crate::runner::run(lib, &cfg, |_| {}).expect("belief run")
    };
    // Mean over consecutive pairs of request texts (`text` of a context).
    let mean = |results: &[crate::runner::EpisodeResult], text: &dyn Fn(&Value) -> String| {
        let (mut pairs, mut sum) = (0usize, 0.0);
        for r in results {
            let texts: Vec<String> = r
                .contexts
                .iter()
                .map(|c| format!("{system}{}", text(&c.json)))
                .collect();
            for w in texts.windows(2) {
                let common = w[0]
                    .bytes()
                    .zip(w[1].bytes())
                    .take_while(|(x, y)| x == y)
                    .count();
                sum += common as f64 / w[1].len().max(1) as f64;
                pairs += 1;
            }
        }
        (pairs, sum / pairs.max(1) as f64)
    };
    let sent = |c: &Value| request_text(c, ContextEncoding::Compact);
    let alphabetical = |c: &Value| {
        let body = serde_json::to_string(c).expect("json");
        format!("{CONTEXT_HEADER}\n{body}")
    };
    use dynaplan_agents::context::HistoryWindow::{Sliding, Stepped};
    let observed = run(Observability::Observed, Stepped);
    let (pairs, obs) = mean(&observed, &sent);
    let (_, full) = mean(&run(Observability::Full, Stepped), &sent);
    let sliding = run(Observability::Observed, Sliding);
    let (_, slid) = mean(&sliding, &sent);
    let (_, alpha) = mean(&sliding, &alphabetical);
    PrefixShare {
        pairs,
        observed: obs,
        full,
        sliding: slid,
        alphabetical: alpha,
    }
}

/// Everything `dynaplan bench` reports.
#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    /// `/proc/loadavg` (1, 5, 15 minutes) when the measurement started, where readable: the
    /// machine may be shared, and the figures are wall clock.
    pub load_average: Option<[f64; 3]>,
    pub core: Vec<BenchRow>,
    /// Per-episode step cost at 4096 episodes over the cost at 64 (symbolic), when both sizes
    /// were measured (1.0: no growth).
    pub symbolic_cost_ratio_4096_vs_64: Option<f64>,
    /// The same for physics.
    pub physics_cost_ratio_4096_vs_64: Option<f64>,
    /// None when skipped (`--e2e 0`).
    pub end_to_end: Option<EndToEnd>,
}

/// The 1-, 5- and 15-minute load averages, if the system reports them.
pub fn load_average() -> Option<[f64; 3]> {
    let s = std::fs::read_to_string("/proc/loadavg").ok()?;
    let mut it = s.split_whitespace().map(|x| x.parse::<f64>().ok());
    Some([it.next()??, it.next()??, it.next()??])
}

fn cost_ratio(rows: &[BenchRow], f: impl Fn(&BenchRow) -> f64) -> Option<f64> {
    let at = |n| rows.iter().find(|r| r.episodes == n).map(&f);
    match (at(64), at(4096)) {
        // Cost per step is the inverse of the rate.
        (Some(a), Some(b)) if a > 0.0 && b > 0.0 => Some(a / b),
        _ => None,
    }
}

/// A scratch folder for one measurement (removed by the caller).
fn scratch(label: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("dynaplan-bench-{}-{label}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("a scratch folder in the temp dir");
    d
}

/// `eval` as shipped on `episodes` episodes over every combination: (episodes/s, steps/s).
pub fn eval_rate(lib: &Library, episodes: usize, threads: usize, setup: &AppSetup) -> (f64, f64) {
    let dir = scratch("eval");
    let cfg = crate::runner::RunConfig {
        planner: crate::runner::PlannerKind::Oracle,
        episodes,
        threads,
        mode: ExecMode::Physical,
        perturb: Some(dynaplan_perturb::PerturbConfig::default()),
        record: Some(dir.join("episodes.mcap")),
        setup: setup.clone(),
        ..Default::default()
    };
    let start = Instant::now();
    let results = crate::runner::run(lib, &cfg, |_| {}).expect("eval run");
    let s = start.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(&dir);
    let steps: u64 = results.iter().map(|r| r.num_steps as u64).sum();
    (episodes as f64 / s, steps as f64 / s)
}

/// Stage-2 synthesis as shipped on `episodes` episodes, SFT export included: (episodes/s,
/// steps/s).
pub fn synth_rate(lib: &Library, episodes: usize, threads: usize, setup: &AppSetup) -> (f64, f64) {
    let dir = scratch("synth");
    let base = crate::runner::RunConfig {
        planner: crate::runner::PlannerKind::Belief { noise: 0.3 },
        episodes,
        threads,
        mode: ExecMode::Physical,
        perturb: Some(dynaplan_perturb::PerturbConfig::default()),
        record: Some(dir.join("episodes.mcap")),
        variation: crate::jobs::SYNTHESIS_VARIATION,
        setup: setup.clone(),
        ..Default::default()
    };
    let cfg = crate::jobs::synthesis_config(base, 2, crate::runner::GuardKind::Builtin);
    let start = Instant::now();
    let (results, _) = crate::jobs::synthesize(lib, &cfg, &dir, |_| {}).expect("synthesis run");
    let s = start.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(&dir);
    let steps: u64 = results.iter().map(|r| r.num_steps as u64).sum();
    (episodes as f64 / s, steps as f64 / s)
}

/// CPU milliseconds (of the calling thread, which builds every context itself) to build one
/// planner context with both images (default memory settings), over the initial state of every
/// combination that grounds (seed 0, episode 0), `rounds` times each. Wall-clock milliseconds
/// where the OS does not report thread CPU time.
pub fn context_ms(lib: &Library, rounds: usize) -> f64 {
    context_ms_with(
        lib,
        rounds,
        &dynaplan_agents::context::MemoryConfig::default(),
    )
}

/// [`context_ms`] with memory settings `cfg`.
pub fn context_ms_with(
    lib: &Library,
    rounds: usize,
    cfg: &dynaplan_agents::context::MemoryConfig,
) -> f64 {
    let eps: Vec<_> = (0..lib.combos.len())
        .filter_map(|ci| prepare_episode(lib, &[ci], 0, 0).ok())
        .collect();
    if eps.is_empty() {
        return 0.0;
    }
    let mut calls = 0usize;
    let cpu0 = thread_cpu_s();
    let start = Instant::now();
    for _ in 0..rounds.max(1) {
        for s in &eps {
            let c = dynaplan_agents::context::context_with_images(&s.data, &s.init, &[], cfg);
            std::hint::black_box(c);
            calls += 1;
        }
    }
    let secs = match (cpu0, thread_cpu_s()) {
        (Some(a), Some(b)) => b - a,
        _ => start.elapsed().as_secs_f64(),
    };
    secs * 1000.0 / calls as f64
}

/// Default memory settings with `observability` and images on or off.
fn memory(
    observability: dynaplan_agents::context::Observability,
    images: bool,
) -> dynaplan_agents::context::MemoryConfig {
    dynaplan_agents::context::MemoryConfig {
        observability,
        images,
        ..Default::default()
    }
}

/// Measure the core at each world size and, unless `e2e_episodes` is 0, the end-to-end rates.
pub fn run_report(
    lib: &Library,
    sizes: &[usize],
    min_steps: usize,
    e2e_episodes: usize,
    threads: usize,
    setup: &AppSetup,
) -> BenchReport {
    let load_average = load_average();
    let core = run_bench(lib, sizes, min_steps, setup);
    let end_to_end = (e2e_episodes > 0).then(|| {
        let (eval, eval_steps) = eval_rate(lib, e2e_episodes, threads, setup);
        let (synth, synth_steps) = synth_rate(lib, e2e_episodes, threads, setup);
        EndToEnd {
            episodes: e2e_episodes,
            threads,
            eval_episodes_per_s: eval,
            eval_steps_per_s: eval_steps,
            synth_episodes_per_s: synth,
            synth_steps_per_s: synth_steps,
            context_ms_per_call: context_ms(lib, 3),
            context_room_ms_per_call: context_ms_with(lib, 3, &memory(Observability::Room, true)),
            context_rays_ms_per_call: context_ms_with(
                lib,
                3,
                &memory(Observability::Observed, false),
            ),
            context_room_json_ms_per_call: context_ms_with(
                lib,
                3,
                &memory(Observability::Room, false),
            ),
            prefix_share: prefix_share(lib, e2e_episodes, threads),
        }
    });
    BenchReport {
        load_average,
        symbolic_cost_ratio_4096_vs_64: cost_ratio(&core, |r| r.symbolic_steps_per_s),
        physics_cost_ratio_4096_vs_64: cost_ratio(&core, |r| r.physics_steps_per_s),
        core,
        end_to_end,
    }
}

#[cfg(test)]
mod tests {
    use super::plan_of;

    #[test]
    fn small_worlds_sample_plans_from_the_whole_list() {
        let picked: Vec<_> = (0..4).map(|i| plan_of(i, 4, 183)).collect();
        assert_eq!(picked, [0, 45, 91, 137]);
        // Large worlds use every plan, each equally often (to within one).
        let mut counts = vec![0; 183];
        for i in 0..1024 {
            counts[plan_of(i, 1024, 183)] += 1;
        }
        assert!(counts.iter().all(|&c| c == 5 || c == 6), "{counts:?}");
        assert_eq!(plan_of(0, 1, 183), 0);
    }
}
