//! Rough evaluator throughput: `cargo run --release --example eval_speed [FILE.bddl]`.
//!
//! Evaluates the goal of FILE (default: a built-in problem) against a facts
//! table of pseudo-random true atoms, and prints evaluations per second.

use std::time::Instant;

use dynaplan_bddl::{Arg, Compiled, Facts, parse_problem};

const DEFAULT: &str = "(define (problem speed) (:domain omnigibson)
  (:objects plate.n.04_1 plate.n.04_2 plate.n.04_3 plate.n.04_4 - plate.n.04
            apple.n.01_1 apple.n.01_2 apple.n.01_3 apple.n.01_4 apple.n.01_5 - apple.n.01
            sink.n.01_1 - sink.n.01 table.n.02_1 - table.n.02)
  (:init (ontop plate.n.04_1 table.n.02_1))
  (:goal (and
    (forall (?plate.n.04 - plate.n.04) (not (covered ?plate.n.04 ?sink.n.01_1)))
    (forpairs (?plate.n.04 - plate.n.04) (?apple.n.01 - apple.n.01) (ontop ?apple.n.01 ?plate.n.04))
    (forn (2) (?apple.n.01 - apple.n.01) (cooked ?apple.n.01))
    (exists (?apple.n.01 - apple.n.01) (inside ?apple.n.01 ?sink.n.01_1)))))";

/// A dense truth table: (predicate hash, a, b) -> bit, filled pseudo-randomly.
struct Table {
    n: usize,
    bits: Vec<bool>,
}

fn pred_id(p: &str) -> usize {
    p.bytes()
        .fold(7usize, |h, b| h.wrapping_mul(31).wrapping_add(b as usize))
        % 64
}

impl Facts for Table {
    fn holds(&self, predicate: &str, args: &[Arg<'_>]) -> bool {
        let idx = |a: &Arg<'_>| match *a {
            Arg::Obj(i) => i + 1,
            Arg::Word(_) => 0,
        };
        let a = args.first().map_or(0, idx);
        let b = args.get(1).map_or(0, idx);
        self.bits[(pred_id(predicate) * (self.n + 1) + a) * (self.n + 1) + b]
    }
}

fn main() {
    let (src, file) = match std::env::args().nth(1) {
        Some(f) => (std::fs::read_to_string(&f).expect("read file"), f),
        None => (DEFAULT.to_string(), "speed.bddl".to_string()),
    };
    let p = parse_problem(&src, &file).unwrap_or_else(|e| panic!("{e}"));
    let c = Compiled::new(&p, &file).unwrap_or_else(|e| panic!("{e}"));
    let n = c.objects().len();
    let mut seed = 0x9e37_79b9_7f4a_7c15u64;
    let bits = (0..64 * (n + 1) * (n + 1))
        .map(|_| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed.is_multiple_of(3)
        })
        .collect();
    let table = Table { n, bits };
    let iters = 1_000_000;
    let start = Instant::now();
    let mut sat = 0usize;
    for _ in 0..iters {
        sat += c.conjuncts_satisfied(std::hint::black_box(&table));
    }
    let secs = start.elapsed().as_secs_f64();
    println!(
        "{file}: {} objects, {} conjuncts; {iters} goal evaluations in {secs:.3}s = {:.2} M/s ({:.0} ns each; checksum {sat})",
        n,
        c.goal_conjuncts(),
        iters as f64 / secs / 1e6,
        secs * 1e9 / iters as f64
    );
}
