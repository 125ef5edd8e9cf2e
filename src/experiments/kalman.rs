//! The single-track Kalman filter ([`crate::estimators::kalman`]) as a second baseline beside
//! the networks and the formulas, on every test condition.
//!
//! Two filters are tuned on the training logs only ([`crate::estimators::kalman_fit`]), one per
//! set of sensors the networks read:
//! - **wheel speeds** (lateral accelerometer, steering angle, front wheel speeds, speed; no
//!   gyro): judged on the yaw rate (the yaw-rate network reads wheel speeds and `ay`, no gyro)
//!   and on the four lateral forces (the lateral-force networks read `ay` and the steering
//!   angle, no gyro);
//! - **gyro** (lateral accelerometer, steering angle, speed, yaw-rate gyro): judged on the
//!   sideslip angle (the sideslip network reads the gyro).
//!
//! Each estimate is judged as the networks are ([`crate::estimators::evaluate`]): on the
//! samples the estimator's [`SampleFilter`](crate::estimators::spec::SampleFilter) keeps, with
//! the estimator's tolerance band, by [`crate::metrics`]. [`compare`] puts the filter's total
//! error beside the network's and the formula's rows of an [`EvalTable`].
//!
//! Pure: logs and tables in, rows and tables out.

use crate::data::dataset::{self, DatasetError, LabelledLog};
use crate::estimators::evaluate::{baseline_name, EvalTable, Method, Segment};
use crate::estimators::kalman_fit::{self, FittedFilter, KalmanFitError, NoiseGrid, YawSource};
use crate::estimators::spec::{CatalogueConfig, EstimatorSpec, Variable};
use crate::metrics::{self, Metrics, MetricsError};
use crate::report::table::Table;
use crate::vehicle::VehicleParams;
use serde::{Deserialize, Serialize};

/// Why the comparison could not be made.
#[derive(Debug, thiserror::Error)]
pub enum KalmanStudyError {
    /// Tuning or running the filter failed.
    #[error("Kalman filter: {0}")]
    Fit(#[from] KalmanFitError),
    /// An estimator's samples could not be selected.
    #[error("Kalman filter: {0}")]
    Dataset(#[from] DatasetError),
    /// The metrics failed (a NaN estimate, say).
    #[error("Kalman filter on {label}, {estimator}: {source}")]
    Metrics {
        /// The log.
        label: String,
        /// The estimator.
        estimator: String,
        /// Why.
        #[source]
        source: MetricsError,
    },
}

/// The two tuned filters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KalmanFilters {
    /// Reading the front wheel speeds as its yaw-rate measurement (no gyro).
    pub wheel_speeds: FittedFilter,
    /// Reading the gyro.
    pub gyro: FittedFilter,
}

impl KalmanFilters {
    /// The filter judged on `variable`: the gyro filter for the sideslip, the wheel-speed
    /// filter for the yaw rate and the lateral forces; `None` for the other variables.
    pub fn for_variable(&self, variable: Variable) -> Option<&FittedFilter> {
        match variable {
            Variable::Beta => Some(&self.gyro),
            Variable::YawRate | Variable::Fy => Some(&self.wheel_speeds),
            Variable::Fz | Variable::Slip => None,
        }
    }
}

/// Tunes both filters on the training logs `train` for the car `vehicle`.
pub fn fit_filters(
    train: &[LabelledLog<'_>],
    vehicle: &VehicleParams,
    catalogue: &CatalogueConfig,
) -> Result<KalmanFilters, KalmanStudyError> {
    let grid = NoiseGrid::default();
    let fit = |source| kalman_fit::fit(train, vehicle, source, catalogue, &grid);
    Ok(KalmanFilters {
        wheel_speeds: fit(YawSource::WheelSpeeds)?,
        gyro: fit(YawSource::Gyro)?,
    })
}

/// The filter's metrics for one estimator on one log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KalmanRow {
    /// The log's label.
    pub manoeuvre: String,
    /// The estimator it stands beside (`fy_fl`, `yaw_rate`, `beta`).
    pub estimator: String,
    /// Its variable.
    pub variable: Variable,
    /// Which filter.
    pub source: YawSource,
    /// The metrics on the estimator's samples (`None`: no sample or a zero target).
    pub metrics: Option<Metrics>,
}

/// Runs the filters on `log` and judges them for every estimator of `specs` they estimate
/// (lateral forces, yaw rate, sideslip), on that estimator's samples and tolerance.
pub fn evaluate_kalman(
    filters: &KalmanFilters,
    specs: &[EstimatorSpec],
    log: LabelledLog<'_>,
) -> Result<Vec<KalmanRow>, KalmanStudyError> {
    let wheel = filters.wheel_speeds.run(log)?;
    let gyro = filters.gyro.run(log)?;
    let mut rows = Vec::new();
    for spec in specs {
        let estimate: &[f64] = match (spec.variable, spec.wheel_index()) {
            (Variable::Beta, _) => &gyro.beta,
            (Variable::YawRate, _) => &wheel.yaw_rate,
            (Variable::Fy, Some(w)) => &wheel.fy[w],
            _ => continue,
        };
        let source = filters
            .for_variable(spec.variable)
            .expect("the variables above have a filter")
            .source;
        let ex = dataset::extract(spec, log)?;
        let e = dataset::select_rows(estimate, &ex.rows);
        let m = match metrics::compute_with(&ex.target, &e, spec.tolerance) {
            Ok(m) => Some(m),
            Err(MetricsError::Empty | MetricsError::ZeroTarget { .. }) => None,
            Err(source) => {
                return Err(KalmanStudyError::Metrics {
                    label: log.label.into(),
                    estimator: spec.name.clone(),
                    source,
                })
            }
        };
        rows.push(KalmanRow {
            manoeuvre: log.label.into(),
            estimator: spec.name.clone(),
            variable: spec.variable,
            source,
            metrics: m,
        });
    }
    Ok(rows)
}

/// The whole comparison: tunes both filters on `train` (the car `vehicle`), runs them on each
/// test `(condition name, log, evaluation table of that log)` and returns the filters and the
/// rows of every condition, in order. Estimators not in `specs` are left out.
pub fn kalman_comparison(
    train: &[LabelledLog<'_>],
    vehicle: &VehicleParams,
    specs: &[EstimatorSpec],
    tests: &[(&str, LabelledLog<'_>, &EvalTable)],
) -> Result<(KalmanFilters, Vec<ComparisonRow>), KalmanStudyError> {
    let filters = fit_filters(train, vehicle, &CatalogueConfig::default())?;
    let mut rows = Vec::new();
    for &(name, log, table) in tests {
        let k = evaluate_kalman(&filters, specs, log)?;
        rows.extend(compare(name, table, &k));
    }
    Ok((filters, rows))
}

/// One estimator on one condition: network, formula and Kalman filter side by side.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ComparisonRow {
    /// The condition's name (`double lane change`, `cease`, `slow`, ...).
    pub condition: String,
    /// The estimator.
    pub estimator: String,
    /// Its variable.
    pub variable: Variable,
    /// The network's metrics (the integrated estimator).
    pub network: Option<Metrics>,
    /// The formula's metrics.
    pub formula: Option<Metrics>,
    /// The Kalman filter's metrics.
    pub kalman: Option<Metrics>,
    /// What the filter read for its yaw rate.
    pub kalman_source: YawSource,
}

impl ComparisonRow {
    /// Which of the three has the lowest total error (`network`, `formula`, `Kalman filter`).
    pub fn best(&self) -> Option<&'static str> {
        [
            ("network", self.network),
            ("formula", self.formula),
            ("Kalman filter", self.kalman),
        ]
        .into_iter()
        .filter_map(|(n, m)| m.map(|m| (n, m.total_error_pct)))
        // A NaN error (an estimate that is not finite) is never the best.
        .filter(|(_, e)| !e.is_nan())
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(n, _)| n)
    }
}

/// The rows of `kalman` for the condition `condition` beside the network and formula rows of
/// `table` (all samples) for the same log and estimator, in `kalman`'s order.
pub fn compare(condition: &str, table: &EvalTable, kalman: &[KalmanRow]) -> Vec<ComparisonRow> {
    kalman
        .iter()
        .map(|k| {
            let pick = |method| {
                table
                    .find(&k.manoeuvre, &k.estimator, method, Segment::All)
                    .and_then(|r| r.metrics)
            };
            ComparisonRow {
                condition: condition.into(),
                estimator: k.estimator.clone(),
                variable: k.variable,
                network: pick(Method::Network),
                formula: pick(Method::Baseline),
                kalman: k.metrics,
                kalman_source: k.source,
            }
        })
        .collect()
}

/// The comparison as a report table: total error [%] of each method, and which is lowest.
pub fn comparison_table(rows: &[ComparisonRow], num: impl Fn(f64) -> String) -> Table {
    let mut t = Table::new([
        "condition",
        "estimator",
        "network total %",
        "formula total %",
        "Kalman filter total %",
        "Kalman reads",
        "lowest",
    ]);
    let total = |m: Option<Metrics>| m.map_or_else(|| "-".to_string(), |m| num(m.total_error_pct));
    for r in rows {
        t.push_row([
            r.condition.clone(),
            r.estimator.clone(),
            total(r.network),
            total(r.formula),
            total(r.kalman),
            r.kalman_source.name().to_string(),
            r.best().unwrap_or("-").to_string(),
        ])
        .expect("seven cells");
    }
    t
}

/// Every metric of every row, full precision (`kalman.csv`): for each of network, formula and
/// Kalman filter its max, mean and total error [%] and share within tolerance [%].
pub fn comparison_csv(rows: &[ComparisonRow]) -> Table {
    let mut headers = vec![
        "condition".to_string(),
        "estimator".to_string(),
        "formula".to_string(),
        "kalman_reads".to_string(),
    ];
    for m in ["network", "formula", "kalman"] {
        for f in [
            "max_error_pct",
            "mean_error_pct",
            "total_error_pct",
            "within_pct",
        ] {
            headers.push(format!("{m}_{f}"));
        }
    }
    let mut t = Table::new(headers);
    for r in rows {
        let mut c = vec![
            r.condition.clone(),
            r.estimator.clone(),
            baseline_name(r.variable).to_string(),
            r.kalman_source.name().to_string(),
        ];
        for m in [r.network, r.formula, r.kalman] {
            match m {
                Some(m) => c.extend(
                    [
                        m.max_error_pct,
                        m.mean_error_pct,
                        m.total_error_pct,
                        m.within_pct,
                    ]
                    .map(|v| format!("{v}")),
                ),
                None => c.extend((0..4).map(|_| String::new())),
            }
        }
        t.push_row(c).expect("one cell per header");
    }
    t
}
