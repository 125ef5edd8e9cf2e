//! Tuning the single-track Kalman filter ([`super::kalman`]) on training logs only, as a user
//! with a real car would: the car's documented data (mass, yaw inertia, axle distances,
//! steering ratio, CoG height, tracks) are taken as known, and everything a user would not know
//! exactly is fitted on the training manoeuvres, never on a test manoeuvre:
//!
//! 1. **Tires** ([`fit_tire`]): per axle, `F_y = C alpha + E alpha^3` by linear least squares
//!    over the training samples above the minimum speed, with `alpha` computed from the logged
//!    sideslip, yaw rate, speed and steering angle (the single-track kinematics of
//!    [`super::kalman`]) and `F_y` the logged axle force (the two wheels' lateral forces, the
//!    same targets the lateral-force networks are trained on). A fit whose `E` comes out
//!    positive (no fall-off in the data) is refitted linear (`E = 0`).
//! 2. **Accelerometer gain** ([`fit_ay_gain`]): `a_y = k_ay (F_yF cos(delta) + F_yR) / m`, one
//!    least-squares coefficient from the logged accelerometer and forces.
//! 3. **Wheel-speed yaw rate** ([`fit_wheel_yaw`]): `r cos(delta) = a_diff (omega_FR -
//!    omega_FL) + a_load v_x a_y`, least squares against the logged yaw rate (the yaw-rate
//!    network's target).
//! 4. **Left-right split** ([`fit_split`]): per axle, the share of the load transfer and the
//!    toe force of [`AxleSplit`], least squares against the logged wheel forces.
//! 5. **Noise levels** ([`tune_noise`]): a deterministic grid over `q_vy`, `q_r` and `r_yaw`
//!    ([`NoiseGrid`]), each point scored by running the filter causally over every training
//!    log; the score is the mean of the pooled total errors `||e - y|| / ||y||` of the
//!    sideslip (moving samples), the yaw rate (all samples) and the front and rear axle forces
//!    (turning samples), and the lowest score wins (ties: the first in grid order). `r_ay` is
//!    held at [`NoiseGrid::R_AY`]: scaling `Q` and `R` together leaves the gain unchanged, so
//!    only the ratios matter.
//!
//! Pure: logs in, parameters and series out.

use super::kalman::{
    AxleSplit, AxleTire, Estimate, KalmanError, KalmanParams, NoiseLevels, Sample, SingleTrackCar,
    SingleTrackEkf, WheelYaw,
};
use super::spec::CatalogueConfig;
use crate::data::dataset::LabelledLog;
use crate::log::{channels, LogError};
use crate::vehicle::VehicleParams;
use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};

/// What the filter reads as its yaw-rate measurement.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum YawSource {
    /// The yaw-rate gyro (as the sideslip network reads it).
    Gyro,
    /// The front wheel speeds through [`WheelYaw`] (as the yaw-rate network reads wheel
    /// speeds and no gyro).
    WheelSpeeds,
}

impl YawSource {
    /// Short name for tables.
    pub fn name(self) -> &'static str {
        match self {
            YawSource::Gyro => "gyro",
            YawSource::WheelSpeeds => "wheel speeds",
        }
    }
}

/// Why the filter could not be tuned or run.
#[derive(Debug, thiserror::Error)]
pub enum KalmanFitError {
    /// A channel is missing from a log.
    #[error("{label}: {source}")]
    Log {
        /// The log.
        label: String,
        /// Why.
        #[source]
        source: LogError,
    },
    /// The filter refused its parameters or inputs.
    #[error("{label}: {source}")]
    Filter {
        /// The log (or `parameters`).
        label: String,
        /// Why.
        #[source]
        source: KalmanError,
    },
    /// The training logs cannot determine a parameter.
    #[error("cannot fit the Kalman filter's {what} on the training logs: {why}; train on manoeuvres with cornering (a slalom, a circle)")]
    Underdetermined {
        /// The parameter.
        what: &'static str,
        /// Why.
        why: &'static str,
    },
}

/// The noise-level grid of [`tune_noise`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NoiseGrid {
    /// Candidates for `q_vy` \[m^2/s^3\].
    pub q_vy: Vec<f64>,
    /// Candidates for `q_r` \[rad^2/s^3\].
    pub q_r: Vec<f64>,
    /// Candidates for `r_yaw` \[(rad/s)^2\].
    pub r_yaw: Vec<f64>,
}

impl NoiseGrid {
    /// The fixed accelerometer variance, (0.3 m/s^2)^2.
    pub const R_AY: f64 = 0.09;
}

impl Default for NoiseGrid {
    /// Decades around plausible levels: `q_vy` 1e-3..10, `q_r` 1e-5..1e-1, `r_yaw` 1e-7..1e-2
    /// (5 x 5 x 6 = 150 points).
    fn default() -> Self {
        let decades = |lo: i32, hi: i32| (lo..=hi).map(|e| 10f64.powi(e)).collect();
        NoiseGrid {
            q_vy: decades(-3, 1),
            q_r: decades(-5, -1),
            r_yaw: decades(-7, -2),
        }
    }
}

/// One scored grid point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GridPoint {
    /// The levels.
    pub noise: NoiseLevels,
    /// Mean pooled total error on the training logs [%].
    pub score: f64,
}

/// What the fit found on the training logs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitReport {
    /// Relative RMS residual of the front tire fit [%].
    pub front_residual_pct: f64,
    /// Relative RMS residual of the rear tire fit [%].
    pub rear_residual_pct: f64,
    /// Samples the tire fits used.
    pub tire_samples: usize,
    /// Every grid point, in grid order.
    pub grid: Vec<GridPoint>,
    /// The chosen point's score [%].
    pub score: f64,
}

/// A tuned filter: its parameters, what it reads, and what it needs to split axle forces.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FittedFilter {
    /// The filter's parameters.
    pub params: KalmanParams,
    /// Its yaw-rate measurement.
    pub source: YawSource,
    /// The wheel-speed yaw calibration (used with [`YawSource::WheelSpeeds`]).
    pub wheel_yaw: WheelYaw,
    /// How each axle's force divides between its wheels (front, rear).
    pub splits: [AxleSplit; 2],
    /// How the fit went.
    pub report: FitReport,
}

/// The filter's estimates over one log.
#[derive(Debug, Clone, PartialEq)]
pub struct FilterSeries {
    /// Body sideslip angle \[rad\].
    pub beta: Vec<f64>,
    /// Yaw rate \[rad/s\].
    pub yaw_rate: Vec<f64>,
    /// Lateral forces FL, FR, RL, RR (wheel frame) \[N\].
    pub fy: [Vec<f64>; 4],
    /// Front and rear axle forces \[N\].
    pub axle: [Vec<f64>; 2],
}

fn col<'a>(log: LabelledLog<'a>, name: &str) -> Result<&'a [f64], KalmanFitError> {
    log.log.column(name).map_err(|source| KalmanFitError::Log {
        label: log.label.into(),
        source,
    })
}

/// The four wheels' logged lateral forces, FL, FR, RL, RR.
fn lateral_forces<'a>(log: LabelledLog<'a>) -> Result<[&'a [f64]; 4], KalmanFitError> {
    Ok([
        col(log, channels::FY_FL)?,
        col(log, channels::FY_FR)?,
        col(log, channels::FY_RL)?,
        col(log, channels::FY_RR)?,
    ])
}

/// The logged kinematic slip angles `[alpha_F, alpha_R]` of sample `i`.
fn kinematic_slip(car: &SingleTrackCar, vx: f64, beta: f64, r: f64, delta_sw: f64) -> [f64; 2] {
    let vy = vx * beta.tan();
    let delta = delta_sw / car.steering_ratio;
    [
        delta - ((vy + car.lf * r) / vx).atan(),
        -((vy - car.lr * r) / vx).atan(),
    ]
}

/// Least squares with two regressors: `y ~ a x1 + b x2`; `None` when singular.
fn ls2(rows: impl Iterator<Item = ([f64; 2], f64)>) -> Option<Vector2<f64>> {
    let mut a = Matrix2::zeros();
    let mut b = Vector2::zeros();
    for (x, y) in rows {
        let x = Vector2::new(x[0], x[1]);
        a += x * x.transpose();
        b += x * y;
    }
    a.lu().solve(&b).filter(|v| v.iter().all(|c| c.is_finite()))
}

/// Fits one axle's tire (`front` or rear) on `logs`; returns it and the relative RMS residual
/// [%] and the number of samples used.
pub fn fit_tire(
    logs: &[LabelledLog<'_>],
    car: &SingleTrackCar,
    front: bool,
    min_speed: f64,
) -> Result<(AxleTire, f64, usize), KalmanFitError> {
    let mut rows: Vec<(f64, f64)> = Vec::new();
    let (left, right) = if front {
        (channels::FY_FL, channels::FY_FR)
    } else {
        (channels::FY_RL, channels::FY_RR)
    };
    for &log in logs {
        let (vx, beta, r, dsw) = (
            col(log, channels::VX)?,
            col(log, channels::BETA)?,
            col(log, channels::YAW_RATE)?,
            col(log, channels::DELTA_SW)?,
        );
        let (fl, fr) = (col(log, left)?, col(log, right)?);
        for i in 0..vx.len() {
            if vx[i] < min_speed {
                continue;
            }
            let a = kinematic_slip(car, vx[i], beta[i], r[i], dsw[i])[usize::from(!front)];
            let f = fl[i] + fr[i];
            if a.is_finite() && f.is_finite() {
                rows.push((a, f));
            }
        }
    }
    let what = if front { "front tire" } else { "rear tire" };
    let cubic = ls2(rows.iter().map(|&(a, f)| ([a, a.powi(3)], f)));
    let (c, e) = match cubic {
        Some(p) if p[0] > 0.0 && p[1] <= 0.0 => (p[0], p[1]),
        _ => {
            let (num, den) = rows
                .iter()
                .fold((0.0, 0.0), |(n, d), &(a, f)| (n + a * f, d + a * a));
            if !(den > 0.0 && num > 0.0) {
                return Err(KalmanFitError::Underdetermined {
                    what,
                    why: "no sample with a slip angle, or forces against the slip angle",
                });
            }
            (num / den, 0.0)
        }
    };
    let tire = AxleTire::new(c, e).map_err(|source| KalmanFitError::Filter {
        label: "parameters".into(),
        source,
    })?;
    let (se, sy) = rows.iter().fold((0.0, 0.0), |(se, sy), &(a, f)| {
        (se + (f - tire.force(a).0).powi(2), sy + f * f)
    });
    Ok((tire, 100.0 * (se / sy).sqrt(), rows.len()))
}

/// Fits the accelerometer gain `k_ay` on `logs`.
pub fn fit_ay_gain(logs: &[LabelledLog<'_>], car: &SingleTrackCar) -> Result<f64, KalmanFitError> {
    let (mut num, mut den) = (0.0, 0.0);
    for &log in logs {
        let ay = col(log, channels::AY)?;
        let dsw = col(log, channels::DELTA_SW)?;
        let f = lateral_forces(log)?;
        for i in 0..ay.len() {
            let cd = (dsw[i] / car.steering_ratio).cos();
            let a = ((f[0][i] + f[1][i]) * cd + f[2][i] + f[3][i]) / car.mass;
            num += a * ay[i];
            den += a * a;
        }
    }
    let k = num / den;
    if !(den > 0.0 && k.is_finite() && k > 0.0) {
        return Err(KalmanFitError::Underdetermined {
            what: "accelerometer gain",
            why: "no lateral force in the logs",
        });
    }
    Ok(k)
}

/// Fits the wheel-speed yaw rate ([`WheelYaw`]) on `logs`, over samples above `min_speed`.
pub fn fit_wheel_yaw(
    logs: &[LabelledLog<'_>],
    car: &SingleTrackCar,
    min_speed: f64,
) -> Result<WheelYaw, KalmanFitError> {
    let mut rows = Vec::new();
    for &log in logs {
        let (vx, ay, dsw, r) = (
            col(log, channels::VX)?,
            col(log, channels::AY)?,
            col(log, channels::DELTA_SW)?,
            col(log, channels::YAW_RATE)?,
        );
        let (wl, wr) = (col(log, channels::OMEGA_FL)?, col(log, channels::OMEGA_FR)?);
        for i in 0..vx.len() {
            if vx[i] >= min_speed {
                let cd = (dsw[i] / car.steering_ratio).cos();
                rows.push(([wr[i] - wl[i], vx[i] * ay[i]], r[i] * cd));
            }
        }
    }
    match ls2(rows.into_iter()) {
        Some(p) if p[0] > 0.0 => Ok(WheelYaw {
            a_diff: p[0],
            a_load: p[1],
        }),
        _ => Err(KalmanFitError::Underdetermined {
            what: "wheel-speed yaw rate",
            why: "no turning samples (or a wheel-speed difference against the yaw rate)",
        }),
    }
}

/// Fits how the front (`front`) or rear axle's force divides between its wheels
/// ([`AxleSplit`]): least squares of `F_left - F_axle / 2` on `-F_axle h a_y / (b g)` and `-1`
/// over the training samples where the steering-wheel angle is at least `min_steering` (the
/// lateral-force networks' samples), with the logged wheel forces.
pub fn fit_split(
    logs: &[LabelledLog<'_>],
    vehicle: &VehicleParams,
    front: bool,
    min_steering: f64,
) -> Result<AxleSplit, KalmanFitError> {
    let (left, right, track) = if front {
        (channels::FY_FL, channels::FY_FR, vehicle.track_front)
    } else {
        (channels::FY_RL, channels::FY_RR, vehicle.track_rear)
    };
    let k = vehicle.h_cog / (track * vehicle.g);
    let mut rows = Vec::new();
    for &log in logs {
        let (ay, dsw) = (col(log, channels::AY)?, col(log, channels::DELTA_SW)?);
        let (fl, fr) = (col(log, left)?, col(log, right)?);
        for i in 0..ay.len() {
            if dsw[i].abs() >= min_steering {
                let f = fl[i] + fr[i];
                rows.push(([-f * k * ay[i], -1.0], fl[i] - f / 2.0));
            }
        }
    }
    let p = ls2(rows.into_iter()).ok_or(KalmanFitError::Underdetermined {
        what: "left-right split of the axle forces",
        why: "no turning samples",
    })?;
    Ok(AxleSplit {
        load_share: p[0],
        toe_force: p[1],
        h_cog: vehicle.h_cog,
        track,
        g: vehicle.g,
    })
}

impl FittedFilter {
    /// The filter's input samples and time stamps on `log`.
    pub fn samples(&self, log: LabelledLog<'_>) -> Result<(Vec<f64>, Vec<Sample>), KalmanFitError> {
        let (vx, ay, dsw) = (
            col(log, channels::VX)?,
            col(log, channels::AY)?,
            col(log, channels::DELTA_SW)?,
        );
        let n = vx.len();
        let t: Vec<f64> = match log.log.column(channels::T) {
            Ok(t) => t.to_vec(),
            Err(_) => (0..n).map(|i| i as f64 * 0.01).collect(),
        };
        let yaw: Vec<f64> = match self.source {
            YawSource::Gyro => col(log, channels::YAW_RATE)?.to_vec(),
            YawSource::WheelSpeeds => {
                let (wl, wr) = (col(log, channels::OMEGA_FL)?, col(log, channels::OMEGA_FR)?);
                let ratio = self.params.car.steering_ratio;
                (0..n)
                    .map(|i| {
                        self.wheel_yaw
                            .yaw_rate(wl[i], wr[i], vx[i], ay[i], dsw[i] / ratio)
                    })
                    .collect()
            }
        };
        let samples = (0..n)
            .map(|i| Sample {
                vx: vx[i],
                delta_sw: dsw[i],
                ay: ay[i],
                yaw_rate: yaw[i],
            })
            .collect();
        Ok((t, samples))
    }

    /// Runs the filter causally over `log`.
    pub fn run(&self, log: LabelledLog<'_>) -> Result<FilterSeries, KalmanFitError> {
        let (t, samples) = self.samples(log)?;
        let est = SingleTrackEkf::run(self.params, &t, &samples).map_err(|source| {
            KalmanFitError::Filter {
                label: log.label.into(),
                source,
            }
        })?;
        Ok(self.series(&samples, &est))
    }

    fn series(&self, samples: &[Sample], est: &[Estimate]) -> FilterSeries {
        let mut fy: [Vec<f64>; 4] = Default::default();
        for (s, e) in samples.iter().zip(est) {
            let [fl, fr] = self.splits[0].split(e.fy_front, s.ay);
            let [rl, rr] = self.splits[1].split(e.fy_rear, s.ay);
            for (v, f) in fy.iter_mut().zip([fl, fr, rl, rr]) {
                v.push(f);
            }
        }
        FilterSeries {
            beta: est.iter().map(|e| e.beta).collect(),
            yaw_rate: est.iter().map(|e| e.yaw_rate).collect(),
            fy,
            axle: [
                est.iter().map(|e| e.fy_front).collect(),
                est.iter().map(|e| e.fy_rear).collect(),
            ],
        }
    }
}

/// Pooled squared errors and squared targets of one quantity.
#[derive(Default, Clone, Copy)]
struct Pool {
    err: f64,
    target: f64,
}

impl Pool {
    fn add(&mut self, y: f64, e: f64) {
        self.err += (e - y).powi(2);
        self.target += y * y;
    }

    fn total_pct(&self) -> Option<f64> {
        (self.target > 0.0).then(|| 100.0 * (self.err / self.target).sqrt())
    }
}

/// The training score of `filter` (see the module documentation) on `logs`; `min_speed` and
/// `min_steering` select the moving and turning samples as the catalogue does.
pub fn score(
    filter: &FittedFilter,
    logs: &[LabelledLog<'_>],
    min_speed: f64,
    min_steering: f64,
) -> Result<f64, KalmanFitError> {
    let mut pools = [Pool::default(); 4];
    for &log in logs {
        let s = filter.run(log)?;
        let (vx, dsw) = (col(log, channels::VX)?, col(log, channels::DELTA_SW)?);
        let (beta, r) = (col(log, channels::BETA)?, col(log, channels::YAW_RATE)?);
        let f = lateral_forces(log)?;
        for i in 0..vx.len() {
            if vx[i].abs() >= min_speed {
                pools[0].add(beta[i], s.beta[i]);
            }
            pools[1].add(r[i], s.yaw_rate[i]);
            if dsw[i].abs() >= min_steering {
                pools[2].add(f[0][i] + f[1][i], s.axle[0][i]);
                pools[3].add(f[2][i] + f[3][i], s.axle[1][i]);
            }
        }
    }
    let v: Vec<f64> = pools.iter().filter_map(Pool::total_pct).collect();
    if v.is_empty() {
        return Err(KalmanFitError::Underdetermined {
            what: "noise levels",
            why: "the logs have no sideslip, yaw rate or lateral force",
        });
    }
    Ok(v.iter().sum::<f64>() / v.len() as f64)
}

/// Scores every point of `grid` on `logs` and sets the best into `filter`; returns every
/// point in grid order.
pub fn tune_noise(
    filter: &mut FittedFilter,
    logs: &[LabelledLog<'_>],
    grid: &NoiseGrid,
    min_speed: f64,
    min_steering: f64,
) -> Result<Vec<GridPoint>, KalmanFitError> {
    let mut points = Vec::new();
    let mut best: Option<GridPoint> = None;
    for &q_vy in &grid.q_vy {
        for &q_r in &grid.q_r {
            for &r_yaw in &grid.r_yaw {
                let noise = NoiseLevels {
                    q_vy,
                    q_r,
                    r_ay: NoiseGrid::R_AY,
                    r_yaw,
                };
                let mut trial = filter.clone();
                trial.params.noise = noise;
                let p = GridPoint {
                    noise,
                    score: score(&trial, logs, min_speed, min_steering)?,
                };
                if best.is_none_or(|b| p.score < b.score) {
                    best = Some(p);
                }
                points.push(p);
            }
        }
    }
    let best = best.ok_or(KalmanFitError::Underdetermined {
        what: "noise levels",
        why: "the noise grid is empty",
    })?;
    filter.params.noise = best.noise;
    filter.report.score = best.score;
    Ok(points)
}

/// Tunes a filter reading `source` on the training `logs` for the car `vehicle` (its
/// documented data; see the module documentation), with the catalogue's minimum speed and
/// steering angle and the noise grid `grid`.
pub fn fit(
    logs: &[LabelledLog<'_>],
    vehicle: &VehicleParams,
    source: YawSource,
    catalogue: &CatalogueConfig,
    grid: &NoiseGrid,
) -> Result<FittedFilter, KalmanFitError> {
    let car = SingleTrackCar::from(vehicle);
    let min_speed = catalogue.min_speed;
    let (front, front_res, n) = fit_tire(logs, &car, true, min_speed)?;
    let (rear, rear_res, _) = fit_tire(logs, &car, false, min_speed)?;
    let ay_gain = fit_ay_gain(logs, &car)?;
    let wheel_yaw = match source {
        YawSource::WheelSpeeds => fit_wheel_yaw(logs, &car, min_speed)?,
        YawSource::Gyro => WheelYaw {
            a_diff: 0.0,
            a_load: 0.0,
        },
    };
    let params = KalmanParams {
        car,
        front,
        rear,
        ay_gain,
        noise: NoiseLevels {
            q_vy: 1.0,
            q_r: 1.0,
            r_ay: 1.0,
            r_yaw: 1.0,
        },
        min_speed,
        substeps: KalmanParams::DEFAULT_SUBSTEPS,
    };
    params.validate().map_err(|source| KalmanFitError::Filter {
        label: "parameters".into(),
        source,
    })?;
    let mut filter = FittedFilter {
        params,
        source,
        wheel_yaw,
        splits: [
            fit_split(logs, vehicle, true, catalogue.fy_min_steering)?,
            fit_split(logs, vehicle, false, catalogue.fy_min_steering)?,
        ],
        report: FitReport {
            front_residual_pct: front_res,
            rear_residual_pct: rear_res,
            tire_samples: n,
            grid: Vec::new(),
            score: f64::NAN,
        },
    };
    let points = tune_noise(
        &mut filter,
        logs,
        grid,
        min_speed,
        catalogue.fy_min_steering,
    )?;
    filter.report.grid = points;
    Ok(filter)
}
