//! Network inputs computed from a log's channels.
//!
//! A [`Feature`] names where one network input comes from: a channel as logged, the difference
//! of two channels (the paper's §4.4 feeds the yaw-rate network `omega_fl - omega_fr` and
//! `omega_fl - omega_rl` "instead of giving them in raw format"), a channel through a causal
//! second-order low-pass ([`LowPass`]: what a sprung body's deflection does with an
//! acceleration), or a quantity that another estimator provides at run time (the vertical
//! force that the slip networks read, the paper's Fig. 8). Features read their channels by
//! name, so they work on simulated logs and on any measured CSV with the same channel names
//! alike.
//!
//! Pure functions over columns: no I/O.

use crate::log::Log;
use serde::{Deserialize, Serialize};

/// Where one network input comes from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Feature {
    /// A channel as logged, e.g. `ax`.
    Channel {
        /// The channel name (see `vestim::log::channels`).
        name: String,
    },
    /// The difference `minuend - subtrahend` of two channels of the same unit, e.g.
    /// `omega_fl - omega_fr`.
    Difference {
        /// The channel subtracted from.
        minuend: String,
        /// The channel subtracted.
        subtrahend: String,
    },
    /// The ratio `numerator / max(abs(denominator), floor)`, e.g. `yaw_rate / vx`, the path
    /// curvature the body turns at: a speed-free measure of how hard the car turns. The floor
    /// keeps the ratio finite at standstill.
    Ratio {
        /// The channel divided.
        numerator: String,
        /// The channel divided by.
        denominator: String,
        /// Smallest magnitude of the denominator used (in its unit), `> 0`.
        floor: f64,
    },
    /// The channel through the causal second-order low-pass [`LowPass`] (unity gain at rest),
    /// stepped on the log's time `t`. The body's pitch and roll follow the accelerations
    /// through its springs and dampers; a wheel's vertical force carries that lagged part
    /// beside the instantaneous one ([`crate::estimators::spec::EstimatorSpec::with_dynamics`]).
    LowPass {
        /// The channel filtered.
        channel: String,
        /// The natural frequency \[rad/s\], `> 0`.
        natural_frequency: f64,
        /// The damping ratio, `> 0`.
        damping: f64,
    },
    /// A quantity that the estimator `estimator` outputs when the integrated estimator runs,
    /// read from the channel `channel` of a log when the network is trained (and when it is
    /// evaluated alone). The slip networks read the vertical force this way.
    Estimated {
        /// Name of the estimator that provides it at run time (e.g. `fz_fl`).
        estimator: String,
        /// The logged channel holding the true value (e.g. `fz_fl`).
        channel: String,
    },
}

/// A feature that cannot be computed from a log.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FeatureError {
    /// A channel the feature needs is not in the log.
    #[error("{source_label} has no channel `{channel}` (needed for input {feature}); its channels are: {available}. Add that column (header `{channel} [unit]`) or simulate with a vestim log")]
    MissingChannel {
        /// What the log is (a file path, or e.g. "simulated slalom").
        source_label: String,
        /// The missing channel.
        channel: String,
        /// The feature that needs it.
        feature: String,
        /// The channels the log has, comma-separated.
        available: String,
    },
    /// A low-pass feature's log is not sampled finely enough for the filter (or its time does
    /// not increase).
    #[error("{source_label}: input {feature} needs time steps of at most {limit:.4} s (natural frequency times step at most {LOW_PASS_STEP_LIMIT}), but row {row} steps by {dt} s; resample the log or give a time column `t` that increases")]
    SampleTime {
        /// What the log is.
        source_label: String,
        /// The feature.
        feature: String,
        /// The row whose step is refused.
        row: usize,
        /// Its time step \[s\].
        dt: f64,
        /// The largest step the filter takes \[s\].
        limit: f64,
    },
    /// A low-pass with a natural frequency or damping that is not a positive number.
    #[error("input {feature}: a low-pass needs a positive natural frequency and damping; fix the model file or retrain")]
    Parameter {
        /// The feature.
        feature: String,
    },
    /// The two channels of a difference have different units.
    #[error("{source_label}: input {feature} subtracts a channel in [{unit_b}] from one in [{unit_a}]; both must have the same unit")]
    UnitMismatch {
        /// What the log is.
        source_label: String,
        /// The feature (`minuend-subtrahend`).
        feature: String,
        /// The minuend's unit.
        unit_a: String,
        /// The subtrahend's unit.
        unit_b: String,
    },
}

impl Feature {
    /// A plain channel.
    pub fn channel(name: &str) -> Self {
        Feature::Channel { name: name.into() }
    }

    /// The difference `a - b`.
    pub fn difference(a: &str, b: &str) -> Self {
        Feature::Difference {
            minuend: a.into(),
            subtrahend: b.into(),
        }
    }

    /// The ratio `a / max(abs(b), floor)`.
    pub fn ratio(a: &str, b: &str, floor: f64) -> Self {
        Feature::Ratio {
            numerator: a.into(),
            denominator: b.into(),
            floor,
        }
    }

    /// `channel` through the low-pass of natural frequency `wn` \[rad/s\] and damping `zeta`.
    pub fn low_pass(channel: &str, wn: f64, zeta: f64) -> Self {
        Feature::LowPass {
            channel: channel.into(),
            natural_frequency: wn,
            damping: zeta,
        }
    }

    /// A value read from `channel` in training, from `estimator`'s output at run time.
    pub fn estimated(estimator: &str, channel: &str) -> Self {
        Feature::Estimated {
            estimator: estimator.into(),
            channel: channel.into(),
        }
    }

    /// The feature's name as shown in model files and tables: `ax`, `omega_fl-omega_fr`.
    pub fn name(&self) -> String {
        match self {
            Feature::Channel { name } => name.clone(),
            Feature::Difference {
                minuend,
                subtrahend,
            } => format!("{minuend}-{subtrahend}"),
            Feature::Ratio {
                numerator,
                denominator,
                ..
            } => format!("{numerator}/{denominator}"),
            Feature::LowPass {
                channel,
                natural_frequency,
                damping,
            } => format!("lowpass({channel};{natural_frequency}rad/s;{damping})"),
            Feature::Estimated { channel, .. } => channel.clone(),
        }
    }

    /// The log channels it reads (at training time).
    pub fn channels(&self) -> Vec<&str> {
        match self {
            Feature::Channel { name } => vec![name],
            Feature::Difference {
                minuend,
                subtrahend,
            } => vec![minuend, subtrahend],
            Feature::Ratio {
                numerator,
                denominator,
                ..
            } => vec![numerator, denominator],
            Feature::LowPass { channel, .. } => vec![channel],
            Feature::Estimated { channel, .. } => vec![channel],
        }
    }

    /// Whether the feature's value at a sample depends on earlier samples (a low-pass).
    pub fn is_dynamic(&self) -> bool {
        matches!(self, Feature::LowPass { .. })
    }

    /// The estimator whose output replaces this input in the integrated estimator, if any.
    pub fn run_time_estimator(&self) -> Option<&str> {
        match self {
            Feature::Estimated { estimator, .. } => Some(estimator),
            _ => None,
        }
    }

    /// The feature's unit, taken from the log's channel catalogue.
    pub fn unit(&self, log: &Log, source_label: &str) -> Result<String, FeatureError> {
        let units: Vec<String> = self
            .channels()
            .into_iter()
            .map(|c| unit_of(log, c, self, source_label))
            .collect::<Result<_, _>>()?;
        if let Feature::Ratio { .. } = self {
            return Ok(format!("({})/({})", units[0], units[1]));
        }
        if units.len() == 2 && units[0] != units[1] {
            return Err(FeatureError::UnitMismatch {
                source_label: source_label.into(),
                feature: self.name(),
                unit_a: units[0].clone(),
                unit_b: units[1].clone(),
            });
        }
        Ok(units[0].clone())
    }

    /// The feature's values over the whole log (one per row). `source_label` names the log in
    /// errors (a file path or "simulated slalom").
    pub fn evaluate(&self, log: &Log, source_label: &str) -> Result<Vec<f64>, FeatureError> {
        let col = |c: &str| column(log, c, self, source_label);
        match self {
            Feature::Channel { name } | Feature::Estimated { channel: name, .. } => {
                Ok(col(name)?.to_vec())
            }
            Feature::Difference {
                minuend,
                subtrahend,
            } => {
                self.unit(log, source_label)?;
                let (a, b) = (col(minuend)?, col(subtrahend)?);
                Ok(a.iter().zip(b).map(|(p, q)| p - q).collect())
            }
            Feature::Ratio {
                numerator,
                denominator,
                floor,
            } => {
                let (a, b) = (col(numerator)?, col(denominator)?);
                Ok(a.iter()
                    .zip(b)
                    .map(|(p, q)| p / q.abs().max(*floor))
                    .collect())
            }
            Feature::LowPass {
                channel,
                natural_frequency,
                damping,
            } => {
                if !(natural_frequency.is_finite()
                    && *natural_frequency > 0.0
                    && damping.is_finite()
                    && *damping > 0.0)
                {
                    return Err(FeatureError::Parameter {
                        feature: self.name(),
                    });
                }
                let x = col(channel)?;
                let t = column(log, "t", self, source_label)?;
                let filter = LowPass::new(*natural_frequency, *damping);
                let mut state = LowPassState::default();
                let mut out = Vec::with_capacity(x.len());
                for (row, (&v, &tk)) in x.iter().zip(t).enumerate() {
                    out.push(filter.step(&mut state, v, tk).map_err(|dt| {
                        FeatureError::SampleTime {
                            source_label: source_label.into(),
                            feature: self.name(),
                            row,
                            dt,
                            limit: filter.max_step(),
                        }
                    })?);
                }
                Ok(out)
            }
        }
    }
}

/// The largest `natural frequency x time step` a [`LowPass`] steps with: its semi-implicit
/// Euler step stays stable and within a few per cent of the continuous filter's phase below it.
pub const LOW_PASS_STEP_LIMIT: f64 = 0.5;

/// The second-order low-pass `y'' = wn^2 (x - y) - 2 zeta wn y'` (unity gain at rest), stepped
/// causally by the semi-implicit (symplectic) Euler rule on each sample's time step `dt`:
/// `v += dt (wn^2 (x - y) - 2 zeta wn v)`, then `y += dt v`. The first sample starts it at
/// rest on its input (`y = x`, `v = 0`). The C, ONNX and FMU exports step the same rule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LowPass {
    /// Natural frequency \[rad/s\].
    pub wn: f64,
    /// Damping ratio.
    pub zeta: f64,
}

/// A [`LowPass`]'s state between samples: its output, the output's rate and the last time
/// (`None` before the first sample).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LowPassState {
    /// Output.
    pub y: f64,
    /// Its rate.
    pub v: f64,
    /// The last sample's time, `None` before the first.
    pub t: Option<f64>,
}

impl LowPass {
    /// The filter of natural frequency `wn` \[rad/s\] and damping `zeta`.
    pub fn new(wn: f64, zeta: f64) -> Self {
        Self { wn, zeta }
    }

    /// The step's two gains `(wn^2, 2 zeta wn)`, as every export writes them.
    pub fn gains(&self) -> (f64, f64) {
        (self.wn * self.wn, 2.0 * self.zeta * self.wn)
    }

    /// The largest time step it takes \[s\].
    pub fn max_step(&self) -> f64 {
        LOW_PASS_STEP_LIMIT / self.wn
    }

    /// The output at input `x` and time `t`, or the refused step (`dt <= 0` or above
    /// [`Self::max_step`]).
    pub fn step(&self, s: &mut LowPassState, x: f64, t: f64) -> Result<f64, f64> {
        match s.t {
            None => {
                *s = LowPassState {
                    y: x,
                    v: 0.0,
                    t: Some(t),
                };
            }
            Some(last) => {
                let dt = t - last;
                if !self.takes(dt) {
                    return Err(dt);
                }
                self.advance(s, x, dt);
                s.t = Some(t);
            }
        }
        Ok(s.y)
    }

    /// Whether it steps by `dt`: `0 < dt <= max_step`.
    pub fn takes(&self, dt: f64) -> bool {
        dt > 0.0 && dt <= self.max_step()
    }

    /// One step of `dt` on input `x` from a started state, unchecked.
    pub fn advance(&self, s: &mut LowPassState, x: f64, dt: f64) {
        let (k1, k2) = self.gains();
        s.v += dt * (k1 * (x - s.y) - k2 * s.v);
        s.y += dt * s.v;
    }
}

impl std::fmt::Display for Feature {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.name())
    }
}

/// The channel names of a log, comma-separated (for error messages).
pub fn channel_list(log: &Log) -> String {
    log.channels()
        .iter()
        .map(|c| c.name.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

/// Column `name` of `log`, or an error naming the channel, the feature and the log.
pub fn column<'a>(
    log: &'a Log,
    name: &str,
    feature: &Feature,
    source_label: &str,
) -> Result<&'a [f64], FeatureError> {
    log.column(name).map_err(|_| FeatureError::MissingChannel {
        source_label: source_label.into(),
        channel: name.into(),
        feature: feature.name(),
        available: channel_list(log),
    })
}

fn unit_of(
    log: &Log,
    name: &str,
    feature: &Feature,
    source_label: &str,
) -> Result<String, FeatureError> {
    log.channels()
        .iter()
        .find(|c| c.name == name)
        .map(|c| c.unit.clone())
        .ok_or_else(|| FeatureError::MissingChannel {
            source_label: source_label.into(),
            channel: name.into(),
            feature: feature.name(),
            available: channel_list(log),
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::ChannelInfo;

    fn log() -> Log {
        Log::from_columns(
            vec![
                ChannelInfo::new("omega_fl", "rad/s", ""),
                ChannelInfo::new("omega_fr", "rad/s", ""),
                ChannelInfo::new("ay", "m/s^2", ""),
            ],
            vec![
                vec![10.0, 11.0, 12.5],
                vec![9.0, 11.5, 12.0],
                vec![0.1, 0.2, 0.3],
            ],
        )
        .unwrap()
    }

    #[test]
    fn a_difference_subtracts_its_channels() {
        let l = log();
        let f = Feature::difference("omega_fl", "omega_fr");
        assert_eq!(f.name(), "omega_fl-omega_fr");
        assert_eq!(f.evaluate(&l, "x").unwrap(), vec![1.0, -0.5, 0.5]);
        assert_eq!(f.unit(&l, "x").unwrap(), "rad/s");
        assert_eq!(f.channels(), vec!["omega_fl", "omega_fr"]);
        assert_eq!(f.run_time_estimator(), None);
    }

    #[test]
    fn a_ratio_divides_by_the_floored_magnitude() {
        let l = log();
        let f = Feature::ratio("ay", "omega_fl", 10.5);
        assert_eq!(f.name(), "ay/omega_fl");
        assert_eq!(f.unit(&l, "x").unwrap(), "(m/s^2)/(rad/s)");
        let v = f.evaluate(&l, "x").unwrap();
        assert_eq!(v, vec![0.1 / 10.5, 0.2 / 11.0, 0.3 / 12.5]);
    }

    #[test]
    fn an_estimated_feature_reads_its_channel_in_training() {
        let l = log();
        let f = Feature::estimated("ay_net", "ay");
        assert_eq!(f.evaluate(&l, "x").unwrap(), l.column("ay").unwrap());
        assert_eq!(f.run_time_estimator(), Some("ay_net"));
    }

    #[test]
    fn a_missing_channel_is_named_with_the_file_and_what_exists() {
        let l = log();
        let e = Feature::difference("omega_fl", "omega_rl")
            .evaluate(&l, "runs/dlc.csv")
            .unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("runs/dlc.csv"), "{msg}");
        assert!(msg.contains("`omega_rl`"), "{msg}");
        assert!(msg.contains("omega_fl, omega_fr, ay"), "{msg}");
    }

    #[test]
    fn a_difference_of_different_units_is_refused() {
        let e = Feature::difference("omega_fl", "ay")
            .evaluate(&log(), "f.csv")
            .unwrap_err();
        assert!(matches!(e, FeatureError::UnitMismatch { .. }), "{e}");
    }

    fn timed(x: Vec<f64>, dt: f64) -> Log {
        let t = (0..x.len()).map(|k| k as f64 * dt).collect();
        Log::from_columns(
            vec![
                ChannelInfo::new("t", "s", ""),
                ChannelInfo::new("ax", "m/s^2", ""),
            ],
            vec![t, x],
        )
        .unwrap()
    }

    #[test]
    fn a_low_pass_starts_at_rest_and_settles_on_a_step() {
        // A step from 0 to 1 at the second sample: y starts at 0, overshoots with damping
        // 0.3 (the continuous filter peaks at 1 + exp(-pi z / sqrt(1 - z^2)) = 1.37) and
        // settles on 1 (unity gain at rest).
        let mut x = vec![1.0; 600];
        x[0] = 0.0;
        let f = Feature::low_pass("ax", 10.0, 0.3);
        let y = f.evaluate(&timed(x, 0.01), "x").unwrap();
        assert_eq!(y[0], 0.0);
        let peak = y.iter().cloned().fold(f64::MIN, f64::max);
        assert!((peak - 1.37).abs() < 0.03, "{peak}");
        assert!((y[599] - 1.0).abs() < 1e-6, "{}", y[599]);
        assert_eq!(f.unit(&timed(vec![0.0], 0.01), "x").unwrap(), "m/s^2");
        assert!(f.is_dynamic() && !Feature::channel("ax").is_dynamic());
        assert_eq!(f.name(), "lowpass(ax;10rad/s;0.3)");
    }

    #[test]
    fn a_low_pass_is_causal() {
        // Changing a later sample leaves every earlier output as it was.
        let x: Vec<f64> = (0..200).map(|k| (k as f64 * 0.1).sin()).collect();
        let mut x2 = x.clone();
        x2[150] += 5.0;
        let f = Feature::low_pass("ax", 20.0, 0.5);
        let a = f.evaluate(&timed(x, 0.01), "x").unwrap();
        let b = f.evaluate(&timed(x2, 0.01), "x").unwrap();
        assert_eq!(a[..150], b[..150]);
        assert_ne!(a[150], b[150]);
    }

    #[test]
    fn a_low_pass_refuses_steps_too_long_for_it_and_bad_parameters() {
        let e = Feature::low_pass("ax", 20.0, 0.5)
            .evaluate(&timed(vec![0.0; 3], 0.05), "slow.csv")
            .unwrap_err();
        assert!(matches!(e, FeatureError::SampleTime { row: 1, .. }), "{e}");
        assert!(e.to_string().contains("slow.csv"), "{e}");
        let e = Feature::low_pass("ax", 0.0, 0.5)
            .evaluate(&timed(vec![0.0; 3], 0.01), "x")
            .unwrap_err();
        assert!(matches!(e, FeatureError::Parameter { .. }), "{e}");
        // No time column: named like any missing channel.
        let e = Feature::low_pass("ay", 10.0, 0.5)
            .evaluate(&log(), "x")
            .unwrap_err();
        assert!(matches!(e, FeatureError::MissingChannel { .. }), "{e}");
    }

    #[test]
    fn features_round_trip_through_json() {
        for f in [
            Feature::channel("ax"),
            Feature::difference("a", "b"),
            Feature::ratio("a", "b", 0.5),
            Feature::estimated("fz_fl", "fz_fl"),
            Feature::low_pass("ax", 12.0, 0.3),
        ] {
            let text = serde_json::to_string(&f).unwrap();
            assert_eq!(serde_json::from_str::<Feature>(&text).unwrap(), f);
        }
    }
}
