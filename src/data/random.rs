//! The random numbers the data tools draw: a minimal uniform-source trait, a seeded
//! generator, Gaussian draws by Box-Muller, and per-stream seed derivation.
//!
//! The noise models and the validation split only need uniform draws in `[0, 1)`, so they are
//! written against [`UniformSource`]. [`SplitMix64`] (Steele, Lea and Flood, "Fast splittable
//! pseudorandom number generators", OOPSLA 2014; the constants of Vigna's reference
//! implementation) is the seeded generator they use; any other generator (the crate's
//! `vestim::rng` once it lands) plugs in by implementing the trait.

/// A source of uniform draws in `[0, 1)`.
pub trait UniformSource {
    /// The next draw, uniform in `[0, 1)`.
    fn next_f64(&mut self) -> f64;
}

/// SplitMix64: a 64-bit-state generator that passes BigCrush, seeded by any `u64`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A generator seeded with `seed` (every seed, 0 included, is fine).
    pub fn new(seed: u64) -> Self {
        SplitMix64 { state: seed }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        mix64(self.state)
    }

    /// A uniform integer in `0..n` (`n > 0`), by Lemire's multiply-shift with rejection
    /// (Lemire, "Fast random integer generation in an interval", ACM TOMACS 2019).
    pub fn below(&mut self, n: u64) -> u64 {
        assert!(n > 0, "below(0) has no value to return");
        let threshold = n.wrapping_neg() % n;
        loop {
            let m = u128::from(self.next_u64()) * u128::from(n);
            if (m as u64) >= threshold {
                return (m >> 64) as u64;
            }
        }
    }
}

impl UniformSource for SplitMix64 {
    /// The top 53 bits as a double in `[0, 1)`.
    fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// SplitMix64's output function (a bijective avalanche mix of 64 bits).
fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed of an independent stream named `name` under a master `seed`.
///
/// Noise on channel `ay` then does not depend on which other channels were noised, or in
/// which order: `stream_seed(seed, "ay")` is the same in every experiment with that seed.
/// The name is hashed with FNV-1a (Fowler, Noll, Vo) and mixed with the seed by SplitMix64's
/// output function.
pub fn stream_seed(seed: u64, name: &str) -> u64 {
    let mut h: u64 = 0xCBF2_9CE4_8422_2325;
    for b in name.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01B3);
    }
    mix64(seed ^ mix64(h))
}

/// A standard normal draw by the Box-Muller transform (Box and Muller, Ann. Math. Stat. 1958),
/// from two uniform draws. `1 - u` keeps the logarithm's argument in `(0, 1]`.
pub fn standard_normal(src: &mut dyn UniformSource) -> f64 {
    let u1 = 1.0 - src.next_f64();
    let u2 = src.next_f64();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_seed_gives_the_same_stream_and_others_differ() {
        let a: Vec<u64> = (0..8)
            .scan(SplitMix64::new(7), |g, _| Some(g.next_u64()))
            .collect();
        let b: Vec<u64> = (0..8)
            .scan(SplitMix64::new(7), |g, _| Some(g.next_u64()))
            .collect();
        let c: Vec<u64> = (0..8)
            .scan(SplitMix64::new(8), |g, _| Some(g.next_u64()))
            .collect();
        assert_eq!(a, b);
        assert!(a.iter().zip(&c).all(|(x, y)| x != y));
    }

    #[test]
    fn uniform_draws_fill_the_unit_interval_evenly() {
        let mut g = SplitMix64::new(1);
        let n = 100_000;
        let mut bins = [0usize; 10];
        let mut sum = 0.0;
        for _ in 0..n {
            let u = g.next_f64();
            assert!((0.0..1.0).contains(&u));
            bins[(u * 10.0) as usize] += 1;
            sum += u;
        }
        // Mean 1/2 with standard error sqrt(1/12 / n); 5 standard errors.
        assert!((sum / n as f64 - 0.5).abs() < 5.0 * (1.0 / 12.0 / n as f64).sqrt());
        // Each bin holds n/10 with standard deviation sqrt(n p (1-p)) = 95.
        for b in bins {
            assert!((b as f64 - 10_000.0).abs() < 5.0 * 95.0, "bins {bins:?}");
        }
    }

    #[test]
    fn below_stays_in_range_and_hits_every_value() {
        let mut g = SplitMix64::new(3);
        let mut seen = [false; 7];
        for _ in 0..1000 {
            let k = g.below(7) as usize;
            seen[k] = true;
        }
        assert!(seen.iter().all(|&s| s));
        assert_eq!(g.below(1), 0);
    }

    #[test]
    fn normal_draws_have_zero_mean_and_unit_variance() {
        let mut g = SplitMix64::new(11);
        let n = 100_000;
        let xs: Vec<f64> = (0..n).map(|_| standard_normal(&mut g)).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        assert!(mean.abs() < 5.0 / (n as f64).sqrt(), "mean {mean}");
        // The variance estimate has standard error sqrt(2/n).
        assert!(
            (var - 1.0).abs() < 5.0 * (2.0 / n as f64).sqrt(),
            "var {var}"
        );
        assert!(xs.iter().all(|x| x.is_finite()));
    }

    #[test]
    fn stream_seeds_depend_on_seed_and_name() {
        assert_eq!(stream_seed(1, "ax"), stream_seed(1, "ax"));
        assert_ne!(stream_seed(1, "ax"), stream_seed(1, "ay"));
        assert_ne!(stream_seed(1, "ax"), stream_seed(2, "ax"));
    }
}
