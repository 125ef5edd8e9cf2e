//! What a hidden-size scan trains: the jobs, their seeds, and how shards split them.
//!
//! A scan is the cartesian product of estimators, hidden sizes `H` and restarts. Its jobs are
//! listed in one canonical order (estimator as given, then `H` ascending, then restart
//! ascending); that order fixes the shard partition and the row order of every results table,
//! so a sharded or resumed scan writes the same table as one uninterrupted run.
//!
//! Seeds do not depend on the order, the shard or on what was trained before: the seed of a job
//! is a hash of `(base seed, estimator name, H, restart)` ([`job_seed`]).

use serde::{Deserialize, Serialize};
use std::fmt;

/// A hidden-size list, a shard or a plan that cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PlanError {
    /// A `--hidden` item that is neither `N`, `A..B` nor `A..B:STEP`.
    #[error("hidden sizes {text:?}: item {item:?} is not N, A..B or A..B:STEP (e.g. `1..60`, `19,40`, `1..60:5`)")]
    HiddenSyntax {
        /// The whole specification.
        text: String,
        /// The offending item.
        item: String,
    },
    /// A size or range that is empty, zero, descending or above the layout's maximum.
    #[error("hidden sizes {text:?}: {why}")]
    HiddenRange {
        /// The whole specification.
        text: String,
        /// What is wrong with it.
        why: String,
    },
    /// A `--shard` that is not `i/n` with `1 <= i <= n`.
    #[error("shard {0:?} is not i/n with 1 <= i <= n (e.g. `--shard 2/8`)")]
    Shard(String),
    /// No estimators.
    #[error("a scan needs at least one estimator")]
    NoEstimators,
    /// An estimator listed twice.
    #[error("estimator {0:?} is listed twice")]
    DuplicateEstimator(String),
    /// An estimator name that cannot be a CSV field or a file name.
    #[error("estimator name {0:?} must be non-empty and use only letters, digits, '_' and '-'")]
    EstimatorName(String),
    /// Zero restarts.
    #[error("a scan needs at least one restart per hidden size (--restarts 1 or more)")]
    NoRestarts,
}

/// Parses a hidden-size list: comma-separated items, each `N`, `A..B` (inclusive, as in the
/// paper's "range scan up to 60 neurons") or `A..B:STEP`; `A..=B` is accepted as a synonym.
/// The result is sorted and free of duplicates.
///
/// ```
/// use vestim::experiments::scan::parse_hidden;
/// assert_eq!(parse_hidden("1..4").unwrap(), vec![1, 2, 3, 4]);
/// assert_eq!(parse_hidden("40,19,1..10:5").unwrap(), vec![1, 6, 19, 40]);
/// ```
pub fn parse_hidden(text: &str) -> Result<Vec<usize>, PlanError> {
    let syntax = |item: &str| PlanError::HiddenSyntax {
        text: text.to_string(),
        item: item.to_string(),
    };
    let range = |why: String| PlanError::HiddenRange {
        text: text.to_string(),
        why,
    };
    let number = |s: &str, item: &str| s.trim().parse::<usize>().map_err(|_| syntax(item));
    let mut out = Vec::new();
    for item in text.split(',') {
        let item = item.trim();
        if item.is_empty() {
            return Err(syntax(item));
        }
        if let Some((a, rest)) = item.split_once("..") {
            let rest = rest.strip_prefix('=').unwrap_or(rest);
            let (b, step) = match rest.split_once(':') {
                Some((b, s)) => (b, number(s, item)?),
                None => (rest, 1),
            };
            let (a, b) = (number(a, item)?, number(b, item)?);
            if step == 0 {
                return Err(range(format!("{item:?} has step 0")));
            }
            if a > b {
                return Err(range(format!("{item:?} runs downwards; write {b}..{a}")));
            }
            // Bounded before the range is expanded (`1..18446744073709551615` must not allocate).
            if b > crate::nn::layout::MAX_HIDDEN {
                return Err(range(format!(
                    "{b} hidden units is above the maximum of {}",
                    crate::nn::layout::MAX_HIDDEN
                )));
            }
            out.extend((a..=b).step_by(step));
        } else {
            out.push(number(item, item)?);
        }
    }
    out.sort_unstable();
    out.dedup();
    if out.first() == Some(&0) {
        return Err(range("a network needs at least 1 hidden unit".into()));
    }
    if let Some(&h) = out.last().filter(|&&h| h > crate::nn::layout::MAX_HIDDEN) {
        return Err(range(format!(
            "{h} hidden units is above the maximum of {}",
            crate::nn::layout::MAX_HIDDEN
        )));
    }
    Ok(out)
}

/// One of `count` disjoint parts of a scan (`--shard index/count`, 1-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Shard {
    /// Which part, `1..=count`.
    pub index: usize,
    /// How many parts.
    pub count: usize,
}

impl Shard {
    /// The whole scan (shard 1/1).
    pub const WHOLE: Shard = Shard { index: 1, count: 1 };

    /// A validated shard.
    pub fn new(index: usize, count: usize) -> Result<Self, PlanError> {
        if count == 0 || index == 0 || index > count {
            return Err(PlanError::Shard(format!("{index}/{count}")));
        }
        Ok(Self { index, count })
    }

    /// Parses `i/n`.
    pub fn parse(text: &str) -> Result<Self, PlanError> {
        let bad = || PlanError::Shard(text.to_string());
        let (i, n) = text.trim().split_once('/').ok_or_else(bad)?;
        let i = i.trim().parse().map_err(|_| bad())?;
        let n = n.trim().parse().map_err(|_| bad())?;
        Self::new(i, n).map_err(|_| bad())
    }

    /// Whether this is the whole scan.
    pub fn is_whole(&self) -> bool {
        self.count == 1
    }

    /// Whether the job at canonical position `position` belongs to this shard: positions are
    /// dealt round-robin, so every shard gets every hidden size in turn and the shards' work is
    /// balanced although a network's cost grows with `H`.
    pub fn owns(&self, position: usize) -> bool {
        position % self.count == self.index - 1
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// The identity of one scan job: which estimator, how many hidden units, which restart.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct JobKey {
    /// Estimator name (e.g. `fz_rl`).
    pub estimator: String,
    /// Hidden units `H`.
    pub hidden: usize,
    /// Restart index, `0..restarts`.
    pub restart: usize,
}

impl fmt::Display for JobKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} H={} restart {}",
            self.estimator, self.hidden, self.restart
        )
    }
}

/// One network to train: its key, its seed and its place in the canonical order.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Job {
    /// What it is.
    pub key: JobKey,
    /// Seed of its initial weights (and of anything else random in its training).
    pub seed: u64,
    /// Position in the plan's canonical order.
    pub position: usize,
}

/// A whole scan: estimators x hidden sizes x restarts, with a base seed.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ScanPlan {
    /// Estimator names, in the order given (the table keeps it).
    pub estimators: Vec<String>,
    /// Hidden sizes, ascending, without duplicates.
    pub hidden: Vec<usize>,
    /// Restarts per (estimator, H).
    pub restarts: usize,
    /// Base seed; each job's seed is derived from it by [`job_seed`].
    pub seed: u64,
}

impl ScanPlan {
    /// A validated plan; `hidden` is sorted and deduplicated.
    pub fn new(
        estimators: Vec<String>,
        mut hidden: Vec<usize>,
        restarts: usize,
        seed: u64,
    ) -> Result<Self, PlanError> {
        if estimators.is_empty() {
            return Err(PlanError::NoEstimators);
        }
        for (k, e) in estimators.iter().enumerate() {
            let ok = !e.is_empty()
                && e.chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
            if !ok {
                return Err(PlanError::EstimatorName(e.clone()));
            }
            if estimators[..k].contains(e) {
                return Err(PlanError::DuplicateEstimator(e.clone()));
            }
        }
        hidden.sort_unstable();
        hidden.dedup();
        let text = format!("{hidden:?}");
        if hidden.is_empty() {
            return Err(PlanError::HiddenRange {
                text,
                why: "no hidden sizes".into(),
            });
        }
        if hidden[0] == 0 || hidden[hidden.len() - 1] > crate::nn::layout::MAX_HIDDEN {
            return Err(PlanError::HiddenRange {
                text,
                why: format!("sizes must lie in 1..={}", crate::nn::layout::MAX_HIDDEN),
            });
        }
        if restarts == 0 {
            return Err(PlanError::NoRestarts);
        }
        Ok(Self {
            estimators,
            hidden,
            restarts,
            seed,
        })
    }

    /// Number of jobs in the whole plan.
    pub fn len(&self) -> usize {
        self.estimators.len() * self.hidden.len() * self.restarts
    }

    /// Never true for a validated plan.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Every job, in canonical order (estimator as listed, then `H`, then restart).
    pub fn jobs(&self) -> Vec<Job> {
        let mut out = Vec::with_capacity(self.len());
        for e in &self.estimators {
            for &h in &self.hidden {
                for r in 0..self.restarts {
                    out.push(Job {
                        seed: job_seed(self.seed, e, h, r),
                        key: JobKey {
                            estimator: e.clone(),
                            hidden: h,
                            restart: r,
                        },
                        position: out.len(),
                    });
                }
            }
        }
        out
    }

    /// The jobs of one shard, in canonical order.
    pub fn shard_jobs(&self, shard: Shard) -> Vec<Job> {
        self.jobs()
            .into_iter()
            .filter(|j| shard.owns(j.position))
            .collect()
    }

    /// Canonical position of a key, or `None` when the key is not part of this plan.
    pub fn position(&self, key: &JobKey) -> Option<usize> {
        let e = self.estimators.iter().position(|e| *e == key.estimator)?;
        let h = self.hidden.iter().position(|&h| h == key.hidden)?;
        (key.restart < self.restarts)
            .then(|| (e * self.hidden.len() + h) * self.restarts + key.restart)
    }
}

/// The seed of one job: a hash of `(base, estimator, hidden, restart)`.
///
/// The estimator name is hashed with FNV-1a (Fowler, Noll and Vo), and the four parts are
/// combined through the SplitMix64 finaliser (Steele, Lea and Flood 2014), so seeds of
/// neighbouring jobs are unrelated and do not depend on anything but the job itself.
pub fn job_seed(base: u64, estimator: &str, hidden: usize, restart: usize) -> u64 {
    let mut fnv: u64 = 0xcbf2_9ce4_8422_2325;
    for b in estimator.bytes() {
        fnv ^= u64::from(b);
        fnv = fnv.wrapping_mul(0x0000_0100_0000_01b3);
    }
    let mut h = mix(base);
    for part in [fnv, hidden as u64, restart as u64] {
        h = mix(h ^ part);
    }
    h
}

/// The SplitMix64 output function applied to `z + golden gamma`.
fn mix(z: u64) -> u64 {
    let mut z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    fn plan() -> ScanPlan {
        ScanPlan::new(
            vec!["fz_rl".into(), "yaw_rate".into()],
            (1..=7).collect(),
            3,
            42,
        )
        .unwrap()
    }

    #[test]
    fn hidden_lists_parse_ranges_steps_and_lists() {
        assert_eq!(parse_hidden("1..60").unwrap(), (1..=60).collect::<Vec<_>>());
        assert_eq!(parse_hidden("1..=3").unwrap(), vec![1, 2, 3]);
        assert_eq!(parse_hidden(" 5 , 2..3 ").unwrap(), vec![2, 3, 5]);
        assert_eq!(parse_hidden("1..10:4").unwrap(), vec![1, 5, 9]);
        assert_eq!(parse_hidden("19,19,40").unwrap(), vec![19, 40]);
    }

    #[test]
    fn bad_hidden_lists_are_refused_with_the_item() {
        for bad in [
            "", "a", "1..", "..4", "3..1", "0..4", "1..4:0", "2000", "1,,2",
        ] {
            assert!(parse_hidden(bad).is_err(), "{bad:?} accepted");
        }
        let e = parse_hidden("1..4,x").unwrap_err().to_string();
        assert!(e.contains("\"x\""), "{e}");
    }

    #[test]
    fn shards_parse_and_refuse_impossible_ones() {
        assert_eq!(Shard::parse("2/8").unwrap(), Shard { index: 2, count: 8 });
        for bad in ["0/3", "4/3", "1/0", "1", "a/b", "1/2/3"] {
            assert!(Shard::parse(bad).is_err(), "{bad:?} accepted");
        }
    }

    #[test]
    fn jobs_follow_the_canonical_order_and_positions_invert() {
        let p = plan();
        let jobs = p.jobs();
        assert_eq!(jobs.len(), p.len());
        for (k, j) in jobs.iter().enumerate() {
            assert_eq!(j.position, k);
            assert_eq!(p.position(&j.key), Some(k));
        }
        for w in jobs.windows(2) {
            let (a, b) = (&w[0].key, &w[1].key);
            let ea = p.estimators.iter().position(|e| *e == a.estimator);
            let eb = p.estimators.iter().position(|e| *e == b.estimator);
            assert!((ea, a.hidden, a.restart) < (eb, b.hidden, b.restart));
        }
        let foreign = JobKey {
            estimator: "beta".into(),
            hidden: 1,
            restart: 0,
        };
        assert_eq!(p.position(&foreign), None);
    }

    #[test]
    fn every_shard_count_partitions_the_jobs_exactly_once() {
        let p = plan();
        let all: HashSet<JobKey> = p.jobs().into_iter().map(|j| j.key).collect();
        for n in 1..=(p.len() + 2) {
            let mut seen = HashSet::new();
            for i in 1..=n {
                for j in p.shard_jobs(Shard::new(i, n).unwrap()) {
                    assert!(seen.insert(j.key.clone()), "{} in two shards of {n}", j.key);
                }
            }
            assert_eq!(seen, all, "shards of {n} miss jobs");
        }
    }

    #[test]
    fn shards_are_balanced_within_one_job() {
        let p = plan();
        for n in 1..=10 {
            let sizes: Vec<usize> = (1..=n)
                .map(|i| p.shard_jobs(Shard::new(i, n).unwrap()).len())
                .collect();
            let (lo, hi) = (sizes.iter().min().unwrap(), sizes.iter().max().unwrap());
            assert!(hi - lo <= 1, "{sizes:?}");
        }
    }

    #[test]
    fn seeds_depend_on_the_job_only_and_differ_between_jobs() {
        let p = plan();
        let seeds: HashSet<u64> = p.jobs().iter().map(|j| j.seed).collect();
        assert_eq!(seeds.len(), p.len(), "seed collision");
        // The same job in a larger plan, or in a shard, keeps its seed.
        let bigger = ScanPlan::new(
            vec!["beta".into(), "yaw_rate".into(), "fz_rl".into()],
            (1..=60).collect(),
            5,
            42,
        )
        .unwrap();
        let by_key: std::collections::HashMap<JobKey, u64> =
            bigger.jobs().into_iter().map(|j| (j.key, j.seed)).collect();
        for j in p.shard_jobs(Shard::new(2, 3).unwrap()) {
            assert_eq!(by_key[&j.key], j.seed);
        }
        assert_ne!(job_seed(42, "fz_rl", 1, 0), job_seed(43, "fz_rl", 1, 0));
        assert_ne!(job_seed(42, "fz_rl", 1, 0), job_seed(42, "fz_rr", 1, 0));
    }

    #[test]
    fn invalid_plans_are_refused() {
        assert!(ScanPlan::new(vec![], vec![1], 1, 0).is_err());
        assert!(ScanPlan::new(vec!["a".into(), "a".into()], vec![1], 1, 0).is_err());
        assert!(ScanPlan::new(vec!["a b".into()], vec![1], 1, 0).is_err());
        assert!(ScanPlan::new(vec!["a".into()], vec![], 1, 0).is_err());
        assert!(ScanPlan::new(vec!["a".into()], vec![0, 1], 1, 0).is_err());
        assert!(ScanPlan::new(vec!["a".into()], vec![1], 0, 0).is_err());
    }
}
