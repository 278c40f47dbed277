//! Counter-based randomness: every draw is a pure function of (run seed, episode index, stream,
//! counter), so results never depend on batching or threads.

/// SplitMix64 finaliser.
pub fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Named random streams of an episode.
pub mod stream {
    pub const GROUND: u64 = 1;
    pub const PLANNER: u64 = 2;
    pub const PERTURB: u64 = 3;
    pub const PHYSICS: u64 = 4;
    pub const GUARD: u64 = 5;
    /// Scene variants (keyed by variant id; clutter is then placed with the GROUND stream).
    pub const SCENE: u64 = 6;
}

/// A stable 64-bit key of a name (FNV-1a): an index for randomness keyed by a name rather than
/// a position in a list, so that one item drawn alone draws what it draws among many.
pub fn name_key(name: &str) -> u64 {
    name.bytes().fold(0xCBF2_9CE4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01B3)
    })
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Rng {
    key: u64,
    counter: u64,
}

impl Rng {
    pub fn new(run_seed: u64, episode: u64, stream: u64) -> Self {
        Self {
            key: mix(mix(run_seed ^ 0xD1B5_4A32_D192_ED03).wrapping_add(episode) ^ mix(stream)),
            counter: 0,
        }
    }

    pub fn next_u64(&mut self) -> u64 {
        self.counter += 1;
        mix(self.key ^ mix(self.counter))
    }

    /// Uniform in [0, 1).
    pub fn f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }

    /// Uniform in [0, n).
    pub fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            return 0;
        }
        ((self.next_u64() >> 11) % n as u64) as usize
    }

    pub fn chance(&mut self, p: f32) -> bool {
        self.f32() < p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_pure_functions_of_their_key() {
        let mut a = Rng::new(7, 3, stream::PLANNER);
        let mut b = Rng::new(7, 3, stream::PLANNER);
        let mut c = Rng::new(7, 4, stream::PLANNER);
        let xa: Vec<u64> = (0..4).map(|_| a.next_u64()).collect();
        let xb: Vec<u64> = (0..4).map(|_| b.next_u64()).collect();
        let xc: Vec<u64> = (0..4).map(|_| c.next_u64()).collect();
        assert_eq!(xa, xb);
        assert_ne!(xa, xc);
        assert!((0..1000).all(|_| a.f32() < 1.0));
    }

    #[test]
    fn name_keys_are_fnv1a() {
        // Reference values of 64-bit FNV-1a.
        assert_eq!(name_key(""), 0xCBF2_9CE4_8422_2325);
        assert_eq!(name_key("a"), 0xAF63_DC4C_8601_EC8C);
        assert_ne!(name_key("ab"), name_key("ba"));
    }
}
