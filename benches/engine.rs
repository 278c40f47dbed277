//! Criterion benches of the engine's hot paths (grouped by module).

use criterion::{Criterion, criterion_group, criterion_main};
use dynaplan::runner::{prepare_episode, prepare_episode_with};
use dynaplan_core::prelude::*;

fn benches(c: &mut Criterion) {
    let lib = dynaplan::load_library(&dynaplan::default_assets()).unwrap();
    let mut reg = PrimitiveRegistry::default();
    dynaplan_skills::primitives::register_builtins(&mut reg);
    let all: Vec<usize> = (0..lib.combos.len()).collect();
    let mut g = c.benchmark_group("world");
    g.bench_function("ground_episode", |b| {
        let mut i = 0u64;
        b.iter(|| {
            i += 1;
            prepare_episode(&lib, &all, 1, i).unwrap()
        })
    });
    // A fresh seeded variant per episode: jitter draws, two grid builds, layout checks,
    // clutter placement.
    g.bench_function("ground_episode_in_variant", |b| {
        let mut i = 0u64;
        let v = dynaplan::jobs::SYNTHESIS_VARIATION;
        b.iter(|| {
            i += 1;
            prepare_episode_with(&lib, &all, 1, i, &v).unwrap()
        })
    });
    g.finish();
    let s = prepare_episode(&lib, &[0], 1, 0).unwrap();
    let plan = dynaplan_agents::oracle::plan(&reg, &s.data, &s.init, Default::default()).unwrap();
    let mut g = c.benchmark_group("skills");
    g.bench_function("replay_oracle_plan_symbolic", |b| {
        b.iter(|| {
            let mut st = s.init.clone();
            for a in &plan {
                let mut ex = Exec {
                    st: &mut st,
                    es: &s.data,
                    mode: ExecMode::Symbolic,
                };
                reg.run(&mut ex, a);
            }
            st
        })
    });
    g.finish();
    let mut g = c.benchmark_group("agents");
    g.sample_size(10);
    g.bench_function("oracle_plan", |b| {
        b.iter(|| dynaplan_agents::oracle::plan(&reg, &s.data, &s.init, Default::default()))
    });
    g.finish();
    let mut g = c.benchmark_group("physics");
    g.sample_size(10);
    g.bench_function("build_and_settle_world", |b| {
        b.iter(|| {
            let mut p = dynaplan_physics::build_world(&s.data, &s.init);
            dynaplan_physics::settle(&mut p, 240)
        })
    });
    g.finish();
}

criterion_group!(engine, benches);
criterion_main!(engine);
