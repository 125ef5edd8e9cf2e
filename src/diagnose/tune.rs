//! The detector's tuning constants chosen on held-in fault-free logs, never on the tests.
//!
//! [`super::calibrate::calibrate`] fits the error models, the fault signatures and a first
//! threshold per residual on the *fit* logs (the estimators' training manoeuvres). Three more
//! choices decide how often a hard manoeuvre the fit logs never drove raises an alarm: each
//! residual's threshold, the operating envelope's tolerance
//! ([`super::detect::OperatingEnvelope::tolerance`]) and the window of `yaw_mean`
//! ([`super::residual::Coefficients::mean_window`]), and a fourth, the factor that widens the
//! error envelope while the yaw-rate estimator is outside what it learned
//! ([`super::calibrate::CalibrationConfig::envelope`]). [`calibrate_tuned`] chooses all four on
//! *held-in* logs: fault-free logs that are neither fit logs nor test manoeuvres or test
//! conditions (for the built-in car, the extended training set's runs outside the paper's set:
//! braking and throttle in bends at 45, 95 and 120 km/h, friction 0.6-1.0, mass x0.8-x1.15;
//! [`crate::experiments::diagnosis::held_in_logs`]), with the sensors' typical noise
//! ([`TuningGrid::draws`] seeded draws per log, three by default). The rule:
//!
//! 1. **Thresholds**: for every candidate (envelope factor, window, tolerance), each residual's
//!    threshold is the
//!    largest of the fit logs' threshold and [`super::calibrate::CalibrationConfig::margin`]
//!    (1.5) times the largest fault-free CUSUM statistic of that residual on the held-in logs
//!    (samples the envelope leaves untested count 0): the smallest threshold with no false
//!    alarm on the held-in logs, times the margin.
//! 2. **Factor, window and tolerance**: every candidate of the grid ([`TuningGrid::envelopes`]
//!    x [`TuningGrid::windows`] x [`TuningGrid::tolerances`]; one factor for a set without a
//!    network), with its thresholds of step 1,
//!    diagnoses gyro biases injected on the held-in logs ([`TuningGrid::onsets`] seeded onsets
//!    per log, 5 s long): the 2 deg/s ([`TuningGrid::target_size`]), counted when an
//!    alarm within 1 s names the gyro, and the small ones of [`TuningGrid::bias_sizes`] (below
//!    the physics-only floor, where the networks' advantage is decided), counted when a
//!    crossing from the onset to 1 s after the end names the gyro, as in the campaign. The
//!    chosen candidate finds the most 2 deg/s biases within 1 s, counted up to 95 % of them
//!    (the target: beyond it they no longer decide), then the most small ones, then
//!    tests the most held-in samples, then has the shorter window, then comes first in the grid
//!    (the factors are tried from 3 down).
//!
//! The test manoeuvres' statistics are read by nothing here: the campaign measures the result.

use super::calibrate::{calibrate, diagnose_residuals, Calibration, CalibrationConfig};
use super::detect::{normalise, Cusum, OperatingEnvelope};
use super::fault::{Fault, FaultKind};
use super::residual::{self, Geometry, NetworkEstimates, Residuals, Signals, COUNT};
use super::{DiagnoseError, ResidualSet, Sensor};
use crate::estimators::integrated::IntegratedModel;
use crate::rng::{stream_seed, Rng};
use serde::{Deserialize, Serialize};

/// What [`calibrate_tuned`] tries.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TuningGrid {
    /// Candidate windows of `yaw_mean` \[samples\].
    pub windows: Vec<usize>,
    /// Candidate operating tolerances \[m/s^2\].
    pub tolerances: Vec<f64>,
    /// Candidate factors of a residual's error envelope while the yaw-rate estimator is
    /// outside what it learned ([`super::calibrate::CalibrationConfig::envelope`]); the first
    /// is kept on a tie. Absent in files written before it existed: the calibration's own.
    #[serde(default)]
    pub envelopes: Vec<f64>,
    /// Small gyro biases injected on the held-in logs \[rad/s\].
    pub bias_sizes: Vec<f64>,
    /// The gyro bias that must be found within 1 s \[rad/s\].
    pub target_size: f64,
    /// Onsets per held-in log.
    pub onsets: usize,
    /// Fault duration \[s\].
    pub duration: f64,
    /// Seeded noise draws per held-in log: the thresholds are 1.5 times the largest
    /// fault-free statistic over all of them. Three, not one: the largest statistic of one
    /// noise draw underestimates its tail, and with one draw the grey-box yaw estimator with
    /// `vx` (`greybox+vx`) got thresholds that the test driving crossed 12.6 times per hour
    /// (10 on the lane change); with three, 0.97 per hour, and the kept sensor's figures are
    /// unchanged (`vestim diagnose --campaign`, BENCHMARKS.md).
    pub draws: usize,
}

impl Default for TuningGrid {
    fn default() -> Self {
        TuningGrid {
            windows: vec![10, 25, 50, 100, 200],
            tolerances: vec![0.5, 0.75, 1.0, 1.5, 2.0, 3.0],
            envelopes: vec![3.0, 2.0, 1.0],
            bias_sizes: [0.35f64, 0.5, 0.71, 1.0]
                .iter()
                .map(|d| d.to_radians())
                .collect(),
            target_size: 2f64.to_radians(),
            onsets: 5,
            duration: 5.0,
            draws: 3,
        }
    }
}

fn default_envelope() -> f64 {
    3.0
}

/// One candidate of the grid, measured on the held-in logs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TuningRow {
    /// `yaw_mean`'s window \[samples\].
    pub window: usize,
    /// Operating tolerance \[m/s^2\].
    pub tolerance: f64,
    /// The error envelope's factor outside what the estimator learned (absent in files written
    /// before it was tuned: 3).
    #[serde(default = "default_envelope")]
    pub envelope: f64,
    /// The largest fault-free CUSUM statistic per residual on the held-in logs.
    pub held_in_max: [f64; COUNT],
    /// The held-in log of each of those statistics (empty where it is 0).
    pub held_in_worst: Vec<String>,
    /// The thresholds the fit logs alone gave ([`calibrate`]).
    pub fit_thresholds: [f64; COUNT],
    /// The thresholds of the rule's step 1.
    pub thresholds: [f64; COUNT],
    /// Share of the held-in samples tested (inside the operating envelope).
    pub tested: f64,
    /// Small gyro biases detected and isolated to the gyro.
    pub detected: usize,
    /// Small gyro biases injected.
    pub runs: usize,
    /// [`TuningGrid::target_size`] biases detected within 1 s and isolated to the gyro.
    pub target_detected: usize,
    /// [`TuningGrid::target_size`] biases injected.
    pub target_runs: usize,
}

/// The record of a tuning: what it was chosen on, every candidate, and the one chosen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tuning {
    /// The held-in logs' labels.
    pub held_in: Vec<String>,
    /// Fault-free held-in time, all draws \[s\].
    pub seconds: f64,
    /// The grid.
    pub grid: TuningGrid,
    /// Every candidate.
    pub rows: Vec<TuningRow>,
    /// Index of the chosen row.
    pub chosen: usize,
}

impl Tuning {
    /// The chosen candidate.
    pub fn chosen(&self) -> &TuningRow {
        &self.rows[self.chosen]
    }
}

/// Per run, each sample's distance beyond the operating envelope \[m/s^2\].
type Distances = Vec<Vec<f64>>;

/// The largest CUSUM statistic per residual over `z` (from sample `skip` on).
fn max_statistic(z: &[Vec<f64>; COUNT], nu: f64, skip: usize) -> [f64; COUNT] {
    std::array::from_fn(|i| {
        let mut c = Cusum::new(nu, f64::INFINITY);
        let mut m = 0.0f64;
        for (k, v) in z[i].iter().enumerate().skip(skip) {
            c.step(*v, k);
            m = m.max(c.statistic());
        }
        m
    })
}

/// Calibrates `set` on `fit_logs` and chooses the thresholds, the operating tolerance and
/// `yaw_mean`'s window on `held_in` by the rule of the module documentation. `cfg`'s
/// `mean_window` and `operating_tolerance` are replaced by the chosen ones. The gyro biases
/// reuse the healthy run's network outputs: the yaw-rate network does not read the gyro.
pub fn calibrate_tuned(
    set: ResidualSet,
    model: Option<&IntegratedModel>,
    geometry: Geometry,
    fit_logs: &[(String, Signals)],
    held_in: &[(String, Signals)],
    cfg: &CalibrationConfig,
    grid: &TuningGrid,
) -> Result<Calibration, DiagnoseError> {
    if held_in.is_empty() || grid.windows.is_empty() || grid.tolerances.is_empty() {
        return Err(DiagnoseError::Calibration(
            "tuning needs held-in logs, windows and tolerances".into(),
        ));
    }
    // Noisy draws of the held-in logs, their networks' outputs and their faults' onsets.
    let mut draws: Vec<Signals> = Vec::new();
    let mut labels: Vec<String> = Vec::new();
    let mut onsets: Vec<Vec<f64>> = Vec::new();
    for (label, s) in held_in {
        for d in 0..grid.draws.max(1) {
            let mut n = s.clone();
            n.add_noise(
                &cfg.noise,
                stream_seed(cfg.seed, &format!("held-in {label} {d}")),
            );
            let (t0, t1) = (n.t[0], n.t[n.len() - 1]);
            let mut rng = Rng::seed_from_u64(stream_seed(
                cfg.seed,
                &format!("held-in onsets {label} {d}"),
            ));
            let hi = (t1 - grid.duration - 1.0).max(t0 + 1.0);
            onsets.push(
                (0..grid.onsets)
                    .map(|_| (rng.uniform(t0 + 1.0, hi) * 100.0).round() / 100.0)
                    .collect(),
            );
            draws.push(n);
            labels.push(label.clone());
        }
    }
    let nets: Vec<Option<NetworkEstimates>> = draws
        .iter()
        .map(|s| match (set, model) {
            (ResidualSet::Network, Some(m)) => NetworkEstimates::compute(m, s).map(Some),
            _ => Ok(None),
        })
        .collect::<Result<_, _>>()?;
    // The injected faults: (draw, fault, whether it is the 2 deg/s target).
    let mut faults: Vec<(usize, Fault, bool)> = Vec::new();
    for (d, ons) in onsets.iter().enumerate() {
        for &onset in ons {
            for (j, &size) in grid
                .bias_sizes
                .iter()
                .chain([&grid.target_size])
                .enumerate()
            {
                let f = Fault {
                    sensor: Sensor::YawRate,
                    kind: FaultKind::Bias,
                    onset,
                    duration: Some(grid.duration),
                    size: Some(size),
                    rate: 0.0,
                    seed: 0,
                };
                faults.push((d, f, j == grid.bias_sizes.len()));
            }
        }
    }
    let faulty = |d: usize, f: &Fault| {
        let mut s = draws[d].clone();
        s.apply(&[*f]);
        s
    };
    let skip = residual::WINDOW;
    let mut rows = Vec::new();
    let mut cals = Vec::new();
    // The operating points' distances from the envelope, which neither the window nor the
    // tolerance changes: computed once, for the healthy draws and every fault run.
    let mut distances: Option<(Distances, Distances)> = None;
    // The factor widens only a network's residuals (outside its envelope): without a network
    // every factor gives the same calibration, and the first stands for all.
    let envelopes = match (grid.envelopes.first(), set, model) {
        (None, _, _) => vec![cfg.envelope],
        (Some(e), ResidualSet::Physics, _) | (Some(e), _, None) => vec![*e],
        _ => grid.envelopes.clone(),
    };
    for (&env, &w) in envelopes
        .iter()
        .flat_map(|e| grid.windows.iter().map(move |w| (e, w)))
    {
        let base = calibrate(
            set,
            model,
            geometry,
            fit_logs,
            &CalibrationConfig {
                mean_window: w,
                envelope: env,
                ..cfg.clone()
            },
        )?;
        let op0 = base
            .operating
            .clone()
            .ok_or_else(|| DiagnoseError::Calibration("no operating envelope to tune".into()))?;
        let compute = |s: &Signals, net: &Option<NetworkEstimates>| {
            residual::compute(set, &geometry, &base.coefficients, s, net.as_ref())
        };
        let healthy: Vec<Residuals> = draws
            .iter()
            .zip(&nets)
            .map(|(s, n)| compute(s, n))
            .collect();
        let (dist_healthy, dist_faulty) = distances.get_or_insert_with(|| {
            (
                healthy.iter().map(|r| op0.distances(r)).collect(),
                faults
                    .iter()
                    .map(|(d, f, _)| op0.distances(&compute(&faulty(*d, f), &nets[*d])))
                    .collect(),
            )
        });
        for &tol in &grid.tolerances {
            let mut cal = base.clone();
            cal.config.operating_tolerance = tol;
            let op = OperatingEnvelope {
                tolerance: tol,
                ..op0.clone()
            };
            cal.operating = Some(op.clone());
            let mut held_in_max = [0.0f64; COUNT];
            let mut held_in_worst = vec![String::new(); COUNT];
            let (mut tested, mut samples) = (0usize, 0usize);
            for ((r, dist), label) in healthy.iter().zip(dist_healthy.iter()).zip(&labels) {
                let mut r = r.clone();
                op.mark_with(dist, &mut r);
                tested += r.unseen[skip..].iter().filter(|u| !**u).count();
                samples += r.unseen.len() - skip;
                let m = max_statistic(&normalise(&r, &cal.models), cal.nu, skip);
                for i in 0..COUNT {
                    if m[i] > held_in_max[i] {
                        held_in_max[i] = m[i];
                        held_in_worst[i] = label.clone();
                    }
                }
            }
            for (h, m) in cal.thresholds.iter_mut().zip(held_in_max) {
                *h = h.max(cfg.margin * m);
            }
            let (mut detected, mut runs) = (0usize, 0usize);
            let (mut target_detected, mut target_runs) = (0usize, 0usize);
            for ((d, f, target), dist) in faults.iter().zip(dist_faulty.iter()) {
                let sf = faulty(*d, f);
                let mut r = compute(&sf, &nets[*d]);
                op.mark_with(dist, &mut r);
                let k_on = sf.t.partition_point(|t| *t < f.onset);
                let t_last = f.end() + super::campaign::DETECTION_GRACE;
                let k_last = sf.t.partition_point(|t| *t <= t_last);
                let dg = diagnose_residuals(&cal, &sf, r, 1.0);
                let named = dg
                    .crossings
                    .iter()
                    .find(|a| a.sample >= k_on && a.sample < k_last)
                    .filter(|a| a.sensor == Sensor::YawRate);
                if *target {
                    target_runs += 1;
                    target_detected += usize::from(named.is_some_and(|a| a.time - f.onset <= 1.0));
                } else {
                    runs += 1;
                    detected += usize::from(named.is_some());
                }
            }
            rows.push(TuningRow {
                window: w,
                tolerance: tol,
                envelope: env,
                held_in_max,
                held_in_worst,
                fit_thresholds: base.thresholds,
                thresholds: cal.thresholds,
                tested: tested as f64 / samples.max(1) as f64,
                detected,
                runs,
                target_detected,
                target_runs,
            });
            cals.push(cal);
        }
    }
    // The 2 deg/s target up to 95 %, the small biases, the share tested, the shorter window.
    let key = |r: &TuningRow| {
        let enough = (0.95 * r.target_runs as f64).ceil() as usize;
        (r.target_detected.min(enough), r.detected, r.tested)
    };
    let mut chosen = 0;
    for (i, r) in rows.iter().enumerate() {
        let (a, b) = (key(r), key(&rows[chosen]));
        let better = a.0 > b.0
            || (a.0 == b.0 && a.1 > b.1)
            || (a.0 == b.0 && a.1 == b.1 && a.2 > b.2)
            || (a.0 == b.0 && a.1 == b.1 && a.2 == b.2 && r.window < rows[chosen].window);
        if better {
            chosen = i;
        }
    }
    let mut cal = cals.swap_remove(chosen);
    cal.tuning = Some(Tuning {
        held_in: held_in.iter().map(|(l, _)| l.clone()).collect(),
        seconds: draws.iter().map(|d| d.t[d.len() - 1] - d.t[0]).sum(),
        grid: grid.clone(),
        rows,
        chosen,
    });
    Ok(cal)
}
