//! Calibration on fault-free training logs, and the diagnosis of one log with it.
//!
//! [`calibrate`] takes the fault-free logs the estimators were trained on (with the sensors'
//! measurement noise added, several seeded draws) and
//!
//! 1. fits the physical relations' coefficients ([`super::residual::fit_coefficients`]);
//! 2. fits each residual's error model ([`super::detect::ErrorModel`]) by least squares of the
//!    squared residual on the squared excitations (coefficients kept non-negative), its floor
//!    the calmest quarter's error; while the yaw-rate estimator is outside what it learned
//!    every residual's sigma is widened by [`CalibrationConfig::envelope`], and the yaw
//!    residuals' is at least three times that estimator's own validation error
//!    ([`yaw_validation_sigma`]);
//! 3. sets each residual's CUSUM threshold to the largest of Siegmund's threshold for the
//!    stated false-alarm rate ([`super::detect::siegmund_threshold`], shared among the 18
//!    one-sided sums), [`CalibrationConfig::margin`] times the largest fault-free statistic
//!    seen on the calibration logs (the residuals are not white: manoeuvre errors are slow);
//! 4. keeps the calibration logs' operating points `(ax, ay)` ([`OperatingEnvelope`]): farther
//!    than [`CalibrationConfig::operating_tolerance`] from them, where no error model was
//!    checked, the residuals are not tested;
//! 5. measures the fault signature matrix: the mean response of every normalised residual to a
//!    bias on each sensor ([`signature_bias`]), and the networks' mean sensitivity to each
//!    sensor, which isolation combines with the relations' derivatives at the current sample
//!    ([`local_signatures`]).
//!
//! [`super::tune::calibrate_tuned`] calls it for every candidate window of `yaw_mean` and
//! tolerance, raises the thresholds to what held-in fault-free logs (neither these nor tests)
//! need, and keeps the candidate that finds the most gyro biases injected on them: the
//! thresholds, the tolerance and the window are chosen without the test logs (the smallest
//! thresholds 10 and 50, the 1 m/s^2 and the 0.25 s of earlier versions were chosen after
//! looking at the test logs' fault-free statistics; they are gone).
//!
//! [`diagnose`] then runs the residuals, the CUSUMs and the isolation causally over a log.

use super::detect::{normalise, siegmund_threshold, Cusum, ErrorModel, OperatingEnvelope};
use super::fault::{Fault, FaultKind};
use super::isolate;
use super::residual::{self, Coefficients, Geometry, NetworkEstimates, Residuals, Signals, COUNT};
use super::{DiagnoseError, ResidualSet, Sensor};
use crate::estimators::integrated::IntegratedModel;
use serde::{Deserialize, Serialize};

/// How to calibrate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationConfig {
    /// The CUSUM reference value, in sigmas.
    pub nu: f64,
    /// The stated false-alarm rate \[1/h\].
    pub false_alarms_per_hour: f64,
    /// Factor above the largest fault-free statistic of the calibration logs.
    pub margin: f64,
    /// Measurement noise of each sensor added to the calibration logs.
    pub noise: [f64; 8],
    /// Seeded noise draws per calibration log.
    pub draws: usize,
    /// Seed of the draws.
    pub seed: u64,
    /// Factor on every residual's sigma while the yaw network is outside what it learned (its
    /// inputs outside the training range or its envelope score above the cut-off).
    pub envelope: f64,
    /// Window of `yaw_mean` \[samples\] ([`Coefficients::mean_window`]).
    /// [`super::tune::calibrate_tuned`] chooses it on held-in logs; [`calibrate`] uses it as given.
    #[serde(default = "default_mean_window")]
    pub mean_window: usize,
    /// Smallest coefficient of the ensemble spread in the yaw residuals' error model (network
    /// set): 1 reads the spread as a lower bound of the network's error's standard deviation.
    #[serde(default = "default_spread_floor")]
    pub spread_floor: f64,
    /// How far from the calibration logs' operating points (`(ax, ay)`, beyond the
    /// representative points' covering radius) the error models are still trusted
    /// \[m/s^2\] ([`OperatingEnvelope`]).
    #[serde(default = "default_operating_tolerance")]
    pub operating_tolerance: f64,
    /// Time after an operating point outside that still is not tested \[s\].
    #[serde(default = "default_operating_hold")]
    pub operating_hold: f64,
}

fn default_mean_window() -> usize {
    residual::MEAN_WINDOW
}

fn default_spread_floor() -> f64 {
    1.0
}

fn default_operating_tolerance() -> f64 {
    1.0
}

fn default_operating_hold() -> f64 {
    0.5
}

impl Default for CalibrationConfig {
    fn default() -> Self {
        CalibrationConfig {
            nu: 1.0,
            false_alarms_per_hour: 1.0,
            margin: 1.5,
            noise: residual::SENSOR_NOISE,
            draws: 2,
            seed: 0,
            envelope: 3.0,
            mean_window: default_mean_window(),
            spread_floor: default_spread_floor(),
            operating_tolerance: default_operating_tolerance(),
            operating_hold: default_operating_hold(),
        }
    }
}

/// The format of `calibration.json` this vestim writes: 2 since the yaw-rate estimator's
/// fingerprint, the residuals' speeds and the untested slow samples (files without a version
/// read as 0).
pub const CALIBRATION_VERSION: u32 = 2;

/// Everything a diagnosis needs besides the model, saved as `calibration.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// The file format ([`CALIBRATION_VERSION`]; 0 in files written before it existed).
    #[serde(default)]
    pub version: u32,
    /// Which residuals.
    pub set: ResidualSet,
    /// The car's geometry.
    pub geometry: Geometry,
    /// The fitted relations.
    pub coefficients: Coefficients,
    /// Error model per residual.
    pub models: [ErrorModel; COUNT],
    /// CUSUM reference value.
    pub nu: f64,
    /// CUSUM threshold per residual.
    pub thresholds: [f64; COUNT],
    /// The largest fault-free CUSUM statistic per residual on the calibration logs.
    pub calibration_max: [f64; COUNT],
    /// Fault signature matrix: `signatures[sensor][residual]`, the mean normalised response to
    /// the bias [`signature_bias`] of each sensor.
    pub signatures: [[f64; COUNT]; 8],
    /// Mean change of the raw `yaw` residual per unit bias on each sensor (the networks' or
    /// eq. 4's sensitivity to their inputs), measured with the signatures.
    pub yaw_sensitivity: [f64; 8],
    /// The operating points the calibration logs covered (none in a calibration written
    /// before it existed: then every sample is tested).
    #[serde(default)]
    pub operating: Option<OperatingEnvelope>,
    /// The configuration used.
    pub config: CalibrationConfig,
    /// The calibration logs' labels and total duration \[s\].
    pub calibrated_on: Vec<String>,
    /// Fault-free time calibrated on, all draws \[s\].
    pub seconds: f64,
    /// How the thresholds, the operating tolerance and `yaw_mean`'s window were chosen on
    /// held-in logs ([`super::tune::calibrate_tuned`]); none for [`calibrate`] alone.
    #[serde(default)]
    pub tuning: Option<super::tune::Tuning>,
    /// The fingerprint of the yaw-rate estimator the network set was calibrated with
    /// ([`yaw_fingerprint`]): its error models and thresholds hold for that estimator only.
    /// None for the physics set, and in files written before it existed.
    #[serde(default)]
    pub yaw_estimator: Option<String>,
}

/// A fingerprint of `model`'s yaw-rate estimator (the only estimator the residuals read): the
/// 64-bit FNV-1a hash of its JSON, in hex; None without one.
pub fn yaw_fingerprint(model: &IntegratedModel) -> Option<String> {
    let e = model
        .estimators()
        .iter()
        .find(|e| e.spec.name == "yaw_rate")?;
    let json = serde_json::to_string(e).ok()?;
    let h = json.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    });
    Some(format!("{h:016x}"))
}

/// The bias injected on each sensor to measure its signature (SI units): 2 deg/s, 0.5 m/s^2,
/// 0.5 m/s^2, 1 rad/s per wheel, 2 deg.
pub fn signature_bias(s: Sensor) -> f64 {
    match s {
        Sensor::YawRate => 2f64.to_radians(),
        Sensor::Ax | Sensor::Ay => 0.5,
        Sensor::Wheel(_) => 1.0,
        Sensor::SteeringWheel => 2f64.to_radians(),
    }
}

/// Residuals of `signals` in `set` (running the networks when the set needs them), marked
/// where `operating` does not cover the operating point.
pub fn residuals_of(
    set: ResidualSet,
    model: Option<&IntegratedModel>,
    geometry: &Geometry,
    coefficients: &Coefficients,
    operating: Option<&OperatingEnvelope>,
    signals: &Signals,
) -> Result<Residuals, DiagnoseError> {
    let net = match (set, model) {
        (ResidualSet::Network, Some(m)) => Some(NetworkEstimates::compute(m, signals)?),
        (ResidualSet::Network, None) => {
            return Err(DiagnoseError::Calibration(
                "the network residuals need a model (--model estimators.json)".into(),
            ))
        }
        _ => None,
    };
    let mut r = residual::compute(set, geometry, coefficients, signals, net.as_ref());
    if let Some(o) = operating {
        o.mark(&mut r);
    }
    Ok(r)
}

impl Calibration {
    /// The residuals of `signals` under this calibration ([`residuals_of`]).
    pub fn residuals(
        &self,
        model: Option<&IntegratedModel>,
        signals: &Signals,
    ) -> Result<Residuals, DiagnoseError> {
        if let (ResidualSet::Network, Some(want), Some(m)) = (self.set, &self.yaw_estimator, model)
        {
            let got = yaw_fingerprint(m);
            if got.as_ref() != Some(want) {
                return Err(DiagnoseError::Calibration(format!(
                    "the calibration was made for another yaw-rate estimator (fingerprint {want}, this model's {}): its error models and thresholds do not hold for this one; calibrate for this model (drop --calibration)",
                    got.as_deref().unwrap_or("none")
                )));
            }
        }
        residuals_of(
            self.set,
            model,
            &self.geometry,
            &self.coefficients,
            self.operating.as_ref(),
            signals,
        )
    }
}

/// Non-negative least squares of `y` on the columns of `x` (few columns): ordinary least
/// squares, dropping the most negative coefficient until none is negative.
fn nnls(x: &[Vec<f64>], y: &[f64]) -> Vec<f64> {
    let p = x.len();
    let mut active: Vec<bool> = vec![true; p];
    loop {
        let idx: Vec<usize> = (0..p).filter(|&i| active[i]).collect();
        let m = idx.len();
        let mut a = vec![vec![0.0; m]; m];
        let mut b = vec![0.0; m];
        for (r, yv) in y.iter().enumerate() {
            for (i, &ci) in idx.iter().enumerate() {
                b[i] += x[ci][r] * yv;
                for (j, &cj) in idx.iter().enumerate() {
                    a[i][j] += x[ci][r] * x[cj][r];
                }
            }
        }
        let sol = solve(a, b);
        let mut out = vec![0.0; p];
        for (i, &ci) in idx.iter().enumerate() {
            out[ci] = sol[i];
        }
        match idx
            .iter()
            .copied()
            .filter(|&i| out[i] < 0.0)
            .min_by(|&a, &b| out[a].total_cmp(&out[b]))
        {
            Some(worst) if m > 1 => active[worst] = false,
            Some(_) => return vec![0.0; p],
            None => return out,
        }
    }
}

/// Gaussian elimination with partial pivoting (tiny systems); singular directions get 0.
#[allow(clippy::needless_range_loop)] // index arithmetic over rows and columns reads as the maths
fn solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Vec<f64> {
    let n = b.len();
    for c in 0..n {
        let piv = (c..n)
            .max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))
            .expect("rows");
        a.swap(c, piv);
        b.swap(c, piv);
        if a[c][c].abs() < 1e-300 {
            continue;
        }
        for r in c + 1..n {
            let f = a[r][c] / a[c][c];
            for k in c..n {
                a[r][k] -= f * a[c][k];
            }
            b[r] -= f * b[c];
        }
    }
    let mut x = vec![0.0; n];
    for c in (0..n).rev() {
        if a[c][c].abs() < 1e-300 {
            continue;
        }
        let s: f64 = (c + 1..n).map(|k| a[c][k] * x[k]).sum();
        x[c] = (b[c] - s) / a[c][c];
    }
    x
}

/// The yaw-rate network's validation error as a standard deviation \[rad/s\], if known.
pub fn yaw_validation_sigma(model: &IntegratedModel) -> Option<f64> {
    let e = model
        .estimators()
        .iter()
        .find(|e| e.spec.name == "yaw_rate")?;
    let mse = e.training.validation_loss?;
    let scale = e.normalization()?.mse_scale();
    Some((mse * scale).sqrt())
}

/// Calibrates `set` on the fault-free `logs` (`(label, signals)`, noise-free as simulated).
pub fn calibrate(
    set: ResidualSet,
    model: Option<&IntegratedModel>,
    geometry: Geometry,
    logs: &[(String, Signals)],
    cfg: &CalibrationConfig,
) -> Result<Calibration, DiagnoseError> {
    if logs.is_empty() {
        return Err(DiagnoseError::Calibration("no calibration log".into()));
    }
    // Noisy draws of every log.
    let mut draws: Vec<Signals> = Vec::new();
    for (label, s) in logs {
        for d in 0..cfg.draws.max(1) {
            let mut n = s.clone();
            n.add_noise(
                &cfg.noise,
                crate::rng::stream_seed(cfg.seed, &format!("calibration {label} {d}")),
            );
            draws.push(n);
        }
    }
    let refs: Vec<&Signals> = draws.iter().collect();
    let coefficients = Coefficients {
        mean_window: cfg.mean_window.max(1),
        ..residual::fit_coefficients(&refs, &geometry)
    };
    let res: Vec<Residuals> = draws
        .iter()
        .map(|s| residuals_of(set, model, &geometry, &coefficients, None, s))
        .collect::<Result<_, _>>()?;
    let skip = residual::WINDOW;
    let val_sigma = match (set, model) {
        (ResidualSet::Network, Some(m)) => yaw_validation_sigma(m),
        _ => None,
    };
    let mut models = [ErrorModel {
        mean: 0.0,
        s0: 1.0,
        jerk: 0.0,
        load_x: 0.0,
        load_y: 0.0,
        steer: 0.0,
        spread: 0.0,
        envelope: cfg.envelope,
        outside_floor: 0.0,
        scale: 1.0,
        min_speed: 0.0,
    }; COUNT];
    for (i, m) in models.iter_mut().enumerate() {
        // The samples the residual is tested on: not below its speed.
        let tested = |r: &Residuals, k: usize| {
            r.speed[k].abs() >= residual::min_speed(i).max(residual::MIN_TEST_SPEED)
        };
        let mut vals = Vec::new();
        for r in &res {
            vals.extend(
                (skip..r.jerk.len())
                    .filter(|&k| tested(r, k))
                    .map(|k| r.values[i][k]),
            );
        }
        let mean = vals.iter().sum::<f64>() / vals.len() as f64;
        let y: Vec<f64> = vals.iter().map(|v| (v - mean).powi(2)).collect();
        let mut cols: Vec<Vec<f64>> =
            vec![vec![1.0; y.len()], vec![], vec![], vec![], vec![], vec![]];
        for r in &res {
            for k in (skip..r.jerk.len()).filter(|&k| tested(r, k)) {
                cols[1].push(r.jerk[k].powi(2));
                cols[2].push(r.load_x[k].powi(2));
                cols[3].push(r.load_y[k].powi(2));
                cols[4].push(r.steer_rate[k].powi(2));
                // The ensemble's spread speaks for the yaw residual only.
                cols[5].push(if residual::is_yaw(i) {
                    r.spread[k].powi(2)
                } else {
                    0.0
                });
            }
        }
        let coef = nnls(&cols, &y);
        // Floor: the error in the calmest quarter of the samples (by the modelled excitation).
        let excite: Vec<f64> = (0..y.len())
            .map(|k| (1..cols.len()).map(|c| coef[c] * cols[c][k]).sum::<f64>())
            .collect();
        let mut order: Vec<usize> = (0..y.len()).collect();
        order.sort_by(|a, b| excite[*a].total_cmp(&excite[*b]));
        let calm = &order[..(y.len() / 4).max(1)];
        let calm_var = calm.iter().map(|k| y[*k]).sum::<f64>() / calm.len() as f64;
        let s0 = coef[0].max(calm_var).max(1e-24).sqrt();
        let mut em = ErrorModel {
            mean,
            s0,
            jerk: coef[1].max(0.0).sqrt(),
            load_x: coef[2].max(0.0).sqrt(),
            load_y: coef[3].max(0.0).sqrt(),
            steer: coef[4].max(0.0).sqrt(),
            // The ensemble's spread read as (at least) the standard deviation of the network's
            // own error (Lakshminarayanan et al., "Simple and scalable predictive uncertainty
            // estimation using deep ensembles", 2017): the training logs rarely show where the
            // members disagree (a long steady curve), so the fit alone may all but drop it.
            spread: if residual::is_yaw(i) && set == ResidualSet::Network {
                coef[5].max(0.0).sqrt().max(cfg.spread_floor)
            } else {
                coef[5].max(0.0).sqrt()
            },
            envelope: cfg.envelope,
            outside_floor: if residual::is_yaw(i) {
                3.0 * val_sigma.unwrap_or(0.0)
            } else {
                0.0
            },
            scale: 1.0,
            min_speed: residual::min_speed(i),
        };
        let mut zs: Vec<f64> = Vec::with_capacity(y.len());
        for r in &res {
            for k in (skip..r.jerk.len()).filter(|&k| tested(r, k)) {
                zs.push(((r.values[i][k] - mean) / em.sigma(r, k)).abs());
            }
        }
        em.scale = crate::diagnose::campaign::quantile(&zs, 0.999)
            .unwrap_or(1.0)
            .max(1e-6);
        *m = em;
    }
    // Thresholds.
    let dt = (logs[0].1.t[1] - logs[0].1.t[0]).max(1e-6);
    let operating = OperatingEnvelope::fit(
        &res,
        cfg.operating_tolerance,
        (cfg.operating_hold / dt).round() as usize,
    )
    .map_err(DiagnoseError::Calibration)?;
    let arl = 2.0 * COUNT as f64 * 3600.0 / dt / cfg.false_alarms_per_hour;
    // The normalised residuals are white noise of standard deviation about 1/scale where
    // the sensors' noise dominates: Siegmund's threshold for that noise, in z units.
    let h_white = |m: &ErrorModel| siegmund_threshold(cfg.nu * m.scale, arl) / m.scale;
    let mut cal_max = [0.0f64; COUNT];
    for r in &res {
        let z = normalise(r, &models);
        for i in 0..COUNT {
            let mut c = Cusum::new(cfg.nu, f64::INFINITY);
            for (k, v) in z[i].iter().enumerate().skip(skip) {
                c.step(*v, k);
                cal_max[i] = cal_max[i].max(c.statistic());
            }
        }
    }
    let thresholds: [f64; COUNT] =
        std::array::from_fn(|i| h_white(&models[i]).max(cfg.margin * cal_max[i]));
    // Signatures.
    let mut signatures = [[0.0; COUNT]; 8];
    let mut yaw_sensitivity = [0.0; 8];
    for (si, s) in Sensor::ALL.iter().enumerate() {
        let mut sum = [0.0; COUNT];
        let mut yaw_sum = 0.0;
        let mut count = 0usize;
        for (d, base) in draws.iter().zip(&res) {
            let mut f = d.clone();
            f.apply(&[Fault {
                sensor: *s,
                kind: FaultKind::Bias,
                onset: d.t[0],
                duration: None,
                size: Some(signature_bias(*s)),
                rate: 0.0,
                seed: 0,
            }]);
            let r = residuals_of(set, model, &geometry, &coefficients, None, &f)?;
            yaw_sum += r.values[0][skip..]
                .iter()
                .zip(&base.values[0][skip..])
                .map(|(a, b)| a - b)
                .sum::<f64>();
            let (z1, z0) = (normalise(&r, &models), normalise(base, &models));
            for i in 0..COUNT {
                sum[i] += z1[i][skip..]
                    .iter()
                    .zip(&z0[i][skip..])
                    .map(|(a, b)| a - b)
                    .sum::<f64>();
            }
            count += d.len() - skip;
        }
        signatures[si] = sum.map(|v| v / count as f64);
        yaw_sensitivity[si] = if *s == Sensor::YawRate {
            1.0
        } else {
            yaw_sum / count as f64 / signature_bias(*s)
        };
    }
    Ok(Calibration {
        version: CALIBRATION_VERSION,
        set,
        geometry,
        coefficients,
        models,
        nu: cfg.nu,
        thresholds,
        calibration_max: cal_max,
        signatures,
        yaw_sensitivity,
        operating: Some(operating),
        config: cfg.clone(),
        calibrated_on: logs.iter().map(|(l, _)| l.clone()).collect(),
        seconds: draws.iter().map(|d| d.t[d.len() - 1] - d.t[0]).sum::<f64>(),
        tuning: None,
        yaw_estimator: match set {
            ResidualSet::Network => model.and_then(yaw_fingerprint),
            ResidualSet::Physics => None,
        },
    })
}

/// The fault signature matrix at sample `k`, in normalised units: each sensor's unit bias
/// through the residuals' partial derivatives at the current speed and steering, over each
/// residual's current sigma (the networks' sensitivity is their calibrated mean,
/// [`Calibration::yaw_sensitivity`]). Where the calibrated matrix averages over speeds, this
/// one knows that the `ay` residual sees a gyro fault in proportion to the speed.
pub fn local_signatures(
    cal: &Calibration,
    signals: &Signals,
    r: &Residuals,
    k: usize,
) -> [[f64; COUNT]; 8] {
    use crate::log::channels::Wheel;
    let g = &cal.geometry;
    let c = &cal.coefficients;
    let vx = signals.vx[k];
    let d = signals.sensor(Sensor::SteeringWheel)[k];
    let psi = signals.sensor(Sensor::YawRate)[k];
    // The `delta` residual is 0 below its speed, and sees no sensor there.
    let steering = vx.abs() >= residual::min_speed(residual::DELTA);
    let mut j = [[0.0; COUNT]; 8];
    for (si, s) in Sensor::ALL.iter().enumerate() {
        let row = &mut j[si];
        // The measured change of the raw yaw residual per unit bias (it was negated before,
        // which gave an ay bias the gyro's pattern of signs: yaw and ay residuals opposite).
        row[0] = if *s == Sensor::YawRate {
            1.0
        } else {
            cal.yaw_sensitivity[si]
        };
        match s {
            Sensor::YawRate => {
                row[1] = -c.k_ay * vx;
                for w in Wheel::ALL {
                    let h = 1e-4;
                    let dv = (residual::wheel_speed(g, w, vx, psi + h, d)
                        - residual::wheel_speed(g, w, vx, psi, d))
                        / h;
                    row[4 + w.index()] = -c.c_wheel[w.index()] * dv;
                }
            }
            Sensor::Ax => row[2] = 1.0,
            Sensor::Ay => {
                row[1] = 1.0;
                if steering {
                    row[residual::DELTA] = -(c.c_delta[0] / vx.powi(2) + c.c_delta[1]);
                }
            }
            Sensor::Wheel(w) => {
                for i in 0..4 {
                    row[4 + i] = -g.r_stat[w.index()] / 4.0;
                }
                row[4 + w.index()] += g.r_stat[w.index()];
            }
            Sensor::SteeringWheel => {
                if steering {
                    row[residual::DELTA] = 1.0;
                }
                for w in [Wheel::FL, Wheel::FR] {
                    let h = 1e-4;
                    let dv = (residual::wheel_speed(g, w, vx, psi, d + h)
                        - residual::wheel_speed(g, w, vx, psi, d))
                        / h;
                    row[4 + w.index()] = -c.c_wheel[w.index()] * dv;
                }
            }
        }
        let common = row[4..8].iter().sum::<f64>() / 4.0;
        if !matches!(s, Sensor::Wheel(_)) {
            row[4..8].iter_mut().for_each(|v| *v -= common);
        }
        // yaw_mean: the yaw residual's mean, the same derivative.
        row[residual::YAW_MEAN] = row[0];
        for (i, v) in row.iter_mut().enumerate() {
            *v /= cal.models[i].sigma(r, k);
        }
    }
    j
}

/// One alarm: when, from which residual, and what the isolation says.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Alarm {
    /// Sample of the alarm.
    pub sample: usize,
    /// Its time \[s\].
    pub time: f64,
    /// The residual whose CUSUM crossed first.
    pub residual: String,
    /// The estimated change time \[s\].
    pub change_time: f64,
    /// The isolated sensor.
    pub sensor: Sensor,
    /// The isolation scores of every sensor ([`Sensor::ALL`] order).
    pub scores: [f64; 8],
    /// The kind of fault.
    pub kind: FaultKind,
    /// When the kind was decided \[s\].
    pub kind_time: f64,
}

/// A diagnosis of one log.
#[derive(Debug, Clone, PartialEq)]
pub struct Diagnosis {
    /// The raw residuals.
    pub residuals: Residuals,
    /// The normalised residuals.
    pub z: [Vec<f64>; COUNT],
    /// Each CUSUM's statistic over its threshold (1 = alarm).
    pub statistic: [Vec<f64>; COUNT],
    /// The alarms, one per episode, in time order.
    pub alarms: Vec<Alarm>,
    /// Every threshold crossing (the first of each episode is its alarm), in time order.
    pub crossings: Vec<Alarm>,
}

/// An alarm within this long of the previous crossing continues its episode (one alarm is
/// reported per episode, with the first crossing's isolation) \[s\].
pub const EPISODE: f64 = 2.0;

/// Runs the diagnosis causally over `signals`: residuals, CUSUMs (thresholds times
/// `threshold_scale`) and, at each alarm, the isolation. After an alarm every CUSUM restarts.
pub fn diagnose(
    cal: &Calibration,
    model: Option<&IntegratedModel>,
    signals: &Signals,
    threshold_scale: f64,
) -> Result<Diagnosis, DiagnoseError> {
    let r = cal.residuals(model, signals)?;
    Ok(diagnose_residuals(cal, signals, r, threshold_scale))
}

/// [`diagnose`] on residuals already computed.
pub fn diagnose_residuals(
    cal: &Calibration,
    signals: &Signals,
    r: Residuals,
    threshold_scale: f64,
) -> Diagnosis {
    let z = normalise(&r, &cal.models);
    let n = signals.len();
    let mut cusums: Vec<Cusum> = cal
        .thresholds
        .iter()
        .map(|h| Cusum::new(cal.nu, h * threshold_scale))
        .collect();
    let mut statistic: [Vec<f64>; COUNT] = std::array::from_fn(|_| vec![0.0; n]);
    let mut alarms: Vec<Alarm> = Vec::new();
    let mut crossings: Vec<Alarm> = Vec::new();
    let mut last_hit: Option<(Sensor, f64)> = None;
    let skip = residual::WINDOW;
    for k in skip..n {
        let mut hit: Option<(usize, usize)> = None;
        for i in 0..COUNT {
            let c = cusums[i].step(z[i][k], k);
            statistic[i][k] = cusums[i].statistic() / cusums[i].h;
            if let (Some(x), None) = (c, hit) {
                hit = Some((i, x.start));
            }
        }
        let Some((i, start)) = hit else { continue };
        // The sensor and the kind are decided KIND_DELAY after the alarm, over the residuals
        // from the estimated change on: a gyro bias reaches `yaw_mean` whole only after its
        // window, while `ay` may have crossed first.
        let t_kind = signals.t[k] + isolate::KIND_DELAY;
        let kend = (signals.t.partition_point(|t| *t <= t_kind).min(n) - 1).max(k);
        let v = isolate::mean_vector(&z, start, kend);
        let from = start
            .max(kend.saturating_sub(isolate::ISOLATION_SAMPLES - 1))
            .min(kend);
        let mut sig = [[0.0; COUNT]; 8];
        for kk in from..=kend {
            let l = local_signatures(cal, signals, &r, kk);
            for f in 0..8 {
                for i in 0..COUNT {
                    sig[f][i] += l[f][i] / (kend - from + 1) as f64;
                }
            }
        }
        let scores = isolate::scores(&v, &sig);
        let sensor = isolate::pick(&scores, &v);
        let kind = isolate::kind(
            sensor,
            signals.sensor(sensor),
            &signals.t,
            &r,
            &z,
            &cal.models,
            start,
            kend.max(k),
        );
        for c in &mut cusums {
            c.reset(k + 1);
        }
        let same_episode = last_hit.is_some_and(|(_, t)| signals.t[k] - t <= EPISODE);
        last_hit = Some((sensor, signals.t[k]));
        let alarm = Alarm {
            sample: k,
            time: signals.t[k],
            residual: residual::NAMES[i].into(),
            change_time: signals.t[start],
            sensor,
            scores,
            kind,
            kind_time: signals.t[kend.max(k)],
        };
        if !same_episode {
            alarms.push(alarm.clone());
        }
        crossings.push(alarm);
    }
    Diagnosis {
        residuals: r,
        z,
        statistic,
        alarms,
        crossings,
    }
}
