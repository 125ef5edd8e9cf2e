//! Sensor fault models, applied to a log's measured channels.
//!
//! Each [`Fault`] acts on one [`Sensor`] from `onset` for `duration` (to the end of the log
//! when `None`). With `x` the healthy signal, `t0` the onset and `t` in the active interval:
//!
//! | kind | faulty signal | size |
//! |---|---|---|
//! | `bias` | `x + b` | `b`, in the sensor's unit |
//! | `drift` | `x + d (t - t0)` | `d`, the sensor's unit per second |
//! | `gain` | `(1 + g) x` | `g`, a fraction (`10 %` = 0.1) |
//! | `stuck_at` | `x(t0)`, or the given value | optional value in the sensor's unit |
//! | `noise` | `x + s n(t)`, `n` standard normal | `s`, the sensor's unit |
//! | `dropout` | `0` (signal lost) | none |
//! | `spikes` | `x + a u(t)`, `u = +-1` with probability `rate dt` per sample | `a`, the sensor's unit |
//!
//! Random draws (noise, spikes) come from the fault's seed. After the active interval the
//! sensor reads the healthy signal again. Sizes are kept in SI units; [`parse_size`] turns a
//! text such as `2 deg/s` into one, refusing a number without a unit.

use super::Sensor;
use crate::rng::Rng;
use serde::{Deserialize, Serialize};

/// What goes wrong with a sensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    /// A constant offset.
    Bias,
    /// An offset growing linearly in time (a ramp).
    Drift,
    /// A scale-factor error.
    Gain,
    /// A frozen output.
    StuckAt,
    /// Added white noise.
    Noise,
    /// The signal is lost: the sensor reads 0.
    Dropout,
    /// Isolated outliers.
    Spikes,
}

impl FaultKind {
    /// Every kind, in table order.
    pub const ALL: [FaultKind; 7] = [
        FaultKind::Bias,
        FaultKind::Drift,
        FaultKind::Gain,
        FaultKind::StuckAt,
        FaultKind::Noise,
        FaultKind::Dropout,
        FaultKind::Spikes,
    ];

    /// The name used in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            FaultKind::Bias => "bias",
            FaultKind::Drift => "drift",
            FaultKind::Gain => "gain",
            FaultKind::StuckAt => "stuck_at",
            FaultKind::Noise => "noise",
            FaultKind::Dropout => "dropout",
            FaultKind::Spikes => "spikes",
        }
    }

    /// The kind called `name` (also `stuck`).
    pub fn from_name(name: &str) -> Option<FaultKind> {
        let n = name.trim().to_ascii_lowercase().replace('-', "_");
        if n == "stuck" {
            return Some(FaultKind::StuckAt);
        }
        FaultKind::ALL.into_iter().find(|k| k.name() == n)
    }

    /// Whether the kind needs a size (`stuck_at` takes an optional one, `dropout` none).
    pub fn needs_size(self) -> bool {
        !matches!(self, FaultKind::StuckAt | FaultKind::Dropout)
    }
}

impl std::fmt::Display for FaultKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// One fault on one sensor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Fault {
    /// The faulty sensor.
    pub sensor: Sensor,
    /// What goes wrong.
    pub kind: FaultKind,
    /// When it starts \[s\] (log time).
    pub onset: f64,
    /// How long it lasts \[s\]; `None`: to the end of the log.
    pub duration: Option<f64>,
    /// Its size in SI units (see the module table); `None` for `dropout` and a `stuck_at` that
    /// freezes the value at the onset.
    pub size: Option<f64>,
    /// Spikes per second (`spikes` only).
    pub rate: f64,
    /// Seed of the random draws (`noise`, `spikes`).
    pub seed: u64,
}

/// A fault that cannot be applied.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FaultError {
    /// A size text that cannot be read.
    #[error("fault size \"{text}\" for {sensor} ({kind}): {reason}. Write a number and a unit, e.g. {example}")]
    Size {
        /// The text.
        text: String,
        /// The sensor.
        sensor: String,
        /// The kind.
        kind: String,
        /// What is wrong.
        reason: String,
        /// An accepted spelling.
        example: String,
    },
    /// A kind that needs a size got none, or one that takes none got one.
    #[error("a {kind} fault on {sensor} {problem}")]
    SizeUse {
        /// The sensor.
        sensor: String,
        /// The kind.
        kind: String,
        /// What is wrong.
        problem: String,
    },
    /// The fault starts outside the log, or its timing is not a finite, positive span.
    #[error("{fault}: {reason} (the log runs from {start} s to {end} s)")]
    Time {
        /// The fault in words.
        fault: String,
        /// What is wrong.
        reason: String,
        /// The log's first time.
        start: f64,
        /// The log's last time.
        end: f64,
    },
    /// A spike rate that is not finite and positive.
    #[error("spike rate {0} /s must be finite and > 0")]
    Rate(f64),
}

/// Units accepted for the sizes of one sensor: `(unit, factor to SI)`.
fn units(sensor: Sensor) -> &'static [(&'static str, f64)] {
    use std::f64::consts::PI;
    const DEG: f64 = PI / 180.0;
    match sensor {
        Sensor::YawRate => &[("rad/s", 1.0), ("deg/s", DEG)],
        Sensor::Ax | Sensor::Ay => &[("m/s^2", 1.0), ("m/s2", 1.0), ("g", 9.806_65)],
        Sensor::Wheel(_) => &[("rad/s", 1.0), ("rpm", 2.0 * PI / 60.0), ("deg/s", DEG)],
        Sensor::SteeringWheel => &[("rad", 1.0), ("deg", DEG)],
    }
}

/// The SI value of a size text such as `2 deg/s`, `0.5 m/s^2`, `10 %` (gain) or
/// `0.1 deg/s/s` (drift: the sensor's unit per second).
pub fn parse_size(text: &str, sensor: Sensor, kind: FaultKind) -> Result<f64, FaultError> {
    let base = units(sensor);
    let example = match kind {
        FaultKind::Gain => "\"10 %\" or \"0.1 -\"".to_string(),
        FaultKind::Drift => format!("\"0.5 {}/s\"", base[0].0),
        _ => base
            .iter()
            .map(|(u, _)| format!("\"2 {u}\""))
            .collect::<Vec<_>>()
            .join(" or "),
    };
    let err = |reason: String| FaultError::Size {
        text: text.into(),
        sensor: sensor.name().into(),
        kind: kind.name().into(),
        reason,
        example: example.clone(),
    };
    let t = text.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || matches!(c, '.' | '-' | '+' | 'e' | 'E')))
        .unwrap_or(t.len());
    // An exponent `e` belongs to the number only when digits follow; "2 e" has none.
    let (num, unit) = t.split_at(split);
    let value: f64 = num.trim().parse().map_err(|_| {
        err(match t.split_whitespace().next() {
            Some(first) if !num.trim().is_empty() || first != t => {
                format!("\"{first}\" is not a number")
            }
            _ => "it does not start with a number".into(),
        })
    })?;
    if !value.is_finite() {
        return Err(err("the number is not finite".into()));
    }
    let unit = unit.trim();
    if unit.is_empty() {
        return Err(err("it has no unit".into()));
    }
    let accepted: Vec<(String, f64)> = match kind {
        FaultKind::Gain => vec![("%".into(), 0.01), ("-".into(), 1.0)],
        FaultKind::Drift => base
            .iter()
            .flat_map(|(u, f)| {
                let mut v = vec![(format!("{u}/s"), *f)];
                if let Some(stem) = u.strip_suffix("/s") {
                    v.push((format!("{stem}/s^2"), *f));
                }
                v
            })
            .collect(),
        _ => base.iter().map(|(u, f)| (u.to_string(), *f)).collect(),
    };
    match accepted.iter().find(|(u, _)| u == unit) {
        Some((_, f)) => Ok(value * f),
        None => Err(err(format!(
            "unit \"{unit}\" is not one of {}",
            accepted
                .iter()
                .map(|(u, _)| u.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ))),
    }
}

impl Fault {
    /// The fault in words: `yaw_rate bias 0.0349 rad/s from 5 s for 10 s`.
    pub fn describe(&self) -> String {
        let size = match (self.kind, self.size) {
            (_, None) => String::new(),
            (FaultKind::Gain, Some(g)) => format!(" {:+.3} %", g * 100.0),
            (FaultKind::Drift, Some(d)) => format!(" {d:.4} {}/s", self.sensor.unit()),
            (_, Some(s)) => format!(" {s:.4} {}", self.sensor.unit()),
        };
        let span = match self.duration {
            Some(d) => format!(" from {} s for {} s", self.onset, d),
            None => format!(" from {} s", self.onset),
        };
        format!("{} {}{size}{span}", self.sensor.name(), self.kind.name())
    }

    /// The end of the active interval \[s\] (infinite when it lasts to the end).
    pub fn end(&self) -> f64 {
        self.onset + self.duration.unwrap_or(f64::INFINITY)
    }

    /// Checks the size and timing against a log running from `start` to `end` \[s\].
    pub fn validate(&self, start: f64, end: f64) -> Result<(), FaultError> {
        let time = |reason: String| FaultError::Time {
            fault: self.describe(),
            reason,
            start,
            end,
        };
        if !self.onset.is_finite() || self.onset < start || self.onset > end {
            return Err(time(format!(
                "its onset {} s is outside the log's time range",
                self.onset
            )));
        }
        if self.onset == end {
            return Err(time(format!(
                "its onset {} s is the log's last sample, so no sample after it would be faulty; give an earlier onset",
                self.onset
            )));
        }
        if let Some(d) = self.duration {
            if !(d.is_finite() && d > 0.0) {
                return Err(time(format!("its duration {d} s must be finite and > 0")));
            }
        }
        let use_err = |problem: &str| FaultError::SizeUse {
            sensor: self.sensor.name().into(),
            kind: self.kind.name().into(),
            problem: problem.into(),
        };
        match (self.kind, self.size) {
            (FaultKind::Dropout, Some(_)) => {
                return Err(use_err(
                    "takes no size (the sensor reads 0); remove the size",
                ))
            }
            (k, None) if k.needs_size() => {
                return Err(use_err(
                    "needs a size with a unit (for example size = \"2 deg/s\")",
                ))
            }
            (_, Some(s)) if !s.is_finite() => return Err(use_err("has a size that is not finite")),
            _ => {}
        }
        if self.kind == FaultKind::Spikes && !(self.rate.is_finite() && self.rate > 0.0) {
            return Err(FaultError::Rate(self.rate));
        }
        Ok(())
    }

    /// Applies the fault in place to the sensor's signal `x`, sampled at times `t`.
    pub fn apply(&self, t: &[f64], x: &mut [f64]) {
        let mut rng = Rng::for_stream(self.seed, crate::rng::name_stream(self.sensor.name()));
        let size = self.size.unwrap_or(0.0);
        let end = self.end();
        let mut frozen: Option<f64> = self.size;
        for k in 0..x.len().min(t.len()) {
            let tk = t[k];
            if tk < self.onset || tk >= end {
                continue;
            }
            let dt = if k > 0 { t[k] - t[k - 1] } else { 0.0 };
            x[k] = match self.kind {
                FaultKind::Bias => x[k] + size,
                FaultKind::Drift => x[k] + size * (tk - self.onset),
                FaultKind::Gain => (1.0 + size) * x[k],
                FaultKind::StuckAt => *frozen.get_or_insert(x[k]),
                FaultKind::Noise => x[k] + size * rng.normal(),
                FaultKind::Dropout => 0.0,
                FaultKind::Spikes => {
                    let hit = rng.next_f64() < self.rate * dt;
                    let sign = if rng.next_f64() < 0.5 { -1.0 } else { 1.0 };
                    if hit {
                        x[k] + sign * size
                    } else {
                        x[k]
                    }
                }
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::channels::Wheel;

    #[test]
    fn sizes_need_a_known_unit() {
        let g = parse_size("2 deg/s", Sensor::YawRate, FaultKind::Bias).unwrap();
        assert!((g - 2f64.to_radians()).abs() < 1e-15);
        assert_eq!(
            parse_size("10 %", Sensor::Ay, FaultKind::Gain).unwrap(),
            0.1
        );
        assert_eq!(
            parse_size("0.5 rad/s/s", Sensor::YawRate, FaultKind::Drift).unwrap(),
            0.5
        );
        assert!(parse_size("60 rpm", Sensor::Wheel(Wheel::FL), FaultKind::Bias).is_ok());
        for bad in ["2", "2 m/s", "x deg/s", ""] {
            let e = parse_size(bad, Sensor::YawRate, FaultKind::Bias).unwrap_err();
            assert!(e.to_string().contains("deg/s"), "{e}");
        }
        let e = parse_size("3", Sensor::Ax, FaultKind::Bias).unwrap_err();
        assert!(e.to_string().contains("no unit"), "{e}");
        // The message quotes what is not a number.
        for (bad, says) in [
            ("nan deg/s", "\"nan\" is not a number"),
            ("nanx deg/s", "\"nanx\" is not a number"),
            ("2.3.4 deg/s", "\"2.3.4\" is not a number"),
            ("deg/s", "does not start with a number"),
        ] {
            let e = parse_size(bad, Sensor::YawRate, FaultKind::Bias)
                .unwrap_err()
                .to_string();
            assert!(e.contains(says), "{bad}: {e}");
        }
    }

    #[test]
    fn an_onset_at_the_last_sample_says_why_it_is_refused() {
        let f = Fault {
            sensor: Sensor::YawRate,
            kind: FaultKind::Bias,
            onset: 22.99,
            duration: None,
            size: Some(0.1),
            rate: 1.0,
            seed: 1,
        };
        let e = f.validate(0.0, 22.99).unwrap_err().to_string();
        assert!(e.contains("last sample"), "{e}");
        assert!(f.validate(0.0, 23.0).is_ok());
        let late = Fault { onset: 23.5, ..f };
        let e = late.validate(0.0, 23.0).unwrap_err().to_string();
        assert!(e.contains("outside the log's time range"), "{e}");
    }
}
