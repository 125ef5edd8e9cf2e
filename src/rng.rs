//! A small, fast, seeded pseudo-random number generator: every random draw in vestim takes a
//! seed and goes through [`Rng`], so the same seed always gives the same run.
//!
//! [`Rng`] is xoshiro256** (Blackman and Vigna, "Scrambled linear pseudorandom number
//! generators", ACM TOMS 47(4), 2021; reference code <https://prng.di.unimi.it/>), a 256-bit
//! state generator with period 2^256 - 1 that passes BigCrush. Its state is filled from a
//! 64-bit seed by [`SplitMix64`] (Steele, Lea and Flood, "Fast splittable pseudorandom number
//! generators", OOPSLA 2014), as its authors recommend, so that nearby seeds give unrelated
//! streams. Not for cryptography.

/// SplitMix64: a 64-bit state generator, used to expand a seed into a xoshiro state and to
/// derive independent sub-seeds (Steele, Lea and Flood 2014; Vigna's `splitmix64.c`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A generator starting from `seed`.
    pub const fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
}

/// The 64-bit FNV-1a hash of a name (Fowler, Noll, Vo): turns a channel or estimator name
/// into a stream number for [`Rng::for_stream`], so that a named stream's draws do not depend on
/// which other streams exist or in which order they are used.
pub fn name_stream(name: &str) -> u64 {
    let mut h: u64 = 0xCBF2_9CE4_8422_2325;
    for b in name.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01B3);
    }
    h
}

/// The seed of an independent task named `name` under a master `seed`: the first output of
/// [`Rng::for_stream`]`(seed, name_stream(name))`.
pub fn stream_seed(seed: u64, name: &str) -> u64 {
    Rng::for_stream(seed, name_stream(name)).next_u64()
}

/// The seeded generator used everywhere in vestim: xoshiro256** seeded through SplitMix64.
///
/// ```
/// use vestim::rng::Rng;
/// let mut a = Rng::seed_from_u64(7);
/// let mut b = Rng::seed_from_u64(7);
/// assert_eq!(a.next_u64(), b.next_u64());
/// let u = a.uniform(-1.0, 1.0);
/// assert!((-1.0..1.0).contains(&u));
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rng {
    s: [u64; 4],
}

impl Rng {
    /// A generator whose 256-bit state is four SplitMix64 outputs of `seed` (never all zero).
    pub fn seed_from_u64(seed: u64) -> Self {
        let mut sm = SplitMix64::new(seed);
        let s = [sm.next_u64(), sm.next_u64(), sm.next_u64(), sm.next_u64()];
        Self::from_state(s)
    }

    /// A generator with the given raw state; an all-zero state (the one fixed point of
    /// xoshiro) is replaced by the state of seed 0.
    pub fn from_state(s: [u64; 4]) -> Self {
        if s == [0; 4] {
            return Self::seed_from_u64(0);
        }
        Self { s }
    }

    /// An independent generator for sub-task `stream` of the task seeded with `seed`, e.g. the
    /// initial weights of restart `stream`: the same `(seed, stream)` always gives the same
    /// generator, and different streams are unrelated.
    pub fn for_stream(seed: u64, stream: u64) -> Self {
        let mut sm = SplitMix64::new(seed);
        let base = sm.next_u64();
        Self::seed_from_u64(base ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03))
    }

    /// The next 64 random bits (xoshiro256**).
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Advances the state by 2^128 draws (the reference `jump`), giving a non-overlapping
    /// sub-sequence for parallel streams.
    pub fn jump(&mut self) {
        const JUMP: [u64; 4] = [
            0x180E_C6D3_3CFD_0ABA,
            0xD5A6_1266_F0C9_392C,
            0xA958_2618_E03F_C9AA,
            0x39AB_DC45_29B1_661C,
        ];
        let mut acc = [0u64; 4];
        for word in JUMP {
            for b in 0..64 {
                if word & (1u64 << b) != 0 {
                    for (a, s) in acc.iter_mut().zip(self.s.iter()) {
                        *a ^= *s;
                    }
                }
                self.next_u64();
            }
        }
        self.s = acc;
    }

    /// A uniform draw from `[0, 1)` with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A uniform draw from `[lo, hi)` (`lo` when `lo == hi`).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        let u = self.next_f64();
        let v = lo + (hi - lo) * u;
        // Rounding may land exactly on `hi`; keep the interval half-open.
        if v >= hi && hi > lo {
            lo.max(hi - (hi - lo) * f64::EPSILON)
        } else {
            v
        }
    }

    /// A uniform integer in `0..n` without modulo bias (Lemire 2019, "Fast random integer
    /// generation in an interval", ACM TOMACS 29(1)). Returns 0 when `n` is 0.
    pub fn below(&mut self, n: u64) -> u64 {
        if n == 0 {
            return 0;
        }
        let mut m = u128::from(self.next_u64()) * u128::from(n);
        let mut low = m as u64;
        if low < n {
            let threshold = n.wrapping_neg() % n;
            while low < threshold {
                m = u128::from(self.next_u64()) * u128::from(n);
                low = m as u64;
            }
        }
        (m >> 64) as u64
    }

    /// A standard normal draw (Marsaglia's polar method; Marsaglia and Bray 1964).
    pub fn normal(&mut self) -> f64 {
        loop {
            let u = 2.0 * self.next_f64() - 1.0;
            let v = 2.0 * self.next_f64() - 1.0;
            let s = u * u + v * v;
            if s > 0.0 && s < 1.0 {
                return u * (-2.0 * s.ln() / s).sqrt();
            }
        }
    }

    /// Shuffles `items` in place (Fisher-Yates, Knuth's Algorithm P).
    pub fn shuffle<T>(&mut self, items: &mut [T]) {
        for i in (1..items.len()).rev() {
            let j = self.below(i as u64 + 1) as usize;
            items.swap(i, j);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Straight transcription of Vigna's reference `splitmix64.c` and `xoshiro256starstar.c`
    /// written with plain `u64` arithmetic in a different style, to cross-check the
    /// implementation above on many draws.
    fn reference_stream(seed: u64, n: usize) -> Vec<u64> {
        let mut x = seed;
        let mut splitmix = || {
            x = x.wrapping_add(0x9e3779b97f4a7c15);
            let mut z = x;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58476d1ce4e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d049bb133111eb);
            z ^ (z >> 31)
        };
        let (mut s0, mut s1, mut s2, mut s3) = (splitmix(), splitmix(), splitmix(), splitmix());
        (0..n)
            .map(|_| {
                let r = (s1.wrapping_mul(5)).rotate_left(7).wrapping_mul(9);
                let t = s1 << 17;
                s2 ^= s0;
                s3 ^= s1;
                s1 ^= s2;
                s0 ^= s3;
                s2 ^= t;
                s3 = s3.rotate_left(45);
                r
            })
            .collect()
    }

    #[test]
    fn first_output_of_state_1234_is_the_hand_computed_value() {
        // rotl(2 * 5, 7) * 9 = 1280 * 9.
        let mut r = Rng::from_state([1, 2, 3, 4]);
        assert_eq!(r.next_u64(), 11520);
    }

    #[test]
    fn matches_the_reference_algorithm() {
        for seed in [0, 1, 42, u64::MAX] {
            let mut r = Rng::seed_from_u64(seed);
            let ours: Vec<u64> = (0..1000).map(|_| r.next_u64()).collect();
            assert_eq!(ours, reference_stream(seed, 1000));
        }
    }

    #[test]
    fn same_seed_same_stream_different_seed_different_stream() {
        let a: Vec<u64> = {
            let mut r = Rng::seed_from_u64(5);
            (0..64).map(|_| r.next_u64()).collect()
        };
        let b: Vec<u64> = {
            let mut r = Rng::seed_from_u64(5);
            (0..64).map(|_| r.next_u64()).collect()
        };
        let c: Vec<u64> = {
            let mut r = Rng::seed_from_u64(6);
            (0..64).map(|_| r.next_u64()).collect()
        };
        assert_eq!(a, b);
        assert!(a.iter().zip(&c).all(|(x, y)| x != y));
        let mut s1 = Rng::for_stream(5, 1);
        let mut s2 = Rng::for_stream(5, 2);
        assert_ne!(s1.next_u64(), s2.next_u64());
        assert_eq!(Rng::for_stream(9, 3), Rng::for_stream(9, 3));
    }

    #[test]
    fn zero_state_is_replaced() {
        let mut r = Rng::from_state([0; 4]);
        assert_ne!(r.next_u64() | r.next_u64(), 0);
    }

    #[test]
    fn jump_moves_to_an_unrelated_part_of_the_stream() {
        let mut a = Rng::seed_from_u64(3);
        let mut b = a.clone();
        b.jump();
        let xs: Vec<u64> = (0..100).map(|_| a.next_u64()).collect();
        let ys: Vec<u64> = (0..100).map(|_| b.next_u64()).collect();
        assert!(xs.iter().all(|x| !ys.contains(x)));
    }

    #[test]
    fn uniform_draws_have_the_moments_of_the_uniform_law() {
        let mut r = Rng::seed_from_u64(11);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| r.next_f64()).collect();
        assert!(xs.iter().all(|&x| (0.0..1.0).contains(&x)));
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        // Standard error of the mean is sqrt(1/12/n) ~ 6.5e-4; allow 5 sigma.
        assert!(
            (mean - 0.5).abs() < 5.0 * (1.0 / 12.0 / n as f64).sqrt(),
            "mean {mean}"
        );
        assert!((var - 1.0 / 12.0).abs() < 2e-3, "variance {var}");
        for _ in 0..1000 {
            let v = r.uniform(-2.0, 3.0);
            assert!((-2.0..3.0).contains(&v));
        }
        assert_eq!(r.uniform(1.5, 1.5), 1.5);
    }

    #[test]
    fn below_is_in_range_and_unbiased() {
        let mut r = Rng::seed_from_u64(12);
        let k = 7u64;
        let n = 70_000;
        let mut counts = [0usize; 7];
        for _ in 0..n {
            let v = r.below(k);
            assert!(v < k);
            counts[v as usize] += 1;
        }
        // Chi-square with 6 degrees of freedom; 22.46 is its 0.999 quantile.
        let expected = n as f64 / k as f64;
        let chi2: f64 = counts
            .iter()
            .map(|&c| (c as f64 - expected).powi(2) / expected)
            .sum();
        assert!(chi2 < 22.46, "chi2 {chi2}, counts {counts:?}");
        assert_eq!(r.below(0), 0);
        assert_eq!(r.below(1), 0);
    }

    #[test]
    fn normal_draws_have_zero_mean_unit_variance() {
        let mut r = Rng::seed_from_u64(13);
        let n = 100_000;
        let xs: Vec<f64> = (0..n).map(|_| r.normal()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 5.0 / (n as f64).sqrt(), "mean {mean}");
        assert!((var - 1.0).abs() < 0.02, "variance {var}");
    }

    #[test]
    fn shuffle_is_a_permutation() {
        let mut r = Rng::seed_from_u64(14);
        let mut v: Vec<usize> = (0..100).collect();
        r.shuffle(&mut v);
        assert_ne!(v, (0..100).collect::<Vec<_>>());
        let mut sorted = v.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..100).collect::<Vec<_>>());
    }
}
