//! Percentile bootstrap over episodes, plain and paired, with a small seeded generator.

use crate::accum::{Accum, Ci, Ci95, Metric};
use crate::episode::EpisodeStats;

/// SplitMix64 (Steele, Lea & Flood 2014): a tiny, well-mixed 64-bit generator, enough for
/// drawing resample indices reproducibly.
#[derive(Clone, Debug)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (`n > 0`), by the multiply-shift reduction.
    pub fn below(&mut self, n: usize) -> usize {
        ((self.next_u64() as u128 * n as u128) >> 64) as usize
    }
}

/// Seed of the generator for one named group: the run seed mixed with an FNV-1a hash of the
/// name, so every group draws its own stream whatever order groups are computed in.
pub(crate) fn group_seed(seed: u64, name: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in name.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    SplitMix64::new(seed ^ h).next_u64()
}

/// Quantile `p` of sorted `v` with linear interpolation between order statistics.
pub(crate) fn quantile(v: &[f64], p: f64) -> f64 {
    let h = (v.len() - 1) as f64 * p;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(v.len() - 1);
    v[lo] + (h - lo as f64) * (v[hi] - v[lo])
}

fn interval(mut v: Vec<f64>) -> Option<Ci> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(Ci {
        lo: quantile(&v, 0.025),
        hi: quantile(&v, 0.975),
    })
}

/// 95% intervals of every metric of [`Metric::WITH_CI`] over `stats`, from `b` resamples.
pub(crate) fn bootstrap(stats: &[&EpisodeStats], b: usize, seed: u64) -> Ci95 {
    let mut out = Ci95::default();
    let n = stats.len();
    if n == 0 || b == 0 {
        return out;
    }
    let mut rng = SplitMix64::new(seed);
    let mut draws: Vec<Vec<f64>> = vec![Vec::with_capacity(b); Metric::WITH_CI.len()];
    for _ in 0..b {
        let mut a = Accum::default();
        for _ in 0..n {
            a.add(stats[rng.below(n)]);
        }
        for (k, m) in Metric::WITH_CI.iter().enumerate() {
            if let Some(v) = a.eval(*m) {
                draws[k].push(v);
            }
        }
    }
    for (m, d) in Metric::WITH_CI.iter().zip(draws) {
        out.set(*m, interval(d));
    }
    out
}

/// Paired intervals of `run − base` for every core metric: episode `i` of `base` is paired
/// with episode `i` of `run`, and each resample uses the same indices on both sides.
pub(crate) fn paired_bootstrap(
    base: &[&EpisodeStats],
    run: &[&EpisodeStats],
    b: usize,
    seed: u64,
) -> Ci95 {
    assert_eq!(
        base.len(),
        run.len(),
        "paired samples must have equal length"
    );
    let mut out = Ci95::default();
    let n = base.len();
    if n == 0 || b == 0 {
        return out;
    }
    let mut rng = SplitMix64::new(seed);
    let mut draws: Vec<Vec<f64>> = vec![Vec::with_capacity(b); Metric::WITH_CI.len()];
    for _ in 0..b {
        let mut a = Accum::default();
        let mut r = Accum::default();
        for _ in 0..n {
            let i = rng.below(n);
            a.add(base[i]);
            r.add(run[i]);
        }
        for (k, m) in Metric::WITH_CI.iter().enumerate() {
            if let (Some(x), Some(y)) = (a.eval(*m), r.eval(*m)) {
                draws[k].push(y - x);
            }
        }
    }
    for (m, d) in Metric::WITH_CI.iter().zip(draws) {
        out.set(*m, interval(d));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix_reference_values() {
        // First outputs of SplitMix64 seeded with 0 (the reference C implementation).
        let mut r = SplitMix64::new(0);
        assert_eq!(r.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(r.next_u64(), 0x6E78_9E6A_A1B9_65F4);
    }

    #[test]
    fn below_stays_in_range_and_covers_it() {
        let mut r = SplitMix64::new(7);
        let mut seen = [0u32; 5];
        for _ in 0..1000 {
            seen[r.below(5)] += 1;
        }
        assert!(seen.iter().all(|&c| c > 150), "{seen:?}");
    }

    #[test]
    fn quantile_interpolates() {
        let v = [0.0, 1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile(&v, 0.0), 0.0);
        assert_eq!(quantile(&v, 1.0), 4.0);
        assert_eq!(quantile(&v, 0.5), 2.0);
        assert!((quantile(&v, 0.125) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn group_seeds_differ_by_name() {
        assert_ne!(group_seed(1, "overall"), group_seed(1, "regime:IID"));
        assert_eq!(group_seed(1, "overall"), group_seed(1, "overall"));
    }
}
