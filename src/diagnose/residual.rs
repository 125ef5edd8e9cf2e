//! Residuals: each measured signal against what the other signals, the integrated estimator's
//! networks and simple physical relations say it should be.
//!
//! With `psi'` the gyro, `vx` the reference speed, `w_i` the wheel speeds, `d` the
//! steering-wheel angle, `i_s` the steering ratio and `N = 10` samples (0.1 s at 100 Hz):
//!
//! - `yaw = psi' - psi'_hat`: the yaw-rate network of the integrated estimator (network set)
//!   or eq. 4, `r_stat,R (w_rr - w_rl) / b_R` (physics set);
//! - `yaw_mean`: the mean of `yaw` over the last [`Coefficients::mean_window`] samples. The sensors' white
//!   noise (the gyro's, and the wheel speeds' through the networks or eq. 4) is most of the
//!   raw `yaw` residual's spread in calm driving; averaged over `N` samples it shrinks by
//!   `sqrt(N)`, while a bias, a mean shift, passes whole: the moving-window estimate of the
//!   shift (the GLR statistic of a mean change with a known window, Basseville and Nikiforov
//!   §2.4), tested by its own CUSUM against its own error model. The window is chosen on
//!   held-in logs ([`super::tune`]);
//! - `ay = ay - k_ay vx psi' - k_rate vx dpsi'/dt`: the turn; `k_ay` (fitted on the
//!   calibration logs, about 1) takes the roll's `g sin(roll)` in the accelerometer up, and the
//!   yaw rate's change over the window (`k_rate`, fitted) the lateral velocity's change in a
//!   transient, which the accelerometer reads too;
//! - `ax = mean_N(ax) - k_ax (vx(t) - vx(t - N dt)) / (N dt)`: both averaged over the same
//!   past window, so the difference has no lag;
//! - `delta = d - (c1 ay / vx^2 + c2 ay)`: the single-track steady state (the Ackermann
//!   term, `c1 = i_s l` from the geometry, and the self-steer gradient `c2`, fitted); it
//!   reads no gyro, so a gyro fault and a steering fault do not share it. Below 10 m/s
//!   ([`SPEED_FLOOR`]) it is 0: there the curvature is not seen in `ay` (parking at full lock
//!   has none), and a steering fault is not tested;
//! - `wheel_w = r_stat w_w - c_w v_w` (`c_w` fitted, about 1), `v_w` the wheel's longitudinal speed from `vx`, `psi'` and, at
//!   the front, the road-wheel angle `d / i_s`, less the mean of the four (a change common to
//!   all wheels, such as a loaded car's smaller rolling radius, is no sensor fault): `(vx -+ psi' b/2) cos(d/i_s) + l_F psi'
//!   sin(d/i_s)`; `R_w` the static loaded radius, in both sets. (The rolling radius at the Fz
//!   networks' vertical force was tried for the network set: it raised false alarms on the
//!   cease manoeuvre's braking to a stop.) In m/s.
//!
//! Everything at sample `k` reads samples `k - N ..= k` only: the residuals are causal. The
//! networks are static maps of the current sample, so evaluating them over the whole log in
//! one call gives every sample what a call per sample would.

use super::{DiagnoseError, ResidualSet, Sensor};
use crate::data::features::Feature;
use crate::estimators::integrated::{IntegratedModel, TrainedEstimator};
use crate::log::channels::{self, Wheel};
use crate::log::{ChannelInfo, Log};
use crate::vehicle::VehicleParams;
use serde::{Deserialize, Serialize};

/// Number of residuals.
pub const COUNT: usize = 9;
/// The residuals' names, in order.
pub const NAMES: [&str; COUNT] = [
    "yaw", "ay", "ax", "delta", "wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr", "yaw_mean",
];
/// The residuals' units.
pub const UNITS: [&str; COUNT] = [
    "rad/s", "m/s^2", "m/s^2", "rad", "m/s", "m/s", "m/s", "m/s", "rad/s",
];
/// Index of `yaw_mean`, the yaw residual's moving mean.
pub const YAW_MEAN: usize = 8;
/// Index of the `delta` (steering) residual.
pub const DELTA: usize = 3;
/// The speed below which residual `i` is not tested \[m/s\]: the steering relation's
/// [`SPEED_FLOOR`] for `delta`, none for the others (below [`MIN_TEST_SPEED`] none is).
pub fn min_speed(i: usize) -> f64 {
    if i == DELTA {
        SPEED_FLOOR
    } else {
        0.0
    }
}
/// Whether residual `i` is one of the two yaw residuals (the ones the yaw-rate network's
/// uncertainty speaks for).
pub fn is_yaw(i: usize) -> bool {
    i == 0 || i == YAW_MEAN
}
/// Default window of the `yaw_mean` residual (samples; 0.25 s at 100 Hz): the sensors' white
/// noise averages out (by 5 = sqrt(25) in standard deviation) while a bias passes whole. The
/// calibration chooses the window it uses ([`Coefficients::mean_window`]) on held-in logs
/// ([`super::tune::calibrate_tuned`]); this one is what a calibration without them keeps.
pub const MEAN_WINDOW: usize = 25;
/// The residual that belongs to each sensor of [`Sensor::ALL`] (its own relation).
pub const PRIMARY: [usize; 8] = [0, 2, 1, 4, 5, 6, 7, 3];
/// Window of the `ax` residual and of the excitation's derivatives (samples).
pub const WINDOW: usize = 10;
/// The sample period the diagnosis runs at \[s\] (100 Hz, as `vestim simulate` logs): its
/// windows are counted in samples and its calibration is made on such logs, so a log at
/// another rate, or with a gap, would be read as other driving.
pub const SAMPLE_PERIOD: f64 = 0.01;
/// Speed below which no residual is tested \[m/s\] (18 km/h, about where vehicle
/// plausibility checks are commonly switched off): at walking pace the wheel-speed relations
/// lose their resolution and, with the wheels at full lock (parking), their validity (the
/// front wheels turn 30 degrees and more), and no calibration log drives there.
pub const MIN_TEST_SPEED: f64 = 5.0;
/// Speed floor of the curvature `ay/vx^2` \[m/s\].
pub const SPEED_FLOOR: f64 = 10.0;

/// The measured signals of a log in SI units: time, the reference speed and the eight sensors.
#[derive(Debug, Clone, PartialEq)]
pub struct Signals {
    /// Time \[s\].
    pub t: Vec<f64>,
    /// Longitudinal reference speed \[m/s\].
    pub vx: Vec<f64>,
    /// The sensors, in [`Sensor::ALL`] order.
    pub sensors: [Vec<f64>; 8],
}

impl Signals {
    /// The signals of `log` (vestim channel names, SI units; `label` names it in errors).
    pub fn from_log(log: &Log, label: &str) -> Result<Signals, DiagnoseError> {
        let col = |name: &str, unit: &str| -> Result<Vec<f64>, DiagnoseError> {
            let c = log.column(name).map_err(|_| DiagnoseError::Log {
                label: label.into(),
                reason: format!(
                    "no channel `{name}` [{unit}], which the diagnosis reads; its channels are: {}",
                    log.names().join(", ")
                ),
            })?;
            let info = &log.channels()[log.index_of(name).expect("found")];
            if !info.unit.is_empty() && info.unit != unit {
                return Err(DiagnoseError::Log {
                    label: label.into(),
                    reason: format!(
                        "channel `{name}` is in {}, expected {unit}; convert it first",
                        info.unit
                    ),
                });
            }
            if let Some(k) = c.iter().position(|v| !v.is_finite()) {
                return Err(DiagnoseError::Log {
                    label: label.into(),
                    reason: format!("channel `{name}` is {} in row {k}; clean that row", c[k]),
                });
            }
            Ok(c.to_vec())
        };
        let t = col(channels::T, "s")?;
        if let Some(k) = t.windows(2).position(|w| w[1] <= w[0]) {
            return Err(DiagnoseError::Log {
                label: label.into(),
                reason: format!(
                    "time does not increase after {} s (data row {}, counted from 1)",
                    t[k],
                    k + 2
                ),
            });
        }
        // A step within 5 % of the sample period.
        let on_period = |step: f64| (step - SAMPLE_PERIOD).abs() <= 0.05 * SAMPLE_PERIOD;
        if let Some(k) = t.windows(2).position(|w| !on_period(w[1] - w[0])) {
            let step = t[k + 1] - t[k];
            let hz = 1.0 / SAMPLE_PERIOD;
            return Err(DiagnoseError::Log {
                label: label.into(),
                // A long step after steps on the period is a gap; otherwise another rate.
                reason: if step > 1.5 * SAMPLE_PERIOD && k > 0 && on_period(t[k] - t[k - 1]) {
                    format!(
                        "the log has a gap of {step:.3} s after {:.3} s (data row {}, counted from 1); the diagnosis reads driving without gaps: cut the log there and diagnose each part",
                        t[k],
                        k + 1
                    )
                } else {
                    format!(
                        "the diagnosis runs at {hz:.0} Hz (its windows are samples of {SAMPLE_PERIOD} s and its calibration is made at that rate), but the log steps {step:.4} s after data row {} (counted from 1); resample it to {hz:.0} Hz (an MDF 4 file: read it with a channel map whose rate_hz = {hz:.0}, see `vestim channels --map-template`)",
                        k + 1,
                    )
                },
            });
        }
        if t.len() < 2 * WINDOW {
            return Err(DiagnoseError::Log {
                label: label.into(),
                reason: format!(
                    "{} samples is too short to diagnose (at least {})",
                    t.len(),
                    2 * WINDOW
                ),
            });
        }
        let vx = col(channels::VX, "m/s")?;
        let mut sensors: [Vec<f64>; 8] = Default::default();
        for (k, s) in Sensor::ALL.iter().enumerate() {
            sensors[k] = col(s.name(), s.unit())?;
        }
        Ok(Signals { t, vx, sensors })
    }

    /// Samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Whether there is no sample.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// The signal of one sensor.
    pub fn sensor(&self, s: Sensor) -> &[f64] {
        &self.sensors[s.index()]
    }

    /// The signals as a log (channels `t`, `vx` and the sensors' names).
    pub fn to_log(&self) -> Log {
        let mut infos = vec![
            ChannelInfo::new(channels::T, "s", "time"),
            ChannelInfo::new(channels::VX, "m/s", "longitudinal reference speed"),
        ];
        let mut cols = vec![self.t.clone(), self.vx.clone()];
        for s in Sensor::ALL {
            infos.push(ChannelInfo::new(s.name(), s.unit(), s.describe()));
            cols.push(self.sensor(s).to_vec());
        }
        Log::from_columns(infos, cols).expect("columns of equal length")
    }

    /// Applies faults in place (see [`super::fault`]).
    pub fn apply(&mut self, faults: &[super::Fault]) {
        for f in faults {
            let i = f.sensor.index();
            f.apply(&self.t, &mut self.sensors[i]);
        }
    }

    /// Adds white measurement noise of standard deviation `sigma[i]` to sensor `i` (seeded).
    pub fn add_noise(&mut self, sigma: &[f64; 8], seed: u64) {
        for (i, s) in Sensor::ALL.iter().enumerate() {
            let mut rng = crate::rng::Rng::for_stream(seed, crate::rng::name_stream(s.name()));
            for v in &mut self.sensors[i] {
                *v += sigma[i] * rng.normal();
            }
        }
    }
}

/// Typical measurement noise of the sensors (standard deviation at 100 Hz): a MEMS gyro
/// 0.1 deg/s, accelerometers 0.03 m/s^2, wheel-speed sensors 0.05 rad/s, the steering-wheel
/// angle 0.05 deg.
pub const SENSOR_NOISE: [f64; 8] = [
    0.1 * std::f64::consts::PI / 180.0,
    0.03,
    0.03,
    0.05,
    0.05,
    0.05,
    0.05,
    0.05 * std::f64::consts::PI / 180.0,
];

/// The vehicle data the relations need (SI).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Geometry {
    /// CoG to front axle \[m\].
    pub lf: f64,
    /// Front track \[m\].
    pub track_front: f64,
    /// Rear track \[m\].
    pub track_rear: f64,
    /// Steering ratio \[-\].
    pub steering_ratio: f64,
    /// Wheelbase \[m\].
    pub wheelbase: f64,
    /// Static loaded radius per wheel \[m\].
    pub r_stat: [f64; 4],
    /// Free tire radius \[m\].
    pub r_free: f64,
    /// Tire vertical stiffness \[N/m\].
    pub k_z: f64,
    /// Reference deflection of the rolling-radius law \[m\].
    pub defl_ref: f64,
    /// Rolling-radius law coefficients (B, D, F).
    pub rolling: [f64; 3],
}

impl From<&VehicleParams> for Geometry {
    fn from(v: &VehicleParams) -> Self {
        let (rf, rr) = (v.r_stat_front(), v.r_stat_rear());
        let rr_law = &v.tire.rolling_radius;
        Geometry {
            lf: v.lf,
            track_front: v.track_front,
            track_rear: v.track_rear,
            steering_ratio: v.steering.ratio,
            wheelbase: v.wheelbase,
            r_stat: [rf, rf, rr, rr],
            r_free: v.tire.radius,
            k_z: v.tire.vertical_stiffness,
            defl_ref: v.mass * v.g / (4.0 * v.tire.vertical_stiffness),
            rolling: [rr_law.b, rr_law.d, rr_law.f],
        }
    }
}

/// Coefficients of the physical relations, fitted on fault-free logs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Coefficients {
    /// `ay` against `vx psi'`.
    pub k_ay: f64,
    /// `ay` against `vx dpsi'/dt` (over the window): the body's lateral velocity changes with
    /// the yaw rate in a transient (`dv_y/dt`, which the accelerometer also reads). Without it
    /// the slalom's transients pulled `k_ay` to 0.96 where a steady turn needs 1.1, and the
    /// cease manoeuvre's long steady curve raised the `ay` residual's false alarms.
    #[serde(default)]
    pub k_ay_rate: f64,
    /// `ax` against `dvx/dt`.
    pub k_ax: f64,
    /// `delta_sw` against `ay/vx^2` (the Ackermann term `i_s l`, from the geometry) and `ay`
    /// (the self-steer gradient, fitted).
    pub c_delta: [f64; 2],
    /// Each wheel's `r_stat w` against its kinematic speed (the rolling radius differs from
    /// the static one by a percent or two, and the driven wheels slip).
    pub c_wheel: [f64; 4],
    /// Window of `yaw_mean` \[samples\] (chosen by the calibration's rule on held-in logs,
    /// [`super::tune::calibrate_tuned`]; [`MEAN_WINDOW`] in a calibration written before).
    #[serde(default = "default_mean_window")]
    pub mean_window: usize,
}

fn default_mean_window() -> usize {
    MEAN_WINDOW
}

impl Default for Coefficients {
    fn default() -> Self {
        Coefficients {
            k_ay: 1.0,
            k_ay_rate: 0.0,
            k_ax: 1.0,
            c_delta: [0.0, 0.0],
            c_wheel: [1.0; 4],
            mean_window: MEAN_WINDOW,
        }
    }
}

/// The longitudinal speed of wheel `w`'s centre along its heading \[m/s\].
pub fn wheel_speed(g: &Geometry, w: Wheel, vx: f64, psi: f64, d_sw: f64) -> f64 {
    let half = if w.is_front() {
        g.track_front
    } else {
        g.track_rear
    } / 2.0;
    let side = if w.is_left() { -1.0 } else { 1.0 };
    let along = vx + side * psi * half;
    if w.is_front() {
        let dw = d_sw / g.steering_ratio;
        along * dw.cos() + g.lf * psi * dw.sin()
    } else {
        along
    }
}

/// What the networks say over a log.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct NetworkEstimates {
    /// Yaw rate, the ensemble mean \[rad/s\].
    pub yaw: Vec<f64>,
    /// Standard deviation of the ensemble members' yaw rates (0 for a single network).
    pub yaw_spread: Vec<f64>,
    /// Whether the yaw-rate network was outside what it learned: an input outside its
    /// training range (clamped), or an envelope score above [`crate::nn::envelope::INSIDE`].
    pub yaw_outside: Vec<bool>,
    /// The yaw-rate network's envelope score ([`TrainedEstimator::assess`]; NaN without an
    /// envelope).
    pub yaw_envelope: Vec<f64>,
}

fn find<'a>(model: &'a IntegratedModel, name: &str) -> Result<&'a TrainedEstimator, DiagnoseError> {
    model
        .estimators()
        .iter()
        .find(|e| e.spec.name == name)
        .ok_or_else(|| DiagnoseError::Calibration(format!("the model has no estimator `{name}`, which the network residuals need; train the whole catalogue with `vestim train-estimators`")))
}

/// One estimator over a log: its ensemble mean, the members' spread, whether it was outside
/// what it learned (an input clamped to the training range, or an envelope score above
/// [`crate::nn::envelope::INSIDE`]) and the envelope score, per sample.
type EstimatorRun = (Vec<f64>, Vec<f64>, Vec<bool>, Vec<f64>);

/// Runs one estimator's networks over a log ([`TrainedEstimator::assess`]). An input that
/// another estimator provides at run time ([`Feature::Estimated`]: the yaw rate's front loads)
/// is that estimator's estimate over the same log, as in the integrated estimator: the
/// diagnosis reads no simulated force.
fn run_estimator(
    model: &IntegratedModel,
    e: &TrainedEstimator,
    log: &Log,
) -> Result<EstimatorRun, DiagnoseError> {
    let cols = e
        .spec
        .inputs
        .iter()
        .map(|f: &Feature| match f.run_time_estimator() {
            Some(dep) => run_estimator(model, find(model, dep)?, log).map(|r| r.0),
            None => f
                .evaluate(log, "signals")
                .map_err(|err| DiagnoseError::Calibration(err.to_string())),
        })
        .collect::<Result<Vec<_>, _>>()?;
    let n = log.len();
    let ni = cols.len();
    let mut x = Vec::with_capacity(n * ni);
    for r in 0..n {
        x.extend(cols.iter().map(|c| c[r]));
    }
    let mut outside = vec![false; n];
    if let Some(norm) = e.normalization().filter(|n| !n.inputs.is_empty()) {
        for (k, v) in x.iter().enumerate() {
            let r = &norm.inputs[k % ni];
            if *v < r.min || *v > r.max {
                outside[k / ni] = true;
            }
        }
    }
    let a = e
        .assess(&x)
        .map_err(|err| DiagnoseError::Calibration(format!("estimator {}: {err}", e.spec.name)))?;
    for (o, s) in outside.iter_mut().zip(&a.envelope) {
        // NaN (no envelope) counts as inside.
        *o |= *s > crate::nn::envelope::INSIDE;
    }
    Ok((a.estimate, a.spread, outside, a.envelope))
}

impl NetworkEstimates {
    /// The yaw-rate network of `model` over `signals`.
    pub fn compute(model: &IntegratedModel, signals: &Signals) -> Result<Self, DiagnoseError> {
        let log = signals.to_log();
        let (yaw, yaw_spread, yaw_outside, yaw_envelope) =
            run_estimator(model, find(model, "yaw_rate")?, &log)?;
        Ok(NetworkEstimates {
            yaw,
            yaw_spread,
            yaw_outside,
            yaw_envelope,
        })
    }
}

/// Residuals over a log, raw (in their units), with the excitation signals the error model
/// reads.
#[derive(Debug, Clone, PartialEq)]
pub struct Residuals {
    /// Which set.
    pub set: ResidualSet,
    /// `values[i][k]`: residual `i` at sample `k`.
    pub values: [Vec<f64>; COUNT],
    /// Transient excitation: the jerk `sqrt(dax/dt^2 + day/dt^2)` over the window \[m/s^3\].
    pub jerk: Vec<f64>,
    /// Longitudinal load `|ax|` \[m/s^2\].
    pub load_x: Vec<f64>,
    /// Lateral load `|ay|` \[m/s^2\].
    pub load_y: Vec<f64>,
    /// Steering rate over the window \[rad/s\]: the larger of the sensor's `|d delta_sw/dt|`
    /// and the smaller of the rates of the steering angles the `delta` relation gives for the
    /// measured `ay` and for `vx psi'` ([`steering_rate`]). A stuck or lost steering signal
    /// cannot hide the steering, which widens every residual's error envelope in transients.
    pub steer_rate: Vec<f64>,
    /// Network uncertainty of the yaw residual: the ensemble spread (0 in the physics set).
    pub spread: Vec<f64>,
    /// Whether the yaw network was outside what it learned (its inputs' range or envelope).
    pub outside: Vec<bool>,
    /// The operating point's longitudinal acceleration, from the reference speed
    /// (`dvx/dt` over the window, which no sensor fault moves) \[m/s^2\].
    pub op_ax: Vec<f64>,
    /// The operating point's lateral acceleration: the median of `ay`, `vx psi'` and
    /// `vx` times eq. 4's yaw rate (one sensor's fault cannot move a median of three
    /// independent readings far), averaged over the window \[m/s^2\].
    pub op_ay: Vec<f64>,
    /// The reference speed `vx` \[m/s\]: below [`MIN_TEST_SPEED`] nothing is tested.
    pub speed: Vec<f64>,
    /// Whether the operating point lies outside what the calibration logs covered
    /// ([`super::detect::OperatingEnvelope`]): there the residuals are not tested. Empty
    /// until an envelope marks it.
    pub unseen: Vec<bool>,
    /// The networks' outputs the residuals used (network set).
    pub estimates: Option<NetworkEstimates>,
}

/// The residuals of `signals` (see the module documentation); `net` must be given for the
/// network set.
pub fn compute(
    set: ResidualSet,
    g: &Geometry,
    c: &Coefficients,
    signals: &Signals,
    net: Option<&NetworkEstimates>,
) -> Residuals {
    let n = signals.len();
    let s = |x: Sensor| signals.sensor(x);
    let (psi, ax, ay, d) = (
        s(Sensor::YawRate),
        s(Sensor::Ax),
        s(Sensor::Ay),
        s(Sensor::SteeringWheel),
    );
    let (t, vx) = (&signals.t, &signals.vx);
    let mut values: [Vec<f64>; COUNT] = std::array::from_fn(|_| vec![0.0; n]);
    let mut jerk = vec![0.0; n];
    let mut load_x = vec![0.0; n];
    let mut load_y = vec![0.0; n];
    let mut steer_rate = vec![0.0; n];
    let mut op_ax = vec![0.0; n];
    let mut op_ay = vec![0.0; n];
    let mut ax_sum = 0.0;
    let mut yaw_sum = 0.0;
    let mut ay_med_sum = 0.0;
    let mut ay_med: Vec<f64> = Vec::with_capacity(n);
    let window = c.mean_window.max(1);
    for k in 0..n {
        // Yaw.
        let psi_hat = match (set, net) {
            (ResidualSet::Network, Some(e)) => e.yaw[k],
            _ => {
                g.r_stat[3] * s(Sensor::Wheel(Wheel::RR))[k] / g.track_rear
                    - g.r_stat[2] * s(Sensor::Wheel(Wheel::RL))[k] / g.track_rear
            }
        };
        values[0][k] = psi[k] - psi_hat;
        yaw_sum += values[0][k];
        if k >= window {
            yaw_sum -= values[0][k - window];
        }
        values[YAW_MEAN][k] = yaw_sum / (k + 1).min(window) as f64;
        let j = k.saturating_sub(WINDOW);
        let psi_rate = if k > j {
            (psi[k] - psi[j]) / (t[k] - t[j])
        } else {
            0.0
        };
        values[1][k] = ay[k] - c.k_ay * vx[k] * psi[k] - c.k_ay_rate * vx[k] * psi_rate;
        // ax over the past window (shorter at the start).
        ax_sum += ax[k];
        if k >= WINDOW {
            ax_sum -= ax[k - WINDOW];
        }
        let (mean_ax, dvdt) = ax_window(k, ax_sum, t, vx);
        values[2][k] = mean_ax - c.k_ax * dvdt;
        // Below the speed floor the steady state does not hold (the Ackermann term would be
        // taken at the floor: parking at full lock reads as a steering fault), and nothing
        // else tells the steering: the residual is 0 there and not tested (its error model's
        // `min_speed`).
        values[DELTA][k] = if vx[k].abs() < min_speed(DELTA) {
            0.0
        } else {
            let curv = ay[k] / vx[k].powi(2);
            d[k] - (c.c_delta[0] * curv + c.c_delta[1] * ay[k])
        };
        // Wheels.
        for w in Wheel::ALL {
            let i = w.index();
            let v_w = wheel_speed(g, w, vx[k], psi[k], d[k]);
            let radius = g.r_stat[i];
            values[4 + i][k] = radius * s(Sensor::Wheel(w))[k] - c.c_wheel[i] * v_w;
        }
        // Without the four wheels' common part: a load or tire change that moves every
        // rolling radius alike is no sensor fault.
        let common = (4..8).map(|i| values[i][k]).sum::<f64>() / 4.0;
        for v in values[4..8].iter_mut() {
            v[k] -= common;
        }
        // The operating point, robust to any one sensor's fault.
        let eq4 = (g.r_stat[3] * s(Sensor::Wheel(Wheel::RR))[k]
            - g.r_stat[2] * s(Sensor::Wheel(Wheel::RL))[k])
            / g.track_rear;
        let med = median3(ay[k], c.k_ay * vx[k] * psi[k], c.k_ay * vx[k] * eq4);
        ay_med.push(med);
        ay_med_sum += med;
        if k >= WINDOW {
            ay_med_sum -= ay_med[k - WINDOW];
        }
        op_ay[k] = ay_med_sum / (k + 1).min(WINDOW) as f64;
        op_ax[k] = dvdt;
        // Excitation.
        if k > j {
            let dt = t[k] - t[j];
            jerk[k] = (((ax[k] - ax[j]) / dt).powi(2) + ((ay[k] - ay[j]) / dt).powi(2)).sqrt();
            steer_rate[k] = steering_rate(
                c,
                [d[j], d[k]],
                [ay[j], ay[k]],
                [psi[j], psi[k]],
                [vx[j], vx[k]],
                dt,
            );
        }
        load_x[k] = ax[k].abs();
        load_y[k] = ay[k].abs();
    }
    let (spread, outside) = match (set, net) {
        (ResidualSet::Network, Some(e)) => (e.yaw_spread.clone(), e.yaw_outside.clone()),
        _ => (vec![0.0; n], vec![false; n]),
    };
    Residuals {
        set,
        values,
        jerk,
        load_x,
        load_y,
        steer_rate,
        spread,
        outside,
        op_ax,
        op_ay,
        speed: vx.clone(),
        unseen: Vec::new(),
        estimates: net.cloned(),
    }
}

/// The steering rate the error models read, from samples `j` and `k` (`dt` apart) of the
/// steering angle `d`, `ay`, `psi'` and `vx`: the larger of the sensor's rate and the smaller
/// of the rates of `c1 a / vx^2 + c2 a` (the `delta` relation) with `a` the measured `ay` and
/// `vx psi'`. Was the sensor's rate alone: a steering dropout or stuck-at then read as calm
/// driving, the `ay` residual's envelope shrank in the lane change and a third of the
/// steering faults were named the lateral accelerometer. A fault on `ay` or the gyro moves
/// one of the two model rates only, and the smaller one stays.
fn steering_rate(
    c: &Coefficients,
    d: [f64; 2],
    ay: [f64; 2],
    psi: [f64; 2],
    vx: [f64; 2],
    dt: f64,
) -> f64 {
    let steer =
        |a: f64, v: f64| c.c_delta[0] * a / v.abs().max(SPEED_FLOOR).powi(2) + c.c_delta[1] * a;
    let from_ay = (steer(ay[1], vx[1]) - steer(ay[0], vx[0])).abs();
    let from_yaw = (steer(vx[1] * psi[1], vx[1]) - steer(vx[0] * psi[0], vx[0])).abs();
    ((d[1] - d[0]).abs().max(from_ay.min(from_yaw))) / dt
}

/// The median of three numbers.
fn median3(a: f64, b: f64, c: f64) -> f64 {
    a.max(b).min(a.min(b).max(c))
}

/// The mean of `ax` over the window ending at `k` (`ax_sum` its sum) and the speed's
/// difference quotient over the same span.
fn ax_window(k: usize, ax_sum: f64, t: &[f64], vx: &[f64]) -> (f64, f64) {
    let j = k.saturating_sub(WINDOW);
    let count = if k >= WINDOW { WINDOW } else { k + 1 };
    let dvdt = if k > j {
        (vx[k] - vx[j]) / (t[k] - t[j])
    } else {
        0.0
    };
    (ax_sum / count as f64, dvdt)
}

/// Least-squares fit of the relations' coefficients on fault-free `logs`.
pub fn fit_coefficients(logs: &[&Signals], g: &Geometry) -> Coefficients {
    // ay ~ k vx psi'; ax ~ k dvx/dt (windowed); delta ~ c1 psi'/vx + c2 ay.
    let (mut sxy_ax, mut sxx_ax) = (0.0, 0.0);
    let mut a_ay = [[0.0; 2]; 2];
    let mut b_ay = [0.0; 2];
    let mut a = [[0.0; 2]; 2];
    let mut b = [0.0; 2];
    let (mut wxy, mut wxx) = ([0.0; 4], [0.0; 4]);
    for s in logs {
        let psi = s.sensor(Sensor::YawRate);
        let ay = s.sensor(Sensor::Ay);
        let d = s.sensor(Sensor::SteeringWheel);
        let ax = s.sensor(Sensor::Ax);
        let mut ax_sum: f64 = ax[..WINDOW.min(ax.len())].iter().sum();
        for k in WINDOW..s.len() {
            let j = k - WINDOW;
            let f_ay = [
                s.vx[k] * psi[k],
                s.vx[k] * (psi[k] - psi[j]) / (s.t[k] - s.t[j]),
            ];
            for i in 0..2 {
                b_ay[i] += f_ay[i] * ay[k];
                for jj in 0..2 {
                    a_ay[i][jj] += f_ay[i] * f_ay[jj];
                }
            }
            ax_sum += ax[k] - ax[k - WINDOW];
            let (mean_ax, dvdt) = ax_window(k, ax_sum, &s.t, &s.vx);
            sxy_ax += mean_ax * dvdt;
            sxx_ax += dvdt * dvdt;
            for w in Wheel::ALL {
                let i = w.index();
                let v = wheel_speed(g, w, s.vx[k], psi[k], d[k]);
                wxy[i] += g.r_stat[i] * s.sensor(Sensor::Wheel(w))[k] * v;
                wxx[i] += v * v;
            }
            // The steering relation holds above the speed floor only (as its residual).
            if s.vx[k].abs() >= min_speed(DELTA) {
                let f = [ay[k] / s.vx[k].powi(2), ay[k]];
                for i in 0..2 {
                    b[i] += f[i] * d[k];
                    for j in 0..2 {
                        a[i][j] += f[i] * f[j];
                    }
                }
            }
        }
    }
    // The training turns are all at one speed, so ay/vx^2 and ay cannot be told apart there:
    // the Ackermann term comes from the geometry, only the self-steer gradient is fitted.
    let c1 = g.steering_ratio * g.wheelbase;
    let c2 = if a[1][1] > 0.0 {
        (b[1] - c1 * a[0][1]) / a[1][1]
    } else {
        0.0
    };
    let c_delta = [c1, c2];
    // ay ~ k vx psi' + k_rate vx dpsi'/dt (2 x 2 normal equations; k alone if singular).
    let det = a_ay[0][0] * a_ay[1][1] - a_ay[0][1] * a_ay[1][0];
    let (k_ay, k_ay_rate) = if det.abs() > 1e-12 * (a_ay[0][0] * a_ay[1][1]).abs().max(1e-300) {
        (
            (b_ay[0] * a_ay[1][1] - b_ay[1] * a_ay[0][1]) / det,
            (a_ay[0][0] * b_ay[1] - a_ay[1][0] * b_ay[0]) / det,
        )
    } else if a_ay[0][0] > 0.0 {
        (b_ay[0] / a_ay[0][0], 0.0)
    } else {
        (1.0, 0.0)
    };
    Coefficients {
        k_ay,
        k_ay_rate,
        k_ax: if sxx_ax > 0.0 { sxy_ax / sxx_ax } else { 1.0 },
        c_delta,
        c_wheel: std::array::from_fn(|i| if wxx[i] > 0.0 { wxy[i] / wxx[i] } else { 1.0 }),
        mean_window: MEAN_WINDOW,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_three_ignores_the_outlier() {
        assert_eq!(median3(1.0, 9.0, 2.0), 2.0);
        assert_eq!(median3(9.0, 1.0, 2.0), 2.0);
        assert_eq!(median3(2.0, 1.0, 9.0), 2.0);
        assert_eq!(median3(-3.0, -3.0, 5.0), -3.0);
    }

    #[test]
    fn yaw_mean_is_the_causal_moving_mean_of_yaw() {
        let n = 200;
        let t: Vec<f64> = (0..n).map(|k| k as f64 * 0.01).collect();
        let mut sensors: [Vec<f64>; 8] = Default::default();
        for (i, s) in sensors.iter_mut().enumerate() {
            *s = (0..n).map(|k| ((k * (i + 3)) % 17) as f64 * 0.01).collect();
        }
        let signals = Signals {
            vx: vec![20.0; n],
            t,
            sensors,
        };
        let g = Geometry::from(&VehicleParams::e30_325i());
        let r = compute(
            ResidualSet::Physics,
            &g,
            &Coefficients::default(),
            &signals,
            None,
        );
        for k in 0..n {
            let from = k.saturating_sub(MEAN_WINDOW - 1);
            let m = r.values[0][from..=k].iter().sum::<f64>() / (k - from + 1) as f64;
            assert!((r.values[YAW_MEAN][k] - m).abs() < 1e-12, "{k}");
        }
    }
}
