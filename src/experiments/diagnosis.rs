//! The diagnosis study: calibration on the simulated training manoeuvres, the fault campaign
//! over the test manoeuvres and conditions, its tables, figures and targets, and the
//! report's diagnosis section ([`report_section`], called by `vestim reproduce`).
//!
//! The maths is in [`crate::diagnose`]; this module simulates, writes files and plots.

use super::report::Item;
use super::reproduce::{CEASE, DLC, TRAINING};
use super::robustness;
use crate::diagnose::calibrate::{self, Calibration, CalibrationConfig, Diagnosis};
use crate::diagnose::campaign::{self, display_size, Campaign, CampaignConfig};
use crate::diagnose::residual::{Geometry, Signals, NAMES, YAW_MEAN};
use crate::diagnose::tune::{self, TuningGrid};
use crate::diagnose::{DiagnoseError, FaultKind, ResidualSet, Sensor};
use crate::estimators::integrated::IntegratedModel;
use crate::experiments::training_set::TrainingSet;
use crate::fsio;
use crate::log::channels::Wheel;
use crate::plot::{self, Figure, Line, TimeSeries};
use crate::report::table::{fmt_sig, Table};
use crate::sim::{self, Manoeuvre, SimOptions};
use crate::vehicle::VehicleParams;
use std::path::{Path, PathBuf};

/// A named curve: its label, x values, y values and a third series drawn with it.
type Curve = (String, Vec<f64>, Vec<f64>, Vec<f64>);

/// An error of the study: the diagnosis itself, a figure or a file.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// The diagnosis.
    #[error(transparent)]
    Diagnose(#[from] DiagnoseError),
    /// A figure.
    #[error("figure {name}: {source}")]
    Plot {
        /// The figure.
        name: String,
        /// Why.
        #[source]
        source: plot::PlotError,
    },
    /// A file.
    #[error(transparent)]
    Write(#[from] fsio::WriteError),
}

fn simulate(car: &VehicleParams, name: &str, opts: &SimOptions) -> Result<Signals, DiagnoseError> {
    let m = Manoeuvre::builtin(name).map_err(|e| DiagnoseError::Simulate {
        name: name.into(),
        reason: e.to_string(),
    })?;
    let log =
        sim::simulate_with(car, &m, opts, &mut |_| {}).map_err(|e| DiagnoseError::Simulate {
            name: name.into(),
            reason: e.to_string(),
        })?;
    Signals::from_log(&log, name)
}

/// The fault-free calibration logs: the training manoeuvres of the built-in car.
pub fn calibration_logs(car: &VehicleParams) -> Result<Vec<(String, Signals)>, DiagnoseError> {
    TRAINING
        .iter()
        .map(|m| Ok((m.to_string(), simulate(car, m, &SimOptions::default())?)))
        .collect()
}

/// The held-in logs of the tuning ([`crate::diagnose::tune`]): the runs of the extended
/// training set (`assets/training_sets/extended.toml`) that the paper's set does not have
/// (braking and throttle in bends at 45, 95 and 120 km/h, friction 0.6-1.0, mass x0.8-x1.15;
/// the velocity profile on friction 0.7 with a heavier car). That set is checked on load to
/// hold no test manoeuvre or condition, and the estimators `train-estimators` trains by
/// default never saw these runs: they are neither the fit logs nor tests.
pub fn held_in_logs(car: &VehicleParams) -> Result<Vec<(String, Signals)>, DiagnoseError> {
    TrainingSet::paper()
        .held_in()
        .runs
        .iter()
        .map(|r| simulate_run(car, r, &r.options(), r.name.clone()))
        .collect()
}

/// One run of a training set simulated on `car` with `options`, its signals labelled `name`.
fn simulate_run(
    car: &VehicleParams,
    r: &crate::experiments::training_set::TrainingRun,
    options: &SimOptions,
    name: String,
) -> Result<(String, Signals), DiagnoseError> {
    let log =
        sim::simulate_with(&r.vehicle(car), &r.manoeuvre, options, &mut |_| {}).map_err(|e| {
            DiagnoseError::Simulate {
                name: name.clone(),
                reason: e.to_string(),
            }
        })?;
    let signals = Signals::from_log(&log, &name)?;
    Ok((name, signals))
}

/// Speed factors of the other fault-free driving ([`other_driving_logs`]).
pub const OTHER_SPEEDS: [f64; 2] = [0.8, 1.1];

/// [`OTHER_SPEEDS`] in words: "0.8 and 1.1".
fn other_speeds() -> String {
    OTHER_SPEEDS.map(|k| k.to_string()).join(" and ")
}

/// Fault-free driving that neither the calibration, the tuning nor the tests saw: each
/// held-in run ([`held_in_logs`]: braking and throttle in bends, the velocity profile; their
/// roads, friction and loads) driven at each of [`OTHER_SPEEDS`] times its speed. The campaign
/// counts both sets' false alarms on it apart from the test driving's
/// ([`Campaign::other_fault_free`]): hard driving at speeds the tuning did not see.
pub fn other_driving_logs(car: &VehicleParams) -> Result<Vec<(String, Signals)>, DiagnoseError> {
    let mut out = Vec::new();
    for r in &TrainingSet::paper().held_in().runs {
        for k in OTHER_SPEEDS {
            let options = SimOptions {
                speed_scale: r.speed_scale * k,
                ..r.options()
            };
            out.push(simulate_run(
                car,
                r,
                &options,
                format!("{} at {k}x speed", r.name),
            )?);
        }
    }
    Ok(out)
}

/// The test logs: the double lane change, the cease manoeuvre and the double lane change at
/// 60 km/h, loaded and wet ([`robustness::conditions`]).
pub fn test_logs(car: &VehicleParams) -> Result<Vec<(String, Signals)>, DiagnoseError> {
    let mut out = vec![
        (DLC.to_string(), simulate(car, DLC, &SimOptions::default())?),
        (
            CEASE.to_string(),
            simulate(car, CEASE, &SimOptions::default())?,
        ),
    ];
    for c in robustness::conditions(car) {
        out.push((
            format!("{DLC} ({})", c.name),
            simulate(&c.vehicle, DLC, &c.options)?,
        ));
    }
    Ok(out)
}

/// Calibrates `set` on the built-in car's training manoeuvres, its thresholds, operating
/// tolerance and `yaw_mean` window chosen on the held-in logs ([`held_in_logs`],
/// [`tune::calibrate_tuned`]).
pub fn calibrate_builtin(
    set: ResidualSet,
    model: Option<&IntegratedModel>,
    seed: u64,
) -> Result<Calibration, DiagnoseError> {
    let car = VehicleParams::e30_325i();
    let logs = calibration_logs(&car)?;
    let held_in = held_in_logs(&car)?;
    tune::calibrate_tuned(
        set,
        model,
        Geometry::from(&car),
        &logs,
        &held_in,
        &CalibrationConfig {
            seed,
            ..CalibrationConfig::default()
        },
        &TuningGrid::default(),
    )
}

/// A campaign with both residual sets, and their calibrations.
pub struct Study {
    /// The model diagnosed: the one given, with the yaw-rate estimator that
    /// [`run_study`]'s choice kept.
    pub model: IntegratedModel,
    /// Where [`run_study`] was given yaw-rate estimators to choose from: each one's held-in
    /// tuning, in the order given, and the index of the one kept.
    pub gyro_choice: Option<(Vec<GyroCandidate>, usize)>,
    /// The campaign.
    pub campaign: Campaign,
    /// Network calibration.
    pub network: Calibration,
    /// Physics calibration.
    pub physics: Calibration,
    /// One example diagnosis per figure: (title, log label, fault, diagnosis, signals).
    pub examples: Vec<Example>,
}

/// One diagnosis shown as a figure.
pub struct Example {
    /// File stem.
    pub stem: String,
    /// What it shows.
    pub title: String,
    /// The fault's onset \[s\].
    pub onset: f64,
    /// The residual plotted.
    pub residual: usize,
    /// The signals' time.
    pub t: Vec<f64>,
    /// The diagnosis.
    pub diagnosis: Diagnosis,
}

/// One yaw-rate estimator the diagnosis could read, judged on the held-in logs.
#[derive(Debug, Clone, PartialEq)]
pub struct GyroCandidate {
    /// Its candidate name ([`crate::estimators::integrated::TrainedEstimator::structure`]).
    pub candidate: String,
    /// What computes it, in words.
    pub describe: String,
    /// The row its tuning chose on the held-in logs.
    pub row: tune::TuningRow,
}

/// The network set's calibration with each of `candidates` as the model's yaw-rate estimator
/// (the only estimator the residuals read), on the built-in car's calibration and held-in logs
/// ([`choose_gyro_sensor_on`]).
pub fn choose_gyro_sensor(
    model: &IntegratedModel,
    candidates: &[crate::estimators::integrated::TrainedEstimator],
    seed: u64,
) -> Result<(IntegratedModel, Calibration, Vec<GyroCandidate>, usize), DiagnoseError> {
    let car = VehicleParams::e30_325i();
    choose_gyro_sensor_on(
        model,
        candidates,
        Geometry::from(&car),
        &calibration_logs(&car)?,
        &held_in_logs(&car)?,
        &CalibrationConfig {
            seed,
            ..CalibrationConfig::default()
        },
        &TuningGrid::default(),
    )
}

/// The network set calibrated on `fit_logs` and tuned on `held_in`
/// ([`tune::calibrate_tuned`]) with each of `candidates` as the model's yaw-rate estimator, and
/// the index of the one kept: the most 2 deg/s gyro biases found within 1 s on the held-in
/// logs, then the most small ones, then the most held-in driving tested (the tuning's own
/// rule); the first on a tie. No test log plays a part. The candidates are compared at the
/// grid's first envelope factor and one noise draw per held-in log (a ninth of the cost of the
/// whole grid at three draws); the kept one is then tuned over every factor and draw. Returns
/// the model with the kept estimator, its calibration over the whole grid, and each
/// candidate's comparison.
pub fn choose_gyro_sensor_on(
    model: &IntegratedModel,
    candidates: &[crate::estimators::integrated::TrainedEstimator],
    geometry: Geometry,
    fit_logs: &[(String, Signals)],
    held_in: &[(String, Signals)],
    cfg: &CalibrationConfig,
    grid: &TuningGrid,
) -> Result<(IntegratedModel, Calibration, Vec<GyroCandidate>, usize), DiagnoseError> {
    if let Some(c) = candidates.iter().find(|c| c.spec.name != "yaw_rate") {
        return Err(DiagnoseError::Calibration(format!(
            "a gyro candidate must be a yaw-rate estimator, not {}",
            c.spec.name
        )));
    }
    // Each candidate's calibration is independent of the others' (in parallel; the choice
    // below is in the order given, so the result does not depend on the threads).
    use rayon::prelude::*;
    // Compared at the grid's first envelope factor and one noise draw per held-in log; the
    // kept one is then tuned over all.
    let compare = TuningGrid {
        envelopes: grid.envelopes.first().map(|e| vec![*e]).unwrap_or_default(),
        draws: 1,
        ..grid.clone()
    };
    let tune_on = |m: &IntegratedModel, g: &TuningGrid| {
        tune::calibrate_tuned(
            ResidualSet::Network,
            Some(m),
            geometry,
            fit_logs,
            held_in,
            cfg,
            g,
        )
    };
    let calibrated: Vec<(IntegratedModel, Calibration, tune::TuningRow)> = candidates
        .par_iter()
        .map(|c| {
            let estimators = model
                .estimators()
                .iter()
                .map(|e| {
                    if e.spec.name == "yaw_rate" {
                        c.clone()
                    } else {
                        e.clone()
                    }
                })
                .collect();
            let m = IntegratedModel::new(estimators, model.metadata.clone())
                .map_err(|e| DiagnoseError::Calibration(e.to_string()))?;
            let cal = tune_on(&m, &compare)?;
            let row = cal
                .tuning
                .as_ref()
                .map(|t| t.chosen().clone())
                .ok_or_else(|| DiagnoseError::Calibration("the calibration is not tuned".into()))?;
            Ok((m, cal, row))
        })
        // Every result first, then the first error in the candidates' order: the same error
        // whichever thread fails first.
        .collect::<Vec<Result<_, DiagnoseError>>>()
        .into_iter()
        .collect::<Result<_, DiagnoseError>>()?;
    let key = |r: &tune::TuningRow| (r.target_detected, r.detected, r.tested);
    let mut kept: Option<usize> = None;
    for (i, (_, _, row)) in calibrated.iter().enumerate() {
        let better = kept.is_none_or(|k| {
            key(row).partial_cmp(&key(&calibrated[k].2)) == Some(std::cmp::Ordering::Greater)
        });
        if better {
            kept = Some(i);
        }
    }
    let i = kept.ok_or_else(|| {
        DiagnoseError::Calibration("give at least one yaw-rate estimator to choose from".into())
    })?;
    let rows = candidates
        .iter()
        .zip(&calibrated)
        .map(|(c, (_, _, row))| GyroCandidate {
            candidate: c.structure().to_string(),
            describe: c.describe(),
            row: row.clone(),
        })
        .collect();
    let (m, mut cal, _) = calibrated.into_iter().nth(i).expect("kept is an index");
    if compare != *grid {
        cal = tune_on(&m, grid)?;
    }
    Ok((m, cal, rows, i))
}

/// Calibrates both sets and runs the campaign over the test manoeuvres. With
/// `gyro_candidates` (yaw-rate estimators trained beside the model's, e.g. every candidate of
/// `--arch auto`), the network set reads the one [`choose_gyro_sensor`] keeps.
pub fn run_study(
    model: &IntegratedModel,
    gyro_candidates: &[crate::estimators::integrated::TrainedEstimator],
    cfg: &CampaignConfig,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Study, DiagnoseError> {
    let car = VehicleParams::e30_325i();
    let (model, network, gyro_choice) = if gyro_candidates.is_empty() {
        let network = calibrate_builtin(ResidualSet::Network, Some(model), cfg.seed)?;
        (model.clone(), network, None)
    } else {
        let (m, cal, rows, i) = choose_gyro_sensor(model, gyro_candidates, cfg.seed)?;
        (m, cal, Some((rows, i)))
    };
    let model = &model;
    let physics = calibrate_builtin(ResidualSet::Physics, None, cfg.seed)?;
    let logs = test_logs(&car)?;
    let mut campaign = campaign::run(cfg, Some(model), &[&network, &physics], &logs, progress)?;
    if cfg.other_draws > 0 {
        campaign.other_fault_free = campaign::fault_free_runs(
            cfg,
            Some(model),
            &[&network, &physics],
            &other_driving_logs(&car)?,
            progress,
        )?;
    }
    // Examples on the double lane change: a 2 deg/s gyro bias and a dropout of omega_rl.
    let mut examples = Vec::new();
    let (label, base) = &logs[0];
    for (stem, sensor, kind, size, residual) in [
        (
            "diagnosis-gyro-bias",
            Sensor::YawRate,
            FaultKind::Bias,
            Some(2f64.to_radians()),
            YAW_MEAN,
        ),
        (
            "diagnosis-wheel-dropout",
            Sensor::Wheel(Wheel::RL),
            FaultKind::Dropout,
            None,
            6,
        ),
    ] {
        let onset = 3.0;
        let mut s = base.clone();
        s.add_noise(&network.config.noise, cfg.seed);
        let f = crate::diagnose::Fault {
            sensor,
            kind,
            onset,
            duration: Some(cfg.duration),
            size,
            rate: cfg.spike_rate,
            seed: cfg.seed,
        };
        s.apply(&[f]);
        let d = calibrate::diagnose(&network, Some(model), &s, 1.0)?;
        examples.push(Example {
            stem: stem.into(),
            title: format!(
                "{label}: {}, residual {} (network set)",
                f.describe(),
                NAMES[residual]
            ),
            onset,
            residual,
            t: s.t.clone(),
            diagnosis: d,
        });
    }
    Ok(Study {
        model: model.clone(),
        gyro_choice,
        campaign,
        network,
        physics,
        examples,
    })
}

fn pct(v: f64) -> String {
    format!("{:.1}", v * 100.0)
}

fn opt(v: Option<f64>, f: impl Fn(f64) -> String) -> String {
    v.map(f).unwrap_or_else(|| "-".into())
}

/// The summary table (one row per set, sensor, kind and size).
pub fn summary_table(c: &Campaign) -> Table {
    let mut t = Table::new([
        "set",
        "sensor",
        "kind",
        "size",
        "unit",
        "runs",
        "detected %",
        "within 1 s %",
        "median delay [s]",
        "p95 delay [s]",
        "isolated %",
        "kind right %",
    ]);
    for r in c.summary() {
        let (v, u) = r
            .size
            .map(|s| display_size(r.sensor, r.kind, s))
            .unwrap_or((f64::NAN, "-"));
        t.push_row([
            r.set.name().to_string(),
            r.sensor.name().to_string(),
            r.kind.name().to_string(),
            if v.is_nan() {
                "-".into()
            } else {
                fmt_sig(v, 3)
            },
            u.to_string(),
            r.cases.to_string(),
            pct(r.detection_rate),
            pct(r.detected_within_1s),
            opt(r.delay_median, |v| format!("{v:.2}")),
            opt(r.delay_p95, |v| format!("{v:.2}")),
            opt(r.isolation_accuracy, pct),
            opt(r.kind_accuracy, pct),
        ])
        .expect("12 cells");
    }
    t
}

/// The sensor confusion matrix of `set` (rows: true sensor; columns: isolated).
pub fn confusion_table(c: &Campaign, set: ResidualSet) -> Table {
    let mut h = vec!["true \\ isolated".to_string()];
    h.extend(Sensor::ALL.iter().map(|s| s.name().to_string()));
    h.push("accuracy %".into());
    let mut t = Table::new(h);
    let m = c.confusion(set);
    for (i, s) in Sensor::ALL.iter().enumerate() {
        let total: usize = m[i].iter().sum();
        let mut row = vec![s.name().to_string()];
        row.extend(m[i].iter().map(|v| v.to_string()));
        row.push(if total > 0 {
            pct(m[i][i] as f64 / total as f64)
        } else {
            "-".into()
        });
        t.push_row(row).expect("cells");
    }
    t
}

/// The kind confusion matrix of `set` (runs isolated to the right sensor).
pub fn kind_table(c: &Campaign, set: ResidualSet) -> Table {
    let mut h = vec!["true \\ named".to_string()];
    h.extend(FaultKind::ALL.iter().map(|k| k.name().to_string()));
    let mut t = Table::new(h);
    let m = c.kind_confusion(set);
    for (i, k) in FaultKind::ALL.iter().enumerate() {
        let mut row = vec![k.name().to_string()];
        row.extend(m[i].iter().map(|v| v.to_string()));
        t.push_row(row).expect("cells");
    }
    t
}

/// Fault-free alarms per test log and set.
pub fn false_alarm_table(c: &Campaign) -> Table {
    let mut t = Table::new(["set", "log", "hours", "alarms", "per hour", "sensors named"]);
    for f in c.fault_free.iter().chain(&c.other_fault_free) {
        let mut names: Vec<&str> = f.alarm_sensors.iter().map(|s| s.name()).collect();
        names.dedup();
        t.push_row([
            f.set.name().to_string(),
            f.log.clone(),
            format!("{:.3}", f.seconds / 3600.0),
            f.alarms.to_string(),
            format!("{:.2}", f.alarms as f64 / (f.seconds / 3600.0)),
            names.join(" "),
        ])
        .expect("6 cells");
    }
    for set in [ResidualSet::Network, ResidualSet::Physics] {
        let mut totals = vec![("all test driving", c.false_alarms_per_hour(set))];
        if !c.other_fault_free.is_empty() {
            totals.insert(
                0,
                (
                    "all other driving (not judged)",
                    c.other_false_alarms_per_hour(set),
                ),
            );
        }
        for (label, (n, h, r)) in totals {
            t.push_row([
                set.name().to_string(),
                label.into(),
                format!("{h:.3}"),
                n.to_string(),
                format!("{r:.2}"),
                String::new(),
            ])
            .expect("6 cells");
        }
    }
    t
}

/// Smallest detectable size per sensor and kind (>= 95 % detected), both sets.
pub fn smallest_table(c: &Campaign) -> Table {
    let mut t = Table::new([
        "sensor",
        "kind",
        "unit",
        "network",
        "physics",
        "network / physics",
    ]);
    for s in &c.config.sensors {
        for k in &c.config.kinds {
            if !k.needs_size() {
                continue;
            }
            let get = |set| c.smallest_detectable(set, *s, *k, 0.95, None);
            let (n, p) = (get(ResidualSet::Network), get(ResidualSet::Physics));
            let unit = display_size(*s, *k, 1.0).1;
            let shown = |v: Option<f64>| opt(v, |x| fmt_sig(display_size(*s, *k, x).0, 3));
            t.push_row([
                s.name().to_string(),
                k.name().to_string(),
                unit.to_string(),
                shown(n),
                shown(p),
                match (n, p) {
                    (Some(a), Some(b)) => format!("{:.2}", a / b),
                    _ => "-".into(),
                },
            ])
            .expect("6 cells");
        }
    }
    t
}

/// The smallest gyro bias detected in at least 95 % of the runs at each threshold scale of
/// the ROC curves, with the false alarms per hour there on the test driving and on the test
/// and other driving together, both sets (`smallest-by-scale.csv`): what each set detects at
/// the same false-alarm rate.
pub fn smallest_by_scale_table(c: &Campaign) -> Table {
    let mut t = Table::new([
        "set",
        "threshold scale",
        "false alarms per hour, test driving",
        "false alarms per hour, test and other driving",
        "smallest gyro bias (deg/s)",
    ]);
    for set in [ResidualSet::Network, ResidualSet::Physics] {
        let all = c.false_alarms_at_scales(set, true);
        for ((scale, per_hour, size), all) in c
            .smallest_detectable_by_scale(set, Sensor::YawRate, FaultKind::Bias, 0.95)
            .into_iter()
            .zip(all)
        {
            t.push_row([
                set.name().to_string(),
                fmt_sig(scale, 3),
                format!("{per_hour:.2}"),
                format!("{all:.2}"),
                opt(size, |x| fmt_sig(x.to_degrees(), 3)),
            ])
            .expect("5 cells");
        }
    }
    t
}

/// The physics set compared with the network set at the same false-alarm rate
/// ([`physics_at_network_rate`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AtRate {
    /// The network set's false alarms per hour at its calibrated thresholds (scale 1, counted
    /// as the ROC counts every scale).
    pub network_rate: f64,
    /// Threshold scales at which the physics set raises no more false alarms than that.
    pub scales: usize,
    /// Over those scales, the smallest gyro bias the physics set finds in 95 % of the runs
    /// \[rad/s\], with the scale (the largest one for that size) and its rate there; `None`
    /// where it finds none of the grid there.
    pub physics: Option<(f64, f64, f64)>,
}

/// What the physics set detects at a false-alarm rate no higher than the network set's at its
/// calibrated thresholds, over the test driving (and, with `other`, the other fault-free
/// driving as well): see [`AtRate`]. Both rates are counted alike, at every threshold scale of
/// the ROC curves; `None` where the grid has no calibrated scale (1).
pub fn physics_at_network_rate(c: &Campaign, other: bool) -> Option<AtRate> {
    let calibrated = c.config.threshold_scales.iter().position(|s| *s == 1.0)?;
    let network_rate = c.false_alarms_at_scales(ResidualSet::Network, other)[calibrated];
    let rates = c.false_alarms_at_scales(ResidualSet::Physics, other);
    let sizes = c.smallest_detectable_by_scale(
        ResidualSet::Physics,
        Sensor::YawRate,
        FaultKind::Bias,
        0.95,
    );
    let qualifying: Vec<(f64, f64, Option<f64>)> = sizes
        .into_iter()
        .zip(rates)
        .filter(|(_, rate)| *rate <= network_rate)
        .map(|((scale, _, size), rate)| (scale, rate, size))
        .collect();
    let physics = qualifying
        .iter()
        .filter_map(|(scale, rate, size)| size.map(|s| (s, *scale, *rate)))
        .min_by(|a, b| a.0.total_cmp(&b.0).then(b.1.total_cmp(&a.1)));
    Some(AtRate {
        network_rate,
        scales: qualifying.len(),
        physics,
    })
}

/// One target and what was measured.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Target {
    /// The target in words.
    pub target: String,
    /// What was measured.
    pub measured: String,
    /// Met or not.
    pub met: bool,
    /// When missed: by how much and why.
    pub note: String,
}

/// The four targets, checked on the campaign.
pub fn targets(study: &Study) -> Vec<Target> {
    let c = &study.campaign;
    let mut out = Vec::new();
    let (n, h, r) = c.false_alarms_per_hour(ResidualSet::Network);
    let worst = c
        .fault_free
        .iter()
        .filter(|f| f.set == ResidualSet::Network && f.alarms > 0)
        .map(|f| format!("{} ({} alarms)", f.log, f.alarms))
        .collect::<Vec<_>>()
        .join(", ");
    out.push(Target {
        target: "at most 1 false alarm per hour of fault-free driving (network set)".into(),
        measured: if c.other_fault_free.is_empty() {
            format!("{n} alarms in {h:.2} h = {r:.2} per hour")
        } else {
            let (on, oh, or) = c.other_false_alarms_per_hour(ResidualSet::Network);
            let (pn, _, pr) = c.other_false_alarms_per_hour(ResidualSet::Physics);
            format!("{n} alarms in {h:.2} h = {r:.2} per hour; on {oh:.2} h of other hard driving (not judged: the held-in runs at {} times their speed) {on} = {or:.2} per hour, the physics set {pn} = {pr:.2} per hour", other_speeds())
        },
        met: r <= 1.0,
        note: if r <= 1.0 {
            String::new()
        } else {
            format!("{:.1}x the target; alarms on {worst}: manoeuvres harder than the calibration logs, where a residual's error exceeds its calibrated model", r)
        },
    });
    let (ok, all) = c.gyro_bias_within_1s(ResidualSet::Network);
    let rate = ok as f64 / all.max(1) as f64;
    out.push(Target {
        target: "2 deg/s gyro bias detected within 1 s and isolated to the gyro in >= 95 % of runs"
            .into(),
        measured: format!("{ok} of {all} runs ({})", pct(rate) + " %"),
        met: rate >= 0.95,
        note: if rate >= 0.95 {
            String::new()
        } else {
            miss_reason(
                study,
                ResidualSet::Network,
                Sensor::YawRate,
                FaultKind::Bias,
            )
        },
    });
    let (ok, all) = c.wheel_dropout_within_0_2s(ResidualSet::Network);
    let rate = ok as f64 / all.max(1) as f64;
    out.push(Target {
        target: "wheel-speed dropout detected within 0.2 s and isolated to the right wheel in >= 95 % of runs".into(),
        measured: format!("{ok} of {all} runs ({} %)", pct(rate)),
        met: rate >= 0.95,
        note: if rate >= 0.95 {
            String::new()
        } else {
            format!("{:.1} points short", (0.95 - rate) * 100.0)
        },
    });
    let n = c.smallest_detectable(
        ResidualSet::Network,
        Sensor::YawRate,
        FaultKind::Bias,
        0.95,
        None,
    );
    let p = c.smallest_detectable(
        ResidualSet::Physics,
        Sensor::YawRate,
        FaultKind::Bias,
        0.95,
        None,
    );
    let (met, measured, note) = match (n, p) {
        (Some(a), Some(b)) => (
            a <= 0.5 * b,
            format!(
                "network {:.3} deg/s, physics {:.3} deg/s (ratio {:.2})",
                a.to_degrees(),
                b.to_degrees(),
                a / b
            ),
            if a <= 0.5 * b {
                String::new()
            } else {
                format!(
                    "ratio {:.2} instead of <= 0.5 (runs detected per size: {}); the yaw residuals' thresholds are what the held-in logs (not tests) need for no false alarm, network: {}; physics: {}. Both estimators err on the held-in driving (braking and throttle in bends, other speeds, friction and loads than their fit logs) for longer than yaw_mean's window, and a bias below that error is not told from it; a ratio of 0.5 would need the network to find {:.2} deg/s",
                    a / b,
                    detection_by_size(c),
                    raised_thresholds(&study.network, &[YAW_MEAN, 0]),
                    raised_thresholds(&study.physics, &[YAW_MEAN, 0]),
                    0.5 * b.to_degrees()
                ) + &match gyro_bias_runs_alike(c) {
                    (alike, runs) if alike == runs && runs > 0 => format!(
                        ". Both sets detect every one of the {runs} gyro-bias runs alike (the same runs, the same delays): the first alarm comes from a residual they share (the ay and steering relations read the gyro too), never from the yaw residuals, the only ones that differ; the ratio stays 1 until the network's yaw residual alarms sooner than those"
                    ),
                    (alike, runs) => format!(
                        ". {alike} of the {runs} gyro-bias runs are detected alike by both sets (same delay)"
                    ),
                }
            },
        ),
        (Some(a), None) => (
            true,
            format!(
                "network {:.3} deg/s, physics: none of the grid",
                a.to_degrees()
            ),
            String::new(),
        ),
        _ => (
            false,
            "network: none of the grid".into(),
            "no size of the grid is detected in 95 % of runs".into(),
        ),
    };
    // At the same false-alarm rate: the thresholds each set is calibrated to (on the held-in
    // driving) give each its own rate on the test driving; the ROC's threshold scales compare
    // them where the physics set raises no more false alarms there than the network set. The
    // target is judged on the test driving (where the false-alarm target counts); the same
    // comparison over the test and the other driving is reported beside it.
    let calibrated_ok = met;
    let at_rate = |at: Option<AtRate>, over: &str| -> (bool, String, Option<(f64, f64)>) {
        match (n, at) {
            (_, None) => (
                false,
                format!("not compared at the same rate {over}: the threshold scales have no 1"),
                None,
            ),
            (None, Some(_)) => (false, String::new(), None),
            (Some(_), Some(AtRate { network_rate, scales: 0, .. })) => (
                calibrated_ok,
                format!("{over} the physics set raises more false alarms than the network set's {network_rate:.2} per hour at every threshold scale"),
                None,
            ),
            (Some(a), Some(AtRate { network_rate, physics: None, .. })) => (
                true,
                format!("{over} (network {network_rate:.2} per hour at its thresholds, network {:.3} deg/s) the physics set finds no size of the grid", a.to_degrees()),
                None,
            ),
            (Some(a), Some(AtRate { network_rate, physics: Some((m, scale, rate)), .. })) => (
                a <= 0.5 * m,
                format!(
                    "{over} (network {network_rate:.2} per hour at its thresholds, physics {rate:.2} at {}x its thresholds) physics {:.3} deg/s (ratio {:.2})",
                    fmt_sig(scale, 3),
                    m.to_degrees(),
                    a / m
                ),
                Some((a / m, scale)),
            ),
        }
    };
    let (ok, on_test, ratio) = at_rate(
        physics_at_network_rate(c, false),
        "at the same false-alarm rate on the test driving",
    );
    let (_, on_all, _) = at_rate(
        physics_at_network_rate(c, true).filter(|_| !c.other_fault_free.is_empty()),
        "over the test and the other driving",
    );
    let mut measured = format!("{measured}; {on_test}");
    if !c.other_fault_free.is_empty() {
        measured = format!("{measured}; {on_all}");
    }
    let note = match ratio {
        Some((r, scale)) if calibrated_ok && !ok && scale < 1.0 => {
            let why = format!(
                "at the same false-alarm rate on the test driving the ratio is {r:.2}: the physics set finds the network set's size at {}x its thresholds. Each set's thresholds are what the held-in driving needs for no false alarm (braking and throttle in bends at other speeds, on other friction and with other loads), which no test log drives; the physics set's are far above what the test driving needs, so the comparison at the calibrated thresholds credits the networks with that margin",
                fmt_sig(scale, 3)
            );
            if note.is_empty() {
                why
            } else {
                format!("{note}; {why}")
            }
        }
        _ if !ok && note.is_empty() => on_test.clone(),
        _ => note,
    };
    let met = calibrated_ok && ok;
    out.push(Target {
        target: "smallest detectable gyro bias with network residuals <= half the physics-only one at the same false-alarm rate"
            .into(),
        measured,
        met,
        note,
    });
    out
}

/// Gyro-bias runs detected per size below 2 deg/s, both sets: "0.5 deg/s: network 10/15,
/// physics 8/15; ...".
fn detection_by_size(c: &Campaign) -> String {
    let rows = c.summary();
    let mut out = Vec::new();
    for r in rows.iter().filter(|r| {
        r.set == ResidualSet::Network
            && r.sensor == Sensor::YawRate
            && r.kind == FaultKind::Bias
            && r.size
                .is_some_and(|s| s.to_degrees() < 1.9 && s.to_degrees() > 0.3)
    }) {
        let p = rows.iter().find(|q| {
            q.set == ResidualSet::Physics
                && q.sensor == r.sensor
                && q.kind == r.kind
                && q.size == r.size
        });
        let count = |x: &campaign::SummaryRow| {
            format!(
                "{}/{}",
                (x.detection_rate * x.cases as f64).round(),
                x.cases
            )
        };
        out.push(format!(
            "{} deg/s: network {}, physics {}",
            fmt_sig(r.size.unwrap_or(0.0).to_degrees(), 2),
            count(r),
            p.map(count).unwrap_or_else(|| "-".into())
        ));
    }
    out.join("; ")
}

/// Whether the two residual sets detect every gyro-bias run alike (same run detected, same
/// delay): then the first alarm comes from a residual both sets share, never from the yaw
/// residuals, which are all that differ. `(alike, runs)`.
fn gyro_bias_runs_alike(c: &Campaign) -> (usize, usize) {
    let bias =
        |x: &&campaign::Case| x.fault.sensor == Sensor::YawRate && x.fault.kind == FaultKind::Bias;
    let net: Vec<&campaign::Case> = c
        .cases
        .iter()
        .filter(bias)
        .filter(|x| x.set == ResidualSet::Network)
        .collect();
    let alike = net
        .iter()
        .filter(|n| {
            c.cases.iter().filter(bias).any(|p| {
                p.set == ResidualSet::Physics
                    && p.log == n.log
                    && p.fault == n.fault
                    && p.delay == n.delay
            })
        })
        .count();
    (alike, net.len())
}

fn miss_reason(study: &Study, set: ResidualSet, s: Sensor, k: FaultKind) -> String {
    let c = &study.campaign;
    let cs: Vec<_> = c
        .cases
        .iter()
        .filter(|x| {
            x.set == set
                && x.fault.sensor == s
                && x.fault.kind == k
                && x.fault
                    .size
                    .is_some_and(|v| (v.to_degrees() - 2.0).abs() < 1e-9)
        })
        .collect();
    let missed = cs.iter().filter(|x| x.delay.is_none()).count();
    let late = cs
        .iter()
        .filter(|x| x.delay.is_some_and(|d| d > 1.0))
        .count();
    let wrong = cs
        .iter()
        .filter(|x| x.delay.is_some() && x.isolated != Some(s))
        .map(|x| {
            format!(
                "{} on {}",
                x.isolated.map(|s| s.name()).unwrap_or("-"),
                x.log
            )
        })
        .collect::<Vec<_>>();
    let late_runs: Vec<String> = cs
        .iter()
        .filter_map(|x| {
            x.delay
                .filter(|d| *d > 1.0)
                .map(|d| format!("{} from {:.2} s: {:.2} s", x.log, x.fault.onset, d))
        })
        .collect();
    let mut why = format!(
        "{missed} missed, {late} later than 1 s{}, {} isolated elsewhere ({})",
        if late_runs.is_empty() {
            String::new()
        } else {
            format!(" ({})", late_runs.join("; "))
        },
        wrong.len(),
        wrong.join(", ")
    );
    if late + missed > 0 {
        why += &format!(
            "; the thresholds are what the held-in logs (not tests) need for no false alarm: {}",
            raised_thresholds(&study.network, &[YAW_MEAN, 0, 1])
        );
    }
    if !wrong.is_empty() {
        why += &format!(
            "; the yaw-rate network reads ay (its sensitivity to ay is about 1/vx), so in the network set an ay bias of -vx b moves the yaw, yaw_mean and ay residuals as a gyro bias b does, and only the delta residual (envelope {:.2} deg of steering-wheel angle) tells the two apart; eq. 4 reads no ay",
            (study.network.models[3].s0 * study.network.models[3].scale).to_degrees()
        );
    }
    why
}

/// The thresholds of `residuals` in words: each with how far the held-in logs raised it
/// above the fit logs' and which held-in log did ("yaw_mean 1672 (4.2x the fit logs' 398, set
/// by bends_120-m0.9)").
fn raised_thresholds(cal: &Calibration, residuals: &[usize]) -> String {
    residuals
        .iter()
        .map(|&i| {
            let h = cal.thresholds[i];
            match cal.tuning.as_ref().map(|t| t.chosen()) {
                Some(r) if h > r.fit_thresholds[i] * 1.0001 => format!(
                    "{} {} ({:.1}x the fit logs' {}, set by {})",
                    NAMES[i],
                    fmt_sig(h, 3),
                    h / r.fit_thresholds[i],
                    fmt_sig(r.fit_thresholds[i], 3),
                    r.held_in_worst[i]
                ),
                _ => format!("{} {} (the fit logs')", NAMES[i], fmt_sig(h, 3)),
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The tuning on held-in logs of a calibration ([`tune::calibrate_tuned`]): every candidate
/// window and tolerance, what it found on the held-in logs and its thresholds.
pub fn tuning_table(cal: &Calibration) -> Table {
    let mut h: Vec<String> = [
        "window [s]",
        "tolerance [m/s^2]",
        "envelope factor",
        "held-in tested %",
        "small gyro biases found",
        "2 deg/s within 1 s",
        "chosen",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    h.extend(NAMES.iter().map(|n| format!("threshold {n}")));
    let mut t = Table::new(h);
    if let Some(tu) = &cal.tuning {
        for (i, r) in tu.rows.iter().enumerate() {
            let mut row = vec![
                format!("{}", r.window as f64 * 0.01),
                fmt_sig(r.tolerance, 3),
                fmt_sig(r.envelope, 2),
                pct(r.tested),
                format!("{}/{}", r.detected, r.runs),
                format!("{}/{}", r.target_detected, r.target_runs),
                if i == tu.chosen { "yes" } else { "" }.to_string(),
            ];
            row.extend(r.thresholds.iter().map(|v| fmt_sig(*v, 3)));
            t.push_row(row).expect("cells");
        }
    }
    t
}

/// The choice of the gyro's virtual sensor ([`choose_gyro_sensor`]): per candidate what its
/// tuning found on the held-in logs; empty without a choice.
pub fn gyro_choice_table(study: &Study) -> Table {
    let mut t = Table::new([
        "candidate",
        "estimator",
        "2 deg/s within 1 s (held-in)",
        "small gyro biases found (held-in)",
        "held-in tested %",
        "window [s]",
        "tolerance [m/s^2]",
        "envelope factor",
        "threshold yaw_mean",
        "kept",
    ]);
    if let Some((rows, kept)) = &study.gyro_choice {
        for (i, c) in rows.iter().enumerate() {
            let r = &c.row;
            t.push_row([
                c.candidate.clone(),
                c.describe.clone(),
                format!("{}/{}", r.target_detected, r.target_runs),
                format!("{}/{}", r.detected, r.runs),
                pct(r.tested),
                format!("{}", r.window as f64 * 0.01),
                fmt_sig(r.tolerance, 3),
                fmt_sig(r.envelope, 2),
                fmt_sig(r.thresholds[YAW_MEAN], 3),
                if i == *kept { "yes" } else { "" }.to_string(),
            ])
            .expect("cells");
        }
    }
    t
}

/// The targets as a table.
pub fn targets_table(ts: &[Target]) -> Table {
    let mut t = Table::new(["target", "measured", "met", "where missed"]);
    for x in ts {
        t.push_row([
            x.target.clone(),
            x.measured.clone(),
            if x.met { "yes" } else { "no" }.to_string(),
            x.note.clone(),
        ])
        .expect("4 cells");
    }
    t
}

/// The fault signature matrix of a calibration, as a table (mean normalised response).
pub fn signature_table(cal: &Calibration) -> Table {
    let mut h = vec!["sensor (bias)".to_string()];
    h.extend(NAMES.iter().map(|s| s.to_string()));
    let mut t = Table::new(h);
    for (i, s) in Sensor::ALL.iter().enumerate() {
        let mut row = vec![s.name().to_string()];
        row.extend(cal.signatures[i].iter().map(|v| format!("{v:.2}")));
        t.push_row(row).expect("cells");
    }
    t
}

fn plot_err(name: &str) -> impl FnOnce(plot::PlotError) -> StudyError + '_ {
    move |source| StudyError::Plot {
        name: name.into(),
        source,
    }
}

/// Writes one figure as PNG and SVG; returns the PNG path.
fn figure(fig: &Figure, dir: &Path, stem: &str) -> Result<PathBuf, StudyError> {
    let [png, _] = plot::write_png_and_svg(fig, &dir.join(stem)).map_err(plot_err(stem))?;
    Ok(png)
}

/// Writes every figure of the study into `dir`; returns the PNG paths with captions.
pub fn write_figures(study: &Study, dir: &Path) -> Result<Vec<(PathBuf, String)>, StudyError> {
    let mut out = Vec::new();
    for ex in &study.examples {
        let d = &ex.diagnosis;
        let stat = &d.statistic[ex.residual];
        let zmax = stat.iter().fold(1.0f64, |m, v| m.max(*v)).min(5.0);
        let ones = vec![1.0; ex.t.len()];
        let clipped: Vec<f64> = stat.iter().map(|v| v.min(5.0)).collect();
        let onset_x = [ex.onset, ex.onset];
        let onset_y = [0.0, zmax];
        let alarm = d.alarms.iter().find(|a| a.time >= ex.onset);
        let ax = alarm.map(|a| [a.time, a.time]).unwrap_or([f64::NAN; 2]);
        let mut lines = vec![
            Line::new(
                format!("CUSUM of {} / threshold", NAMES[ex.residual]),
                &ex.t,
                &clipped,
            ),
            Line::new("threshold", &ex.t, &ones),
            Line::new("fault onset", &onset_x, &onset_y),
        ];
        if alarm.is_some() {
            lines.push(Line::new(
                format!(
                    "alarm: {} {}",
                    alarm.map(|a| a.sensor.name()).unwrap_or(""),
                    alarm.map(|a| a.kind.name()).unwrap_or("")
                ),
                &ax,
                &onset_y,
            ));
        }
        let fig = Figure::TimeSeries(TimeSeries {
            title: ex.title.clone(),
            x_label: "t [s]".into(),
            y_label: "statistic / threshold [-] (clipped at 5)".into(),
            lines,
        });
        let p = figure(&fig, dir, &ex.stem)?;
        out.push((p, ex.title.clone()));
        // The normalised residual itself.
        let z = &d.z[ex.residual];
        let zc: Vec<f64> = z.iter().map(|v| v.clamp(-50.0, 50.0)).collect();
        let fig = Figure::TimeSeries(TimeSeries {
            title: format!("{}: normalised residual", ex.title),
            x_label: "t [s]".into(),
            y_label: format!("z {} [-] (clipped at +-50)", NAMES[ex.residual]),
            lines: vec![
                Line::new("z", &ex.t, &zc),
                Line::new("fault onset", &onset_x, &[-3.0, 3.0]),
            ],
        });
        let stem = format!("{}-z", ex.stem);
        let p = figure(&fig, dir, &stem)?;
        out.push((p, format!("{}: normalised residual", ex.title)));
    }
    let c = &study.campaign;
    // Detection rate and time to detect against size, per sensor, for the bias.
    for kind in [FaultKind::Bias, FaultKind::Drift, FaultKind::Noise] {
        let rows = c.summary();
        let mut data: Vec<Curve> = Vec::new();
        for s in &c.config.sensors {
            for set in [ResidualSet::Network, ResidualSet::Physics] {
                if !matches!(s, Sensor::YawRate) && set == ResidualSet::Physics {
                    continue;
                }
                let mut pts: Vec<(f64, f64, f64)> = rows
                    .iter()
                    .filter(|r| r.set == set && r.sensor == *s && r.kind == kind)
                    .filter_map(|r| {
                        r.size.map(|z| {
                            let (v, _) = display_size(*s, kind, z);
                            (v, r.detection_rate, r.delay_median.unwrap_or(f64::NAN))
                        })
                    })
                    .collect();
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                if pts.is_empty() {
                    continue;
                }
                // Sizes relative to the grid's largest, so every sensor shares one axis.
                let top = pts.last().expect("nonempty").0;
                data.push((
                    format!("{} ({})", s.name(), set.name()),
                    pts.iter().map(|p| p.0 / top).collect(),
                    pts.iter().map(|p| p.1 * 100.0).collect(),
                    pts.iter().map(|p| p.2).collect(),
                ));
            }
        }
        if data.is_empty() {
            continue;
        }
        for (what, idx, ylab) in [
            ("detection rate", 2usize, "detected [%]"),
            ("time to detect", 3, "median time to detect [s]"),
        ] {
            let lines: Vec<Line> = data
                .iter()
                .map(|(l, x, r, d)| Line::new(l.clone(), x, if idx == 2 { r } else { d }))
                .collect();
            let title = format!(
                "{what} against {} size (relative to each grid's largest)",
                kind.name()
            );
            let fig = Figure::TimeSeries(TimeSeries {
                title: title.clone(),
                x_label: "size / largest size of the grid [-]".into(),
                y_label: ylab.into(),
                lines,
            });
            let stem = format!("diagnosis-{}-{}", what.replace(' ', "-"), kind.name());
            out.push((figure(&fig, dir, &stem)?, title));
        }
    }
    // The gyro bias in its own unit, both sets.
    {
        let rows = c.summary();
        let mut data = Vec::new();
        for set in [ResidualSet::Network, ResidualSet::Physics] {
            let mut pts: Vec<(f64, f64, f64)> = rows
                .iter()
                .filter(|r| {
                    r.set == set && r.sensor == Sensor::YawRate && r.kind == FaultKind::Bias
                })
                .filter_map(|r| {
                    r.size.map(|z| {
                        (
                            z.to_degrees(),
                            r.detection_rate * 100.0,
                            r.delay_median.unwrap_or(f64::NAN),
                        )
                    })
                })
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            data.push((set, pts));
        }
        let xs: Vec<Vec<f64>> = data
            .iter()
            .map(|(_, p)| p.iter().map(|q| q.0).collect())
            .collect();
        let rs: Vec<Vec<f64>> = data
            .iter()
            .map(|(_, p)| p.iter().map(|q| q.1).collect())
            .collect();
        let ds: Vec<Vec<f64>> = data
            .iter()
            .map(|(_, p)| p.iter().map(|q| q.2).collect())
            .collect();
        if xs.iter().any(|x| !x.is_empty()) {
            for (stem, ys, ylab, title) in [
                (
                    "diagnosis-gyro-bias-detection",
                    &rs,
                    "detected [%]",
                    "gyro bias: detection rate against size, network and physics residuals",
                ),
                (
                    "diagnosis-gyro-bias-delay",
                    &ds,
                    "median time to detect [s]",
                    "gyro bias: time to detect against size, network and physics residuals",
                ),
            ] {
                let lines = data
                    .iter()
                    .enumerate()
                    .map(|(i, (set, _))| Line::new(set.name(), &xs[i], &ys[i]))
                    .collect();
                let fig = Figure::TimeSeries(TimeSeries {
                    title: title.into(),
                    x_label: "gyro bias [deg/s]".into(),
                    y_label: ylab.into(),
                    lines,
                });
                out.push((figure(&fig, dir, stem)?, title.into()));
            }
        }
    }
    // ROC per sensor.
    for s in &c.config.sensors {
        let curves: Vec<(ResidualSet, Vec<f64>, Vec<f64>)> =
            [ResidualSet::Network, ResidualSet::Physics]
                .into_iter()
                .map(|set| {
                    let mut pts = c.roc(set, *s);
                    pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
                    (
                        set,
                        pts.iter().map(|p| p.0).collect(),
                        pts.iter().map(|p| p.1 * 100.0).collect(),
                    )
                })
                .collect();
        let lines = curves
            .iter()
            .map(|(set, x, y)| Line::new(set.name(), x, y))
            .collect();
        let title = format!("ROC over the threshold: {} (all kinds and sizes)", s.name());
        let fig = Figure::TimeSeries(TimeSeries {
            title: title.clone(),
            x_label: "false alarms per hour of fault-free driving".into(),
            y_label: "detected [%]".into(),
            lines,
        });
        out.push((
            figure(&fig, dir, &format!("diagnosis-roc-{}", s.name()))?,
            title,
        ));
    }
    Ok(out)
}

/// Writes the campaign's CSV and JSON files into `dir`; returns their paths.
pub fn write_tables(study: &Study, dir: &Path) -> Result<Vec<PathBuf>, StudyError> {
    let c = &study.campaign;
    let mut files = Vec::new();
    let mut put = |name: &str, text: String| -> Result<(), StudyError> {
        let p = dir.join(name);
        fsio::atomic_write_bytes(&p, text.as_bytes())?;
        files.push(p);
        Ok(())
    };
    let mut cases = Table::new([
        "set",
        "log",
        "sensor",
        "kind",
        "size_si",
        "onset_s",
        "duration_s",
        "detected",
        "delay_s",
        "isolated",
        "kind_named",
        "early_alarms",
    ]);
    for x in &c.cases {
        cases
            .push_row([
                x.set.name().to_string(),
                x.log.clone(),
                x.fault.sensor.name().to_string(),
                x.fault.kind.name().to_string(),
                x.fault.size.map(|v| format!("{v:e}")).unwrap_or_default(),
                format!("{}", x.fault.onset),
                x.fault.duration.map(|v| v.to_string()).unwrap_or_default(),
                x.delay.is_some().to_string(),
                x.delay.map(|v| format!("{v:.2}")).unwrap_or_default(),
                x.isolated.map(|s| s.name().to_string()).unwrap_or_default(),
                x.kind.map(|k| k.name().to_string()).unwrap_or_default(),
                x.early_alarms.to_string(),
            ])
            .expect("12 cells");
    }
    put("cases.csv", cases.to_csv())?;
    put("summary.csv", summary_table(c).to_csv())?;
    put("false-alarms.csv", false_alarm_table(c).to_csv())?;
    put("smallest-detectable.csv", smallest_table(c).to_csv())?;
    put("smallest-by-scale.csv", smallest_by_scale_table(c).to_csv())?;
    for set in [ResidualSet::Network, ResidualSet::Physics] {
        put(
            &format!("confusion-{}.csv", set.name()),
            confusion_table(c, set).to_csv(),
        )?;
        put(
            &format!("kind-confusion-{}.csv", set.name()),
            kind_table(c, set).to_csv(),
        )?;
    }
    put("targets.csv", targets_table(&targets(study)).to_csv())?;
    put("tuning-network.csv", tuning_table(&study.network).to_csv())?;
    if study.gyro_choice.is_some() {
        put("gyro-choice.csv", gyro_choice_table(study).to_csv())?;
    }
    put("tuning-physics.csv", tuning_table(&study.physics).to_csv())?;
    let json = serde_json::json!({
        "config": c.config,
        "summary": c.summary(),
        "false_alarms": c.fault_free,
        "other_false_alarms": c.other_fault_free,
        "targets": targets(study),
        "confusion_network": c.confusion(ResidualSet::Network),
        "confusion_physics": c.confusion(ResidualSet::Physics),
    });
    put(
        "campaign.json",
        serde_json::to_string_pretty(&json).expect("json") + "\n",
    )?;
    put(
        "calibration-network.json",
        serde_json::to_string_pretty(&study.network).expect("json") + "\n",
    )?;
    put(
        "calibration-physics.json",
        serde_json::to_string_pretty(&study.physics).expect("json") + "\n",
    )?;
    Ok(files)
}

/// The report's diagnosis section: runs the quick campaign with `model` (and the gyro's
/// virtual sensor chosen among `gyro_candidates`, where given), writes its figures into
/// `fig_dir` (whose name, relative to the report, is `fig_rel`) and returns the items, with
/// the model diagnosed where a choice changed it.
pub fn report_section(
    model: &IntegratedModel,
    gyro_candidates: &[crate::estimators::integrated::TrainedEstimator],
    fig_dir: &Path,
    fig_rel: &Path,
    seed: u64,
) -> Result<(Vec<Item>, Option<IntegratedModel>), StudyError> {
    let cfg = CampaignConfig::quick(seed);
    let study = run_study(model, gyro_candidates, &cfg, &mut |_, _| {})?;
    let figs = write_figures(&study, fig_dir)?;
    let c = &study.campaign;
    let other_network = c.other_false_alarms_per_hour(ResidualSet::Network);
    let mut items = vec![
        Item::Heading(2, "Diagnosis: sensor faults found by the virtual sensors".into()),
        Item::Paragraph(format!(
            "The paper proposes its estimators as inputs of a vehicle supervision system. Here they serve as analytical redundancy: residuals between each measured signal (gyro, accelerometers, wheel speeds, steering-wheel angle) and what the networks and simple physical relations say it should be, a CUSUM per residual with error models fitted on the fault-free training logs (with sensor noise), thresholds at least Siegmund's for {} false alarm per hour and raised to what held-in fault-free logs (the extended training set's bends and low-friction runs, neither training logs of the networks nor tests; three sensor-noise draws of each) need for no false alarm, with the operating tolerance, yaw_mean's window and the error envelope's factor outside the yaw estimator's envelope chosen on gyro biases injected on those held-in logs (table below), and isolation by the direction of the residuals' response (the fault signature matrix below). A quick campaign ({} fault runs per residual set over the double lane change, the cease manoeuvre and the double lane change at 60 km/h, loaded and wet; {:.2} h of fault-free driving per set) compares the network residuals with physics-only ones (eq. 4 with the static radius for the gyro, the static radius for the wheels), at each set's calibrated thresholds and at the same false-alarm rate (the threshold scales of the ROC curves). It also drives each held-in run fault-free at {} times its speed ({:.2} h per set): hard driving that neither the calibration, the tuning nor the tests saw, whose false alarms are counted apart and not judged ({} in the network set, {} in the physics set; table below). `vestim diagnose --campaign` runs the full grid.",
            study.network.config.false_alarms_per_hour,
            c.cases.len() / 2,
            c.false_alarms_per_hour(ResidualSet::Network).1,
            other_speeds(),
            other_network.1,
            other_network.0,
            c.other_false_alarms_per_hour(ResidualSet::Physics).0,
        )),
        Item::Table {
            caption: "Targets".into(),
            table: targets_table(&targets(&study)),
        },
    ];
    if let Some((rows, kept)) = &study.gyro_choice {
        items.push(Item::Table {
            caption: format!(
                "The gyro's virtual sensor: the network set reads one yaw-rate estimator, and this run trained {} of them (the best configuration's candidates, first seed). Each was calibrated and tuned on the held-in logs as above (compared at the first envelope factor and one noise draw per held-in log; the kept one is then tuned over every factor at three draws); kept: the one that finds the most 2 deg/s gyro biases within 1 s there, then the most small ones, then tests the most held-in driving ({}; gyro-choice.csv). The tests play no part. The rest of the model is the paper configuration's.",
                rows.len(),
                rows[*kept].candidate
            ),
            table: gyro_choice_table(&study),
        });
    }
    items.extend([
        Item::Table {
            caption: "Fault signature matrix (network set): mean normalised response of each residual to a bias on each sensor (2 deg/s, 0.5 m/s^2, 1 rad/s, 2 deg)".into(),
            table: signature_table(&study.network),
        },
        Item::Table {
            caption: "Tuning on the held-in logs (network set): each candidate window of yaw_mean and operating tolerance, the share of the held-in driving it tests, the gyro biases it finds there and the thresholds that raise no alarm on them".into(),
            table: tuning_table(&study.network),
        },
        Item::Table {
            caption: "False alarms on fault-free driving".into(),
            table: false_alarm_table(c),
        },
        Item::Table {
            caption: "Smallest fault detected in at least 95 % of runs".into(),
            table: smallest_table(c),
        },
        Item::Table {
            caption: "Isolation confusion matrix, network set (detected runs)".into(),
            table: confusion_table(c, ResidualSet::Network),
        },
        Item::Table {
            caption: "Fault kind confusion matrix, network set (runs isolated to the right sensor)".into(),
            table: kind_table(c, ResidualSet::Network),
        },
    ]);
    for (p, caption) in figs {
        let name = p.file_name().expect("file").to_owned();
        items.push(Item::Figure {
            file: fig_rel.join(name),
            caption,
        });
    }
    let chosen = study.gyro_choice.is_some().then(|| study.model.clone());
    Ok((items, chosen))
}
