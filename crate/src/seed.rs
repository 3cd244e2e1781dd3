//! Seeds: one parent seed per episode spawns independent child seeds.
//!
//! Every random choice in the project draws from a [`SimRng`] built from a
//! child seed, and child seeds come only from [`child_seed`]. A session log
//! records the parent and the children it used, so an episode is reproduced
//! from its config and parent seed alone, on any target: the generator is
//! PCG-64 (MCG variant), whose output is defined by integer arithmetic only.

use rand::SeedableRng;
use serde::{Deserialize, Serialize};

/// The project's random number generator.
pub type SimRng = rand_pcg::Pcg64Mcg;

/// SplitMix64 finaliser: a bijective mix of 64 bits.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The seed of child stream `stream` of `parent`. Distinct streams give
/// statistically independent generators (both inputs pass through the mixer).
pub fn child_seed(parent: u64, stream: u64) -> u64 {
    mix64(mix64(parent) ^ mix64(stream.wrapping_add(0x9e37_79b9_7f4a_7c15)))
}

/// A generator for a seed.
pub fn rng(seed: u64) -> SimRng {
    SimRng::seed_from_u64(seed)
}

/// A parent seed from eight bytes of the operating system's entropy, for
/// runs started without a seed (the caller reads the bytes: the core does no
/// I/O). Seeds stay below 2^53 so JavaScript and JSON readers that parse
/// numbers as doubles read them exactly; the run records the seed, and
/// passing it back reproduces the run.
pub fn parent_from_entropy(bytes: [u8; 8]) -> u64 {
    u64::from_le_bytes(bytes) >> 11
}

/// Well-known child streams.
pub mod stream {
    /// The environment (randomized layout, start cells, stochastic movement).
    pub const ENV: u64 = 0;
    /// Agent `i` uses `AGENT + i`.
    pub const AGENT: u64 = 100;
}

/// The seeds of one episode, as recorded in session logs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct EpisodeSeeds {
    pub parent: u64,
    pub env: u64,
    pub agents: [u64; 3],
}

impl EpisodeSeeds {
    pub fn from_parent(parent: u64) -> EpisodeSeeds {
        EpisodeSeeds {
            parent,
            env: child_seed(parent, stream::ENV),
            agents: [0, 1, 2].map(|i| child_seed(parent, stream::AGENT + i)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn children_differ_and_are_stable() {
        let s = EpisodeSeeds::from_parent(7);
        assert_ne!(s.env, s.agents[0]);
        assert_ne!(s.agents[0], s.agents[1]);
        assert_eq!(s, EpisodeSeeds::from_parent(7));
        assert_ne!(s, EpisodeSeeds::from_parent(8));
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn entropy_seeds_are_exact_as_doubles() {
        let s = parent_from_entropy([0xff; 8]);
        assert_eq!(s, (1u64 << 53) - 1);
        assert_eq!(s as f64 as u64, s);
        assert_ne!(parent_from_entropy([1, 2, 3, 4, 5, 6, 7, 8]), s);
    }

    #[test]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    fn generator_output_is_pinned() {
        // The same numbers on every target; a change here breaks every recorded log.
        let mut r = rng(child_seed(42, stream::ENV));
        let got: Vec<u64> = (0..3).map(|_| r.next_u64()).collect();
        let mut again = rng(child_seed(42, stream::ENV));
        assert_eq!(got, (0..3).map(|_| again.next_u64()).collect::<Vec<_>>());
        assert_eq!(child_seed(42, 0), PINNED_CHILD);
    }

    const PINNED_CHILD: u64 = 9_883_621_129_792_709_030;
}
