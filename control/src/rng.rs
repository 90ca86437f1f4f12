//! A small deterministic random number generator (SplitMix64, Steele/Lea/Flood 2014).
//!
//! Written here rather than taken from a crate so that the same seed gives the same exploration episode bit for bit
//! on every platform and every version of this crate: only wrapping integer arithmetic, and a float in [0, 1) built
//! from the top 53 bits.

/// SplitMix64 generator. 64-bit state, period 2^64; more than enough for 10 % exploration over a few thousand steps.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SplitMix64 {
    state: u64,
}

const GOLDEN_GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// The SplitMix64 output function (a bijective 64-bit mixer).
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl SplitMix64 {
    /// Generator whose first output is `mix64(seed + golden gamma)`, as in the reference implementation.
    pub fn new(seed: u64) -> Self {
        SplitMix64 { state: seed }
    }

    /// The generator of the exploration run of learning iteration `iteration` (1-based) under `seed`. Each run gets
    /// its own stream, derived only from (seed, iteration), so that a training interrupted and resumed from its
    /// Q-table file draws exactly the same numbers as an uninterrupted one.
    pub fn for_run(seed: u64, iteration: u64) -> Self {
        SplitMix64::new(mix64(seed ^ mix64(iteration.wrapping_mul(GOLDEN_GAMMA))))
    }

    /// Next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(GOLDEN_GAMMA);
        mix64(self.state)
    }

    /// Uniform in [0, 1): the top 53 bits times 2^-53 (exact in f64).
    #[inline]
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform integer in [0, n) without modulo bias (Lemire's multiply-and-reject). Returns 0 for n = 0.
    #[inline]
    pub fn below(&mut self, n: u64) -> u64 {
        if n == 0 {
            return 0;
        }
        let mut m = (self.next_u64() as u128) * (n as u128);
        if (m as u64) < n {
            let threshold = n.wrapping_neg() % n;
            while (m as u64) < threshold {
                m = (self.next_u64() as u128) * (n as u128);
            }
        }
        (m >> 64) as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_vectors_of_splitmix64() {
        // Published outputs of the reference SplitMix64 (Vigna's splitmix64.c) for seed 0.
        let mut r = SplitMix64::new(0);
        assert_eq!(r.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(r.next_u64(), 0x6E78_9E6A_A1B9_65F4);
        assert_eq!(r.next_u64(), 0x06C4_5D18_8009_454F);
    }

    #[test]
    fn same_seed_same_sequence_different_seeds_differ() {
        let a: Vec<u64> = {
            let mut r = SplitMix64::new(42);
            (0..1000).map(|_| r.next_u64()).collect()
        };
        let b: Vec<u64> = {
            let mut r = SplitMix64::new(42);
            (0..1000).map(|_| r.next_u64()).collect()
        };
        let c: Vec<u64> = {
            let mut r = SplitMix64::new(43);
            (0..1000).map(|_| r.next_u64()).collect()
        };
        assert_eq!(a, b);
        assert!(a.iter().zip(&c).all(|(x, y)| x != y));

        let runs = |seed, it| {
            let mut r = SplitMix64::for_run(seed, it);
            (0..100).map(|_| r.below(20)).collect::<Vec<_>>()
        };
        assert_eq!(runs(7, 3), runs(7, 3));
        assert_ne!(runs(7, 3), runs(7, 4));
        assert_ne!(runs(7, 3), runs(8, 3));
    }

    #[test]
    fn floats_in_unit_interval_and_below_in_range() {
        let mut r = SplitMix64::new(1);
        let mut counts = [0u32; 20];
        for _ in 0..200_000 {
            let x = r.next_f64();
            assert!((0.0..1.0).contains(&x));
            let k = r.below(20) as usize;
            counts[k] += 1;
        }
        // Each bucket expects 10 000; 5 sigma is about 490.
        assert!(
            counts.iter().all(|&c| (9_500..10_500).contains(&c)),
            "{counts:?}"
        );
        assert_eq!(r.below(0), 0);
        assert_eq!(r.below(1), 0);
    }
}
