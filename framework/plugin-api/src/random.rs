//! One small seeded generator for everything in mmpipe that draws at random:
//! synthetic scenes, sampled benchmark problems, test and fuzz inputs.
//!
//! What is drawn from a seed ends up in digests, snapshots and published
//! tables, so the generator must give the same numbers on every machine and
//! with every version of every dependency. A general-purpose crate promises
//! neither (its algorithms and its `gen_range` reductions change between
//! releases); SplitMix64 is a few fully specified lines, fast, and good
//! enough for pictures and samples (it is not meant for cryptography). This
//! module is that algorithm and the few ways of reducing its output that
//! mmpipe uses, each specified exactly, so that a sequence drawn with it is
//! part of the contract and pinned by tests.
//!
//! ```
//! use mmpipe_plugin_api::random::SplitMix64;
//!
//! let mut rng = SplitMix64::new(1);
//! let die = 1 + rng.below(6);
//! let u = rng.next_f64();
//! assert!((1..=6).contains(&die) && (0.0..1.0).contains(&u));
//! ```

/// Added to the state at each step: 2^64 divided by the golden ratio.
const GOLDEN_GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// The SplitMix64 generator (Steele, Lea and Flood, 2014; the constants of
/// Vigna's reference `splitmix64.c`): a 64-bit state advanced by a constant
/// and hashed by [`mix`] on output.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A generator whose first output is `mix(seed)`. Every seed is fine,
    /// 0 included.
    pub const fn new(seed: u64) -> Self {
        SplitMix64 { state: seed }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let out = mix(self.state);
        self.state = self.state.wrapping_add(GOLDEN_GAMMA);
        out
    }

    /// Uniform in `0..n`, by the high 64 bits of the 128-bit product
    /// `next_u64() · n` (one draw, no rejection: the bias is below n / 2^64).
    /// `n = 0` gives 0.
    pub fn below(&mut self, n: usize) -> usize {
        ((u128::from(self.next_u64()) * n as u128) >> 64) as usize
    }

    /// Uniform in `[0, 1)`: the top 53 bits of one draw, divided by 2^53.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `[lo, hi)`: `lo + (hi − lo) · next_f64()`.
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }

    /// Standard normal, by Box–Muller from two [`next_f64`](Self::next_f64)
    /// draws (u1 clamped away from 0; the sine half is not kept).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.next_f64().max(f64::MIN_POSITIVE);
        let u2 = self.next_f64();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// SplitMix64's output function on `x + GOLDEN_GAMMA`, which is what
/// `SplitMix64::new(x).next_u64()` returns: a stateless, well-mixed hash of
/// `x`, for noise that is a pure function of a pixel's index and a seed.
pub fn mix(x: u64) -> u64 {
    let mut z = x.wrapping_add(GOLDEN_GAMMA);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sequence_is_the_reference_one() {
        // The first outputs of Vigna's splitmix64.c seeded with 0; every
        // shipped digest and snapshot drawn from a seed depends on them.
        let mut rng = SplitMix64::new(0);
        assert_eq!(rng.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(rng.next_u64(), 0x6E78_9E6A_A1B9_65F4);
        assert_eq!(rng.next_u64(), 0x06C4_5D18_8009_454F);
        assert_eq!(mix(0), 0xE220_A839_7B1D_CDAF);
        let mut rng = SplitMix64::new(12345);
        let first = rng.next_u64();
        assert_eq!(first, mix(12345));
        assert_eq!(rng.next_u64(), mix(12345u64.wrapping_add(GOLDEN_GAMMA)));
    }

    #[test]
    fn reductions_stay_in_their_ranges() {
        let mut rng = SplitMix64::new(7);
        for n in [1, 2, 3, 10, 1000, usize::MAX] {
            for _ in 0..100 {
                assert!(rng.below(n) < n);
            }
        }
        assert_eq!(rng.below(0), 0);
        for _ in 0..1000 {
            let u = rng.next_f64();
            assert!((0.0..1.0).contains(&u));
            let r = rng.range(-2.0, 3.0);
            assert!((-2.0..3.0).contains(&r));
            assert!(rng.normal().is_finite());
        }
        // below(n) is the high half of the product with one draw.
        let top = SplitMix64::new(0).next_u64();
        assert_eq!(
            SplitMix64::new(0).below(10),
            ((u128::from(top) * 10) >> 64) as usize
        );
    }
}
