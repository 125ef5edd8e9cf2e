//! The random division of samples into training, validation and test parts (MATLAB's
//! `dividerand`), for data without a time order that blocks could follow (`vestim train` on any
//! table). Estimators trained on manoeuvres use the block split of [`super::split`] instead.

use crate::rng::Rng;

use crate::setting::SettingError;

/// Shares of the samples for training, validation and test (MATLAB's `dividerand` ratios).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Division {
    train: f64,
    validation: f64,
    test: f64,
}

impl Default for Division {
    /// 70% training, 15% validation, 15% test (MATLAB's defaults).
    fn default() -> Self {
        Self {
            train: 0.7,
            validation: 0.15,
            test: 0.15,
        }
    }
}

impl Division {
    /// Ratios (not necessarily summing to 1; they are normalised), each finite and `>= 0`,
    /// with a positive training share.
    pub fn new(train: f64, validation: f64, test: f64) -> Result<Self, SettingError> {
        for (name, v) in [
            ("train ratio", train),
            ("validation ratio", validation),
            ("test ratio", test),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(SettingError::new(name, v, "a finite value >= 0"));
            }
        }
        if train <= 0.0 {
            return Err(SettingError::new("train ratio", train, "a value > 0"));
        }
        Ok(Self {
            train,
            validation,
            test,
        })
    }

    /// Everything for training: no early stopping, no test set.
    pub fn all_training() -> Self {
        Self {
            train: 1.0,
            validation: 0.0,
            test: 0.0,
        }
    }

    /// Sample counts `[train, validation, test]` for `n` samples, rounded as `dividerand`
    /// does (validation and test rounded, training the rest), keeping at least one training
    /// sample.
    pub fn counts(&self, n: usize) -> [usize; 3] {
        let total = self.train + self.validation + self.test;
        let mut val = (self.validation / total * n as f64).round() as usize;
        let mut test = (self.test / total * n as f64).round() as usize;
        while val + test >= n && val + test > 0 {
            if test >= val && test > 0 {
                test -= 1;
            } else {
                val -= 1;
            }
        }
        [n - val - test, val, test]
    }
}

/// Sample indices of the three parts.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RandomSplit {
    /// Training samples.
    pub train: Vec<usize>,
    /// Validation samples.
    pub validation: Vec<usize>,
    /// Test samples.
    pub test: Vec<usize>,
}

/// A random division of `0..n` (MATLAB `dividerand`): a seeded permutation cut by
/// [`Division::counts`]; each part is sorted.
pub fn divide_random(n: usize, division: &Division, rng: &mut Rng) -> RandomSplit {
    let [nt, nv, _] = division.counts(n);
    let mut idx: Vec<usize> = (0..n).collect();
    rng.shuffle(&mut idx);
    let mut test = idx.split_off(nt + nv);
    let mut validation = idx.split_off(nt);
    let mut train = idx;
    train.sort_unstable();
    validation.sort_unstable();
    test.sort_unstable();
    RandomSplit {
        train,
        validation,
        test,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_follow_dividerand_and_keep_a_training_sample() {
        let d = Division::default();
        assert_eq!(d.counts(100), [70, 15, 15]);
        // 0.15 * 10 = 1.5 rounds to 2 for validation and test alike.
        assert_eq!(d.counts(10), [6, 2, 2]);
        for n in 1..40 {
            let c = d.counts(n);
            assert_eq!(c.iter().sum::<usize>(), n);
            assert!(c[0] >= 1);
        }
        assert_eq!(Division::all_training().counts(9), [9, 0, 0]);
        assert!(Division::new(0.0, 0.5, 0.5).is_err());
        assert!(Division::new(1.0, -0.1, 0.0).is_err());
    }

    #[test]
    fn the_split_is_a_seeded_partition() {
        let s = divide_random(50, &Division::default(), &mut Rng::seed_from_u64(3));
        let mut all: Vec<usize> = s
            .train
            .iter()
            .chain(&s.validation)
            .chain(&s.test)
            .copied()
            .collect();
        all.sort_unstable();
        assert_eq!(all, (0..50).collect::<Vec<_>>());
        assert_eq!(
            s,
            divide_random(50, &Division::default(), &mut Rng::seed_from_u64(3))
        );
        assert_ne!(
            s,
            divide_random(50, &Division::default(), &mut Rng::seed_from_u64(4))
        );
    }
}
