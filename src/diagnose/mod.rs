//! Diagnosis with the virtual sensors: sensor faults detected and isolated by analytical
//! redundancy (the paper's "diagnostic context"; Isermann, "Fault-Diagnosis Systems", 2006;
//! Blanke et al., "Diagnosis and Fault-Tolerant Control", 2016).
//!
//! - [`fault`]: seeded fault models (bias, drift, gain, stuck-at, noise, dropout, spikes) on
//!   the measured channels, and [`scenario`]: fault scenarios as TOML;
//! - [`residual`]: residuals between each measured signal and what the integrated estimator and
//!   simple physical relations say it should be, normalised by a calibrated error model;
//! - [`detect`]: a two-sided CUSUM per residual, run causally sample by sample;
//! - [`isolate`]: which sensor (directional fault signatures) and which kind of fault;
//! - [`calibrate`]: the error models, thresholds and signatures from fault-free training logs;
//! - [`tune`]: the thresholds, the operating tolerance and `yaw_mean`'s window chosen on
//!   held-in fault-free logs (neither fit logs nor tests);
//! - [`campaign`]: sensor x kind x size x onset over the test manoeuvres, with statistics.
//!
//! Pure maths: no file, no clock. The CLI (`vestim diagnose`) and the report
//! ([`crate::experiments::diagnosis`]) read and write.
//!
//! # The measured signals
//!
//! The eight sensors of [`Sensor::ALL`]: the yaw-rate gyro (`yaw_rate`), the longitudinal and
//! lateral accelerometers (`ax`, `ay`), the four wheel-speed sensors (`omega_fl` ..
//! `omega_rr`) and the steering-wheel angle sensor (`delta_sw`). The longitudinal speed `vx`
//! is taken as a healthy reference (in a car it would come from a ground-speed sensor or a
//! speed observer); it is not one of the sensors diagnosed.
//!
//! # The residuals and the fault signature matrix
//!
//! With `psi'` the gyro, `w_i` the wheel speeds, `d` the steering-wheel angle (see
//! [`residual`] for the exact formulas):
//!
//! | residual | relation | yaw_rate | ax | ay | omega_fl | omega_fr | omega_rl | omega_rr | delta_sw |
//! |---|---|---|---|---|---|---|---|---|---|
//! | `yaw` (networks) | gyro - yaw-rate network (`w_fl-w_fr`, `w_fl-w_rl`, `ay`) | X | | x | X | X | X | | |
//! | `yaw` (physics) | gyro - eq. 4 (`r_stat (w_rr - w_rl) / b_R`) | X | | | | | X | X | |
//! | `ay` | `ay - k vx psi' - k_rate vx dpsi'/dt` | X | | X | | | | | |
//! | `ax` | `ax - dvx/dt` (same 0.1 s window) | | X | | | | | | |
//! | `delta` | `d - (c1 ay/vx^2 + c2 ay)` | | | X | | | | | X |
//! | `wheel_w` | `r_stat w_w - v_w(vx, psi', d)` | x | | | (w) | (w) | (w) | (w) | x |
//! | `yaw_mean` | the moving mean of `yaw` (window chosen on held-in logs) | X | | x | X | X | X | | |
//!
//! (`yaw_mean` in the physics set: the mean of eq. 4's `yaw`, so `omega_rl`, `omega_rr`
//! instead of the network's inputs.) `yaw_mean` carries a bias past the sensors' white noise,
//! which is most of the raw `yaw` residual's spread in calm driving: it is what finds a 2 deg/s
//! gyro bias within a second. Where the car is driven in a way the calibration logs never were
//! (their operating points `(ax, ay)`, [`detect::OperatingEnvelope`]), no residual is tested;
//! where the yaw-rate network is outside its own envelope ([`crate::nn::envelope`]) every
//! residual's error envelope widens (by [`calibrate::CalibrationConfig::envelope`]; the yaw
//! residuals' to at least three times the network's validation error): the flag marks driving
//! unlike the training manoeuvres, where the other relations err more too. Widening the yaw
//! residuals alone was measured and lost wheel dropouts: 56 of 60 found within 0.2 s against 58
//! (full campaign, seed 1, 2026-12-18).
//!
//! `X` a strong, `x` a weak dependence; `(w)`: only the wheel's own residual. Every column
//! differs from every other, so each single sensor fault has its own
//! signature; isolation compares the residuals' response with each column's *direction*,
//! measured by injecting a unit bias on the calibration logs ([`calibrate`]), which also tells
//! the wheel-speed faults the yaw-rate network reads (`omega_fl`: yaw and wheel_fl in a fixed
//! ratio) apart even where the yaw residual fires for both the gyro and a wheel.

pub mod calibrate;
pub mod campaign;
pub mod detect;
pub mod fault;
pub mod isolate;
pub mod residual;
pub mod scenario;
pub mod tune;

use crate::log::channels::Wheel;
use serde::{Deserialize, Serialize};

pub use fault::{Fault, FaultError, FaultKind};

/// A measured signal that can fail.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(into = "String", try_from = "String")]
pub enum Sensor {
    /// The yaw-rate gyro \[rad/s\].
    YawRate,
    /// The longitudinal accelerometer \[m/s^2\].
    Ax,
    /// The lateral accelerometer \[m/s^2\].
    Ay,
    /// A wheel-speed sensor \[rad/s\].
    Wheel(Wheel),
    /// The steering-wheel angle sensor \[rad\].
    SteeringWheel,
}

impl Sensor {
    /// Every sensor, in table order.
    pub const ALL: [Sensor; 8] = [
        Sensor::YawRate,
        Sensor::Ax,
        Sensor::Ay,
        Sensor::Wheel(Wheel::FL),
        Sensor::Wheel(Wheel::FR),
        Sensor::Wheel(Wheel::RL),
        Sensor::Wheel(Wheel::RR),
        Sensor::SteeringWheel,
    ];

    /// The channel it writes (and its name everywhere).
    pub fn name(self) -> &'static str {
        use crate::log::channels as c;
        match self {
            Sensor::YawRate => c::YAW_RATE,
            Sensor::Ax => c::AX,
            Sensor::Ay => c::AY,
            Sensor::Wheel(Wheel::FL) => c::OMEGA_FL,
            Sensor::Wheel(Wheel::FR) => c::OMEGA_FR,
            Sensor::Wheel(Wheel::RL) => c::OMEGA_RL,
            Sensor::Wheel(Wheel::RR) => c::OMEGA_RR,
            Sensor::SteeringWheel => c::DELTA_SW,
        }
    }

    /// Its SI unit.
    pub fn unit(self) -> &'static str {
        match self {
            Sensor::YawRate | Sensor::Wheel(_) => "rad/s",
            Sensor::Ax | Sensor::Ay => "m/s^2",
            Sensor::SteeringWheel => "rad",
        }
    }

    /// What it is, in words.
    pub fn describe(self) -> &'static str {
        match self {
            Sensor::YawRate => "yaw-rate gyro",
            Sensor::Ax => "longitudinal accelerometer",
            Sensor::Ay => "lateral accelerometer",
            Sensor::Wheel(Wheel::FL) => "wheel-speed sensor front left",
            Sensor::Wheel(Wheel::FR) => "wheel-speed sensor front right",
            Sensor::Wheel(Wheel::RL) => "wheel-speed sensor rear left",
            Sensor::Wheel(Wheel::RR) => "wheel-speed sensor rear right",
            Sensor::SteeringWheel => "steering-wheel angle sensor",
        }
    }

    /// Its index in [`Sensor::ALL`].
    pub fn index(self) -> usize {
        Sensor::ALL
            .iter()
            .position(|s| *s == self)
            .expect("every sensor is listed")
    }

    /// The sensor named `name` (its channel name; `gyro` is accepted for the yaw rate).
    pub fn from_name(name: &str) -> Result<Sensor, UnknownSensor> {
        let n = name.trim().to_ascii_lowercase();
        if n == "gyro" {
            return Ok(Sensor::YawRate);
        }
        Sensor::ALL
            .into_iter()
            .find(|s| s.name() == n)
            .ok_or_else(|| UnknownSensor(name.into()))
    }
}

impl std::fmt::Display for Sensor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl From<Sensor> for String {
    fn from(s: Sensor) -> String {
        s.name().into()
    }
}

impl TryFrom<String> for Sensor {
    type Error = UnknownSensor;
    fn try_from(s: String) -> Result<Self, Self::Error> {
        Sensor::from_name(&s)
    }
}

/// A sensor name that is not one of [`Sensor::ALL`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown sensor \"{0}\"; the sensors are yaw_rate (or gyro), ax, ay, omega_fl, omega_fr, omega_rl, omega_rr, delta_sw")]
pub struct UnknownSensor(pub String);

/// Which relations the residuals use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ResidualSet {
    /// The integrated estimator's yaw-rate network for the gyro, physical relations
    /// elsewhere.
    Network,
    /// Physical relations only (eq. 4 with the static radius for the gyro, the static radius
    /// for the wheels): the baseline.
    Physics,
}

impl ResidualSet {
    /// `network` or `physics`.
    pub fn name(self) -> &'static str {
        match self {
            ResidualSet::Network => "network",
            ResidualSet::Physics => "physics",
        }
    }
}

/// Anything that stops a diagnosis.
#[derive(Debug, thiserror::Error)]
pub enum DiagnoseError {
    /// A fault cannot be applied.
    #[error(transparent)]
    Fault(#[from] FaultError),
    /// A scenario file cannot be read.
    #[error(transparent)]
    Scenario(#[from] scenario::ScenarioError),
    /// The log lacks a channel or has a bad value.
    #[error("{label}: {reason}")]
    Log {
        /// The log.
        label: String,
        /// What is wrong.
        reason: String,
    },
    /// The model lacks an estimator the residuals need, or fails on the data.
    #[error(transparent)]
    Model(#[from] crate::estimators::integrated::IntegratedError),
    /// A simulation failed.
    #[error("simulating {name}: {reason}")]
    Simulate {
        /// The manoeuvre.
        name: String,
        /// What the simulator said.
        reason: String,
    },
    /// A calibration that cannot be used.
    #[error("calibration: {0}")]
    Calibration(String),
}
