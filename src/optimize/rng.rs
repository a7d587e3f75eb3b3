//! The optimiser's random numbers: small independent streams derived from the run's seed.
//!
//! Every random decision of a run is drawn from a stream named by `(seed, generation, slot)`
//! (a slot is an individual, a mating pair or the selection step), never from a shared
//! generator. Work on different slots can therefore run on any thread in any order and the
//! result is bit-identical whatever the thread count. The generator is xoshiro256++ seeded
//! through SplitMix64 (Blackman & Vigna); it is part of the reproducibility contract, so
//! changing it changes every seeded result.

/// SplitMix64 step: the standard seeding mixer.
fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// One random stream (xoshiro256++).
#[derive(Debug, Clone)]
pub struct Stream {
    s: [u64; 4],
}

/// Slot of the selection step of a generation (distinct from any individual's index).
pub const SELECTION_SLOT: u64 = u64::MAX;

impl Stream {
    /// The stream of `slot` in `generation` of the run seeded `seed`.
    #[must_use]
    pub fn new(seed: u64, generation: u64, slot: u64) -> Self {
        let mut sm = seed;
        let a = splitmix64(&mut sm);
        let mut sm = a ^ generation.wrapping_mul(0xD1B5_4A32_D192_ED03);
        let b = splitmix64(&mut sm);
        let mut sm = b ^ slot.wrapping_mul(0xABC9_8388_FB8F_AC03);
        let s = [
            splitmix64(&mut sm),
            splitmix64(&mut sm),
            splitmix64(&mut sm),
            splitmix64(&mut sm),
        ];
        Self { s }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1) with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        // 2^-53: the spacing of doubles in [0.5, 1).
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform index in `0..n` (`n` ≥ 1).
    pub fn index(&mut self, n: usize) -> usize {
        ((self.uniform() * n as f64) as usize).min(n.saturating_sub(1))
    }

    /// Standard normal (Box–Muller, one value per call).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}
