//! Seeded randomness keyed by particle id and step, never by `Entity` (docs/design.md §2, determinism).

/// SplitMix64 generator (Steele, Lea & Flood 2014): tiny, fast, statistically sound for sampling.
#[derive(Debug, Clone)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A generator from a seed.
    pub const fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    /// A generator keyed by (scene seed, particle id, step): the same key gives the same stream.
    pub fn keyed(seed: u64, id: u64, step: u64) -> Self {
        let mut g = Self::new(seed ^ id.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let a = g.next_u64();
        Self::new(a ^ step.wrapping_mul(0xD1B5_4A32_D192_ED03))
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }

    /// Uniform in [0, 1) as f64.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}
