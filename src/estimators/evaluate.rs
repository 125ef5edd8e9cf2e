//! Judging the estimators on a manoeuvre they never saw: every metric of
//! [`crate::metrics`] for every network and its physical baseline, as one table.
//!
//! For each estimator of an [`IntegratedModel`] and one test log (the double lane change, the
//! cease manoeuvre, or a measured CSV with vestim's channel names), [`evaluate`] computes on the
//! samples that the estimator's [`SampleFilter`](super::spec::SampleFilter) keeps:
//!
//! - the network run as the integrated estimator (the slip networks read the estimated vertical
//!   forces, the paper's Fig. 8);
//! - for the slip networks also the network alone, reading the simulated vertical force (what it
//!   saw in training), so the cost of chaining shows;
//! - the physical baseline: eq. 1 for Fz, eq. 3 for slip, eq. 4 for the yaw rate (paper §2,
//!   [`super::physics`]), the quasi-static axle split for Fy and the linear single-track
//!   sideslip ([`super::reference`]), which the paper does not have;
//!
//! each over all filtered samples ([`Segment::All`]) and over the transients
//! ([`Segment::Transient`]: samples where the jerk `sqrt(dax/dt^2 + day/dt^2)` exceeds a
//! threshold), where the quasi-static baselines' assumptions break.
//!
//! Pure: the table and the plotted series come back as values; the CLI prints and writes them.

use super::integrated::{FzSource, IntegratedError, IntegratedModel};
use super::physics::BaselineError;
use super::reference::Reference;
use super::spec::{EstimatorSpec, Variable};
use crate::data::dataset::{self, DatasetError, LabelledLog};
use crate::metrics::{self, Metrics, MetricsError};
use serde::{Deserialize, Serialize};

/// Which samples a row's metrics cover.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Segment {
    /// Every sample the estimator's filter keeps.
    All,
    /// Of those, the ones where the jerk exceeds [`EvalOptions::transient_jerk`].
    Transient,
}

impl Segment {
    /// `all` or `transient`.
    pub fn name(self) -> &'static str {
        match self {
            Segment::All => "all",
            Segment::Transient => "transient",
        }
    }
}

/// What produced an estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// The network inside the integrated estimator (slip reads estimated Fz).
    Network,
    /// The slip network alone, reading the simulated Fz it was trained on.
    NetworkSimulatedFz,
    /// The physical baseline or reference.
    Baseline,
}

impl Method {
    /// Short name for tables.
    pub fn name(self) -> &'static str {
        match self {
            Method::Network => "network",
            Method::NetworkSimulatedFz => "network (simulated Fz in)",
            Method::Baseline => "baseline",
        }
    }
}

/// The physical baseline of a variable, as named in tables.
pub fn baseline_name(variable: Variable) -> &'static str {
    match variable {
        Variable::Fz => "eq. 1 (quasi-static load transfer)",
        Variable::Fy => "axle split by load (eq. 2, not in the paper)",
        Variable::Slip => "eq. 3 (static radius)",
        Variable::YawRate => "eq. 4 (rear wheel speeds)",
        Variable::Beta => "linear single-track, steady state (not in the paper)",
    }
}

/// One line of the evaluation table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalRow {
    /// The manoeuvre (log label).
    pub manoeuvre: String,
    /// The estimator, e.g. `fz_rl`.
    pub estimator: String,
    /// Its variable.
    pub variable: Variable,
    /// What produced the estimate.
    pub method: Method,
    /// The method in words (for baselines, which formula).
    pub method_detail: String,
    /// Which samples.
    pub segment: Segment,
    /// The target's unit.
    pub unit: String,
    /// Every metric; `None` when the segment has no sample (or a zero target).
    pub metrics: Option<Metrics>,
    /// Share of samples within [`absolute_band`] of the variable, in %, where it has one.
    pub within_abs_pct: Option<f64>,
}

/// A second, absolute tolerance band for the variables whose paper figure is ambiguous: slip is
/// itself a percentage, so the paper's "slip within +-6 %" also reads as an error of at most
/// 6 percentage points of slip (0.06). Reported beside the full-scale band.
pub fn absolute_band(variable: Variable) -> Option<f64> {
    match variable {
        Variable::Slip => Some(0.06),
        _ => None,
    }
}

/// Every row of one or more evaluations.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct EvalTable {
    /// The rows, grouped by manoeuvre and estimator.
    pub rows: Vec<EvalRow>,
}

impl EvalTable {
    /// Column names of [`EvalTable::cells`].
    pub fn headers() -> Vec<&'static str> {
        let mut h = vec![
            "manoeuvre",
            "estimator",
            "method",
            "segment",
            "unit",
            "tolerance",
        ];
        h.extend(Metrics::COLUMNS);
        h.extend(["abs_band", "within_abs_pct"]);
        h
    }

    /// Each row as text cells (numbers with full precision; missing metrics empty).
    pub fn cells(&self) -> Vec<Vec<String>> {
        self.rows
            .iter()
            .map(|r| {
                let mut c = vec![
                    r.manoeuvre.clone(),
                    r.estimator.clone(),
                    r.method.name().to_string(),
                    r.segment.name().to_string(),
                    r.unit.clone(),
                ];
                match &r.metrics {
                    Some(m) => {
                        c.push(describe_tolerance(&m.tolerance));
                        c.extend(m.values().iter().map(|v| format!("{v}")));
                    }
                    None => c.extend((0..=Metrics::COLUMNS.len()).map(|_| String::new())),
                }
                c.push(absolute_band(r.variable).map_or(String::new(), |b| format!("{b}")));
                c.push(r.within_abs_pct.map_or(String::new(), |v| format!("{v}")));
                c
            })
            .collect()
    }

    /// The row for one estimator, method and segment of a manoeuvre.
    pub fn find(
        &self,
        manoeuvre: &str,
        estimator: &str,
        method: Method,
        segment: Segment,
    ) -> Option<&EvalRow> {
        self.rows.iter().find(|r| {
            r.manoeuvre == manoeuvre
                && r.estimator == estimator
                && r.method == method
                && r.segment == segment
        })
    }
}

/// A tolerance band in words: `+-5% (floor 10% of peak)`.
pub fn describe_tolerance(t: &metrics::Tolerance) -> String {
    match *t {
        metrics::Tolerance::Relative {
            fraction,
            floor_fraction,
        } => format!(
            "+-{}% (floor {}% of peak)",
            100.0 * fraction,
            100.0 * floor_fraction
        ),
        metrics::Tolerance::Absolute { band } => format!("+-{band}"),
    }
}

/// An estimator's series over its filtered samples, for figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstimateSeries {
    /// The estimator.
    pub estimator: String,
    /// The target's unit.
    pub unit: String,
    /// Time of each sample \[s\] (row index * 0.01 when the log has no `t`).
    pub t: Vec<f64>,
    /// The logged target.
    pub target: Vec<f64>,
    /// The integrated estimator's output.
    pub network: Vec<f64>,
    /// The baseline.
    pub baseline: Vec<f64>,
    /// Whether each sample is a transient.
    pub transient: Vec<bool>,
}

/// The result of [`evaluate`] on one log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// The metric rows.
    pub table: EvalTable,
    /// The plotted series, one per estimator.
    pub series: Vec<EstimateSeries>,
}

/// Knobs of an evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EvalOptions {
    /// Jerk above which a sample counts as transient [m/s^3].
    pub transient_jerk: f64,
}

impl Default for EvalOptions {
    /// 5 m/s^3: well above the jerk of steady driving and slow speed changes, below that of a
    /// lane-change steer or a pedal stab.
    fn default() -> Self {
        EvalOptions {
            transient_jerk: 5.0,
        }
    }
}

/// An evaluation that cannot be done.
#[derive(Debug, thiserror::Error)]
pub enum EvaluateError {
    /// The model could not run on the log.
    #[error(transparent)]
    Model(#[from] IntegratedError),
    /// A target or filter channel is missing or broken.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// The baselines could not run.
    #[error("{label}: physical baseline: {source}")]
    Baseline {
        /// The log.
        label: String,
        /// Why.
        #[source]
        source: BaselineError,
    },
    /// The estimator's target has no physical formula.
    #[error("estimator {estimator}: no physical baseline for target `{target}` (eq. 1, 3 and 4 cover fz_<wheel>, slip_<wheel> and yaw_rate)")]
    NoBaseline {
        /// The estimator.
        estimator: String,
        /// Its target.
        target: String,
    },
    /// A channel the baselines or the transient detector read is missing.
    #[error("{label} has no channel `{channel}`, which {needed_by} needs; its channels are: {available}")]
    MissingChannel {
        /// The log.
        label: String,
        /// The channel.
        channel: String,
        /// Who needs it.
        needed_by: String,
        /// The channels it has.
        available: String,
    },
    /// Metrics failed (a NaN estimate, say).
    #[error("{label}: estimator {estimator} ({method}): {source}")]
    Metrics {
        /// The log.
        label: String,
        /// The estimator.
        estimator: String,
        /// The method.
        method: &'static str,
        /// Why.
        #[source]
        source: MetricsError,
    },
}

/// Jerk magnitude `sqrt(dax/dt^2 + day/dt^2)` by central differences (one-sided at the ends).
pub fn jerk(t: &[f64], ax: &[f64], ay: &[f64]) -> Vec<f64> {
    let n = t.len();
    (0..n)
        .map(|i| {
            if n < 2 {
                return 0.0;
            }
            let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
            let dt = t[b] - t[a];
            if dt <= 0.0 {
                return 0.0;
            }
            ((ax[b] - ax[a]) / dt).hypot((ay[b] - ay[a]) / dt)
        })
        .collect()
}

/// Evaluates every estimator of `model` and its baseline on `log` (see the module docs).
pub fn evaluate(
    model: &IntegratedModel,
    reference: &Reference,
    log: LabelledLog<'_>,
    opts: &EvalOptions,
) -> Result<Evaluation, EvaluateError> {
    let chained = model.run(log, FzSource::Estimated)?;
    let alone = model.run(log, FzSource::Logged)?;
    let col = |name: &str, needed_by: &str| -> Result<&[f64], EvaluateError> {
        log.log
            .column(name)
            .map_err(|_| EvaluateError::MissingChannel {
                label: log.label.into(),
                channel: name.into(),
                needed_by: needed_by.into(),
                available: crate::data::features::channel_list(log.log),
            })
    };
    let n = log.log.len();
    let t: Vec<f64> = match log.log.column("t") {
        Ok(t) => t.to_vec(),
        Err(_) => (0..n).map(|i| i as f64 * 0.01).collect(),
    };
    let ax = col("ax", "eq. 1 and the transient detector")?;
    let ay = col("ay", "eq. 1 and the transient detector")?;
    let transient: Vec<bool> = jerk(&t, ax, ay)
        .into_iter()
        .map(|j| j > opts.transient_jerk)
        .collect();
    let mut table = EvalTable::default();
    let mut series = Vec::new();
    for spec in model.specs() {
        let ex = dataset::extract(spec, log)?;
        let baseline = baseline_series(spec, reference, log, &col)?;
        let unit = log
            .log
            .channels()
            .iter()
            .find(|c| c.name == spec.target)
            .map(|c| c.unit.clone())
            .unwrap_or_default();
        let pick = |v: &[f64]| dataset::select_rows(v, &ex.rows);
        let net = pick(chained.get(&spec.name).expect("every spec has an output"));
        let base = pick(&baseline);
        let tr = pick_bool(&transient, &ex.rows);
        let mut methods: Vec<(Method, String, Vec<f64>)> = vec![(
            Method::Network,
            format!("MLP {}-{}-1", spec.inputs.len(), spec.hidden),
            net.clone(),
        )];
        if spec.variable == Variable::Slip {
            methods.push((
                Method::NetworkSimulatedFz,
                format!(
                    "MLP {}-{}-1 fed the logged Fz",
                    spec.inputs.len(),
                    spec.hidden
                ),
                pick(alone.get(&spec.name).expect("every spec has an output")),
            ));
        }
        methods.push((
            Method::Baseline,
            baseline_name(spec.variable).to_string(),
            base.clone(),
        ));
        for (method, detail, est) in &methods {
            for segment in [Segment::All, Segment::Transient] {
                let keep: Vec<usize> = (0..ex.len())
                    .filter(|&i| segment == Segment::All || tr[i])
                    .collect();
                let y: Vec<f64> = keep.iter().map(|&i| ex.target[i]).collect();
                let e: Vec<f64> = keep.iter().map(|&i| est[i]).collect();
                let m = match metrics::compute_with(&y, &e, spec.tolerance) {
                    Ok(m) => Some(m),
                    Err(MetricsError::Empty | MetricsError::ZeroTarget { .. }) => None,
                    Err(source) => {
                        return Err(EvaluateError::Metrics {
                            label: log.label.into(),
                            estimator: spec.name.clone(),
                            method: method.name(),
                            source,
                        })
                    }
                };
                let within_abs_pct = match (absolute_band(spec.variable), &m) {
                    (Some(band), Some(_)) => Some(
                        metrics::within_pct(&y, &e, metrics::Tolerance::absolute(band))
                            .expect("validated by compute_with"),
                    ),
                    _ => None,
                };
                table.rows.push(EvalRow {
                    within_abs_pct,
                    manoeuvre: log.label.into(),
                    estimator: spec.name.clone(),
                    variable: spec.variable,
                    method: *method,
                    method_detail: detail.clone(),
                    segment,
                    unit: unit.clone(),
                    metrics: m,
                });
            }
        }
        series.push(EstimateSeries {
            estimator: spec.name.clone(),
            unit,
            t: pick(&t),
            target: ex.target.clone(),
            network: net,
            baseline: base,
            transient: tr,
        });
    }
    Ok(Evaluation { table, series })
}

fn pick_bool(v: &[bool], rows: &[usize]) -> Vec<bool> {
    rows.iter().map(|&r| v[r]).collect()
}

/// Looks up a column by name for a named consumer (for error messages).
type ColumnOf<'a> = dyn Fn(&str, &str) -> Result<&'a [f64], EvaluateError> + 'a;

/// The baseline of `spec` over the whole log.
fn baseline_series<'a>(
    spec: &EstimatorSpec,
    reference: &Reference,
    log: LabelledLog<'a>,
    col: &ColumnOf<'a>,
) -> Result<Vec<f64>, EvaluateError> {
    let who = baseline_name(spec.variable);
    let wheel = spec.wheel_index();
    Ok(match spec.variable {
        Variable::Fz | Variable::Slip | Variable::YawRate => reference
            .physics()
            .baseline_for(&spec.target, log.log)
            .map_err(|source| EvaluateError::Baseline {
                label: log.label.into(),
                source,
            })?
            .ok_or_else(|| EvaluateError::NoBaseline {
                estimator: spec.name.clone(),
                target: spec.target.clone(),
            })?,
        Variable::Fy => {
            let (ax, ay) = (col("ax", who)?, col("ay", who)?);
            let w = wheel.expect("per-wheel");
            ax.iter()
                .zip(ay)
                .map(|(a, b)| reference.fy(*a, *b)[w])
                .collect()
        }
        Variable::Beta => {
            let (ay, r, vx) = (col("ay", who)?, col("yaw_rate", who)?, col("vx", who)?);
            (0..ay.len())
                .map(|i| reference.beta(ay[i], r[i], vx[i]))
                .collect()
        }
    })
}

/// Whether a smaller or a larger figure is better.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Better {
    /// Errors.
    Lower,
    /// Shares within tolerance.
    Higher,
}

/// Which metric a paper figure is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Figure {
    /// `max_error_pct`.
    MaxError,
    /// `mean_error_pct`.
    MeanError,
    /// `total_error_pct`.
    TotalError,
    /// `within_pct` (of the estimator's tolerance band).
    Within,
    /// `within_abs_pct` (of [`absolute_band`]).
    WithinAbsolute,
}

impl Figure {
    fn of(self, r: &EvalRow) -> Option<f64> {
        let m = r.metrics.as_ref()?;
        Some(match self {
            Figure::MaxError => m.max_error_pct,
            Figure::MeanError => m.mean_error_pct,
            Figure::TotalError => m.total_error_pct,
            Figure::Within => m.within_pct,
            Figure::WithinAbsolute => r.within_abs_pct?,
        })
    }

    fn better(self) -> Better {
        match self {
            Figure::Within | Figure::WithinAbsolute => Better::Higher,
            _ => Better::Lower,
        }
    }
}

/// One of the paper's reported figures beside vestim's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PaperRow {
    /// What the paper reports, in words.
    pub claim: String,
    /// The manoeuvre (log label).
    pub manoeuvre: String,
    /// The variable.
    pub variable: Variable,
    /// The metric.
    pub figure: Figure,
    /// The estimator whose value is [`PaperRow::vestim`] (the wheel the paper shows).
    pub estimator: String,
    /// The paper's value [%]: the error, or for bands the share the paper implies (100 %: "the
    /// estimate is within the band").
    pub paper: f64,
    /// vestim's value on the wheel the paper shows (RL for Fz, as its Figs. 4 and 9), or on the
    /// single estimator.
    pub vestim: Option<f64>,
    /// vestim's worst value over the four wheels (per-wheel variables).
    pub vestim_worst: Option<f64>,
    /// The physical baseline's value on the same wheel, if it has one.
    pub baseline: Option<f64>,
    /// Whether vestim's shown-wheel value matches or beats the paper's.
    pub met: Option<bool>,
}

impl PaperRow {
    /// Column names of [`PaperRow::cells`].
    pub const HEADERS: [&'static str; 7] = [
        "paper figure",
        "manoeuvre",
        "paper %",
        "vestim %",
        "vestim worst wheel %",
        "physical baseline %",
        "matched",
    ];

    /// The row as text cells, numbers written by `num`, a missing value or an unjudged
    /// figure as `-`.
    pub fn cells(&self, num: impl Fn(f64) -> String) -> [String; 7] {
        let opt = |v: Option<f64>| v.map_or_else(|| "-".to_string(), &num);
        [
            self.claim.clone(),
            self.manoeuvre.clone(),
            num(self.paper),
            opt(self.vestim),
            opt(self.vestim_worst),
            opt(self.baseline),
            self.met
                .map_or("-", |m| if m { "yes" } else { "no" })
                .to_string(),
        ]
    }
}

/// The paper's figures (§4 and §5.1) beside vestim's, from an evaluation table holding the
/// double lane change (`dlc`) and the cease manoeuvre (`cease`):
///
/// | claim | paper |
/// |---|---|
/// | Fz max error, DLC (Fig. 4, rear left) | 10 % |
/// | Fy mean error, DLC (Fig. 5) | 15.8 % |
/// | slip within +-6 % of its peak, DLC (Fig. 6; shown, not judged) | all samples |
/// | slip within +-0.06 (6 % points; the reading that is judged) | all samples |
/// | yaw rate within +-5 %, DLC (Fig. 7) | all samples |
/// | Fz total error, cease (Fig. 9) | 3.86 % |
///
/// The paper shows one wheel per figure without always saying which; vestim reports the rear
/// left for Fz (the paper's Fig. 4 and eq. 1), the front left otherwise, and the worst wheel.
///
/// Fig. 6 is judged in percentage points of slip (`met` is `None` for the full-scale reading):
/// the paper plots slip in % ("the maximum slip is well below 10 %"), and on a lane change at
/// constant speed a front wheel rolls freely, so its slip peak is of the order of 1e-3 and a
/// band of 6 % of that peak (about 6e-5) is narrower than any wheel-speed sensor resolves.
pub fn paper_comparison(table: &EvalTable, dlc: &str, cease: &str) -> Vec<PaperRow> {
    let claims: [(&str, &str, Variable, Figure, f64, &str, bool); 6] = [
        (
            "Fz max error (Fig. 4)",
            dlc,
            Variable::Fz,
            Figure::MaxError,
            10.0,
            "fz_rl",
            true,
        ),
        (
            "Fy mean error (Fig. 5)",
            dlc,
            Variable::Fy,
            Figure::MeanError,
            15.8,
            "fy_fl",
            true,
        ),
        (
            "slip within +-6 % of its peak (Fig. 6, full-scale reading; not judged)",
            dlc,
            Variable::Slip,
            Figure::Within,
            100.0,
            "slip_fl",
            false,
        ),
        (
            "slip within +-0.06 (Fig. 6 read in % points)",
            dlc,
            Variable::Slip,
            Figure::WithinAbsolute,
            100.0,
            "slip_fl",
            true,
        ),
        (
            "yaw rate within +-5 % (Fig. 7)",
            dlc,
            Variable::YawRate,
            Figure::Within,
            100.0,
            "yaw_rate",
            true,
        ),
        (
            "Fz total error (Fig. 9)",
            cease,
            Variable::Fz,
            Figure::TotalError,
            3.86,
            "fz_rl",
            true,
        ),
    ];
    claims
        .iter()
        .map(|&(claim, man, variable, figure, paper, shown, judged)| {
            let value = |estimator: &str, method: Method| {
                table
                    .find(man, estimator, method, Segment::All)
                    .and_then(|r| figure.of(r))
            };
            let vestim = value(shown, Method::Network);
            let wheels: Vec<f64> = table
                .rows
                .iter()
                .filter(|r| {
                    r.manoeuvre == man
                        && r.variable == variable
                        && r.method == Method::Network
                        && r.segment == Segment::All
                })
                .filter_map(|r| figure.of(r))
                .collect();
            let vestim_worst = match figure.better() {
                Better::Lower => wheels.iter().copied().reduce(f64::max),
                Better::Higher => wheels.iter().copied().reduce(f64::min),
            };
            let met = vestim.filter(|_| judged).map(|v| match figure.better() {
                Better::Lower => v <= paper,
                Better::Higher => v >= paper,
            });
            PaperRow {
                claim: claim.into(),
                manoeuvre: man.into(),
                variable,
                figure,
                estimator: shown.into(),
                paper,
                vestim,
                vestim_worst,
                baseline: value(shown, Method::Baseline),
                met,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimators::reference::ReferenceParams;
    use crate::estimators::train::tests::small_model;
    use crate::vehicle::VehicleParams;

    fn reference() -> Reference {
        Reference::new(ReferenceParams::from_vehicle(&VehicleParams::e30_325i())).unwrap()
    }

    #[test]
    fn jerk_of_ramps_is_their_slope() {
        let t: Vec<f64> = (0..50).map(|i| i as f64 * 0.01).collect();
        let ax: Vec<f64> = t.iter().map(|s| 3.0 * s).collect();
        let ay: Vec<f64> = t.iter().map(|s| -4.0 * s + 1.0).collect();
        for j in jerk(&t, &ax, &ay) {
            assert!((j - 5.0).abs() < 1e-9, "{j}");
        }
        assert_eq!(jerk(&t, &vec![2.0; 50], &vec![2.0; 50]), vec![0.0; 50]);
    }

    #[test]
    fn every_estimator_gets_network_and_baseline_rows_on_its_own_samples() {
        let (model, test) = small_model(20);
        let log = LabelledLog {
            label: "synthetic",
            log: &test,
        };
        let e = evaluate(&model, &reference(), log, &EvalOptions::default()).unwrap();
        for spec in model.specs() {
            let rows: Vec<&EvalRow> = e
                .table
                .rows
                .iter()
                .filter(|r| r.estimator == spec.name)
                .collect();
            let methods = if spec.variable == Variable::Slip {
                3
            } else {
                2
            };
            assert_eq!(rows.len(), 2 * methods, "{}", spec.name);
            let ex = dataset::extract(spec, log).unwrap();
            let all = e
                .table
                .find("synthetic", &spec.name, Method::Network, Segment::All)
                .unwrap();
            assert_eq!(all.metrics.unwrap().n, ex.len());
            let tr = e
                .table
                .find("synthetic", &spec.name, Method::Network, Segment::Transient)
                .unwrap();
            assert!(tr.metrics.map_or(0, |m| m.n) <= ex.len());
            assert_eq!(
                all.within_abs_pct.is_some(),
                spec.variable == Variable::Slip
            );
            let s = e.series.iter().find(|s| s.estimator == spec.name).unwrap();
            assert_eq!(s.t.len(), ex.len());
            assert_eq!(s.target, ex.target);
        }
        // The eq. 1 row is eq. 1 evaluated on the log.
        let fz = reference()
            .physics()
            .fz_series(test.column("ax").unwrap(), test.column("ay").unwrap())
            .unwrap();
        let want = metrics::compute_with(
            test.column("fz_fl").unwrap(),
            &fz[0],
            crate::estimators::spec::tolerance_of(Variable::Fz),
        )
        .unwrap();
        let got = e
            .table
            .find("synthetic", "fz_fl", Method::Baseline, Segment::All)
            .unwrap();
        assert_eq!(got.metrics.unwrap(), want);
        assert_eq!(e.table.cells()[0].len(), EvalTable::headers().len());
    }

    #[test]
    fn the_paper_comparison_reads_the_shown_wheel_and_the_worst() {
        let (model, test) = small_model(20);
        let mut table = EvalTable::default();
        for label in ["dlc", "cease"] {
            let e = evaluate(
                &model,
                &reference(),
                LabelledLog { label, log: &test },
                &EvalOptions::default(),
            )
            .unwrap();
            table.rows.extend(e.table.rows);
        }
        let rows = paper_comparison(&table, "dlc", "cease");
        assert_eq!(rows.len(), 6);
        let fz = &rows[0];
        // The small model only has fz_fl, so the rear-left figure is absent but the worst wheel
        // is fz_fl's.
        assert_eq!(fz.vestim, None);
        let fl = table
            .find("dlc", "fz_fl", Method::Network, Segment::All)
            .unwrap()
            .metrics
            .unwrap();
        assert_eq!(fz.vestim_worst, Some(fl.max_error_pct));
        let yaw = rows
            .iter()
            .find(|r| r.variable == Variable::YawRate)
            .unwrap();
        let y = table
            .find("dlc", "yaw_rate", Method::Network, Segment::All)
            .unwrap()
            .metrics
            .unwrap();
        assert_eq!(yaw.vestim, Some(y.within_pct));
        assert_eq!(yaw.met, Some(y.within_pct >= 100.0));
        assert_eq!(rows[5].manoeuvre, "cease");
        let full_scale_slip = rows
            .iter()
            .find(|r| r.variable == Variable::Slip && r.figure == Figure::Within)
            .unwrap();
        assert_eq!(full_scale_slip.met, None, "shown, not judged");
    }
}
