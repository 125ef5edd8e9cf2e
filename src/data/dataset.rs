//! Each estimator's inputs and target, assembled from logs.
//!
//! For one [`Recipe`] (an estimator's, [`crate::estimators::spec::EstimatorSpec::recipe`]) and one log (a simulated manoeuvre or any CSV with vestim's channel
//! names), [`extract`] computes the input features, reads the target, and keeps the rows that
//! pass the recipe's [`SampleFilter`](crate::data::recipe::SampleFilter) (e.g. the lateral-force networks only while turning).
//! [`build`] does this for every training manoeuvre and then, per manoeuvre:
//!
//! 1. trims monotone or redundant stretches ([`crate::data::trim`], the paper's §3.1) among the
//!    filtered rows;
//! 2. splits the manoeuvre into training and validation blocks ([`crate::data::split`]) and
//!    sorts the kept rows into them;
//!
//! and concatenates the manoeuvres into one training and one validation set with a
//! [`DatasetReport`] of how many samples survived each step. Test manoeuvres (double lane
//! change, cease) are never passed to [`build`]; they go through [`extract`] alone.
//!
//! Pure: no files, no printing. The label of a log (its file path or e.g. "simulated slalom")
//! is carried only to name it in errors.

use crate::data::features::{self, FeatureError};
use crate::data::recipe::Recipe;
use crate::data::set::{Part, TrainingSet};
use crate::data::split::{self, SplitError, SplitSpec};
use crate::data::trim::{self, TrimError, TrimRule};
use crate::log::Log;
use crate::nn::model::Channel;
use serde::{Deserialize, Serialize};

/// A log and what to call it in messages.
#[derive(Debug, Clone, Copy)]
pub struct LabelledLog<'a> {
    /// A file path or a description ("simulated slalom").
    pub label: &'a str,
    /// The log.
    pub log: &'a Log,
}

/// An estimator's data that cannot be assembled.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DatasetError {
    /// A channel is missing, or a difference mixes units.
    #[error("estimator {estimator}: {source}")]
    Feature {
        /// The estimator.
        estimator: String,
        /// What went wrong.
        #[source]
        source: Box<FeatureError>,
    },
    /// A NaN or infinite value in a channel the estimator reads.
    #[error("{source_label}: estimator {estimator}: {what} is {value} in row {row} (t = {t}); clean or drop that row")]
    NonFinite {
        /// The log.
        source_label: String,
        /// The estimator.
        estimator: String,
        /// The input or target.
        what: String,
        /// Row index (0-based, after the header).
        row: usize,
        /// The time of that row, NaN if the log has no `t`.
        t: f64,
        /// The value.
        value: f64,
    },
    /// No row passes the estimator's sample filter.
    #[error("{source_label}: estimator {estimator} keeps no sample of {total}: it uses {filter}; the manoeuvre never meets that condition")]
    NoSamples {
        /// The log.
        source_label: String,
        /// The estimator.
        estimator: String,
        /// Rows in the log.
        total: usize,
        /// The filter, described.
        filter: String,
    },
    /// Trimming refused the data or the rule.
    #[error("{source_label}: estimator {estimator}: trimming failed: {source}")]
    Trim {
        /// The log.
        source_label: String,
        /// The estimator.
        estimator: String,
        /// Why.
        #[source]
        source: TrimError,
    },
    /// The validation split could not be made.
    #[error("{source_label}: estimator {estimator}: validation split failed: {source}")]
    Split {
        /// The log.
        source_label: String,
        /// The estimator.
        estimator: String,
        /// Why.
        #[source]
        source: SplitError,
    },
    /// No training manoeuvre given.
    #[error("estimator {estimator}: no training logs given")]
    NoLogs {
        /// The estimator.
        estimator: String,
    },
    /// Trimming and splitting left no training or no validation sample.
    #[error("estimator {estimator}: after trimming and splitting {train} training and {validation} validation samples remain; lower the trim thresholds or the validation fraction, or use longer manoeuvres")]
    TooFew {
        /// The estimator.
        estimator: String,
        /// Training samples left.
        train: usize,
        /// Validation samples left.
        validation: usize,
    },
}

/// An estimator's rows of one log: the filtered inputs and target.
#[derive(Debug, Clone, PartialEq)]
pub struct Extracted {
    /// One column per input feature (the spec's order), one value per kept row.
    pub inputs: Vec<Vec<f64>>,
    /// The target, one value per kept row.
    pub target: Vec<f64>,
    /// Indices of the kept rows in the log, ascending.
    pub rows: Vec<usize>,
    /// Rows in the log.
    pub total: usize,
}

impl Extracted {
    /// Number of kept rows.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether no row was kept.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The kept rows' inputs, sample-major (`x[n * inputs + i]`), as the engines take them.
    pub fn sample_major(&self) -> Vec<f64> {
        sample_major(&self.inputs)
    }
}

/// Columns (one per input) to a sample-major vector.
pub fn sample_major(columns: &[Vec<f64>]) -> Vec<f64> {
    let n = columns.first().map_or(0, Vec::len);
    let mut x = Vec::with_capacity(n * columns.len());
    for r in 0..n {
        for c in columns {
            x.push(c[r]);
        }
    }
    x
}

/// The rows of `log` that `filter` keeps (all rows for [`SampleFilter::All`](crate::data::recipe::SampleFilter::All)).
pub fn filter_rows<'r>(
    recipe: impl Into<Recipe<'r>>,
    log: LabelledLog<'_>,
) -> Result<Vec<usize>, DatasetError> {
    let spec = recipe.into();
    let total = log.log.len();
    let Some(channel) = spec.filter.channel() else {
        return Ok((0..total).collect());
    };
    let feature = features::Feature::channel(channel);
    let col = features::column(log.log, channel, &feature, log.label).map_err(|source| {
        DatasetError::Feature {
            estimator: spec.name.to_string(),
            source: Box::new(source),
        }
    })?;
    Ok((0..total).filter(|&r| spec.filter.keeps(col[r])).collect())
}

/// The estimator's inputs and target over the rows of `log` that its filter keeps.
///
/// Errors name the estimator, the log and the channel (missing) or row (non-finite).
pub fn extract<'r>(
    recipe: impl Into<Recipe<'r>>,
    log: LabelledLog<'_>,
) -> Result<Extracted, DatasetError> {
    let spec = recipe.into();
    let total = log.log.len();
    let feature_err = |source| DatasetError::Feature {
        estimator: spec.name.to_string(),
        source: Box::new(source),
    };
    // Read every column first, so a missing channel is reported before anything else.
    let full: Vec<Vec<f64>> = spec
        .inputs
        .iter()
        .map(|f| f.evaluate(log.log, log.label))
        .collect::<Result<_, _>>()
        .map_err(feature_err)?;
    let target_feature = features::Feature::channel(spec.target);
    let target =
        features::column(log.log, spec.target, &target_feature, log.label).map_err(feature_err)?;
    let rows = filter_rows(spec, log)?;
    if rows.is_empty() {
        return Err(DatasetError::NoSamples {
            source_label: log.label.into(),
            estimator: spec.name.to_string(),
            total,
            filter: spec.filter.describe(),
        });
    }
    let time = log.log.column("t").ok();
    let non_finite = |what: String, row: usize, value: f64| DatasetError::NonFinite {
        source_label: log.label.into(),
        estimator: spec.name.to_string(),
        what,
        row,
        t: time.map_or(f64::NAN, |t| t[row]),
        value,
    };
    let mut inputs: Vec<Vec<f64>> = vec![Vec::with_capacity(rows.len()); full.len()];
    let mut y = Vec::with_capacity(rows.len());
    for &r in &rows {
        for (k, col) in full.iter().enumerate() {
            let v = col[r];
            if !v.is_finite() {
                return Err(non_finite(format!("input {}", spec.inputs[k]), r, v));
            }
            inputs[k].push(v);
        }
        let v = target[r];
        if !v.is_finite() {
            return Err(non_finite(format!("target {}", spec.target), r, v));
        }
        y.push(v);
    }
    Ok(Extracted {
        inputs,
        target: y,
        rows,
        total,
    })
}

/// How training data is trimmed and split.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DatasetConfig {
    /// The trimming rule; `None` keeps every filtered sample.
    pub trim: Option<TrimRule>,
    /// The validation split of each training manoeuvre (its seed is mixed with the
    /// manoeuvre's position so that manoeuvres get different blocks).
    pub split: SplitSpec,
}

impl DatasetConfig {
    /// The data module's default trim rule and a 15 % split in 1 s blocks, seeded.
    pub fn new(seed: u64) -> Self {
        DatasetConfig {
            trim: Some(TrimRule::default()),
            split: SplitSpec::new(seed),
        }
    }
}

/// What happened to one manoeuvre's samples on the way into the training data.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ManoeuvreReport {
    /// The log's label.
    pub label: String,
    /// Rows in the log.
    pub total: usize,
    /// Rows that passed the estimator's sample filter.
    pub filtered: usize,
    /// Of those, kept by trimming.
    pub kept: usize,
    /// Of those, in training blocks.
    pub train: usize,
    /// Of those, in validation blocks.
    pub validation: usize,
}

/// Sample counts of one estimator's training data, per manoeuvre.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct DatasetReport {
    /// The estimator.
    pub estimator: String,
    /// One entry per training manoeuvre, in the order given.
    pub manoeuvres: Vec<ManoeuvreReport>,
}

impl DatasetReport {
    /// Sum over manoeuvres of `(total, filtered, kept, train, validation)`.
    pub fn totals(&self) -> (usize, usize, usize, usize, usize) {
        self.manoeuvres.iter().fold((0, 0, 0, 0, 0), |a, m| {
            (
                a.0 + m.total,
                a.1 + m.filtered,
                a.2 + m.kept,
                a.3 + m.train,
                a.4 + m.validation,
            )
        })
    }
}

impl std::fmt::Display for DatasetReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (total, filtered, kept, train, val) = self.totals();
        write!(
            f,
            "{}: kept {kept} of {total} samples ({filtered} pass the filter; {train} train, {val} validation)",
            self.estimator
        )
    }
}

/// An estimator's training and validation samples in physical units (not yet normalised),
/// with what became of each manoeuvre's samples.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingData {
    /// The samples (no test part: test manoeuvres never pass through [`build`]), with the input
    /// and target channels named and their units taken from the first log's catalogue.
    pub set: TrainingSet,
    /// The sample counts.
    pub report: DatasetReport,
}

/// Assembles an estimator's training and validation data from the training manoeuvres (each
/// filtered, trimmed and split on its own; see the module documentation). A manoeuvre where
/// no sample passes the estimator's filter contributes nothing (the lateral-force networks
/// learn nothing from a straight-line run); an error only if no manoeuvre has a sample.
pub fn build<'r>(
    recipe: impl Into<Recipe<'r>>,
    logs: &[LabelledLog<'_>],
    cfg: &DatasetConfig,
) -> Result<TrainingData, DatasetError> {
    let spec = recipe.into();
    let first = logs.first().ok_or_else(|| DatasetError::NoLogs {
        estimator: spec.name.to_string(),
    })?;
    let feature_err = |source| DatasetError::Feature {
        estimator: spec.name.to_string(),
        source: Box::new(source),
    };
    let input_units = spec
        .inputs
        .iter()
        .map(|f| f.unit(first.log, first.label))
        .collect::<Result<Vec<_>, _>>()
        .map_err(feature_err)?;
    let target_unit = features::Feature::channel(spec.target)
        .unit(first.log, first.label)
        .map_err(feature_err)?;
    let mut data = TrainingData {
        set: TrainingSet {
            name: spec.name.to_string(),
            inputs: spec
                .inputs
                .iter()
                .zip(input_units)
                .map(|(f, unit)| Channel {
                    name: f.name(),
                    unit,
                })
                .collect(),
            target: Channel {
                name: spec.target.to_string(),
                unit: target_unit,
            },
            train: Part::default(),
            validation: Part::default(),
            test: Part::default(),
        },
        report: DatasetReport {
            estimator: spec.name.to_string(),
            manoeuvres: Vec::new(),
        },
    };
    for (m, log) in logs.iter().enumerate() {
        // A manoeuvre that never meets the filter (no turning in a straight-line run)
        // contributes no samples; only all manoeuvres together must have some.
        let ex = match extract(spec, *log) {
            Err(DatasetError::NoSamples { total, .. }) => {
                data.report.manoeuvres.push(ManoeuvreReport {
                    label: log.label.into(),
                    total,
                    filtered: 0,
                    kept: 0,
                    train: 0,
                    validation: 0,
                });
                continue;
            }
            other => other?,
        };
        let kept: Vec<usize> = match &cfg.trim {
            Some(rule) => {
                let cols: Vec<&[f64]> = ex.inputs.iter().map(Vec::as_slice).collect();
                trim::trim(&cols, &ex.target, rule)
                    .map_err(|source| DatasetError::Trim {
                        source_label: log.label.into(),
                        estimator: spec.name.to_string(),
                        source,
                    })?
                    .kept
            }
            None => (0..ex.len()).collect(),
        };
        // Split on the log's own row numbers, so validation blocks are stretches of time.
        let spec_m = SplitSpec {
            seed: cfg.split.seed ^ (m as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15),
            ..cfg.split
        };
        let split_err = |source| DatasetError::Split {
            source_label: log.label.into(),
            estimator: spec.name.to_string(),
            source,
        };
        let s = split::split(ex.total, &spec_m).map_err(split_err)?;
        let kept_rows: Vec<usize> = kept.iter().map(|&k| ex.rows[k]).collect();
        let (train_rows, val_rows) = s.partition(&kept_rows).map_err(split_err)?;
        // Map log rows back to positions in `ex` (both ascending).
        let pos = |rows: &[usize]| -> Vec<usize> {
            rows.iter()
                .map(|r| ex.rows.binary_search(r).expect("row from ex.rows"))
                .collect()
        };
        for (k, part) in [
            (pos(&train_rows), &mut data.set.train),
            (pos(&val_rows), &mut data.set.validation),
        ] {
            for i in k {
                part.x.extend(ex.inputs.iter().map(|c| c[i]));
                part.y.push(ex.target[i]);
            }
        }
        data.report.manoeuvres.push(ManoeuvreReport {
            label: log.label.into(),
            total: ex.total,
            filtered: ex.len(),
            kept: kept.len(),
            train: train_rows.len(),
            validation: val_rows.len(),
        });
    }
    if data.set.train.is_empty()
        || (cfg.split.validation_fraction > 0.0 && data.set.validation.is_empty())
    {
        return Err(DatasetError::TooFew {
            estimator: spec.name.to_string(),
            train: data.set.train.len(),
            validation: data.set.validation.len(),
        });
    }
    Ok(data)
}

/// An estimator's set as the catalogue trains it ([`build`]: its training manoeuvres filtered,
/// trimmed and split into training and validation blocks) with its test samples from `test`
/// (filtered alone: test manoeuvres are never trimmed or split).
pub fn build_with_test<'r>(
    recipe: impl Into<Recipe<'r>>,
    train: &[LabelledLog<'_>],
    test: Option<LabelledLog<'_>>,
    cfg: &DatasetConfig,
) -> Result<TrainingSet, DatasetError> {
    let recipe = recipe.into();
    let mut set = build(recipe, train, cfg)?.set;
    if let Some(t) = test {
        let ex = extract(recipe, t)?;
        set.test = Part::new(ex.sample_major(), ex.target);
    }
    Ok(set)
}

/// The values of a whole-log series at `rows` (as [`Extracted::rows`] lists them).
pub fn select_rows(values: &[f64], rows: &[usize]) -> Vec<f64> {
    rows.iter().map(|&r| values[r]).collect()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::estimators::spec::{catalogue, find, CatalogueConfig, EstimatorSpec};
    use crate::log::{channels, ChannelInfo};

    /// Two logs labelled "a" and "b", in that order.
    pub(crate) fn two_logs<'a>(a: &'a Log, b: &'a Log) -> [LabelledLog<'a>; 2] {
        [
            LabelledLog { label: "a", log: a },
            LabelledLog { label: "b", log: b },
        ]
    }

    /// A 20 s log at 10 ms with every catalogue channel: a weave on `delta_sw`, an accelerating
    /// `vx` that starts at rest, and a few channels as functions of them.
    fn synthetic(n: usize) -> Log {
        let infos = channels::catalogue();
        let cols: Vec<Vec<f64>> = infos
            .iter()
            .map(|c| {
                (0..n)
                    .map(|i| {
                        let t = i as f64 * 0.01;
                        match c.name.as_str() {
                            "t" => t,
                            "delta_sw" => 0.3 * (0.8 * t).sin(),
                            "vx" => 0.9 * t,
                            "ay" => 3.0 * (0.8 * t).sin(),
                            "ax" => 0.9,
                            _ => (i % 97) as f64 * 0.5 + c.name.len() as f64,
                        }
                    })
                    .collect()
            })
            .collect();
        Log::from_columns(infos, cols).unwrap()
    }

    fn specs() -> Vec<EstimatorSpec> {
        catalogue(&CatalogueConfig::default())
    }

    fn spec(name: &str) -> EstimatorSpec {
        find(&specs(), name).unwrap().clone()
    }

    #[test]
    fn extraction_keeps_exactly_the_filtered_rows() {
        let log = synthetic(2000);
        let l = LabelledLog {
            label: "synthetic",
            log: &log,
        };
        let fy = &spec("fy_fl");
        let ex = extract(fy, l).unwrap();
        let d = log.column("delta_sw").unwrap();
        let want: Vec<usize> = (0..log.len())
            .filter(|&r| d[r].abs() >= CatalogueConfig::DEFAULT_FY_MIN_STEERING)
            .collect();
        assert_eq!(ex.rows, want);
        assert!(ex.len() < log.len() && !ex.is_empty());
        for (k, &r) in ex.rows.iter().enumerate() {
            assert_eq!(ex.inputs[0][k], log.column("ay").unwrap()[r]);
            assert_eq!(ex.inputs[1][k], d[r]);
            assert_eq!(ex.target[k], log.column("fy_fl").unwrap()[r]);
        }
        let x = ex.sample_major();
        assert_eq!(x.len(), 2 * ex.len());
        assert_eq!(&x[2..4], &[ex.inputs[0][1], ex.inputs[1][1]]);

        let yaw = &spec("yaw_rate");
        let ex = extract(yaw, l).unwrap();
        assert_eq!(ex.len(), log.len());
        let (fl, fr) = (
            log.column("omega_fl").unwrap(),
            log.column("omega_fr").unwrap(),
        );
        assert_eq!(ex.inputs[0][7], fl[7] - fr[7]);
    }

    #[test]
    fn a_missing_channel_names_the_channel_the_estimator_and_the_file() {
        let full = synthetic(300);
        let keep: Vec<ChannelInfo> = full
            .channels()
            .iter()
            .filter(|c| c.name != "omega_rl")
            .cloned()
            .collect();
        let cols = keep
            .iter()
            .map(|c| full.column(&c.name).unwrap().to_vec())
            .collect();
        let log = Log::from_columns(keep, cols).unwrap();
        let yaw = &spec("yaw_rate");
        let e = extract(
            yaw,
            LabelledLog {
                label: "data/measured.csv",
                log: &log,
            },
        )
        .unwrap_err();
        let msg = e.to_string();
        for part in ["yaw_rate", "`omega_rl`", "data/measured.csv"] {
            assert!(msg.contains(part), "{part} not in: {msg}");
        }
    }

    #[test]
    fn a_non_finite_value_names_its_row_and_time() {
        let log = synthetic(300);
        let mut cols: Vec<Vec<f64>> = log
            .channels()
            .iter()
            .map(|c| log.column(&c.name).unwrap().to_vec())
            .collect();
        let ax = log.index_of("ax").unwrap();
        cols[ax][123] = f64::NAN;
        let log = Log::from_columns(log.channels().to_vec(), cols).unwrap();
        let fz = &spec("fz_fl");
        match extract(
            fz,
            LabelledLog {
                label: "f.csv",
                log: &log,
            },
        )
        .unwrap_err()
        {
            DatasetError::NonFinite { row, t, what, .. } => {
                assert_eq!(row, 123);
                assert!((t - 1.23).abs() < 1e-12);
                assert!(what.contains("ax"));
            }
            other => panic!("{other}"),
        }
    }

    #[test]
    fn a_filter_that_keeps_nothing_is_an_error() {
        let log = synthetic(150); // vx below 2 m/s throughout
        let slip = &spec("slip_rr");
        let e = extract(
            slip,
            LabelledLog {
                label: "slow",
                log: &log,
            },
        )
        .unwrap_err();
        assert!(
            matches!(e, DatasetError::NoSamples { total: 150, .. }),
            "{e}"
        );
    }

    #[test]
    fn training_data_counts_add_up_and_validation_is_held_out_in_time_blocks() {
        let (a, b) = (synthetic(2000), synthetic(1500));
        let logs = two_logs(&a, &b);
        for spec in specs() {
            let cfg = DatasetConfig::new(7);
            let d = build(&spec, &logs, &cfg).unwrap();
            assert_eq!(d.report.manoeuvres.len(), 2);
            for m in &d.report.manoeuvres {
                assert!(m.train + m.validation <= m.kept, "{m:?}");
                assert!(m.kept <= m.filtered && m.filtered <= m.total, "{m:?}");
                assert!(m.validation > 0 && m.train > m.validation, "{m:?}");
            }
            let (_, _, _, train, val) = d.report.totals();
            assert_eq!(d.set.train.len(), train);
            assert_eq!(d.set.validation.len(), val);
            assert_eq!(d.set.train.x.len(), train * spec.inputs.len());
            assert_eq!(d.set.inputs.len(), spec.inputs.len());
            assert_eq!(
                d.set.target.unit,
                channels::describe(&spec.target).unwrap().unit
            );
            // Without trimming every filtered sample lands in train, validation or a guard.
            let all = DatasetConfig { trim: None, ..cfg };
            let d = build(&spec, &logs, &all).unwrap();
            for m in &d.report.manoeuvres {
                assert_eq!(m.kept, m.filtered);
                assert_eq!(m.train + m.validation, m.kept, "no guard by default");
            }
        }
    }

    #[test]
    fn a_manoeuvre_without_filtered_samples_contributes_none() {
        let (a, slow) = (synthetic(2000), synthetic(150));
        let slip = &spec("slip_fl");
        let logs = [
            LabelledLog {
                label: "a",
                log: &a,
            },
            LabelledLog {
                label: "slow",
                log: &slow,
            },
        ];
        let d = build(slip, &logs, &DatasetConfig::new(3)).unwrap();
        assert_eq!(d.report.manoeuvres[1].filtered, 0);
        assert_eq!(d.report.manoeuvres[1].total, 150);
        assert!(d.report.manoeuvres[0].train > 0);
        let only_slow = [LabelledLog {
            label: "slow",
            log: &slow,
        }];
        assert!(matches!(
            build(slip, &only_slow, &DatasetConfig::new(3)),
            Err(DatasetError::TooFew { .. })
        ));
    }

    #[test]
    fn the_split_seed_changes_the_validation_blocks_reproducibly() {
        let a = synthetic(3000);
        let logs = [LabelledLog {
            label: "a",
            log: &a,
        }];
        let fz = &spec("fz_fl");
        let one = build(fz, &logs, &DatasetConfig::new(1)).unwrap();
        assert_eq!(one, build(fz, &logs, &DatasetConfig::new(1)).unwrap());
        let differs = (2..10).any(|s| {
            build(fz, &logs, &DatasetConfig::new(s))
                .unwrap()
                .set
                .validation
                .y
                != one.set.validation.y
        });
        assert!(differs);
        assert!(matches!(
            build(fz, &[], &DatasetConfig::new(1)),
            Err(DatasetError::NoLogs { .. })
        ));
    }
}
