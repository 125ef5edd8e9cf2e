//! Seeded noise models for estimator inputs: how robust is a virtual sensor to a bad sensor?
//!
//! - [`NoiseModel::UniformFactor`]: the paper's eq. 5 (Khaled et al.,
//!   `a = (0.8 + 0.4 * rand(2, data_size)) .* a`): every value is multiplied by its own
//!   independent factor drawn uniformly from `[1 - L, 1 + L]`; the paper uses `L = 0.2`.
//! - [`NoiseModel::Gaussian`]: additive white Gaussian noise of standard deviation `sigma`.
//! - [`NoiseModel::Bias`]: a constant offset (a miscalibrated sensor).
//! - [`NoiseModel::Quantisation`]: rounding to a grid of step `step` (a coarse ADC).
//!
//! The additive models take their size either in the signal's unit ([`Scale::Absolute`]) or
//! relative to the RMS of the clean signal being noised ([`Scale::Rms`], the RMS over the
//! slice passed to [`NoiseModel::apply`], i.e. over the whole manoeuvre). [`NoiseKind::at_level`]
//! maps one dimensionless `level` (0 to 0.5 for the sweep the paper leaves for future work)
//! onto each model, with `level = 0` the identity for every kind.
//!
//! Every random draw comes from the crate's seeded generator [`Rng`]; [`channel_rng`] gives
//! each channel its own stream, as [`apply_to_log`] does.

use crate::log::{Log, LogError};
use crate::rng::Rng;
use serde::{Deserialize, Serialize};

/// The unit of an additive model's size.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scale {
    /// In the signal's own unit (m/s^2 for an acceleration).
    Absolute,
    /// As a fraction of the clean signal's RMS over the noised slice.
    Rms,
}

/// One noise model with its parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum NoiseModel {
    /// Paper eq. 5: `x_n * u_n`, `u_n` independent and uniform in `[1 - level, 1 + level]`.
    UniformFactor {
        /// Half-width `L` of the factor's range, in `[0, 1]` (0.2 in the paper).
        level: f64,
    },
    /// `x_n + sigma * z_n`, `z_n` independent standard normal (Box-Muller).
    Gaussian {
        /// Standard deviation, `>= 0`, in the unit given by `scale`.
        sigma: f64,
        /// Unit of `sigma`.
        scale: Scale,
    },
    /// `x_n + offset`.
    Bias {
        /// The offset (any sign), in the unit given by `scale`.
        offset: f64,
        /// Unit of `offset`.
        scale: Scale,
    },
    /// `step * round(x_n / step)` (round half away from zero); `step = 0` is the identity.
    Quantisation {
        /// Grid step, `>= 0`, in the unit given by `scale`.
        step: f64,
        /// Unit of `step`.
        scale: Scale,
    },
}

/// The family of a [`NoiseModel`], for level sweeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NoiseKind {
    /// [`NoiseModel::UniformFactor`].
    UniformFactor,
    /// [`NoiseModel::Gaussian`].
    Gaussian,
    /// [`NoiseModel::Bias`].
    Bias,
    /// [`NoiseModel::Quantisation`].
    Quantisation,
}

impl NoiseKind {
    /// Every kind, in a fixed order (for sweeps and tables).
    pub const ALL: [NoiseKind; 4] = [
        NoiseKind::UniformFactor,
        NoiseKind::Gaussian,
        NoiseKind::Bias,
        NoiseKind::Quantisation,
    ];

    /// The model of this kind at a dimensionless `level`:
    /// uniform factor `L = level`; Gaussian `sigma = level * RMS`; bias `offset = level * RMS`;
    /// quantisation `step = level * RMS`. `level = 0` is the identity for every kind.
    pub fn at_level(self, level: f64) -> NoiseModel {
        match self {
            NoiseKind::UniformFactor => NoiseModel::UniformFactor { level },
            NoiseKind::Gaussian => NoiseModel::Gaussian {
                sigma: level,
                scale: Scale::Rms,
            },
            NoiseKind::Bias => NoiseModel::Bias {
                offset: level,
                scale: Scale::Rms,
            },
            NoiseKind::Quantisation => NoiseModel::Quantisation {
                step: level,
                scale: Scale::Rms,
            },
        }
    }

    /// A snake_case name (as in TOML/JSON and CSV columns).
    pub fn name(self) -> &'static str {
        match self {
            NoiseKind::UniformFactor => "uniform_factor",
            NoiseKind::Gaussian => "gaussian",
            NoiseKind::Bias => "bias",
            NoiseKind::Quantisation => "quantisation",
        }
    }
}

/// A noise model that cannot be applied.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NoiseError {
    /// A parameter out of its range.
    #[error("noise model {kind}: {what} = {value} is invalid; it must be {expected}")]
    BadParameter {
        /// The model's kind name.
        kind: &'static str,
        /// The parameter.
        what: &'static str,
        /// Its value.
        value: f64,
        /// The allowed range, in words.
        expected: &'static str,
    },
    /// A NaN or infinite input value.
    #[error("input sample {index} is {value}; noise can only be added to finite values")]
    NonFinite {
        /// Its index (0-based).
        index: usize,
        /// The value.
        value: f64,
    },
}

impl NoiseModel {
    /// The paper's eq. 5 at its 20 %.
    pub const PAPER_EQ5: NoiseModel = NoiseModel::UniformFactor { level: 0.2 };

    /// The model's kind.
    pub fn kind(&self) -> NoiseKind {
        match self {
            NoiseModel::UniformFactor { .. } => NoiseKind::UniformFactor,
            NoiseModel::Gaussian { .. } => NoiseKind::Gaussian,
            NoiseModel::Bias { .. } => NoiseKind::Bias,
            NoiseModel::Quantisation { .. } => NoiseKind::Quantisation,
        }
    }

    /// Checks the parameters (also needed after deserialising one).
    pub fn validate(&self) -> Result<(), NoiseError> {
        let kind = self.kind().name();
        let bad = |what, value, expected| {
            Err(NoiseError::BadParameter {
                kind,
                what,
                value,
                expected,
            })
        };
        match *self {
            NoiseModel::UniformFactor { level } if !(0.0..=1.0).contains(&level) => bad(
                "level",
                level,
                "in [0, 1] (a factor range [1-L, 1+L] that keeps the sign)",
            ),
            NoiseModel::Gaussian { sigma, .. } if !(sigma.is_finite() && sigma >= 0.0) => {
                bad("sigma", sigma, "finite and >= 0")
            }
            NoiseModel::Bias { offset, .. } if !offset.is_finite() => {
                bad("offset", offset, "finite")
            }
            NoiseModel::Quantisation { step, .. } if !(step.is_finite() && step >= 0.0) => {
                bad("step", step, "finite and >= 0 (0 means no quantisation)")
            }
            _ => Ok(()),
        }
    }

    /// The noisy copy of `x`, drawing from `rng` (one uniform draw per value for the uniform
    /// factor, one normal draw per value for the Gaussian, none for bias and quantisation).
    pub fn apply(&self, x: &[f64], rng: &mut Rng) -> Result<Vec<f64>, NoiseError> {
        self.validate()?;
        if let Some((index, &value)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(NoiseError::NonFinite { index, value });
        }
        let size = |value: f64, scale: Scale| match scale {
            Scale::Absolute => value,
            Scale::Rms => value * rms(x),
        };
        Ok(match *self {
            NoiseModel::UniformFactor { level } => x
                .iter()
                .map(|v| v * (1.0 - level + 2.0 * level * rng.next_f64()))
                .collect(),
            NoiseModel::Gaussian { sigma, scale } => {
                let s = size(sigma, scale);
                x.iter().map(|v| v + s * rng.normal()).collect()
            }
            NoiseModel::Bias { offset, scale } => {
                let b = size(offset, scale);
                x.iter().map(|v| v + b).collect()
            }
            NoiseModel::Quantisation { step, scale } => {
                let q = size(step, scale);
                if q > 0.0 {
                    x.iter().map(|v| q * (v / q).round()).collect()
                } else {
                    x.to_vec()
                }
            }
        })
    }

    /// [`NoiseModel::apply`] with a fresh [`Rng`] seeded by `seed`.
    pub fn apply_seeded(&self, x: &[f64], seed: u64) -> Result<Vec<f64>, NoiseError> {
        self.apply(x, &mut Rng::seed_from_u64(seed))
    }
}

impl std::fmt::Display for NoiseModel {
    /// A short label for legends and tables, e.g. `uniform factor +-20% (eq. 5)`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let unit = |scale: &Scale| match scale {
            Scale::Absolute => "",
            Scale::Rms => " x RMS",
        };
        match self {
            NoiseModel::UniformFactor { level } => {
                write!(f, "uniform factor +-{}% (eq. 5)", fmt_num(100.0 * level))
            }
            NoiseModel::Gaussian { sigma, scale } => {
                write!(f, "gaussian sigma {}{}", fmt_num(*sigma), unit(scale))
            }
            NoiseModel::Bias { offset, scale } => {
                write!(f, "bias {}{}", fmt_num(*offset), unit(scale))
            }
            NoiseModel::Quantisation { step, scale } => {
                write!(f, "quantisation step {}{}", fmt_num(*step), unit(scale))
            }
        }
    }
}

/// The generator of channel `name`'s noise under a master `seed`:
/// [`Rng::for_stream`]`(seed, fnv1a(name))`, with the name hashed by FNV-1a (Fowler, Noll,
/// Vo). The noise on `ay` is then the same in every experiment with that seed, whichever
/// other channels are noised and in whatever order.
pub fn channel_rng(seed: u64, name: &str) -> Rng {
    Rng::for_stream(seed, crate::rng::name_stream(name))
}

/// Noise that cannot be added to a log's channels.
#[derive(Debug, thiserror::Error)]
pub enum NoiseLogError {
    /// A channel the log does not have.
    #[error(transparent)]
    Log(#[from] LogError),
    /// The model refused a channel's values.
    #[error("channel `{channel}`: {source}")]
    Noise {
        /// The channel.
        channel: String,
        /// Why.
        #[source]
        source: NoiseError,
    },
}

/// A copy of `log` whose `channels` carry `model`'s noise, each channel drawing from its own
/// stream [`channel_rng`]`(seed, name)` (so the noise on `ay` is the same whether or not
/// `ax` is noised too); the other channels are copied unchanged.
pub fn apply_to_log(
    log: &Log,
    channels: &[&str],
    model: &NoiseModel,
    seed: u64,
) -> Result<Log, NoiseLogError> {
    for name in channels {
        log.column(name)?;
    }
    let mut columns = Vec::with_capacity(log.channels().len());
    for (i, info) in log.channels().iter().enumerate() {
        let clean = log.column_at(i);
        if channels.contains(&info.name.as_str()) {
            let noisy = model
                .apply(clean, &mut channel_rng(seed, &info.name))
                .map_err(|source| NoiseLogError::Noise {
                    channel: info.name.clone(),
                    source,
                })?;
            columns.push(noisy);
        } else {
            columns.push(clean.to_vec());
        }
    }
    Ok(Log::from_columns(log.channels().to_vec(), columns)?)
}

/// Up to 4 significant digits without trailing zeros.
fn fmt_num(v: f64) -> String {
    let s = format!("{:.4}", v);
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// Root mean square of `x` (0 for an empty slice).
fn rms(x: &[f64]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn signal(n: usize) -> Vec<f64> {
        (0..n)
            .map(|i| 3.0 * (i as f64 * 0.01).sin() + 0.5)
            .collect()
    }

    #[test]
    fn eq5_factors_lie_in_their_range_with_the_right_mean_and_spread() {
        let n = 100_000;
        let ones = vec![1.0; n];
        let f = NoiseModel::PAPER_EQ5.apply_seeded(&ones, 42).unwrap();
        assert!(f.iter().all(|u| (0.8..=1.2).contains(u)));
        let mean = f.iter().sum::<f64>() / n as f64;
        let var = f.iter().map(|u| (u - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        // Uniform on [0.8, 1.2]: mean 1, variance 0.4^2 / 12.
        let sd = (0.4f64.powi(2) / 12.0).sqrt();
        assert!(
            (mean - 1.0).abs() < 5.0 * sd / (n as f64).sqrt(),
            "mean {mean}"
        );
        assert!(
            (var.sqrt() / sd - 1.0).abs() < 0.02,
            "sd {} vs {sd}",
            var.sqrt()
        );
        // Both ends of the range are reached.
        let lo = f.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = f.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        assert!(lo < 0.801 && hi > 1.199, "range [{lo}, {hi}]");
    }

    #[test]
    fn eq5_multiplies_each_value_by_its_own_factor() {
        let x = signal(1000);
        let y = NoiseModel::PAPER_EQ5.apply_seeded(&x, 1).unwrap();
        for (a, b) in x.iter().zip(&y) {
            assert!((b - a).abs() <= 0.2 * a.abs() + 1e-15);
            // The sign never flips for L <= 1.
            assert!(a * b >= 0.0);
        }
        let ratios: Vec<f64> = x.iter().zip(&y).map(|(a, b)| b / a).collect();
        assert!(
            ratios.windows(2).any(|w| (w[0] - w[1]).abs() > 1e-3),
            "factors are independent"
        );
    }

    #[test]
    fn gaussian_noise_has_the_asked_spread_in_both_scales() {
        let n = 50_000;
        let x = signal(n);
        let check = |model: NoiseModel, want_sd: f64| {
            let y = model.apply_seeded(&x, 9).unwrap();
            let d: Vec<f64> = x.iter().zip(&y).map(|(a, b)| b - a).collect();
            let mean = d.iter().sum::<f64>() / n as f64;
            let sd = (d.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
            assert!(
                mean.abs() < 5.0 * want_sd / (n as f64).sqrt(),
                "mean {mean}"
            );
            assert!((sd / want_sd - 1.0).abs() < 0.03, "sd {sd} vs {want_sd}");
        };
        check(
            NoiseModel::Gaussian {
                sigma: 0.3,
                scale: Scale::Absolute,
            },
            0.3,
        );
        check(
            NoiseModel::Gaussian {
                sigma: 0.1,
                scale: Scale::Rms,
            },
            0.1 * rms(&x),
        );
    }

    #[test]
    fn bias_shifts_and_quantisation_rounds_to_the_grid() {
        let x = signal(500);
        let b = NoiseModel::Bias {
            offset: -0.25,
            scale: Scale::Absolute,
        }
        .apply_seeded(&x, 0)
        .unwrap();
        assert!(x.iter().zip(&b).all(|(a, v)| (v - a + 0.25).abs() < 1e-12));
        let rb = NoiseModel::Bias {
            offset: 0.1,
            scale: Scale::Rms,
        }
        .apply_seeded(&x, 0)
        .unwrap();
        assert!(x
            .iter()
            .zip(&rb)
            .all(|(a, v)| (v - a - 0.1 * rms(&x)).abs() < 1e-12));

        let step = 0.2;
        let q = NoiseModel::Quantisation {
            step,
            scale: Scale::Absolute,
        }
        .apply_seeded(&x, 0)
        .unwrap();
        for (a, v) in x.iter().zip(&q) {
            assert!((v - a).abs() <= step / 2.0 + 1e-12);
            let k = v / step;
            assert!((k - k.round()).abs() < 1e-9, "{v} is not on the grid");
        }
        // Quantising twice changes nothing.
        let qq = NoiseModel::Quantisation {
            step,
            scale: Scale::Absolute,
        }
        .apply_seeded(&q, 0)
        .unwrap();
        assert!(q.iter().zip(&qq).all(|(a, b)| (a - b).abs() < 1e-12));
    }

    #[test]
    fn level_zero_is_the_identity_for_every_kind() {
        let x = signal(300);
        for kind in NoiseKind::ALL {
            let y = kind.at_level(0.0).apply_seeded(&x, 5).unwrap();
            assert_eq!(y, x, "{kind:?} at level 0");
        }
    }

    #[test]
    fn a_larger_level_means_larger_errors() {
        let x = signal(5000);
        for kind in NoiseKind::ALL {
            let err = |level: f64| {
                let y = kind.at_level(level).apply_seeded(&x, 5).unwrap();
                x.iter().zip(&y).map(|(a, b)| (a - b).abs()).sum::<f64>()
            };
            assert!(err(0.1) < err(0.3) && err(0.3) < err(0.5), "{kind:?}");
        }
    }

    #[test]
    fn the_same_seed_reproduces_and_another_seed_differs() {
        let x = signal(200);
        for model in [NoiseModel::PAPER_EQ5, NoiseKind::Gaussian.at_level(0.2)] {
            let a = model.apply_seeded(&x, 17).unwrap();
            let b = model.apply_seeded(&x, 17).unwrap();
            let c = model.apply_seeded(&x, 18).unwrap();
            assert_eq!(a, b);
            assert_ne!(a, c);
        }
    }

    #[test]
    fn bad_parameters_and_inputs_are_refused() {
        for model in [
            NoiseModel::UniformFactor { level: 1.5 },
            NoiseModel::UniformFactor { level: -0.1 },
            NoiseModel::Gaussian {
                sigma: -1.0,
                scale: Scale::Absolute,
            },
            NoiseModel::Gaussian {
                sigma: f64::NAN,
                scale: Scale::Rms,
            },
            NoiseModel::Bias {
                offset: f64::INFINITY,
                scale: Scale::Absolute,
            },
            NoiseModel::Quantisation {
                step: -0.1,
                scale: Scale::Absolute,
            },
        ] {
            let err = model.apply_seeded(&[1.0], 0).unwrap_err();
            assert!(
                matches!(err, NoiseError::BadParameter { .. }),
                "{model:?}: {err}"
            );
            assert!(err.to_string().contains(model.kind().name()));
        }
        let err = NoiseModel::PAPER_EQ5
            .apply_seeded(&[1.0, f64::NAN], 0)
            .unwrap_err();
        assert_eq!(
            err.to_string(),
            "input sample 1 is NaN; noise can only be added to finite values"
        );
    }

    #[test]
    fn channel_streams_depend_on_seed_and_name() {
        let draw = |seed, name| channel_rng(seed, name).next_u64();
        assert_eq!(draw(1, "ax"), draw(1, "ax"));
        assert_ne!(draw(1, "ax"), draw(1, "ay"));
        assert_ne!(draw(1, "ax"), draw(2, "ax"));
    }

    #[test]
    fn a_log_gets_independent_noise_per_channel() {
        use crate::log::{channels, ChannelInfo};
        let info = [channels::T, channels::AX, channels::AY]
            .iter()
            .map(|n| ChannelInfo::new(n, "", ""))
            .collect();
        let x = signal(400);
        let log = Log::from_columns(info, vec![x.clone(), x.clone(), x.clone()]).unwrap();
        let both = apply_to_log(
            &log,
            &[channels::AX, channels::AY],
            &NoiseModel::PAPER_EQ5,
            3,
        )
        .unwrap();
        let only_ay = apply_to_log(&log, &[channels::AY], &NoiseModel::PAPER_EQ5, 3).unwrap();
        assert_eq!(both.column(channels::T).unwrap(), &x[..]);
        assert_ne!(
            both.column(channels::AX).unwrap(),
            both.column(channels::AY).unwrap()
        );
        assert_eq!(
            both.column(channels::AY).unwrap(),
            only_ay.column(channels::AY).unwrap()
        );
        assert_eq!(only_ay.column(channels::AX).unwrap(), &x[..]);
        let err = apply_to_log(&log, &["nope"], &NoiseModel::PAPER_EQ5, 3).unwrap_err();
        assert!(err.to_string().contains("nope"), "{err}");
        let bad = NoiseModel::UniformFactor { level: 2.0 };
        let err = apply_to_log(&log, &[channels::AX], &bad, 3).unwrap_err();
        assert!(err.to_string().starts_with("channel `ax`"), "{err}");
    }

    #[test]
    fn models_round_trip_through_json_and_toml_shapes() {
        for kind in NoiseKind::ALL {
            let m = kind.at_level(0.3);
            let json = serde_json::to_string(&m).unwrap();
            assert!(
                json.contains(&format!("\"kind\":\"{}\"", kind.name())),
                "{json}"
            );
            let back: NoiseModel = serde_json::from_str(&json).unwrap();
            assert_eq!(back, m);
        }
        let m: NoiseModel =
            toml::from_str("kind = \"gaussian\"\nsigma = 0.5\nscale = \"absolute\"").unwrap();
        assert_eq!(
            m,
            NoiseModel::Gaussian {
                sigma: 0.5,
                scale: Scale::Absolute
            }
        );
        assert_eq!(
            NoiseModel::PAPER_EQ5.to_string(),
            "uniform factor +-20% (eq. 5)"
        );
    }
}
