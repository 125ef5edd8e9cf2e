//! The validation split for early stopping: contiguous blocks of time, chosen by a seed.
//!
//! Why blocks and not random samples: the logs are sampled every 10 ms, and neighbouring
//! samples are nearly identical (a car does not change its accelerations in 10 ms). A
//! validation set of randomly drawn samples would sit between training samples that are
//! almost its copies, so the validation error would track the training error and early
//! stopping would never fire when the network starts to overfit. Whole blocks of
//! `block_len` samples (1 s by default) are held out instead, with an optional `guard` of
//! samples dropped from training on each side of a validation block, so the validation
//! error measures how well the network interpolates to stretches of driving it has not seen.
//!
//! The blocks are chosen stratified: the `nb` blocks are cut into `nv` consecutive groups of
//! (nearly) equal size and one block is drawn at random in each group, so validation covers
//! the whole manoeuvre (start, middle, end) and not one lucky stretch.
//!
//! The split works on sample indices `0..n` of one manoeuvre; [`Split::partition`] then
//! sorts any subset (the indices kept by trimming) into its training and validation parts.
//! Split each training manoeuvre separately. The test manoeuvres (double lane change, cease)
//! never enter a split.

use crate::rng::Rng;
use serde::{Deserialize, Serialize};

/// How to split one manoeuvre.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SplitSpec {
    /// Share of blocks held out for validation, in `[0, 1)` (0.15 as MATLAB's default
    /// 70/15/15). Must leave at least one training block.
    pub validation_fraction: f64,
    /// Samples per block (100 = 1 s at the 10 ms log rate). `>= 1`.
    pub block_len: usize,
    /// Samples dropped from training on each side of every validation block.
    pub guard: usize,
    /// Seed of the block choice.
    pub seed: u64,
}

impl SplitSpec {
    /// 15 % validation in blocks of 100 samples, no guard, the given seed.
    pub fn new(seed: u64) -> Self {
        SplitSpec {
            validation_fraction: 0.15,
            block_len: 100,
            guard: 0,
            seed,
        }
    }
}

/// Which samples of a manoeuvre train and which validate.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Split {
    role: Vec<Role>,
}

/// What one sample is used for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// Training.
    Train,
    /// Validation (early stopping).
    Validation,
    /// Neither: a guard sample next to a validation block.
    Guard,
}

/// A split that cannot be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SplitError {
    /// `block_len` is 0.
    #[error("split block length must be at least 1 sample")]
    ZeroBlock,
    /// The validation share is not in `[0, 1)`.
    #[error("validation fraction {fraction} must be in [0, 1) (0.15 holds out 15 % and trains on the rest)")]
    BadFraction {
        /// The share given.
        fraction: f64,
    },
    /// Too few blocks for the share asked.
    #[error(
        "{n} samples make {blocks} blocks of {block_len}, too few to hold out a fraction {fraction} and still train; use shorter blocks or a longer manoeuvre"
    )]
    TooFewBlocks {
        /// Samples in the manoeuvre.
        n: usize,
        /// Blocks they make.
        blocks: usize,
        /// Block length.
        block_len: usize,
        /// The share asked.
        fraction: f64,
    },
    /// An index passed to [`Split::partition`] beyond the split's length.
    #[error("sample index {index} is outside the split's {n} samples; split the same manoeuvre you trimmed")]
    OutOfRange {
        /// The index.
        index: usize,
        /// The split's length.
        n: usize,
    },
}

/// Splits samples `0..n` of one manoeuvre by `spec`.
///
/// The number of validation blocks is `round(share * blocks)`, at least 1 when the share is
/// positive; the last block may be shorter than `block_len`.
pub fn split(n: usize, spec: &SplitSpec) -> Result<Split, SplitError> {
    if spec.block_len == 0 {
        return Err(SplitError::ZeroBlock);
    }
    let fraction = spec.validation_fraction;
    if !(0.0..1.0).contains(&fraction) {
        return Err(SplitError::BadFraction { fraction });
    }
    let mut role = vec![Role::Train; n];
    if fraction == 0.0 || n == 0 {
        return Ok(Split { role });
    }
    let blocks = n.div_ceil(spec.block_len);
    let nv = ((fraction * blocks as f64).round() as usize).max(1);
    if nv >= blocks {
        return Err(SplitError::TooFewBlocks {
            n,
            blocks,
            block_len: spec.block_len,
            fraction,
        });
    }
    let mut rng = Rng::seed_from_u64(spec.seed);
    for g in 0..nv {
        let (first, last) = (g * blocks / nv, (g + 1) * blocks / nv);
        let b = first + rng.below((last - first) as u64) as usize;
        let (start, end) = (b * spec.block_len, ((b + 1) * spec.block_len).min(n));
        for r in &mut role[start.saturating_sub(spec.guard)..(end + spec.guard).min(n)] {
            if *r == Role::Train {
                *r = Role::Guard;
            }
        }
        role[start..end].fill(Role::Validation);
    }
    Ok(Split { role })
}

impl Split {
    /// Number of samples the split covers.
    pub fn len(&self) -> usize {
        self.role.len()
    }

    /// Whether it covers no samples.
    pub fn is_empty(&self) -> bool {
        self.role.is_empty()
    }

    /// The role of sample `i`, `None` beyond the end.
    pub fn role(&self, i: usize) -> Option<Role> {
        self.role.get(i).copied()
    }

    /// All training indices, ascending.
    pub fn train(&self) -> Vec<usize> {
        self.indices(Role::Train)
    }

    /// All validation indices, ascending.
    pub fn validation(&self) -> Vec<usize> {
        self.indices(Role::Validation)
    }

    fn indices(&self, want: Role) -> Vec<usize> {
        (0..self.role.len())
            .filter(|&i| self.role[i] == want)
            .collect()
    }

    /// Sorts `indices` (e.g. the ones trimming kept) into `(train, validation)`, keeping their
    /// order; guard samples go to neither.
    pub fn partition(&self, indices: &[usize]) -> Result<(Vec<usize>, Vec<usize>), SplitError> {
        let (mut train, mut validation) = (Vec::new(), Vec::new());
        for &index in indices {
            match self.role(index) {
                Some(Role::Train) => train.push(index),
                Some(Role::Validation) => validation.push(index),
                Some(Role::Guard) => {}
                None => {
                    return Err(SplitError::OutOfRange {
                        index,
                        n: self.role.len(),
                    })
                }
            }
        }
        Ok((train, validation))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn runs(s: &Split) -> Vec<(Role, usize)> {
        let mut out: Vec<(Role, usize)> = Vec::new();
        for i in 0..s.len() {
            let r = s.role(i).unwrap();
            match out.last_mut() {
                Some((last, len)) if *last == r => *len += 1,
                _ => out.push((r, 1)),
            }
        }
        out
    }

    #[test]
    fn validation_is_made_of_whole_blocks_in_the_asked_share() {
        let spec = SplitSpec {
            validation_fraction: 0.15,
            block_len: 100,
            guard: 0,
            seed: 3,
        };
        let s = split(4000, &spec).unwrap();
        // 40 blocks, 6 of them validation.
        assert_eq!(s.validation().len(), 600);
        assert_eq!(s.train().len(), 3400);
        for (r, len) in runs(&s) {
            if r == Role::Validation {
                assert_eq!(len % 100, 0, "validation runs are whole blocks");
            }
        }
        for i in s.validation() {
            let b = i / 100;
            assert!((b * 100..(b + 1) * 100).all(|j| s.role(j) == Some(Role::Validation)));
        }
    }

    #[test]
    fn validation_blocks_are_spread_over_the_manoeuvre() {
        let spec = SplitSpec {
            validation_fraction: 0.2,
            block_len: 50,
            guard: 0,
            seed: 11,
        };
        let n = 5000;
        let s = split(n, &spec).unwrap();
        // 100 blocks, 20 groups of 5: every fifth of the manoeuvre holds validation samples.
        for q in 0..5 {
            let part = q * n / 5..(q + 1) * n / 5;
            assert!(
                part.clone().any(|i| s.role(i) == Some(Role::Validation)),
                "fifth {q}"
            );
        }
    }

    #[test]
    fn the_seed_chooses_the_blocks_reproducibly() {
        let a = split(3000, &SplitSpec::new(1)).unwrap();
        let b = split(3000, &SplitSpec::new(1)).unwrap();
        assert_eq!(a, b);
        let differs = (2..20).any(|seed| split(3000, &SplitSpec::new(seed)).unwrap() != a);
        assert!(differs);
    }

    #[test]
    fn guards_separate_training_from_validation() {
        let spec = SplitSpec {
            validation_fraction: 0.1,
            block_len: 100,
            guard: 5,
            seed: 2,
        };
        let s = split(2000, &spec).unwrap();
        for i in s.validation() {
            for j in i.saturating_sub(5)..(i + 6).min(2000) {
                assert_ne!(
                    s.role(j),
                    Some(Role::Train),
                    "training sample {j} next to validation {i}"
                );
            }
        }
        let guards = (0..2000)
            .filter(|&i| s.role(i) == Some(Role::Guard))
            .count();
        assert!(guards > 0 && guards <= 2 * 5 * 2);
        assert_eq!(s.train().len() + s.validation().len() + guards, 2000);
    }

    #[test]
    fn partition_sorts_trimmed_indices() {
        let s = split(
            1000,
            &SplitSpec {
                validation_fraction: 0.3,
                block_len: 100,
                guard: 0,
                seed: 5,
            },
        )
        .unwrap();
        let kept: Vec<usize> = (0..1000).step_by(7).collect();
        let (t, v) = s.partition(&kept).unwrap();
        assert_eq!(t.len() + v.len(), kept.len());
        assert!(t.iter().all(|&i| s.role(i) == Some(Role::Train)));
        assert!(v.iter().all(|&i| s.role(i) == Some(Role::Validation)));
        assert_eq!(
            s.partition(&[1000]),
            Err(SplitError::OutOfRange {
                index: 1000,
                n: 1000
            })
        );
    }

    #[test]
    fn impossible_splits_are_refused() {
        let base = SplitSpec::new(0);
        assert_eq!(
            split(
                100,
                &SplitSpec {
                    block_len: 0,
                    ..base
                }
            ),
            Err(SplitError::ZeroBlock)
        );
        for fraction in [1.0, -0.1, f64::NAN] {
            assert!(matches!(
                split(
                    100,
                    &SplitSpec {
                        validation_fraction: fraction,
                        ..base
                    }
                ),
                Err(SplitError::BadFraction { .. })
            ));
        }
        // 150 samples make 2 blocks of 100; 90 % of them would be both.
        assert!(matches!(
            split(
                150,
                &SplitSpec {
                    validation_fraction: 0.9,
                    ..base
                }
            ),
            Err(SplitError::TooFewBlocks { blocks: 2, .. })
        ));
        // One block cannot hold out anything and still train.
        assert!(split(80, &base).is_err());
        // No validation asked: everything trains.
        let all = split(
            80,
            &SplitSpec {
                validation_fraction: 0.0,
                ..base
            },
        )
        .unwrap();
        assert_eq!(all.train().len(), 80);
    }
}
