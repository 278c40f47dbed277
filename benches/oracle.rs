//! Criterion benches of the oracle's search on tasks with 3, 6 and 12 movables
//! (`tests/fixtures/oracle_scale`, run in the bundled `house_a`): the heuristic search, and
//! breadth-first search where it finishes within its node budget. Node counts (and the
//! outcome of searches that run out of budget) are printed once per case, before timing.

use criterion::{Criterion, criterion_group, criterion_main};
use dynaplan_agents::oracle::{self, SearchLimits, SearchOptions, SearchOutcome};
use dynaplan_core::prelude::*;
use std::path::Path;

const LIMITS: SearchLimits = SearchLimits {
    max_depth: 40,
    max_nodes: 400_000,
};

fn benches(c: &mut Criterion) {
    let mut lib = dynaplan::load_library(&dynaplan::default_assets()).unwrap();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/oracle_scale");
    let combos = lib.add_tasks(&dir).expect("fixture tasks load");
    let mut reg = PrimitiveRegistry::default();
    dynaplan_skills::primitives::register_builtins(&mut reg);
    let mut g = c.benchmark_group("oracle");
    g.sample_size(10);
    for ci in combos {
        let name = lib.tasks[lib.combos[ci].task].name.clone();
        let s = dynaplan::runner::prepare_episode(&lib, &[ci], 0, 0).unwrap();
        let (es, st) = (&s.data, &s.init);
        let movables = es
            .objs
            .iter()
            .filter(|o| o.task_object && o.kind == ObjKind::Movable)
            .count();
        for (label, opts) in [
            ("heuristic", SearchOptions::new(LIMITS)),
            ("bfs", SearchOptions::bfs(LIMITS)),
        ] {
            let t = std::time::Instant::now();
            let r = oracle::plan_with_report(&reg, es, st, &opts);
            let once = t.elapsed();
            eprintln!(
                "oracle/{label}/{name}: {movables} movables, {:?}, plan {:?}, {} nodes \
                 generated, {} expanded, pool {:?}, {:.1} ms once",
                r.outcome,
                r.plan.as_ref().map(|p| p.len()),
                r.nodes,
                r.expanded,
                r.pool,
                once.as_secs_f64() * 1000.0
            );
            // Only searches that finish are timed (a budget-bound BFS is reported above).
            if r.outcome != SearchOutcome::Solved {
                continue;
            }
            g.bench_function(format!("{label}/{movables}_movables"), |b| {
                b.iter(|| oracle::plan_with_report(&reg, es, st, &opts))
            });
        }
    }
    g.finish();
}

criterion_group!(oracle_benches, benches);
criterion_main!(oracle_benches);
