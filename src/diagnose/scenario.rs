//! Fault scenarios as editable TOML (`assets/faults/*.toml`):
//!
//! ```toml
//! seed = 7                 # seeds the random faults (noise, spikes); optional, default 0
//!
//! [[fault]]
//! sensor = "yaw_rate"      # yaw_rate (gyro), ax, ay, omega_fl .. omega_rr, delta_sw
//! kind = "bias"            # bias, drift, gain, stuck_at, noise, dropout, spikes
//! size = "2 deg/s"         # a number and a unit; drift: unit/s; gain: % or -
//! onset_s = 5.0            # log time [s]
//! duration_s = 10.0        # optional: to the end of the log when left out
//! # rate_hz = 2.0          # spikes only: spikes per second
//! ```
//!
//! Every field is checked when the scenario is applied to a log ([`Scenario::resolve`]): an
//! unknown sensor or kind, a size without a unit and an onset outside the log are errors that
//! name the fault.

use super::fault::{parse_size, Fault, FaultError, FaultKind};
use super::Sensor;
use serde::{Deserialize, Serialize};

/// One fault as written in a scenario file (sizes as text with their unit).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    /// The sensor's name.
    pub sensor: String,
    /// The kind's name.
    pub kind: String,
    /// The size with its unit (none for `dropout`, optional for `stuck_at`).
    #[serde(default)]
    pub size: Option<String>,
    /// Onset \[s\].
    pub onset_s: f64,
    /// Duration \[s\]; to the end of the log when absent.
    #[serde(default)]
    pub duration_s: Option<f64>,
    /// Spikes per second (`spikes` only; default 2).
    #[serde(default)]
    pub rate_hz: Option<f64>,
}

/// A scenario: faults applied together.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Seed of the random faults.
    #[serde(default)]
    pub seed: u64,
    /// The faults.
    #[serde(default, rename = "fault")]
    pub faults: Vec<FaultSpec>,
}

/// A scenario that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    /// Not TOML of the expected shape.
    #[error("{label} is not a fault scenario: {reason}. See assets/faults/ for examples")]
    Parse {
        /// The file.
        label: String,
        /// What the parser said.
        reason: String,
    },
    /// A fault that cannot be applied.
    #[error("{label}, fault {index} (sensor \"{sensor}\"): {source}")]
    Fault {
        /// The file.
        label: String,
        /// 1-based position in the file.
        index: usize,
        /// Its sensor as written.
        sensor: String,
        /// Why.
        #[source]
        source: Box<FaultSpecError>,
    },
    /// A scenario without a fault.
    #[error("{0} lists no fault; add a [[fault]] table")]
    Empty(String),
}

/// Why one fault of a scenario is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FaultSpecError {
    /// Unknown sensor.
    #[error(transparent)]
    Sensor(#[from] super::UnknownSensor),
    /// Unknown kind.
    #[error("unknown fault kind \"{0}\"; the kinds are bias, drift, gain, stuck_at, noise, dropout, spikes")]
    Kind(String),
    /// Bad size or timing.
    #[error(transparent)]
    Fault(#[from] FaultError),
}

/// The default spike rate \[1/s\].
pub const DEFAULT_SPIKE_RATE: f64 = 2.0;

impl FaultSpec {
    /// The fault, checked against a log from `start` to `end` \[s\]; `seed` seeds its draws.
    pub fn resolve(&self, seed: u64, start: f64, end: f64) -> Result<Fault, FaultSpecError> {
        let sensor = Sensor::from_name(&self.sensor)?;
        let kind = FaultKind::from_name(&self.kind)
            .ok_or_else(|| FaultSpecError::Kind(self.kind.clone()))?;
        let size = match &self.size {
            Some(s) => Some(parse_size(s, sensor, kind)?),
            None => None,
        };
        let f = Fault {
            sensor,
            kind,
            onset: self.onset_s,
            duration: self.duration_s,
            size,
            rate: self.rate_hz.unwrap_or(DEFAULT_SPIKE_RATE),
            seed,
        };
        f.validate(start, end)?;
        Ok(f)
    }
}

impl Scenario {
    /// Reads a scenario from TOML text; `label` names the file in errors.
    pub fn from_toml(text: &str, label: &str) -> Result<Scenario, ScenarioError> {
        let s: Scenario = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            label: label.into(),
            reason: e.to_string().trim().to_string(),
        })?;
        if s.faults.is_empty() {
            return Err(ScenarioError::Empty(label.into()));
        }
        Ok(s)
    }

    /// Every fault, checked against a log from `start` to `end` \[s\]. Fault `k` draws from
    /// the stream `k` of the scenario's seed.
    pub fn resolve(&self, label: &str, start: f64, end: f64) -> Result<Vec<Fault>, ScenarioError> {
        self.faults
            .iter()
            .enumerate()
            .map(|(k, f)| {
                f.resolve(
                    crate::rng::stream_seed(self.seed, &format!("fault-{k}")),
                    start,
                    end,
                )
                .map_err(|source| ScenarioError::Fault {
                    label: label.into(),
                    index: k + 1,
                    sensor: f.sensor.clone(),
                    source: Box::new(source),
                })
            })
            .collect()
    }
}
