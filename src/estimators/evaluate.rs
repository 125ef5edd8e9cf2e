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
//! - for slip also eq. 3 with the load-dependent effective rolling radius
//!   ([`Reference::slip_loaded`]) beside the static radius;
//!
//! each over all filtered samples ([`Segment::All`]) and over the transients
//! ([`Segment::Transient`]: samples where the jerk `sqrt(dax/dt^2 + day/dt^2)` exceeds a
//! threshold), where the quasi-static baselines' assumptions break, and for slip over the
//! samples where the wheel really slips ([`Segment::Slipping`]: `|slip| >` [`SLIPPING`]).
//!
//! Every tolerance band is full scale: `+-fraction` of the target's peak over the test
//! ([`crate::estimators::spec::tolerance_of`]). On the slipping samples the peak is the same
//! as the whole test's (the peak sample slips), so slip "within +-6 %" there is within 6 % of
//! the test's peak `|slip|`.
//!
//! Several evaluations of models that differ only in their training seed combine into one
//! table of medians with each metric's minimum and maximum over the seeds
//! ([`EvalTable::over_seeds`], [`crate::metrics::seed_stats`]).
//!
//! Pure: the table and the plotted series come back as values; the CLI prints and writes them.

use super::integrated::{FzSource, IntegratedError, IntegratedModel};
use super::physics::BaselineError;
use super::reference::Reference;
use super::spec::{EstimatorSpec, Variable};
use crate::data::dataset::{self, DatasetError, LabelledLog};
use crate::metrics::{self, Metrics, MetricsError, SeedStats};
use serde::{Deserialize, Serialize};

/// Which samples a row's metrics cover.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Segment {
    /// Every sample the estimator's filter keeps.
    All,
    /// Of those, the ones where the jerk exceeds [`EvalOptions::transient_jerk`].
    Transient,
    /// Slip estimators only: the samples where `|slip|` exceeds [`SLIPPING`] (traction and
    /// braking).
    Slipping,
}

/// The `|slip|` above which a sample counts as slipping (1 %): traction or braking, not a
/// free-rolling wheel.
pub const SLIPPING: f64 = 0.01;

impl Segment {
    /// `all` or `transient`.
    pub fn name(self) -> &'static str {
        match self {
            Segment::All => "all",
            Segment::Transient => "transient",
            Segment::Slipping => "slipping",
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
    /// Slip only: eq. 3 with the load-dependent effective rolling radius.
    BaselineLoadedRadius,
}

impl Method {
    /// Short name for tables.
    pub fn name(self) -> &'static str {
        match self {
            Method::Network => "network",
            Method::NetworkSimulatedFz => "network (simulated Fz in)",
            Method::Baseline => "baseline",
            Method::BaselineLoadedRadius => "baseline (loaded radius)",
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
    /// Every metric; `None` when the segment has no sample (or a zero target). In a table
    /// over seeds, each metric is the median over the seeds.
    pub metrics: Option<Metrics>,
    /// In a table over seeds: the seeds and each metric's smallest and largest value.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seeds: Option<SeedSpread>,
}

/// The spread over seeds of one row's metrics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeedSpread {
    /// The training seeds, in the order given.
    pub seeds: Vec<u64>,
    /// Each metric's smallest value over the seeds.
    pub min: Metrics,
    /// Each metric's largest value over the seeds.
    pub max: Metrics,
}

/// Metrics whose every field is `stat` over the fields of `ms` (all with the first's tolerance).
fn fieldwise(ms: &[Metrics], stat: impl Fn(SeedStats) -> f64) -> Metrics {
    let f = |get: fn(&Metrics) -> f64| {
        let v: Vec<f64> = ms.iter().map(get).collect();
        metrics::seed_stats(&v).map_or(f64::NAN, &stat)
    };
    Metrics {
        n: f(|m| m.n as f64).round() as usize,
        max_error_pct: f(|m| m.max_error_pct),
        mean_error_pct: f(|m| m.mean_error_pct),
        total_error_pct: f(|m| m.total_error_pct),
        rmse: f(|m| m.rmse),
        max_abs_error: f(|m| m.max_abs_error),
        bias: f(|m| m.bias),
        within_pct: f(|m| m.within_pct),
        tolerance: ms[0].tolerance,
    }
}

/// Tables over seeds that do not line up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SeedTableError {
    /// No table at all.
    #[error("no evaluation to combine over seeds; give at least one seed")]
    Empty,
    /// The tables hold different rows.
    #[error("the evaluation of seed {seed} has other rows than seed {first}'s (row {row}: {what}); evaluate models of the same estimators on the same logs")]
    Mismatch {
        /// The first seed.
        first: u64,
        /// The seed that differs.
        seed: u64,
        /// The row index.
        row: usize,
        /// What differs.
        what: String,
    },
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
        h.push("seeds");
        for (lo, hi) in &SPREAD_COLUMNS[1..] {
            h.extend([*lo, *hi]);
        }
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
                let spread = r.seeds.as_ref();
                c.push(spread.map_or("1".into(), |s| {
                    s.seeds
                        .iter()
                        .map(|x| x.to_string())
                        .collect::<Vec<_>>()
                        .join(" ")
                }));
                // Without a spread (one model) the minimum and maximum are the value itself.
                let (lo, hi) = match (spread, &r.metrics) {
                    (Some(s), Some(_)) => (Some(s.min.values()), Some(s.max.values())),
                    (None, Some(m)) => (Some(m.values()), Some(m.values())),
                    _ => (None, None),
                };
                for k in 1..Metrics::COLUMNS.len() {
                    for side in [lo, hi] {
                        c.push(side.map_or(String::new(), |v| format!("{}", v[k])));
                    }
                }
                c
            })
            .collect()
    }

    /// The table of medians over several seeds' evaluations of the same estimators on the
    /// same logs: each row's metrics are the per-field medians of that row over the seeds
    /// ([`crate::metrics::seed_stats`]), with their minimum and maximum in
    /// [`EvalRow::seeds`]. One seed gives its own table with a spread of zero width.
    pub fn over_seeds(tables: &[(u64, &EvalTable)]) -> Result<EvalTable, SeedTableError> {
        let (first, base) = *tables.first().ok_or(SeedTableError::Empty)?;
        for (seed, t) in &tables[1..] {
            let mismatch = |row: usize, what: String| SeedTableError::Mismatch {
                first,
                seed: *seed,
                row,
                what,
            };
            if t.rows.len() != base.rows.len() {
                return Err(mismatch(
                    t.rows.len().min(base.rows.len()),
                    format!("{} rows against {}", t.rows.len(), base.rows.len()),
                ));
            }
            for (i, (a, b)) in base.rows.iter().zip(&t.rows).enumerate() {
                if (&a.manoeuvre, &a.estimator, a.method, a.segment)
                    != (&b.manoeuvre, &b.estimator, b.method, b.segment)
                {
                    return Err(mismatch(
                        i,
                        format!(
                            "{} {} {} {} against {} {} {} {}",
                            b.manoeuvre,
                            b.estimator,
                            b.method.name(),
                            b.segment.name(),
                            a.manoeuvre,
                            a.estimator,
                            a.method.name(),
                            a.segment.name()
                        ),
                    ));
                }
            }
        }
        let seeds: Vec<u64> = tables.iter().map(|(s, _)| *s).collect();
        let rows = base
            .rows
            .iter()
            .enumerate()
            .map(|(i, row)| {
                let ms: Vec<Metrics> = tables
                    .iter()
                    .filter_map(|(_, t)| t.rows[i].metrics)
                    .collect();
                let mut out = row.clone();
                out.metrics = None;
                out.seeds = None;
                if !ms.is_empty() {
                    out.metrics = Some(fieldwise(&ms, |s| s.median));
                    out.seeds = Some(SeedSpread {
                        seeds: seeds.clone(),
                        min: fieldwise(&ms, |s| s.min),
                        max: fieldwise(&ms, |s| s.max),
                    });
                }
                out
            })
            .collect();
        Ok(EvalTable { rows })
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

/// The names of each metric's minimum and maximum columns over seeds, in the order of
/// [`Metrics::COLUMNS`] (the first, `n`, has none).
const SPREAD_COLUMNS: [(&str, &str); 8] = [
    ("", ""),
    ("max_error_pct_min", "max_error_pct_max"),
    ("mean_error_pct_min", "mean_error_pct_max"),
    ("total_error_pct_min", "total_error_pct_max"),
    ("rmse_min", "rmse_max"),
    ("max_abs_error_min", "max_abs_error_max"),
    ("bias_min", "bias_max"),
    ("within_pct_min", "within_pct_max"),
];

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
    /// Evaluations of several seeds' models that do not line up.
    #[error(transparent)]
    Seeds(#[from] SeedTableError),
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
        let what = model
            .estimators()
            .iter()
            .find(|e| e.spec.name == spec.name)
            .map(|e| {
                let (n, h) = (e.spec.inputs.len(), e.spec.hidden);
                match e.structure() {
                    "mlp" => format!("MLP {n}-{h}-1"),
                    "cascade" => format!("cascade MLP {n}-{h}-1"),
                    "greybox" => format!("grey-box, MLP {n}-{h}-1 on the residual"),
                    "greybox+vx" => format!("grey-box with vx, MLP {n}-{h}-1 on the residual"),
                    other => other.to_string(),
                }
            })
            .unwrap_or_default();
        let mut methods: Vec<(Method, String, Vec<f64>)> =
            vec![(Method::Network, what, net.clone())];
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
        if spec.variable == Variable::Slip && reference.has_loaded_radius() {
            let loaded = loaded_slip_series(spec, reference, &col)?;
            methods.push((
                Method::BaselineLoadedRadius,
                "eq. 3 (effective rolling radius at eq. 1's load)".to_string(),
                pick(&loaded),
            ));
        }
        let segments: &[Segment] = if spec.variable == Variable::Slip {
            &[Segment::All, Segment::Transient, Segment::Slipping]
        } else {
            &[Segment::All, Segment::Transient]
        };
        for (method, detail, est) in &methods {
            for &segment in segments {
                let keep: Vec<usize> = (0..ex.len())
                    .filter(|&i| match segment {
                        Segment::All => true,
                        Segment::Transient => tr[i],
                        Segment::Slipping => ex.target[i].abs() > SLIPPING,
                    })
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
                table.rows.push(EvalRow {
                    seeds: None,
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

/// Eq. 3 with the load-dependent effective rolling radius of a slip estimator's wheel over
/// the whole log ([`Reference::slip_loaded`]).
fn loaded_slip_series<'a>(
    spec: &EstimatorSpec,
    reference: &Reference,
    col: &ColumnOf<'a>,
) -> Result<Vec<f64>, EvaluateError> {
    let who = "eq. 3 with the loaded radius";
    let w = spec.wheel_index().expect("slip is per wheel");
    let wheel = crate::log::channels::Wheel::ALL[w];
    let omega_name = crate::log::channels::wheel(crate::log::channels::Quantity::Omega, wheel);
    let (vx, ax, ay) = (col("vx", who)?, col("ax", who)?, col("ay", who)?);
    let omega = col(omega_name, who)?;
    Ok((0..vx.len())
        .map(|i| {
            reference
                .slip_loaded(wheel, vx[i], omega[i], ax[i], ay[i])
                .expect("checked by has_loaded_radius")
        })
        .collect())
}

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
    /// `within_pct` (of the estimator's full-scale tolerance band).
    Within,
}

impl Figure {
    /// The figure in a set of metrics.
    pub fn of_metrics(self, m: &Metrics) -> f64 {
        match self {
            Figure::MaxError => m.max_error_pct,
            Figure::MeanError => m.mean_error_pct,
            Figure::TotalError => m.total_error_pct,
            Figure::Within => m.within_pct,
        }
    }

    fn of(self, r: &EvalRow) -> Option<f64> {
        r.metrics.as_ref().map(|m| self.of_metrics(m))
    }

    /// Whether a smaller or a larger value is better.
    pub fn better(self) -> Better {
        match self {
            Figure::Within => Better::Higher,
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
    /// Which samples.
    pub segment: Segment,
    /// The estimator whose value is [`PaperRow::vestim`] (the wheel the paper shows).
    pub estimator: String,
    /// The paper's value [%]: the error, or for bands the share the paper implies (100 %: "the
    /// estimate is within the band").
    pub paper: f64,
    /// vestim's value on the wheel the paper shows (RL for Fz, as its Figs. 4 and 9), or on the
    /// single estimator; over seeds, the median of the per-seed values.
    pub vestim: Option<f64>,
    /// Over seeds: the smallest and the largest per-seed value of [`PaperRow::vestim`] (equal
    /// to it for one seed).
    pub vestim_range: Option<(f64, f64)>,
    /// The number of seeds the figure is the median of.
    pub seeds: usize,
    /// vestim's worst value over the four wheels (per-wheel variables), of the medians.
    pub vestim_worst: Option<f64>,
    /// The physical baseline's value on the same wheel, if it has one.
    pub baseline: Option<f64>,
    /// A second baseline, where the variable has one (slip: eq. 3 with the loaded radius).
    pub baseline_alt: Option<f64>,
    /// Whether vestim's shown-wheel value (the median over seeds) matches or beats the paper's.
    pub met: Option<bool>,
}

impl PaperRow {
    /// Column names of [`PaperRow::cells`].
    pub const HEADERS: [&'static str; 8] = [
        "paper figure",
        "manoeuvre",
        "paper %",
        "vestim % (median [min-max] over seeds)",
        "worst seed %",
        "vestim worst wheel %",
        "physical baseline %",
        "matched (median)",
    ];

    /// The per-seed value furthest on the bad side (the largest error, the smallest share).
    pub fn worst_seed(&self) -> Option<f64> {
        self.vestim_range
            .map(|(lo, hi)| match self.figure.better() {
                Better::Lower => hi,
                Better::Higher => lo,
            })
    }

    /// The row as text cells, numbers written by `num`, a missing value or an unjudged
    /// figure as `-`.
    pub fn cells(&self, num: impl Fn(f64) -> String) -> [String; 8] {
        let opt = |v: Option<f64>| v.map_or_else(|| "-".to_string(), &num);
        let vestim = match (self.vestim, self.vestim_range) {
            (Some(v), Some((lo, hi))) if self.seeds > 1 => {
                format!("{} [{}-{}]", num(v), num(lo), num(hi))
            }
            (v, _) => opt(v),
        };
        let baseline = match (self.baseline, self.baseline_alt) {
            (b, Some(alt)) => format!("{} (static radius) / {} (loaded radius)", opt(b), num(alt)),
            (b, None) => opt(b),
        };
        [
            self.claim.clone(),
            self.manoeuvre.clone(),
            num(self.paper),
            vestim,
            opt(self.worst_seed()),
            opt(self.vestim_worst),
            baseline,
            self.met
                .map_or("-", |m| if m { "yes" } else { "no" })
                .to_string(),
        ]
    }
}

/// The paper's figures (§4 and §5.1) beside vestim's, from an evaluation table holding the
/// double lane change (`dlc`) and the cease manoeuvre (`cease`), one model's or the medians
/// over seeds ([`EvalTable::over_seeds`]):
///
/// | claim | paper |
/// |---|---|
/// | Fz max error, DLC (Fig. 4, rear left) | 10 % |
/// | Fy mean error, DLC (Fig. 5) | 15.8 % |
/// | slip within +-6 % of its peak, DLC (Fig. 6) | all samples |
/// | slip within +-6 % of its peak, cease, samples with `|slip| > 1 %` | all samples |
/// | yaw rate within +-5 %, DLC (Fig. 7) | all samples |
/// | Fz total error, cease (Fig. 9) | 3.86 % |
///
/// The paper shows one wheel per figure without always saying which; vestim reports the rear
/// left for Fz (the paper's Fig. 4 and eq. 1), the front left otherwise, and the worst wheel.
///
/// Slip's +-6 % is read as 6 % of the test's peak `|slip|` (full scale). On a lane change at
/// constant speed a wheel hardly slips (peaks near 0.001), so the paper's band is also judged
/// where slip is large: the cease manoeuvre's traction and braking phases
/// ([`Segment::Slipping`]), on the driven rear left wheel. An absolute band of 0.06 is not
/// used: eq. 3 with the static radius, whose total error is thousands of percent, passes it.
pub fn paper_comparison(table: &EvalTable, dlc: &str, cease: &str) -> Vec<PaperRow> {
    let claims: [Claim; 6] = [
        (
            "Fz max error (Fig. 4)",
            dlc,
            Variable::Fz,
            Figure::MaxError,
            Segment::All,
            10.0,
            "fz_rl",
        ),
        (
            "Fy mean error (Fig. 5)",
            dlc,
            Variable::Fy,
            Figure::MeanError,
            Segment::All,
            15.8,
            "fy_fl",
        ),
        (
            "slip within +-6 % of its peak (Fig. 6)",
            dlc,
            Variable::Slip,
            Figure::Within,
            Segment::All,
            100.0,
            "slip_fl",
        ),
        (
            "slip within +-6 % of its peak, traction and braking (|slip| > 1 %; Fig. 6's band where slip is large)",
            cease,
            Variable::Slip,
            Figure::Within,
            Segment::Slipping,
            100.0,
            "slip_rl",
        ),
        (
            "yaw rate within +-5 % (Fig. 7)",
            dlc,
            Variable::YawRate,
            Figure::Within,
            Segment::All,
            100.0,
            "yaw_rate",
        ),
        (
            "Fz total error (Fig. 9)",
            cease,
            Variable::Fz,
            Figure::TotalError,
            Segment::All,
            3.86,
            "fz_rl",
        ),
    ];
    claims
        .iter()
        .map(|&(claim, man, variable, figure, segment, paper, shown)| {
            paper_row(table, (claim, man, variable, figure, segment, paper, shown))
        })
        .collect()
}

/// A claim of the paper: its words, the manoeuvre, the variable, the metric, the samples, the
/// paper's value and the estimator shown.
pub type Claim<'a> = (&'a str, &'a str, Variable, Figure, Segment, f64, &'a str);

/// One claim read from `table` (one model's or the medians over seeds): the shown
/// estimator's value, its range over seeds, the worst wheel, the baselines, and whether the
/// value (the median) meets the paper's.
pub fn paper_row(
    table: &EvalTable,
    (claim, man, variable, figure, segment, paper, shown): Claim<'_>,
) -> PaperRow {
    let row = |estimator: &str, method: Method| table.find(man, estimator, method, segment);
    let value = |estimator: &str, method: Method| row(estimator, method).and_then(|r| figure.of(r));
    let shown_row = row(shown, Method::Network);
    let vestim = shown_row.and_then(|r| figure.of(r));
    let vestim_range = shown_row.and_then(|r| match (&r.seeds, &r.metrics) {
        (Some(s), Some(_)) => Some((figure.of_metrics(&s.min), figure.of_metrics(&s.max))),
        (None, Some(m)) => Some((figure.of_metrics(m), figure.of_metrics(m))),
        _ => None,
    });
    let seeds = shown_row
        .and_then(|r| r.seeds.as_ref())
        .map_or(1, |s| s.seeds.len());
    let wheels: Vec<f64> = table
        .rows
        .iter()
        .filter(|r| {
            r.manoeuvre == man
                && r.variable == variable
                && r.method == Method::Network
                && r.segment == segment
        })
        .filter_map(|r| figure.of(r))
        .collect();
    let vestim_worst = match figure.better() {
        Better::Lower => wheels.iter().copied().reduce(f64::max),
        Better::Higher => wheels.iter().copied().reduce(f64::min),
    };
    let met = vestim.map(|v| match figure.better() {
        Better::Lower => v <= paper,
        Better::Higher => v >= paper,
    });
    PaperRow {
        claim: claim.into(),
        manoeuvre: man.into(),
        variable,
        figure,
        segment,
        estimator: shown.into(),
        paper,
        vestim,
        vestim_range,
        seeds,
        vestim_worst,
        baseline: value(shown, Method::Baseline),
        baseline_alt: value(shown, Method::BaselineLoadedRadius),
        met,
    }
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
            // Slip: network, network fed the logged Fz, two baselines; over three segments.
            let (methods, segments) = if spec.variable == Variable::Slip {
                (4, 3)
            } else {
                (2, 2)
            };
            assert_eq!(rows.len(), segments * methods, "{}", spec.name);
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
            if spec.variable == Variable::Slip {
                let slipping = e
                    .table
                    .find("synthetic", &spec.name, Method::Network, Segment::Slipping)
                    .unwrap();
                let large = ex.target.iter().filter(|s| s.abs() > SLIPPING).count();
                assert_eq!(slipping.metrics.map_or(0, |m| m.n), large);
            }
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
        // Every figure is judged on the full-scale band, the slip also where it is large.
        assert!(rows
            .iter()
            .all(|r| r.figure != Figure::Within || r.met.is_some() || r.vestim.is_none()));
        assert!(rows
            .iter()
            .any(|r| r.variable == Variable::Slip && r.segment == Segment::Slipping));
    }
}
