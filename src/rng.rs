//! Random streams (protocol.md "Randomness").
//!
//! **Derivation v1.** Every stream is a ChaCha8 generator (rand_chacha,
//! a fixed, platform-independent algorithm) whose 32-byte key is
//! `seed ‖ run ‖ purpose ‖ index`, each a little-endian u64. Nothing else
//! enters: the same (seed, run, purpose, index) gives the same draws at every
//! sweep point, thread count and shard.
//!
//! | purpose | id | index | consumed |
//! |---|---|---|---|
//! | disturbance | 1 | agent | one Bernoulli (+ D normals) per control instant of that agent |
//! | network | 2 | 0 | per message: loss draw(s), then one delay draw; downlink delays |
//!
//! With `"seeds": "independent"` the seed of sweep point p is
//! [`point_seed`]`(seed, p)` (SplitMix64 of the seed and p + 1).
//!
//! One disturbance stream per agent keeps each agent's k-th draw tied to its
//! k-th control instant, whatever the others do, so changing only the network
//! leaves every disturbance draw unchanged (common random numbers).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A random stream: the fixed-algorithm generator every purpose uses.
pub type Stream = ChaCha8Rng;

/// The version of the stream derivation written into outputs.
pub const DERIVATION: &str = "rendezvous-rng-v1 (ChaCha8, key = seed|run|purpose|index LE u64; seeds=independent: seed = point_seed(seed, point))";

/// The seed of sweep point `point` under `"seeds": "independent"`: the
/// experiment seed mixed with the point index by SplitMix64, so points draw
/// independent streams (with `"common"`, every point uses the seed itself).
pub fn point_seed(seed: u64, point: u64) -> u64 {
    let mut z = seed ^ (point.wrapping_add(1)).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// What a stream is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u64)]
pub enum Purpose {
    /// Input disturbances (index: agent).
    Disturbance = 1,
    /// Network losses and delays (index 0).
    Network = 2,
    /// Random communication graphs (index 0; protocol.md "Topologies", rev. 4).
    Graph = 3,
    /// Measurements of the target (index: agent; docs/reference/sensing.md).
    Sensing = 4,
}

/// The stream for (seed, run, purpose, index).
pub fn stream(seed: u64, run: u64, purpose: Purpose, index: u64) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[0..8].copy_from_slice(&seed.to_le_bytes());
    key[8..16].copy_from_slice(&run.to_le_bytes());
    key[16..24].copy_from_slice(&(purpose as u64).to_le_bytes());
    key[24..32].copy_from_slice(&index.to_le_bytes());
    ChaCha8Rng::from_seed(key)
}

/// Uniforms in [0, 1) from a 64-bit LCG seeded with `seed`: a cheap,
/// fixed stream of random cases for unit tests (not a simulation stream).
#[cfg(test)]
pub(crate) fn test_uniforms(mut seed: u64) -> impl FnMut() -> f64 {
    move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a = stream(7, 3, Purpose::Network, 0).next_u64();
        assert_eq!(a, stream(7, 3, Purpose::Network, 0).next_u64());
        assert_ne!(a, stream(7, 4, Purpose::Network, 0).next_u64());
        assert_ne!(a, stream(7, 3, Purpose::Disturbance, 0).next_u64());
        assert_ne!(a, stream(8, 3, Purpose::Network, 0).next_u64());
    }
}
