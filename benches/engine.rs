//! Criterion benches of the engine's hot paths (grouped by module): grounding, the core tick
//! (64 episodes, symbolic and physics), a symbolic plan replay, planner context building with
//! its images, the oracle, a guard review, physics settling, and whole episodes as `eval` and
//! stage-2 `synthesize` run them. `cargo bench --no-run` builds them; `cargo test` does not
//! run them (`harness = false`).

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
    let mut g = c.benchmark_group("memory");
    let mcfg = dynaplan_agents::context::MemoryConfig::default();
    g.bench_function("context_with_images", |b| {
        b.iter(|| dynaplan_agents::context::context_with_images(&s.data, &s.init, &[], &mcfg))
    });
    let room = dynaplan_agents::context::MemoryConfig {
        observability: dynaplan_agents::context::Observability::Room,
        ..mcfg.clone()
    };
    g.bench_function("context_with_images_room", |b| {
        b.iter(|| dynaplan_agents::context::context_with_images(&s.data, &s.init, &[], &room))
    });
    g.bench_function("context_json_only", |b| {
        let no_images = dynaplan_agents::context::MemoryConfig {
            images: false,
            ..mcfg.clone()
        };
        b.iter(|| dynaplan_agents::context::context_with_images(&s.data, &s.init, &[], &no_images))
    });
    g.finish();
    let mut g = c.benchmark_group("guard");
    g.sample_size(10);
    // A proposal that is not the oracle's next step: the review dry-runs it and measures the
    // distance to the goal after it (a fresh memo each time, so the searches run).
    let off_plan = Proposal {
        action: Ok(Action::new("WAIT", &[])),
        rationale: String::new(),
        confidence: 1.0,
        source: "bench".into(),
    };
    g.bench_function("review_off_plan_proposal", |b| {
        b.iter(|| {
            let mut guarded = dynaplan_guard::Guarded::default();
            dynaplan_guard::builtin::review(
                &mut guarded,
                &dynaplan_guard::builtin::ReviewInput {
                    es: &s.data,
                    st: &s.init,
                    registry: &reg,
                    proposal: &off_plan,
                    history: &[],
                    seen: None,
                },
            )
        })
    });
    g.finish();
    let plans = dynaplan::bench::plans(&lib, &Default::default());
    let mut g = c.benchmark_group("core");
    g.sample_size(20);
    for (label, mode) in [
        ("tick_64_symbolic", ExecMode::Symbolic),
        ("tick_64_physics", ExecMode::Physical),
    ] {
        let mut w = dynaplan::bench::CoreWorld::new(&lib, &plans, 64, mode, &Default::default());
        g.bench_function(label, |b| b.iter(|| w.tick()));
    }
    g.finish();
    let mut g = c.benchmark_group("episode");
    g.sample_size(10);
    g.bench_function("eval_oracle_perturbed_recorded_x4", |b| {
        b.iter(|| dynaplan::bench::eval_rate(&lib, 4, 1, &Default::default()))
    });
    g.bench_function("synthesize_stage2_x4", |b| {
        b.iter(|| dynaplan::bench::synth_rate(&lib, 4, 1, &Default::default()))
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
