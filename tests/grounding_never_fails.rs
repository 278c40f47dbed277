//! Every bundled combination grounds for every (seed, episode) tried: 10 seeds × 1098
//! episodes (each of the 183 combinations 6 times per seed), 10,980 groundings of the scene
//! templates, and a smaller sweep in seeded scene variants. A draw without a free spot is
//! retried (bounded) before the deterministic fallback placement.

use dynaplan::runner::{prepare_episode, prepare_episode_with};

#[test]
fn every_combination_grounds_for_every_seed_and_episode() {
    let lib = dynaplan::load_library(&dynaplan::default_assets()).unwrap();
    let combos: Vec<usize> = (0..lib.combos.len()).collect();
    let episodes = 6 * combos.len() as u64;
    let mut failures = vec![];
    let mut n = 0;
    for seed in 0..10u64 {
        for i in 0..episodes {
            n += 1;
            if let Err(e) = prepare_episode(&lib, &combos, seed, i) {
                failures.push(format!("seed {seed} episode {i}: {e}"));
            }
        }
    }
    assert!(n >= 10_000);
    assert!(
        failures.is_empty(),
        "{} of {n} failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn every_combination_grounds_in_seeded_scene_variants() {
    let lib = dynaplan::load_library(&dynaplan::default_assets()).unwrap();
    let combos: Vec<usize> = (0..lib.combos.len()).collect();
    let v = dynaplan::jobs::SYNTHESIS_VARIATION;
    let mut failures = vec![];
    for seed in 0..2u64 {
        for i in 0..2 * combos.len() as u64 {
            if let Err(e) = prepare_episode_with(&lib, &combos, seed, i, &v) {
                failures.push(format!("seed {seed} episode {i}: {e}"));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
