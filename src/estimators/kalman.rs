//! The field's standard estimator as a second baseline: an extended Kalman filter (EKF) on the
//! single-track (bicycle) model, estimating the body sideslip angle, the yaw rate and the axle
//! lateral forces sample by sample, causally, from the sensors an ESP car has.
//!
//! The method is the textbook EKF (Simon, "Optimal State Estimation", 2006, §13.2, the hybrid
//! continuous-discrete form) on the model of the vehicle sideslip observers of Best, Gordon and
//! Dixon ("An extended adaptive Kalman filter for real-time state estimation of vehicle handling
//! dynamics", Vehicle System Dynamics 34, 2000) and Baffet, Charara and Lechner ("Estimation of
//! vehicle sideslip, tire force and wheel cornering stiffness", Control Engineering Practice
//! 17, 2009): a two-state single-track model with nonlinear tires, corrected by the lateral
//! accelerometer and a yaw-rate measurement. Signs follow ISO 8855 (x forward, y left, z up).
//!
//! # State, inputs, measurements
//!
//! State `x = [v_y, r]`: the CoG's lateral velocity \[m/s\] and the yaw rate \[rad/s\]. Inputs
//! (known each sample): the longitudinal speed `v_x` (from the wheel speeds, floored at
//! [`KalmanParams::min_speed`]) and the road-wheel angle `delta = delta_sw / i_s` (steering
//! ratio `i_s`). The axle slip angles and forces:
//!
//! ```text
//! alpha_F = delta - atan((v_y + l_F r) / v_x)      alpha_R = -atan((v_y - l_R r) / v_x)
//! F_yF = tire_F(alpha_F)                            F_yR = tire_R(alpha_R)
//! ```
//!
//! with a cubic tire per axle, `F = C alpha + E alpha^3` (`C > 0` the cornering stiffness,
//! `E <= 0` its fall-off) up to the slip angle of its peak `sqrt(C / (-3 E))` and the peak force
//! beyond ([`AxleTire`]). The process model (Rajamani, "Vehicle Dynamics and Control", 2012,
//! §2.3, with the forces above):
//!
//! ```text
//! dv_y/dt = (F_yF cos(delta) + F_yR) / m - v_x r
//! dr/dt   = (l_F F_yF cos(delta) - l_R F_yR) / I_z
//! ```
//!
//! is integrated by explicit Euler in [`KalmanParams::substeps`] substeps per sample; the
//! Jacobian of the whole step is the product of the substeps' `I + h df/dx`, so it is the exact
//! derivative of the discrete map the filter uses ([`SingleTrackEkf::transition`]). The
//! measurements ([`SingleTrackEkf::measure`]) are
//!
//! ```text
//! a_y,meas = k_ay (F_yF cos(delta) + F_yR) / m          (the body-fixed accelerometer)
//! r_meas   = r                                           (the gyro, or a wheel-speed yaw rate)
//! ```
//!
//! where the gain `k_ay` stands for what the accelerometer adds to the road-plane acceleration
//! (the body's roll tilts it towards gravity, about 10 % more in a turn on the E30).
//!
//! # Predict and update
//!
//! Predict: `x <- phi(x)`, `P <- F P F' + Q dt` with `Q = diag(q_vy, q_r)` (spectral densities).
//! Update with both measurements at once: `S = H P H' + R`, `K = P H' S^-1`,
//! `x <- x + K (z - h(x))`, and the Joseph form `P <- (I - K H) P (I - K H)' + K R K'`, which
//! keeps `P` symmetric and positive semi-definite for any gain (Simon, §5.1). `P` is then
//! symmetrised against rounding.
//!
//! Below [`KalmanParams::min_speed`] the model says nothing (the slip angles are quotients by
//! the speed): the filter holds `v_y = 0`, takes the measured yaw rate, resets `P` and reports
//! zero sideslip and forces, as [`super::reference::Reference::beta`] does at standstill.
//!
//! Pure maths: no I/O. The parameters a user would not know exactly (the tires, `k_ay`, the
//! noise levels, the wheel-speed yaw calibration) are fitted on training logs by
//! [`super::kalman_fit`]; mass, yaw inertia, axle distances and steering ratio are the car's.

use crate::vehicle::VehicleParams;
use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};

/// Parameters or samples the filter cannot use.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KalmanError {
    /// A parameter outside its valid range.
    #[error("Kalman filter parameter {name} = {value} is invalid: {expected}")]
    BadParameter {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        expected: &'static str,
    },
    /// A NaN or infinite input.
    #[error("Kalman filter input {name} at sample {index} is {value}; clean or drop that sample")]
    NonFinite {
        /// The input.
        name: &'static str,
        /// The sample.
        index: usize,
        /// Its value.
        value: f64,
    },
}

fn positive(name: &'static str, value: f64) -> Result<(), KalmanError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(KalmanError::BadParameter {
            name,
            value,
            expected: "finite and > 0",
        })
    }
}

/// The car's data the single-track model needs (SI units): what a user knows from the
/// vehicle's documents.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SingleTrackCar {
    /// Mass \[kg\].
    pub mass: f64,
    /// Yaw inertia about the CoG \[kg m^2\].
    pub yaw_inertia: f64,
    /// CoG to front axle \[m\].
    pub lf: f64,
    /// CoG to rear axle \[m\].
    pub lr: f64,
    /// Steering-wheel angle over road-wheel angle \[-\].
    pub steering_ratio: f64,
}

impl From<&VehicleParams> for SingleTrackCar {
    fn from(v: &VehicleParams) -> Self {
        SingleTrackCar {
            mass: v.mass,
            yaw_inertia: v.inertia_yaw,
            lf: v.lf,
            lr: v.lr,
            steering_ratio: v.steering.ratio,
        }
    }
}

impl SingleTrackCar {
    fn validate(&self) -> Result<(), KalmanError> {
        positive("mass", self.mass)?;
        positive("yaw_inertia", self.yaw_inertia)?;
        positive("lf", self.lf)?;
        positive("lr", self.lr)?;
        positive("steering_ratio", self.steering_ratio)
    }
}

/// One axle's lateral tire characteristic: `F = C alpha + E alpha^3` up to the peak at
/// `alpha_peak = sqrt(C / (-3 E))`, the peak force `F(alpha_peak)` beyond (odd in `alpha`).
/// `E = 0` is the linear tire.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AxleTire {
    /// Cornering stiffness of the axle (both tires) \[N/rad\].
    pub stiffness: f64,
    /// Cubic coefficient \[N/rad^3\], `<= 0`.
    pub cubic: f64,
}

impl AxleTire {
    /// Checks `stiffness > 0` and `cubic <= 0`, both finite.
    pub fn new(stiffness: f64, cubic: f64) -> Result<Self, KalmanError> {
        positive("tire stiffness", stiffness)?;
        if !(cubic.is_finite() && cubic <= 0.0) {
            return Err(KalmanError::BadParameter {
                name: "tire cubic coefficient",
                value: cubic,
                expected: "finite and <= 0",
            });
        }
        Ok(AxleTire { stiffness, cubic })
    }

    /// The slip angle of the peak force \[rad\] (infinite for the linear tire).
    pub fn peak_slip(&self) -> f64 {
        if self.cubic < 0.0 {
            (self.stiffness / (-3.0 * self.cubic)).sqrt()
        } else {
            f64::INFINITY
        }
    }

    /// The force \[N\] at slip angle `alpha` \[rad\] and its derivative \[N/rad\].
    pub fn force(&self, alpha: f64) -> (f64, f64) {
        let peak = self.peak_slip();
        if alpha.abs() >= peak {
            let f = self.stiffness * peak + self.cubic * peak.powi(3);
            (f.copysign(alpha), 0.0)
        } else {
            (
                self.stiffness * alpha + self.cubic * alpha.powi(3),
                self.stiffness + 3.0 * self.cubic * alpha * alpha,
            )
        }
    }
}

/// The noise levels of the filter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NoiseLevels {
    /// Process noise spectral density of `v_y` \[m^2/s^3\].
    pub q_vy: f64,
    /// Process noise spectral density of the yaw rate \[rad^2/s^3\].
    pub q_r: f64,
    /// Variance of the lateral acceleration measurement \[(m/s^2)^2\].
    pub r_ay: f64,
    /// Variance of the yaw-rate measurement \[(rad/s)^2\].
    pub r_yaw: f64,
}

impl NoiseLevels {
    fn validate(&self) -> Result<(), KalmanError> {
        positive("q_vy", self.q_vy)?;
        positive("q_r", self.q_r)?;
        positive("r_ay", self.r_ay)?;
        positive("r_yaw", self.r_yaw)
    }
}

/// Everything the filter needs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct KalmanParams {
    /// The car's known data.
    pub car: SingleTrackCar,
    /// Front axle tires.
    pub front: AxleTire,
    /// Rear axle tires.
    pub rear: AxleTire,
    /// Accelerometer gain over the road-plane lateral acceleration \[-\].
    pub ay_gain: f64,
    /// Noise levels.
    pub noise: NoiseLevels,
    /// Speed below which the model is not run [m/s].
    pub min_speed: f64,
    /// Euler substeps per sample.
    pub substeps: usize,
}

impl KalmanParams {
    /// Default speed floor: 2 m/s, the catalogue's minimum speed for sideslip.
    pub const DEFAULT_MIN_SPEED: f64 = 2.0;
    /// Default substeps: 10, i.e. 1 ms at 100 Hz (the simulator's step; the model's fastest
    /// eigenvalue, about `-(C_F + C_R) / (m v_x)`, is near -74 1/s at 2 m/s with the stiffnesses
    /// fitted on the E30's training logs, 95.7 and 108.8 kN/rad).
    pub const DEFAULT_SUBSTEPS: usize = 10;

    /// Checks every parameter.
    pub fn validate(&self) -> Result<(), KalmanError> {
        self.car.validate()?;
        AxleTire::new(self.front.stiffness, self.front.cubic)?;
        AxleTire::new(self.rear.stiffness, self.rear.cubic)?;
        positive("ay_gain", self.ay_gain)?;
        self.noise.validate()?;
        positive("min_speed", self.min_speed)?;
        if self.substeps == 0 || self.substeps > 1000 {
            return Err(KalmanError::BadParameter {
                name: "substeps",
                value: self.substeps as f64,
                expected: "an integer in 1..=1000",
            });
        }
        Ok(())
    }
}

/// One sample of the filter's inputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Longitudinal speed [m/s].
    pub vx: f64,
    /// Steering-wheel angle \[rad\].
    pub delta_sw: f64,
    /// Lateral accelerometer \[m/s^2\].
    pub ay: f64,
    /// Measured yaw rate (gyro or wheel speeds) \[rad/s\].
    pub yaw_rate: f64,
}

/// The filter's estimate after one sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// Body sideslip angle `atan2(v_y, v_x)` \[rad\].
    pub beta: f64,
    /// Yaw rate \[rad/s\].
    pub yaw_rate: f64,
    /// Lateral CoG velocity [m/s].
    pub vy: f64,
    /// Front axle lateral force, wheel frame \[N\].
    pub fy_front: f64,
    /// Rear axle lateral force \[N\].
    pub fy_rear: f64,
    /// Variance of the sideslip estimate \[rad^2\] (from `P`, to first order).
    pub beta_variance: f64,
}

/// Axle forces and their gradients in the state.
struct Forces {
    front: f64,
    rear: f64,
    d_front: Vector2<f64>,
    d_rear: Vector2<f64>,
}

/// The extended Kalman filter (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct SingleTrackEkf {
    params: KalmanParams,
    x: Vector2<f64>,
    p: Matrix2<f64>,
    started: bool,
}

impl SingleTrackEkf {
    /// Initial variance of `v_y` \[m^2/s^2\].
    pub const P0_VY: f64 = 1.0;
    /// Initial variance of the yaw rate \[rad^2/s^2\].
    pub const P0_R: f64 = 0.01;

    /// A filter at rest (`x = 0`, `P = diag(P0_VY, P0_R)`).
    pub fn new(params: KalmanParams) -> Result<Self, KalmanError> {
        params.validate()?;
        Ok(SingleTrackEkf {
            params,
            x: Vector2::zeros(),
            p: Self::p0(),
            started: false,
        })
    }

    fn p0() -> Matrix2<f64> {
        Matrix2::new(Self::P0_VY, 0.0, 0.0, Self::P0_R)
    }

    /// The parameters.
    pub fn params(&self) -> &KalmanParams {
        &self.params
    }

    /// The state `[v_y, r]`.
    pub fn state(&self) -> Vector2<f64> {
        self.x
    }

    /// The state covariance.
    pub fn covariance(&self) -> Matrix2<f64> {
        self.p
    }

    fn forces(&self, x: &Vector2<f64>, vx: f64, delta: f64) -> Forces {
        let c = &self.params.car;
        let uf = (x[0] + c.lf * x[1]) / vx;
        let ur = (x[0] - c.lr * x[1]) / vx;
        let (front, gf) = self.params.front.force(delta - uf.atan());
        let (rear, gr) = self.params.rear.force(-ur.atan());
        // d alpha / d x = -d atan(u) / d x.
        let kf = -gf / ((1.0 + uf * uf) * vx);
        let kr = -gr / ((1.0 + ur * ur) * vx);
        Forces {
            front,
            rear,
            d_front: Vector2::new(kf, kf * c.lf),
            d_rear: Vector2::new(kr, -kr * c.lr),
        }
    }

    /// The model's time derivative `f(x)` at speed `vx` and road-wheel angle `delta`, and its
    /// Jacobian `df/dx`.
    pub fn derivative(
        &self,
        x: &Vector2<f64>,
        vx: f64,
        delta: f64,
    ) -> (Vector2<f64>, Matrix2<f64>) {
        let c = &self.params.car;
        let f = self.forces(x, vx, delta);
        let cd = delta.cos();
        let lat = (f.front * cd + f.rear) / c.mass;
        let yaw = (c.lf * f.front * cd - c.lr * f.rear) / c.yaw_inertia;
        let d_lat = (f.d_front * cd + f.d_rear) / c.mass;
        let d_yaw = (f.d_front * (c.lf * cd) - f.d_rear * c.lr) / c.yaw_inertia;
        let value = Vector2::new(lat - vx * x[1], yaw);
        let jac = Matrix2::new(d_lat[0], d_lat[1] - vx, d_yaw[0], d_yaw[1]);
        (value, jac)
    }

    /// One sample's discrete transition over `dt` seconds: the state after
    /// [`KalmanParams::substeps`] Euler substeps and the Jacobian of that map.
    pub fn transition(
        &self,
        x: &Vector2<f64>,
        vx: f64,
        delta: f64,
        dt: f64,
    ) -> (Vector2<f64>, Matrix2<f64>) {
        let n = self.params.substeps;
        let h = dt / n as f64;
        let mut x = *x;
        let mut jac = Matrix2::identity();
        for _ in 0..n {
            let (f, j) = self.derivative(&x, vx, delta);
            jac = (Matrix2::identity() + j * h) * jac;
            x += f * h;
        }
        (x, jac)
    }

    /// The predicted measurements `[a_y, r]` and their Jacobian `H`.
    pub fn measure(&self, x: &Vector2<f64>, vx: f64, delta: f64) -> (Vector2<f64>, Matrix2<f64>) {
        let c = &self.params.car;
        let k = self.params.ay_gain / c.mass;
        let f = self.forces(x, vx, delta);
        let cd = delta.cos();
        let ay = k * (f.front * cd + f.rear);
        let d = (f.d_front * cd + f.d_rear) * k;
        (Vector2::new(ay, x[1]), Matrix2::new(d[0], d[1], 0.0, 1.0))
    }

    /// Road-wheel angle of a steering-wheel angle.
    fn delta(&self, delta_sw: f64) -> f64 {
        delta_sw / self.params.car.steering_ratio
    }

    /// Processes one sample taken `dt` seconds after the previous one (ignored for the first)
    /// and returns the estimate.
    pub fn step(&mut self, s: &Sample, dt: f64) -> Estimate {
        let prm = self.params;
        if s.vx.abs() < prm.min_speed {
            self.x = Vector2::new(0.0, s.yaw_rate);
            self.p = Self::p0();
            self.started = false;
            return Estimate {
                beta: 0.0,
                yaw_rate: s.yaw_rate,
                vy: 0.0,
                fy_front: 0.0,
                fy_rear: 0.0,
                beta_variance: 0.0,
            };
        }
        let vx = s.vx;
        let delta = self.delta(s.delta_sw);
        if self.started && dt > 0.0 {
            let (x, jac) = self.transition(&self.x, vx, delta, dt);
            let q = Matrix2::new(prm.noise.q_vy, 0.0, 0.0, prm.noise.q_r) * dt;
            self.x = x;
            self.p = jac * self.p * jac.transpose() + q;
        }
        self.started = true;
        let (z_hat, h) = self.measure(&self.x, vx, delta);
        let r = Matrix2::new(prm.noise.r_ay, 0.0, 0.0, prm.noise.r_yaw);
        let s_mat = h * self.p * h.transpose() + r;
        // S is symmetric positive definite (R > 0); should rounding make it singular, the
        // sample is not used.
        if let Some(s_inv) = s_mat.try_inverse() {
            let gain = self.p * h.transpose() * s_inv;
            let innovation = Vector2::new(s.ay, s.yaw_rate) - z_hat;
            self.x += gain * innovation;
            let ikh = Matrix2::identity() - gain * h;
            let p = ikh * self.p * ikh.transpose() + gain * r * gain.transpose();
            self.p = (p + p.transpose()) * 0.5;
        }
        let f = self.forces(&self.x, vx, delta);
        // d beta / d v_y = v_x / (v_x^2 + v_y^2).
        let db = vx / (vx * vx + self.x[0] * self.x[0]);
        Estimate {
            beta: self.x[0].atan2(vx),
            yaw_rate: self.x[1],
            vy: self.x[0],
            fy_front: f.front,
            fy_rear: f.rear,
            beta_variance: db * db * self.p[(0, 0)],
        }
    }

    /// Runs a fresh filter over `samples` (time stamps `t`, seconds) and returns one estimate
    /// per sample. Refuses non-finite inputs.
    pub fn run(
        params: KalmanParams,
        t: &[f64],
        samples: &[Sample],
    ) -> Result<Vec<Estimate>, KalmanError> {
        let mut ekf = SingleTrackEkf::new(params)?;
        let mut out = Vec::with_capacity(samples.len());
        for (i, s) in samples.iter().enumerate() {
            for (name, value) in [
                ("vx", s.vx),
                ("delta_sw", s.delta_sw),
                ("ay", s.ay),
                ("yaw_rate", s.yaw_rate),
                ("t", t.get(i).copied().unwrap_or(0.0)),
            ] {
                if !value.is_finite() {
                    return Err(KalmanError::NonFinite {
                        name,
                        index: i,
                        value,
                    });
                }
            }
            let dt = if i == 0 { 0.0 } else { t[i] - t[i - 1] };
            out.push(ekf.step(s, dt));
        }
        Ok(out)
    }
}

/// The yaw rate from the front (non-driven) wheel speeds, calibrated for the load-dependent
/// rolling radius: `r = (a_diff (omega_FR - omega_FL) + a_load v_x a_y) / cos(delta)`.
///
/// Each front wheel's centre moves at `v_x -/+ r b_F / 2` along the body (plus equal terms
/// from `v_y + l_F r` across it), so `omega_FR - omega_FL = r b_F cos(delta) / R` for a common
/// rolling radius `R`: `a_diff` stands for `R / b_F`. In a turn the outer wheel carries more
/// load (eq. 1: a load difference proportional to `a_y`) and rolls on a smaller radius, which
/// adds a spin-speed difference proportional to `v_x a_y`: `a_load` removes it. Both are fitted
/// on training logs by least squares ([`super::kalman_fit::fit_wheel_yaw`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WheelYaw {
    /// Gain on the front spin-speed difference \[m/m\], about `r_dyn / b_F`.
    pub a_diff: f64,
    /// Gain on `v_x a_y` \[s^2/m^2\].
    pub a_load: f64,
}

impl WheelYaw {
    /// The yaw rate \[rad/s\] from the front wheel spin speeds \[rad/s\], speed, lateral
    /// acceleration and road-wheel angle.
    pub fn yaw_rate(&self, omega_fl: f64, omega_fr: f64, vx: f64, ay: f64, delta: f64) -> f64 {
        (self.a_diff * (omega_fr - omega_fl) + self.a_load * vx * ay) / delta.cos()
    }
}

/// How an axle's lateral force divides between its two wheels: the left wheel's share is
/// `1/2 - s h a_y / (b g)` (with `s = 1` the share of its eq. 1 vertical load: both wheels at
/// the same friction use, as the eq. 2 reference assumes,
/// [`super::reference::Reference::fy`]), minus a constant toe force `t` (toe-in points the left
/// wheel to the right, so it pushes right and the right wheel left):
///
/// ```text
/// F_left = F_axle (1/2 - s h a_y / (b g)) - t        F_right = F_axle - F_left
/// ```
///
/// A tire's lateral force grows less than in proportion to its load (load sensitivity), so
/// the fitted `s` ([`super::kalman_fit::fit_split`]) is below 1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AxleSplit {
    /// Share of the load transfer `s` \[-\].
    pub load_share: f64,
    /// Toe force `t` \[N\].
    pub toe_force: f64,
    /// CoG height `h` \[m\] (the car's).
    pub h_cog: f64,
    /// The axle's track `b` \[m\] (the car's).
    pub track: f64,
    /// Gravity `g` \[m/s^2\].
    pub g: f64,
}

impl AxleSplit {
    /// `[F_left, F_right]` of an axle force \[N\] at lateral acceleration `ay` \[m/s^2\].
    pub fn split(&self, force: f64, ay: f64) -> [f64; 2] {
        let left = force * (0.5 - self.load_share * self.h_cog * ay / (self.track * self.g))
            - self.toe_force;
        [left, force - left]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> KalmanParams {
        KalmanParams {
            car: SingleTrackCar::from(&VehicleParams::e30_325i()),
            front: AxleTire::new(95_000.0, -5.0e6).unwrap(),
            rear: AxleTire::new(110_000.0, -9.0e6).unwrap(),
            ay_gain: 1.1,
            noise: NoiseLevels {
                q_vy: 0.1,
                q_r: 0.01,
                r_ay: 0.5,
                r_yaw: 1e-4,
            },
            min_speed: 2.0,
            substeps: 10,
        }
    }

    #[test]
    fn the_cubic_tire_is_odd_continuous_and_flat_beyond_its_peak() {
        let t = AxleTire::new(100_000.0, -5.0e6).unwrap();
        let p = t.peak_slip();
        let (below, g_below) = t.force(p - 1e-9);
        let (above, g_above) = t.force(p + 1e-9);
        assert!((below - above).abs() < 1e-3 && g_below.abs() < 1e-2 && g_above == 0.0);
        assert_eq!(t.force(-0.03).0, -t.force(0.03).0);
        assert_eq!(AxleTire::new(1.0, 0.0).unwrap().force(10.0), (10.0, 1.0));
        assert!(AxleTire::new(0.0, 0.0).is_err() && AxleTire::new(1.0, 1.0).is_err());
    }

    #[test]
    fn bad_parameters_are_refused_with_their_name() {
        let mut p = params();
        p.noise.r_yaw = 0.0;
        let e = SingleTrackEkf::new(p).unwrap_err();
        assert!(e.to_string().contains("r_yaw"), "{e}");
        let mut p = params();
        p.substeps = 0;
        assert!(SingleTrackEkf::new(p).is_err());
    }

    #[test]
    fn the_covariance_stays_symmetric_and_positive() {
        let mut ekf = SingleTrackEkf::new(params()).unwrap();
        for i in 0..500 {
            let t = i as f64 * 0.01;
            let s = Sample {
                vx: 20.0,
                delta_sw: 0.5 * (2.0 * t).sin(),
                ay: 4.0 * (2.0 * t).sin(),
                yaw_rate: 0.2 * (2.0 * t).sin(),
            };
            ekf.step(&s, 0.01);
            let p = ekf.covariance();
            assert_eq!(p, p.transpose());
            assert!(p[(0, 0)] > 0.0 && p.determinant() > 0.0);
        }
    }
}
