//! Throughput figures for `dynaplan bench` (also driven by `benches/engine.rs`).

use crate::runner::{build_app, prepare_episode};
use dynaplan_core::assets::Library;
use dynaplan_core::episode::spawn_episode;
use dynaplan_core::prelude::*;
use serde::Serialize;
use std::time::Instant;

/// Figures for one world size.
#[derive(Clone, Debug, Serialize)]
pub struct BenchRow {
    pub episodes: usize,
    /// Primitives resolved per second with no physics (oracle plans replayed symbolically).
    pub symbolic_steps_per_s: f64,
    /// Primitives per second with physics settling every placement.
    pub physics_steps_per_s: f64,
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
fn plans(lib: &Library) -> Vec<(usize, Vec<Action>)> {
    let reg = registry();
    (0..lib.combos.len())
        .filter_map(|ci| {
            let s = prepare_episode(lib, &[ci], 0, 0).ok()?;
            let p = dynaplan_agents::oracle::plan(&reg, &s.data, &s.init, Default::default())?;
            Some((ci, p))
        })
        .collect()
}

fn registry() -> PrimitiveRegistry {
    let mut reg = PrimitiveRegistry::default();
    dynaplan_skills::primitives::register_builtins(&mut reg);
    reg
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

/// Run `n` episodes in one world, each executing its combination's oracle plan step by step
/// (one primitive per episode per tick) and restarting from its initial state when the plan is
/// done; returns primitives resolved per second.
fn throughput(
    lib: &Library,
    plans: &[(usize, Vec<Action>)],
    n: usize,
    mode: ExecMode,
    min_steps: usize,
) -> (f64, u64) {
    if plans.is_empty() {
        return (0.0, 0);
    }
    let mut app = build_app(mode);
    let mut eps = vec![];
    for i in 0..n {
        // Episode i of combination c uses the grounding the plan was made for.
        let k = i % plans.len();
        let ci = plans[k].0;
        let s = prepare_episode(lib, &[ci], 0, 0).expect("grounded when planned");
        let init = s.init.clone();
        eps.push((spawn_episode(app.world_mut(), s), k, init));
    }
    app.update(); // builds physics worlds
    let mut steps = 0usize;
    let mut cursor = vec![0usize; n];
    let start = Instant::now();
    while steps < min_steps {
        for (k, (e, ci, init)) in eps.iter().enumerate() {
            let plan = &plans[*ci].1;
            if cursor[k] == plan.len() {
                cursor[k] = 0;
                restore(&mut app, *e, init);
            }
            let a = plan[cursor[k]].clone();
            cursor[k] += 1;
            let mut em = app.world_mut().entity_mut(*e);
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
        app.update();
        steps += n;
        // Keep step logs from growing without bound.
        for (e, _, _) in &eps {
            app.world_mut().get_mut::<StepLog>(*e).unwrap().0.clear();
        }
    }
    let rate = steps as f64 / start.elapsed().as_secs_f64();
    let mut q = app.world_mut().query::<&dynaplan_physics::EpisodePhysics>();
    let sim_steps = q.iter(app.world()).map(|p| p.steps).sum();
    (rate, sim_steps)
}

fn reset_and_bytes(lib: &Library, n: usize) -> (f64, Option<f64>, usize) {
    let combos: Vec<usize> = (0..lib.combos.len()).collect();
    let mut app = build_app(ExecMode::Physical);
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
pub fn run_bench(lib: &Library, sizes: &[usize], min_steps: usize) -> Vec<BenchRow> {
    let plans = plans(lib);
    sizes
        .iter()
        .map(|&n| {
            let (sym, _) = throughput(lib, &plans, n, ExecMode::Symbolic, min_steps.max(n));
            let (phys, rapier_steps) =
                throughput(lib, &plans, n, ExecMode::Physical, (min_steps / 10).max(n));
            let (reset, bytes, ungroundable) = reset_and_bytes(lib, n);
            BenchRow {
                episodes: n,
                symbolic_steps_per_s: sym,
                physics_steps_per_s: phys,
                rapier_steps,
                reset_ms_per_episode: reset,
                bytes_per_episode: bytes,
                ungroundable,
            }
        })
        .collect()
}
