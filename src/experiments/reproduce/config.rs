//! What a reproduction runs: the quick default and the full study.

use crate::data::noise::NoiseKind;
use crate::estimators::spec::{ArchChoice, ArchPlan};
use crate::estimators::train::TrainConfig;
use crate::experiments::robustness::SweepSpec;
use crate::experiments::training_set::TrainingSet;

/// The estimator shown for each family in per-family figures and scans (the wheels the paper
/// shows: rear left for Fz, front left otherwise).
pub const FAMILY_REPRESENTATIVES: [&str; 5] = ["fz_rl", "fy_fl", "slip_fl", "yaw_rate", "beta"];

/// What to run.
#[derive(Debug, Clone, PartialEq)]
pub struct ReproduceConfig {
    /// Master seed of every random draw but the estimators' training (the noise, the scan).
    pub seed: u64,
    /// The estimators' training seeds: every figure is the median over them, with its range.
    /// All seeds' networks train in one batch.
    pub seeds: Vec<u64>,
    /// Estimators to train (catalogue names); empty trains the whole catalogue.
    pub estimators: Vec<String>,
    /// Most BFGS epochs of the main estimators.
    pub epochs: usize,
    /// Restarts of the main estimators (kept as an averaged ensemble).
    pub restarts: usize,
    /// Validation failures in a row that stop a network.
    pub max_fail: usize,
    /// Estimators whose hidden size is scanned (empty: no scan).
    pub scan_estimators: Vec<String>,
    /// Hidden sizes scanned.
    pub scan_hidden: Vec<usize>,
    /// Restarts per scanned size.
    pub scan_restarts: usize,
    /// Most epochs of a scanned network.
    pub scan_epochs: usize,
    /// Validation failures in a row that stop a scanned network
    /// ([`crate::experiments::scan::DEFAULT_MAX_FAIL`], as `vestim scan`).
    pub scan_max_fail: usize,
    /// The noise sweep.
    pub sweep: SweepSpec,
    /// Whether to simulate and evaluate the untrained conditions.
    pub conditions: bool,
    /// The scan's size rule tolerance (0.05: within 5 % of the best median).
    pub tolerance: f64,
    /// Whether this is the full run (for the report's wording).
    pub full: bool,
    /// The best configuration's architectures (Table 3's "best configuration" column, beside
    /// the paper configuration of plain MLPs): `auto` trains plain, cascade, grey-box and
    /// physics candidates from the same starts and keeps per estimator the one that validates
    /// best on the validation blocks and the held-in runs ([`TrainingSet::held_in`]).
    pub best_arch: ArchPlan,
    /// What the estimators are trained on (the paper's set by default).
    pub training_set: TrainingSet,
    /// The other set, trained too and put beside the first in the report's comparison of
    /// training sets (`None`: no comparison).
    pub compare_set: Option<TrainingSet>,
    /// How many of [`Self::seeds`] (the first ones) train the other set; the comparison puts
    /// both sets side by side over these seeds.
    pub compare_seeds: usize,
}

impl ReproduceConfig {
    /// The number of training seeds by default, quick and full.
    pub const DEFAULT_SEEDS: usize = 5;
    /// The seeds the quick run trains the other training set with: the extended set has about
    /// three times the paper's samples (and three times its training time), and three seeds of
    /// it already took the quick run past two minutes on a 2-core machine at load 2.3
    /// (BENCHMARKS.md). `--compare-seeds 5` or `--full` compare over five.
    pub const QUICK_COMPARE_SEEDS: usize = 2;

    /// `k` consecutive seeds from `seed`: `seed, seed + 1, ...` (wrapping at 2^64).
    pub fn consecutive_seeds(seed: u64, k: usize) -> Vec<u64> {
        (0..k as u64).map(|i| seed.wrapping_add(i)).collect()
    }

    /// The quick default: the whole catalogue trained with the library's defaults
    /// ([`TrainConfig::new`]: trainbfg's 1000 epochs, 3 restarts as an ensemble, early stop
    /// after 100 validation failures) over [`Self::DEFAULT_SEEDS`] seeds from `seed`, the noise sweep at every 10 % with one draw per seed, and a scan of every third size
    /// up to 60 plus the paper's (23 sizes, 3 restarts, 500 epochs) of one estimator per
    /// family (BENCHMARKS.md has measured times); trained on the paper's set, with the
    /// extended set trained on the first [`Self::QUICK_COMPARE_SEEDS`] seeds beside it.
    pub fn quick(seed: u64) -> Self {
        let mut scan_hidden: Vec<usize> = (1..=60).step_by(3).collect();
        scan_hidden.extend([19, 37, 40, 53, 60]);
        scan_hidden.sort_unstable();
        scan_hidden.dedup();
        let train = TrainConfig::new(seed);
        Self {
            seed,
            seeds: Self::consecutive_seeds(seed, Self::DEFAULT_SEEDS),
            estimators: Vec::new(),
            epochs: train.epochs,
            restarts: train.restarts,
            max_fail: train.max_fail,
            scan_estimators: FAMILY_REPRESENTATIVES.map(String::from).to_vec(),
            scan_hidden,
            scan_restarts: 3,
            scan_epochs: 500,
            scan_max_fail: crate::experiments::scan::DEFAULT_MAX_FAIL,
            sweep: SweepSpec {
                kinds: NoiseKind::ALL.to_vec(),
                levels: (0..=5).map(|k| k as f64 * 0.1).collect(),
                // One draw per training seed: the median is over 5 (seed, noise) pairs.
                seeds: 1,
                seed,
            },
            conditions: true,
            tolerance: 0.05,
            full: false,
            best_arch: ArchPlan::all(ArchChoice::Auto),
            training_set: TrainingSet::paper(),
            compare_set: Some(TrainingSet::extended()),
            compare_seeds: Self::QUICK_COMPARE_SEEDS,
        }
    }

    /// The complete study: 5 restarts for the main estimators (over the same seeds), the scan of every size 1..60
    /// with 10 restarts and 1000 epochs, the noise sweep at every 5 % with 5 draws, and the
    /// extended training set over every seed.
    pub fn full(seed: u64) -> Self {
        Self {
            compare_seeds: Self::DEFAULT_SEEDS,
            restarts: 5,
            scan_hidden: (1..=60).collect(),
            scan_restarts: 10,
            scan_epochs: 1000,
            sweep: SweepSpec::full(5, seed),
            full: true,
            ..Self::quick(seed)
        }
    }

    /// Trains on `set` and compares it with `other` (or with nothing).
    pub fn with_training_sets(mut self, set: TrainingSet, other: Option<TrainingSet>) -> Self {
        self.training_set = set;
        self.compare_set = other;
        self
    }

    /// The seeds the comparison of training sets runs over: the first
    /// [`Self::compare_seeds`] of [`Self::seeds`] (at least one).
    pub fn comparison_seeds(&self) -> Vec<u64> {
        let k = self.compare_seeds.clamp(1, self.seeds.len().max(1));
        self.seeds.iter().copied().take(k).collect()
    }
}
