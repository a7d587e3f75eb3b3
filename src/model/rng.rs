//! The simulated leg's one pseudo-random generator (models.md §10): `rand_chacha::ChaCha8Rng`
//! seeded from `leg.seed` with `seed_from_u64`, Gaussian draws by `rand_distr::StandardNormal`
//! and exponential draws by `rand_distr::Exp1` (both crates pinned exactly in Cargo.toml).
//!
//! Each consumer reads its own ChaCha *stream* of that one seeded generator, so that switching
//! one random feature on or off (sensor noise, voluntary pulses) never shifts the draws of
//! another: the pulse times of a run do not move when `leg.noise_deg` changes. Changing the
//! algorithm, the seeding, a stream number or the order of draws changes every simulated
//! recording: treat it like a format change.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

/// Stream of the simulated goniometer (noise, dropouts). Stream 0 is the generator's default.
pub const STREAM_SENSOR: u64 = 0;
/// Stream of the voluntary / disturbance pulses (models.md §9.4).
pub const STREAM_DISTURBANCE: u64 = 1;
/// Stream reserved for random stimulation-test patterns drawn for the simulated leg
/// (models.md §8.4), so that they too derive from `leg.seed` without disturbing the others.
pub const STREAM_STIM_TEST: u64 = 2;

/// The leg's generator for `seed`, positioned at the start of `stream`.
#[must_use]
pub fn leg_rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// A uniform draw in [0, 1) with 53 random bits.
#[inline]
pub fn uniform01(rng: &mut ChaCha8Rng) -> f64 {
    const SCALE: f64 = 1.0 / (1u64 << 53) as f64;
    (rng.next_u64() >> 11) as f64 * SCALE
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_of_one_seed_differ_and_repeat() {
        let mut a = leg_rng(1, STREAM_SENSOR);
        let mut b = leg_rng(1, STREAM_DISTURBANCE);
        let mut a2 = leg_rng(1, STREAM_SENSOR);
        let (x, y, x2) = (a.next_u64(), b.next_u64(), a2.next_u64());
        assert_ne!(x, y);
        assert_eq!(x, x2);
        let u = uniform01(&mut a);
        assert!((0.0..1.0).contains(&u));
    }

    /// First output of `ChaCha8Rng::seed_from_u64(1)` with rand_chacha 0.10.0.
    const PINNED_FIRST_WORD: u64 = 0x6709_4cea_8ca4_0db1;

    #[test]
    fn the_sensor_stream_is_the_plain_seeded_generator() {
        // Pinned: the first word of ChaCha8Rng::seed_from_u64(1). A change here changes every
        // simulated recording (models.md §10).
        let mut plain = ChaCha8Rng::seed_from_u64(1);
        let mut ours = leg_rng(1, STREAM_SENSOR);
        let first = plain.next_u64();
        assert_eq!(first, ours.next_u64());
        assert_eq!(first, PINNED_FIRST_WORD);
    }
}
