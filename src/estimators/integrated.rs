//! The integrated estimator of the paper's Fig. 8: every trained network in one structure that
//! reads the shared inputs once and returns every output, saved as one versioned JSON file.
//!
//! # How the networks are chained
//!
//! The inputs that several networks share (`ax` and `ay` for the four Fz networks and the yaw
//! rate, `ay` and `delta_sw` for the four Fy networks, `vx` for the slip networks and the
//! sideslip) are computed once per log. The networks then run in dependency order: the four Fz
//! networks first, then the slip networks, whose third input is their wheel's *estimated*
//! vertical force ([`Feature::Estimated`]), as the paper's model implies: a car has no Fz
//! sensor, so at run time the only Fz there is comes from the Fz networks.
//!
//! # Trained on simulated Fz, run on estimated Fz (a deliberate choice)
//!
//! The slip networks are trained on the *simulated* vertical force, in the same lock-step batch
//! as every other network ([`super::train`]). At run time they read the Fz networks' output.
//! Training them on estimated Fz instead would need a second, sequential training stage after
//! the Fz networks, and would buy little: on the training manoeuvres the Fz networks reproduce
//! the simulated Fz to within their training error (about 1 % of the wheel load), so a second
//! stage would train on nearly the same inputs. What differs is the Fz error on unseen
//! manoeuvres, which no training on the training manoeuvres can anticipate. The cost of the
//! chaining is measured instead of assumed: [`super::evaluate`] reports every slip network both
//! ways (estimated and logged Fz in).
//!
//! # Inputs outside the training range
//!
//! Each network's inputs are clamped to the range they had in training before it runs
//! ([`TrainedEstimator::predict`]), so a condition beyond anything seen in training saturates
//! the estimate instead of extrapolating it. A cascade network's direct input-to-output terms
//! see the inputs unclamped: beyond the training range its estimate continues along its plane
//! while its tanh units stay clamped.
//!
//! # The file
//!
//! One JSON document: [`FORMAT`], [`VERSION`], training metadata, and per estimator its spec
//! (inputs, target, filter, tolerance), its networks (with normalisation, names and units, as
//! [`crate::nn`] saves one; several when the restarts form an ensemble) and its dataset report. Loading checks the format, the version,
//! every network's shape against its spec and that every chained input names an estimator
//! that exists and is not itself chained.

use super::spec::EstimatorSpec;
use crate::data::dataset::{DatasetReport, LabelledLog};
use crate::data::features::{self, Feature, FeatureError};
use crate::log::{ChannelInfo, Log};
use crate::nn::{Envelope, Model};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// The `format` field of an integrated-estimator file.
pub const FORMAT: &str = "vestim-integrated-estimator";
/// The file format version this build reads and writes (2: each estimator holds a list of
/// networks, an ensemble, where version 1 held one).
pub const VERSION: u32 = 2;

/// Where the slip networks' vertical-force input comes from when the model runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FzSource {
    /// From the Fz networks (the integrated estimator; what a car would do).
    Estimated,
    /// From the log's `fz_w` channels (what the slip networks saw in training).
    Logged,
}

/// How the model was trained.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingMetadata {
    /// The vestim version that trained it.
    pub vestim_version: String,
    /// The master seed.
    pub seed: u64,
    /// The epoch limit.
    pub epochs: usize,
    /// The engine that computed the gradients.
    pub engine: String,
    /// The training logs' labels.
    pub trained_on: Vec<String>,
    /// The vehicle the logs were simulated with (name or file), if known.
    pub vehicle: Option<String>,
    /// Anything else worth keeping (the dataset config, the trainer options), as JSON.
    pub settings: serde_json::Value,
}

/// How one network's training ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingSummary {
    /// Why the best restart stopped (the trainer's reason).
    pub stop_reason: String,
    /// Iterations the best restart ran.
    pub epochs: usize,
    /// Training loss of the kept network(s) (MSE of the mean output on the normalised target).
    pub train_loss: f64,
    /// Validation loss of the kept network(s) (MSE of the mean output on the normalised
    /// target), if there was validation data.
    pub validation_loss: Option<f64>,
    /// The restart with the lowest validation loss; `stop_reason` and `epochs` are its.
    pub restart: usize,
    /// Restarts trained.
    pub restarts: usize,
    /// Networks kept and averaged (1, or `restarts` for an ensemble).
    pub members: usize,
    /// Where training chose between candidates (`--arch auto`): each candidate's validation
    /// error (the kept one is [`TrainedEstimator::structure`]); empty otherwise.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub candidates: Vec<ArchScore>,
    /// RMSE of the estimate on the validation samples in the target's unit (what candidates
    /// are compared on), if there was validation data.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub validation_rmse: Option<f64>,
    /// RMSE of the estimate on each held-in log that has samples of it, in the target's
    /// unit, where training chose between candidates with held-in logs.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub held_in_rmse: Vec<LogRmse>,
    /// The range of the target over the training and validation samples (full scale), in the
    /// target's unit (recorded for every trained estimator; absent in older files): where
    /// training chooses between candidates, errors below
    /// [`crate::estimators::train::RESOLUTION`] of it are not told apart.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub full_scale: Option<f64>,
}

/// An estimate's error on one log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LogRmse {
    /// The log's label.
    pub log: String,
    /// The RMSE, in the target's unit.
    pub rmse: f64,
    /// The median absolute error, in the target's unit: what the choice between candidates
    /// compares on a held-in log ([`crate::estimators::train`]); absent in files written
    /// before it existed (the choice then compares the RMSE).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub median_abs: Option<f64>,
}

impl LogRmse {
    /// The error the choice compares: the median absolute error where recorded, else the
    /// RMSE.
    pub fn judged(&self) -> f64 {
        self.median_abs.unwrap_or(self.rmse)
    }
}

/// One candidate's validation error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArchScore {
    /// The candidate: "mlp", "cascade", "greybox", "physics", "greybox+vx", "physics+vx",
    /// "greybox+lp", "physics+lp", "greybox+fz" or "physics+fz".
    pub candidate: String,
    /// RMSE of its estimate on the validation samples, in the target's unit, if there was
    /// validation data.
    pub validation_rmse: Option<f64>,
    /// RMSE of its estimate on each held-in log with samples of it, in the target's unit,
    /// where they were given.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub held_in_rmse: Vec<LogRmse>,
    /// What the choice minimised ([`crate::estimators::train`]): with held-in logs the
    /// worst ratio to the best candidate over the validation blocks and each held-in log,
    /// else the validation RMSE.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub score: Option<f64>,
}

/// One trained estimator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainedEstimator {
    /// What it is.
    pub spec: EstimatorSpec,
    /// Its networks, each with its normalisation, input and output names and units (stored in
    /// the file exactly as [`crate::nn::Model::to_json`] writes a single network). The estimate
    /// is their mean: one network when the best restart was kept, every restart for an ensemble
    /// ([`super::train::RestartUse`]). All share the normalisation (fitted on the same data).
    #[serde(with = "model_json")]
    pub networks: Vec<Model>,
    /// The samples it was trained on.
    pub dataset: DatasetReport,
    /// How training ended.
    pub training: TrainingSummary,
    /// Where its training inputs lie, in the networks' normalised input space
    /// ([`crate::nn::envelope`]); absent in files written before it existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub envelope: Option<Envelope>,
    /// A grey-box estimator's physical structure, fitted by least squares on the training
    /// samples ([`super::greybox`]): the estimate is its value (on the raw, unclamped inputs)
    /// plus the networks' mean, which learned the residual. Absent for a plain network.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub physics: Option<super::greybox::LinearPhysics>,
    /// For the physical structure alone (no networks): its input and output channels and the
    /// normalised input space its envelope lives in, which the networks carry otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub channels: Option<EstimatorChannels>,
}

/// The channels of an estimator without networks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstimatorChannels {
    /// Input channels, in the spec's input order.
    pub inputs: Vec<crate::nn::model::Channel>,
    /// The estimated channel.
    pub output: crate::nn::model::Channel,
    /// The `mapminmax` normalisation of the training and validation samples: the space of
    /// the envelope, as a network's normalisation is.
    pub normalization: crate::nn::Normalization,
}

/// What an estimator says about a sample beyond its estimate.
#[derive(Debug, Clone, PartialEq)]
pub struct Assessment {
    /// The estimate: the networks' mean ([`TrainedEstimator::predict`]).
    pub estimate: Vec<f64>,
    /// The standard deviation of the networks' estimates around their mean (population form,
    /// divided by the number of networks), in the estimate's unit; 0 for one network.
    pub spread: Vec<f64>,
    /// The envelope score of each sample's raw inputs ([`Envelope::score`]): at most 1 inside
    /// what the estimator learned; NaN without an envelope.
    pub envelope: Vec<f64>,
}

/// A cascade's direct terms see the inputs unclamped: only its hidden layer's inputs are
/// clamped to the training range, so that beyond it the estimate continues along the
/// network's plane (the point of a cascade) while the tanh units stay where they were fitted.
/// Adds `sum_i wl[i] (u_i - uc_i)` (normalised inputs `u` raw, `uc` clamped), denormalised,
/// to the outputs `out` computed on the clamped inputs; nothing for a plain network.
pub(crate) fn add_unclamped_direct_terms(
    m: &crate::nn::Model,
    norm: &crate::nn::Normalization,
    x: &[f64],
    clamped: &[f64],
    out: &mut [f64],
) -> Result<(), crate::nn::ModelError> {
    let l = m.network.layout();
    if l.skips() == 0 {
        return Ok(());
    }
    let wl = &m.network.params()[l.skip()..l.skip() + l.skips()];
    let data = |e: crate::nn::NormError| crate::nn::ModelError::Data(e.to_string());
    let u = norm.apply_inputs(x).map_err(data)?;
    let uc = norm.apply_inputs(clamped).map_err(data)?;
    let zero = norm.output.reverse(0.0);
    for (s, o) in out.iter_mut().enumerate() {
        let d: f64 = (0..l.inputs)
            .map(|i| wl[i] * (u[s * l.inputs + i] - uc[s * l.inputs + i]))
            .sum();
        if d != 0.0 {
            *o += norm.output.reverse(d) - zero;
        }
    }
    Ok(())
}

impl TrainedEstimator {
    /// What the estimator is: "mlp", "cascade", "greybox" (a physical structure with a plain
    /// network on its residual) or "physics" (the structure alone), the last two with "+vx"
    /// where the estimator reads the speed its structure needs beyond the paper's inputs
    /// ([`super::spec::EstimatorSpec::with_speed`]) and "+lp" where it reads its inputs'
    /// low-passed copies ([`super::spec::EstimatorSpec::with_dynamics`]); the name of its
    /// [`super::spec::Candidate`].
    pub fn structure(&self) -> &'static str {
        let speed = self.spec.has_speed();
        let dynamics = self.spec.has_dynamics();
        let loads = self.spec.has_loads();
        match (&self.physics, self.networks.is_empty()) {
            (Some(_), true) if speed => "physics+vx",
            (Some(_), false) if speed => "greybox+vx",
            (Some(_), true) if dynamics => "physics+lp",
            (Some(_), false) if dynamics => "greybox+lp",
            (Some(_), true) if loads => "physics+fz",
            (Some(_), false) if loads => "greybox+fz",
            (Some(_), true) => "physics",
            (Some(_), false) => "greybox",
            (None, _) => self.spec.arch.name(),
        }
    }

    /// What computes the estimate, in words: "one 2-19-1 MLP", "the mean of 3 2-19-1
    /// cascade MLPs", each with "on the residual of <structure>" for a grey-box estimator, or
    /// "<structure> alone, by least squares".
    pub fn describe(&self) -> String {
        let nets = match self.networks.len() {
            0 => String::new(),
            n => format!(
                "{} {}-{}-1 {}MLP{}",
                if n == 1 {
                    "one".to_string()
                } else {
                    format!("the mean of {n}")
                },
                self.spec.inputs.len(),
                self.spec.hidden,
                if self.spec.arch.is_mlp() {
                    ""
                } else {
                    "cascade "
                },
                if n == 1 { "" } else { "s" }
            ),
        };
        match (&self.physics, nets.is_empty()) {
            (Some(p), true) => format!("{} alone, fitted by least squares", p.describe),
            (Some(p), false) => format!("{} plus {nets} on its residual", p.describe),
            (None, _) => nets,
        }
    }

    /// The input channels (names and units), in input order.
    pub fn input_channels(&self) -> &[crate::nn::model::Channel] {
        match (self.networks.first(), &self.channels) {
            (Some(m), _) => &m.inputs,
            (None, Some(c)) => &c.inputs,
            (None, None) => &[],
        }
    }

    /// The `mapminmax` normalisation the estimator was trained in (every network's, or the
    /// structure's channels' for the structure alone): the envelope's space.
    pub fn normalization(&self) -> Option<&crate::nn::Normalization> {
        match (self.networks.first(), &self.channels) {
            (Some(m), _) => m.normalization.as_ref(),
            (None, Some(c)) => Some(&c.normalization),
            (None, None) => None,
        }
    }

    /// The estimate for sample-major raw inputs: the mean of its networks' outputs, each input
    /// first clamped to the range it had in training (the normalisation's `[min, max]`).
    /// Outside the data it was fitted on, a tanh network's output is an extrapolation with no
    /// physics behind it: on the double lane change at 80 km/h on a wet road, where the car
    /// spins and the driver's steering goes far beyond any angle in the dry training runs, it
    /// sent the lateral-force estimates to 7 times the true force (mean error 716 %); clamped,
    /// 191 % (measured before the robustness conditions moved to 60 km/h). On the dry test manoeuvres clamping changes no metric.
    /// Inside the training range this is the plain network (or the plain mean).
    pub fn predict(&self, x: &[f64]) -> Result<Vec<f64>, crate::nn::ModelError> {
        Ok(self.members(x)?.0)
    }

    /// Each network's estimate (clamped inputs, as [`Self::predict`]) and their mean.
    fn members(&self, x: &[f64]) -> Result<(Vec<f64>, Vec<Vec<f64>>), crate::nn::ModelError> {
        let mut outs = Vec::with_capacity(self.networks.len());
        for m in &self.networks {
            let out = match &m.normalization {
                Some(norm) if !norm.inputs.is_empty() => {
                    let ni = norm.inputs.len();
                    let clamped: Vec<f64> = x
                        .iter()
                        .enumerate()
                        .map(|(k, v)| {
                            let r = &norm.inputs[k % ni];
                            v.clamp(r.min, r.max)
                        })
                        .collect();
                    let mut out = m.predict(&clamped)?;
                    add_unclamped_direct_terms(m, norm, x, &clamped, &mut out)?;
                    out
                }
                _ => m.predict(x)?,
            };
            outs.push(out);
        }
        if let Some(p) = &self.physics {
            let base = p.values(x, self.spec.inputs.len());
            if outs.is_empty() {
                // The structure alone.
                outs.push(base);
            } else {
                for o in &mut outs {
                    o.iter_mut().zip(&base).for_each(|(v, b)| *v += b);
                }
            }
        }
        let k = outs.len() as f64;
        let mut mean = vec![0.0; outs.first().map_or(0, Vec::len)];
        for o in &outs {
            mean.iter_mut().zip(o).for_each(|(a, b)| *a += b);
        }
        mean.iter_mut().for_each(|v| *v /= k);
        Ok((mean, outs))
    }

    /// The estimate with the ensemble's spread and the envelope score of every sample of the
    /// sample-major raw inputs `x`.
    pub fn assess(&self, x: &[f64]) -> Result<Assessment, crate::nn::ModelError> {
        let (estimate, outs) = self.members(x)?;
        let k = outs.len() as f64;
        let spread = (0..estimate.len())
            .map(|r| {
                let m = estimate[r];
                (outs.iter().map(|o| (o[r] - m) * (o[r] - m)).sum::<f64>() / k).sqrt()
            })
            .collect();
        let ni = self.spec.inputs.len().max(1);
        let envelope = match (&self.envelope, self.input_channels().is_empty()) {
            (Some(env), false) => x
                .chunks_exact(ni)
                .map(|row| match self.normalization() {
                    Some(norm) if norm.inputs.len() == ni => {
                        let u: Vec<f64> = row
                            .iter()
                            .zip(&norm.inputs)
                            .map(|(v, r)| r.apply(*v))
                            .collect();
                        env.score(&u)
                    }
                    _ => env.score(row),
                })
                .collect(),
            _ => vec![f64::NAN; x.len() / ni],
        };
        Ok(Assessment {
            estimate,
            spread,
            envelope,
        })
    }

    /// The unit of the estimate (the networks' output unit, or the structure's).
    pub fn unit(&self) -> &str {
        match (self.networks.first(), &self.channels) {
            (Some(m), _) => m.output.unit.as_str(),
            (None, Some(c)) => c.output.unit.as_str(),
            (None, None) => "",
        }
    }

    /// Whether one of its inputs is another estimator's output at run time.
    pub fn is_chained(&self) -> bool {
        self.spec
            .inputs
            .iter()
            .any(|f| f.run_time_estimator().is_some())
    }
}

/// A model file that cannot be used, or a log it cannot run on.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IntegratedError {
    /// Not JSON, or not an integrated-estimator document.
    #[error("{label} is not an integrated-estimator file: {reason}. Train one with `vestim train-estimators`")]
    Parse {
        /// The file.
        label: String,
        /// What the parser said.
        reason: String,
    },
    /// A `format` other than [`FORMAT`].
    #[error("{label} has format \"{found}\", expected \"{FORMAT}\" (a single network's file is for `vestim predict`)")]
    Format {
        /// The file.
        label: String,
        /// Its format field.
        found: String,
    },
    /// A version this build does not read.
    #[error("{label} is format version {found}; this vestim reads version {VERSION}. Retrain with this vestim")]
    Version {
        /// The file.
        label: String,
        /// Its version.
        found: u32,
    },
    /// Something inconsistent inside.
    #[error("{label}: estimator {estimator}: {reason}")]
    Invalid {
        /// The file (or "model" when built in memory).
        label: String,
        /// The estimator.
        estimator: String,
        /// What is wrong.
        reason: String,
    },
    /// A network failed on the data.
    #[error("{label}: estimator {estimator}: {reason}")]
    Network {
        /// The log.
        label: String,
        /// The estimator.
        estimator: String,
        /// What the network said.
        reason: String,
    },
    /// A shared input cannot be computed from the log.
    #[error(transparent)]
    Feature(#[from] FeatureError),
    /// A shared input has a NaN or infinity.
    #[error("{label}: input {input} is {value} in row {row}; clean or drop that row")]
    NonFinite {
        /// The log.
        label: String,
        /// The input.
        input: String,
        /// Row (0-based).
        row: usize,
        /// The value.
        value: f64,
    },
}

/// Every estimator's output over a whole log, one column per estimator (catalogue order).
#[derive(Debug, Clone, PartialEq)]
pub struct Outputs {
    names: Vec<String>,
    columns: Vec<Vec<f64>>,
    spread: Vec<Vec<f64>>,
    envelope: Vec<Vec<f64>>,
}

impl Outputs {
    /// The output of estimator `name`.
    pub fn get(&self, name: &str) -> Option<&[f64]> {
        let i = self.names.iter().position(|n| n == name)?;
        Some(&self.columns[i])
    }

    /// Estimator names, in order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The ensemble's spread of estimator `name` ([`Assessment::spread`]).
    pub fn spread(&self, name: &str) -> Option<&[f64]> {
        let i = self.names.iter().position(|n| n == name)?;
        Some(&self.spread[i])
    }

    /// The envelope score of estimator `name`'s inputs ([`Assessment::envelope`]).
    pub fn envelope(&self, name: &str) -> Option<&[f64]> {
        let i = self.names.iter().position(|n| n == name)?;
        Some(&self.envelope[i])
    }
}

/// The integrated estimator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IntegratedModel {
    format: String,
    version: u32,
    /// How it was trained.
    pub metadata: TrainingMetadata,
    estimators: Vec<TrainedEstimator>,
}

impl IntegratedModel {
    /// Bundles trained estimators; checks shapes, unique names and the chaining.
    pub fn new(
        estimators: Vec<TrainedEstimator>,
        metadata: TrainingMetadata,
    ) -> Result<Self, IntegratedError> {
        let m = IntegratedModel {
            format: FORMAT.into(),
            version: VERSION,
            metadata,
            estimators,
        };
        m.validate("model")?;
        Ok(m)
    }

    fn validate(&self, label: &str) -> Result<(), IntegratedError> {
        let invalid = |estimator: &str, reason: String| IntegratedError::Invalid {
            label: label.into(),
            estimator: estimator.into(),
            reason,
        };
        for (k, e) in self.estimators.iter().enumerate() {
            let name = &e.spec.name;
            if self.estimators[..k].iter().any(|o| &o.spec.name == name) {
                return Err(invalid(name, "appears twice".into()));
            }
            let names: Vec<String> = e.spec.inputs.iter().map(Feature::name).collect();
            // What a network (or the structure alone) reads and estimates against the spec.
            let check_channels =
                |what: &str,
                 inputs: &[crate::nn::model::Channel],
                 output: &crate::nn::model::Channel| {
                    let got: Vec<&str> = inputs.iter().map(|c| c.name.as_str()).collect();
                    if names != got {
                        return Err(invalid(
                            name,
                            format!(
                                "{what}'s inputs are [{}] but the spec lists [{}]",
                                got.join(", "),
                                names.join(", ")
                            ),
                        ));
                    }
                    if output.name != e.spec.target {
                        return Err(invalid(
                            name,
                            format!(
                                "{what} estimates {} but the spec's target is {}",
                                output.name, e.spec.target
                            ),
                        ));
                    }
                    Ok(())
                };
            if e.networks.is_empty() {
                // The structure alone: it needs its structure and its channels.
                let (Some(_), Some(c)) = (&e.physics, &e.channels) else {
                    return Err(invalid(
                        name,
                        "has no network, and no physical structure with its channels to stand in for one".into(),
                    ));
                };
                check_channels("its structure", &c.inputs, &c.output)?;
                if c.normalization.inputs.len() != names.len() {
                    return Err(invalid(
                        name,
                        format!(
                            "its normalisation has {} inputs but the spec lists {}",
                            c.normalization.inputs.len(),
                            names.len()
                        ),
                    ));
                }
            }
            if e.spec.variable.per_wheel() != e.spec.wheel_index().is_some() {
                return Err(invalid(
                    name,
                    match &e.spec.wheel {
                        Some(w) if e.spec.variable.per_wheel() => {
                            format!("its wheel {w:?} is none of fl, fr, rl, rr")
                        }
                        Some(w) => {
                            format!("it names wheel {w:?}, but its variable is not a wheel's")
                        }
                        None => {
                            "it estimates a wheel's variable but names no wheel (fl, fr, rl or rr)"
                                .into()
                        }
                    },
                ));
            }
            if let Some(env) = &e.envelope {
                env.check(names.len()).map_err(|r| invalid(name, r))?;
            }
            if let Some(p) = &e.physics {
                if let Some(i) = p.terms.iter().flatten().find(|&&i| i >= names.len()) {
                    return Err(invalid(
                        name,
                        format!(
                            "a physical term reads input {i}, but it has {} inputs",
                            names.len()
                        ),
                    ));
                }
                if p.coef.len() != p.terms.len() {
                    return Err(invalid(
                        name,
                        format!(
                            "its physical structure has {} terms but {} coefficients",
                            p.terms.len(),
                            p.coef.len()
                        ),
                    ));
                }
            }
            for (k, m) in e.networks.iter().enumerate() {
                let layout = m.network.layout();
                if layout.inputs != e.spec.inputs.len() {
                    return Err(invalid(
                        name,
                        format!(
                            "network {k} has {} inputs but the spec lists {}",
                            layout.inputs,
                            e.spec.inputs.len()
                        ),
                    ));
                }
                check_channels(&format!("network {k}"), &m.inputs, &m.output)?;
            }
            for f in &e.spec.inputs {
                if let Some(dep) = f.run_time_estimator() {
                    let Some(d) = self.estimators.iter().find(|o| o.spec.name == dep) else {
                        return Err(invalid(
                            name,
                            format!(
                                "input {f} comes from estimator {dep}, which is not in the file"
                            ),
                        ));
                    };
                    if d.is_chained() {
                        return Err(invalid(
                            name,
                            format!("input {f} comes from estimator {dep}, which itself reads another estimator's output; only one level of chaining is supported"),
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    /// Writes the model as pretty JSON text.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a model always serialises")
    }

    /// Reads a model from JSON text; `label` (the file path) names it in errors.
    pub fn from_json(text: &str, label: &str) -> Result<Self, IntegratedError> {
        #[derive(Deserialize)]
        struct Header {
            format: String,
            version: u32,
        }
        let parse = |e: serde_json::Error| IntegratedError::Parse {
            label: label.into(),
            reason: e.to_string(),
        };
        let h: Header = serde_json::from_str(text).map_err(parse)?;
        if h.format != FORMAT {
            return Err(IntegratedError::Format {
                label: label.into(),
                found: h.format,
            });
        }
        if h.version != VERSION {
            return Err(IntegratedError::Version {
                label: label.into(),
                found: h.version,
            });
        }
        let m: IntegratedModel = serde_json::from_str(text).map_err(parse)?;
        m.validate(label)?;
        Ok(m)
    }

    /// The estimators, in catalogue order.
    pub fn estimators(&self) -> &[TrainedEstimator] {
        &self.estimators
    }

    /// The estimators' specs, in catalogue order.
    pub fn specs(&self) -> impl Iterator<Item = &EstimatorSpec> {
        self.estimators.iter().map(|e| &e.spec)
    }

    /// The distinct measured inputs of all networks, each computed once per log (the left
    /// column of the paper's Fig. 8).
    pub fn shared_inputs(&self) -> Vec<Feature> {
        let mut out: Vec<Feature> = Vec::new();
        for f in self.estimators.iter().flat_map(|e| &e.spec.inputs) {
            if f.run_time_estimator().is_none() && !out.contains(f) {
                out.push(f.clone());
            }
        }
        out
    }

    /// Runs every network over every row of `log`.
    pub fn run(&self, log: LabelledLog<'_>, fz: FzSource) -> Result<Outputs, IntegratedError> {
        let mut values: HashMap<String, Vec<f64>> = HashMap::new();
        for f in self.shared_inputs() {
            let v = f.evaluate(log.log, log.label)?;
            if let Some((row, &value)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
                return Err(IntegratedError::NonFinite {
                    label: log.label.into(),
                    input: f.name(),
                    row,
                    value,
                });
            }
            values.insert(f.name(), v);
        }
        if fz == FzSource::Logged {
            for f in self.estimators.iter().flat_map(|e| &e.spec.inputs) {
                if f.run_time_estimator().is_some() && !values.contains_key(&f.name()) {
                    values.insert(f.name(), f.evaluate(log.log, log.label)?);
                }
            }
        }
        let n = log.log.len();
        let mut columns: Vec<Option<Vec<f64>>> = vec![None; self.estimators.len()];
        let mut spread = vec![Vec::new(); self.estimators.len()];
        let mut envelope = vec![Vec::new(); self.estimators.len()];
        // Unchained networks first, then the ones reading their outputs.
        for chained in [false, true] {
            for (k, e) in self.estimators.iter().enumerate() {
                if e.is_chained() != chained {
                    continue;
                }
                let out = {
                    let inputs: Vec<&[f64]> = e
                        .spec
                        .inputs
                        .iter()
                        .map(|f| match (f.run_time_estimator(), fz) {
                            (Some(dep), FzSource::Estimated) => {
                                let d = self
                                    .estimators
                                    .iter()
                                    .position(|o| o.spec.name == dep)
                                    .expect("validated: the estimator exists");
                                columns[d].as_deref().expect("unchained networks ran first")
                            }
                            _ => values[&f.name()].as_slice(),
                        })
                        .collect();
                    let mut x = Vec::with_capacity(n * inputs.len());
                    for r in 0..n {
                        x.extend(inputs.iter().map(|c| c[r]));
                    }
                    e.assess(&x).map_err(|err| IntegratedError::Network {
                        label: log.label.into(),
                        estimator: e.spec.name.clone(),
                        reason: err.to_string(),
                    })?
                };
                columns[k] = Some(out.estimate);
                spread[k] = out.spread;
                envelope[k] = out.envelope;
            }
        }
        Ok(Outputs {
            names: self
                .estimators
                .iter()
                .map(|e| e.spec.name.clone())
                .collect(),
            columns: columns
                .into_iter()
                .map(|c| c.expect("every network ran"))
                .collect(),
            spread,
            envelope,
        })
    }

    /// The integrated estimator on a log: one channel per estimator, named
    /// `<target>_est` with the target's unit, plus `t` (when the log has it) and 0/1 flags
    /// `turning` and `moving` saying where the filtered estimators (Fy; slip and sideslip)
    /// are valid.
    pub fn estimate(&self, log: LabelledLog<'_>) -> Result<Log, IntegratedError> {
        let out = self.run(log, FzSource::Estimated)?;
        let mut infos = Vec::new();
        let mut cols: Vec<Vec<f64>> = Vec::new();
        if let Ok(t) = log.log.column("t") {
            infos.push(ChannelInfo {
                name: "t".into(),
                unit: "s".into(),
                description: "time".into(),
            });
            cols.push(t.to_vec());
        }
        for e in &self.estimators {
            infos.push(ChannelInfo {
                name: format!("{}_est", e.spec.target),
                unit: e.unit().to_string(),
                description: format!(
                    "{} estimated by {} from {}",
                    e.spec.target,
                    e.describe(),
                    e.spec
                        .inputs
                        .iter()
                        .map(|f| f.name())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            });
            cols.push(out.get(&e.spec.name).expect("ran").to_vec());
        }
        for e in &self.estimators {
            let target = &e.spec.target;
            infos.push(ChannelInfo {
                name: format!("{target}_spread"),
                unit: e.unit().to_string(),
                description: format!(
                    "standard deviation of the {} networks' estimates of {target} around their mean (0 for one network or none)",
                    e.networks.len()
                ),
            });
            cols.push(out.spread(&e.spec.name).expect("ran").to_vec());
            infos.push(ChannelInfo {
                name: format!("{target}_envelope"),
                unit: "-".into(),
                description: format!(
                    "distance of the {target} estimator's inputs to its training and validation inputs (normalised input space) over their covering radius: at most 1 on what it learned; NaN for a model file without an envelope"
                ),
            });
            let score = out.envelope(&e.spec.name).expect("ran");
            cols.push(score.to_vec());
            infos.push(ChannelInfo {
                name: format!("{target}_inside"),
                unit: "-".into(),
                description: format!(
                    "1 where the {target} estimator's inputs lie inside its training envelope ({target}_envelope <= {}), else 0",
                    crate::nn::envelope::INSIDE
                ),
            });
            cols.push(
                score
                    .iter()
                    .map(|v| f64::from(u8::from(Envelope::inside(*v))))
                    .collect(),
            );
        }
        let mut flags: Vec<(String, &super::spec::SampleFilter)> = Vec::new();
        for e in &self.estimators {
            let name = match e.spec.filter {
                super::spec::SampleFilter::All => continue,
                super::spec::SampleFilter::Turning { .. } => "turning",
                super::spec::SampleFilter::Moving { .. } => "moving",
            };
            if !flags.iter().any(|(n, _)| n == name) {
                flags.push((name.into(), &e.spec.filter));
            }
        }
        for (name, filter) in flags {
            let channel = filter.channel().expect("filtered");
            let feature = Feature::channel(channel);
            let c = features::column(log.log, channel, &feature, log.label)?;
            infos.push(ChannelInfo {
                name: name.clone(),
                unit: "-".into(),
                description: format!("1 where {}, else 0", filter.describe()),
            });
            cols.push(
                c.iter()
                    .map(|v| f64::from(u8::from(filter.keeps(*v))))
                    .collect(),
            );
        }
        Ok(Log::from_columns(infos, cols).expect("columns of equal length"))
    }
}

/// (De)serialises a [`Model`] as the JSON object [`Model::to_json`] writes, so an integrated
/// file embeds each network in the single-network format.
mod model_json {
    use crate::nn::Model;
    use serde::{
        de::Error as _, ser::Error as _, Deserialize, Deserializer, Serialize, Serializer,
    };
    use std::path::Path;

    pub fn serialize<S: Serializer>(ms: &[Model], s: S) -> Result<S::Ok, S::Error> {
        let vs = ms
            .iter()
            .map(|m| {
                let text = m.to_json().map_err(S::Error::custom)?;
                serde_json::from_str::<serde_json::Value>(&text).map_err(S::Error::custom)
            })
            .collect::<Result<Vec<_>, _>>()?;
        vs.serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Model>, D::Error> {
        let vs = Vec::<serde_json::Value>::deserialize(d)?;
        vs.iter()
            .enumerate()
            .map(|(k, v)| {
                Model::from_json(&v.to_string(), Path::new(&format!("networks[{k}]")))
                    .map_err(D::Error::custom)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimators::train::tests::small_model;

    fn lab(log: &Log) -> LabelledLog<'_> {
        LabelledLog {
            label: "test.csv",
            log,
        }
    }

    #[test]
    fn the_file_round_trips_exactly() {
        let (model, test) = small_model(10);
        let text = model.to_json();
        let back = IntegratedModel::from_json(&text, "m.json").unwrap();
        assert_eq!(back, model);
        let (a, b) = (
            model.run(lab(&test), FzSource::Estimated).unwrap(),
            back.run(lab(&test), FzSource::Estimated).unwrap(),
        );
        assert_eq!(a, b);
    }

    #[test]
    fn the_slip_networks_read_the_fz_networks_outputs() {
        let (model, test) = small_model(10);
        let chained = model.run(lab(&test), FzSource::Estimated).unwrap();
        let logged = model.run(lab(&test), FzSource::Logged).unwrap();
        // Only the chained network's output depends on where Fz comes from.
        for name in ["fz_fl", "yaw_rate", "fy_fr"] {
            assert_eq!(chained.get(name), logged.get(name), "{name}");
        }
        assert_ne!(chained.get("slip_fl"), logged.get("slip_fl"));
        // Feeding the slip network the Fz network's output by hand gives the chained output.
        let slip = model
            .estimators()
            .iter()
            .find(|e| e.spec.name == "slip_fl")
            .unwrap();
        let fz_est = chained.get("fz_fl").unwrap();
        let (vx, om) = (test.column("vx").unwrap(), test.column("omega_fl").unwrap());
        let x: Vec<f64> = (0..test.len())
            .flat_map(|r| [vx[r], om[r], fz_est[r]])
            .collect();
        assert_eq!(slip.predict(&x).unwrap(), chained.get("slip_fl").unwrap());
        let fz_log = test.column("fz_fl").unwrap();
        let x: Vec<f64> = (0..test.len())
            .flat_map(|r| [vx[r], om[r], fz_log[r]])
            .collect();
        assert_eq!(slip.predict(&x).unwrap(), logged.get("slip_fl").unwrap());
    }

    #[test]
    fn estimate_writes_named_channels_with_units_and_validity_flags() {
        let (model, test) = small_model(10);
        let out = model.estimate(lab(&test)).unwrap();
        assert_eq!(out.len(), test.len());
        let names = out.names();
        assert_eq!(names[0], "t");
        for n in [
            "fz_fl_est",
            "slip_fl_est",
            "yaw_rate_est",
            "fy_fr_est",
            "turning",
            "moving",
        ] {
            assert!(names.contains(&n), "{n} missing in {names:?}");
        }
        let unit = |n: &str| {
            out.channels()
                .iter()
                .find(|c| c.name == n)
                .unwrap()
                .unit
                .clone()
        };
        assert_eq!(unit("fz_fl_est"), "N");
        assert_eq!(unit("yaw_rate_est"), "rad/s");
        let turning = out.column("turning").unwrap();
        let d = test.column("delta_sw").unwrap();
        for r in 0..test.len() {
            assert_eq!(
                turning[r] == 1.0,
                d[r].abs() >= crate::estimators::spec::CatalogueConfig::DEFAULT_FY_MIN_STEERING
            );
        }
        // Measured data needs only the inputs: drop every target and estimate again.
        let keep: Vec<_> = test
            .channels()
            .iter()
            .filter(|c| {
                ["t", "ax", "ay", "vx", "delta_sw"].contains(&c.name.as_str())
                    || c.name.starts_with("omega_")
            })
            .cloned()
            .collect();
        let cols = keep
            .iter()
            .map(|c| test.column(&c.name).unwrap().to_vec())
            .collect();
        let inputs_only = Log::from_columns(keep, cols).unwrap();
        assert_eq!(model.estimate(lab(&inputs_only)).unwrap(), out);
    }

    #[test]
    fn a_log_without_an_input_names_it() {
        let (model, test) = small_model(5);
        let keep: Vec<_> = test
            .channels()
            .iter()
            .filter(|c| c.name != "omega_rl")
            .cloned()
            .collect();
        let cols = keep
            .iter()
            .map(|c| test.column(&c.name).unwrap().to_vec())
            .collect();
        let log = Log::from_columns(keep, cols).unwrap();
        let msg = model
            .estimate(LabelledLog {
                label: "drive.csv",
                log: &log,
            })
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("drive.csv") && msg.contains("`omega_rl`"),
            "{msg}"
        );
    }

    /// The plain mean of the networks' outputs (no clamping).
    fn mean_of(e: &TrainedEstimator, x: &[f64]) -> Vec<f64> {
        let outs: Vec<Vec<f64>> = e.networks.iter().map(|m| m.predict(x).unwrap()).collect();
        (0..outs[0].len())
            .map(|i| outs.iter().map(|o| o[i]).sum::<f64>() / outs.len() as f64)
            .collect()
    }

    #[test]
    fn inputs_beyond_the_training_range_are_clamped_to_it() {
        let (model, _) = small_model(10);
        let fz = model
            .estimators()
            .iter()
            .find(|e| e.spec.name == "fz_fl")
            .unwrap();
        let net = &fz.networks[0];
        let r = &net.normalization.as_ref().unwrap().inputs;
        let inside = [0.5 * (r[0].min + r[0].max), r[1].max];
        let beyond = [inside[0], r[1].max + 50.0];
        assert_eq!(fz.predict(&beyond).unwrap(), fz.predict(&inside).unwrap());
        assert_eq!(fz.predict(&inside).unwrap(), mean_of(fz, &inside));
        assert_ne!(mean_of(fz, &beyond), fz.predict(&beyond).unwrap());
    }

    #[test]
    fn damaged_files_are_refused_with_a_reason() {
        let (model, _) = small_model(5);
        let v: serde_json::Value = serde_json::from_str(&model.to_json()).unwrap();
        let edit = |f: &dyn Fn(&mut serde_json::Value)| {
            let mut w = v.clone();
            f(&mut w);
            IntegratedModel::from_json(&w.to_string(), "m.json").unwrap_err()
        };
        assert!(matches!(
            edit(&|w| w["version"] = 99.into()),
            IntegratedError::Version { found: 99, .. }
        ));
        assert!(matches!(
            edit(&|w| w["format"] = "vestim-mlp".into()),
            IntegratedError::Format { .. }
        ));
        // Drop the Fz network the slip network reads.
        let e = edit(&|w| {
            let arr = w["estimators"].as_array_mut().unwrap();
            arr.retain(|e| e["spec"]["name"] != "fz_fl");
        });
        assert!(e.to_string().contains("fz_fl"), "{e}");
        // A network whose inputs disagree with its spec.
        let e = edit(&|w| w["estimators"][0]["spec"]["inputs"][0]["name"] = "az".into());
        assert!(matches!(e, IntegratedError::Invalid { .. }), "{e}");
        // A NaN weight (written as null) is caught by the network loader.
        let e =
            edit(&|w| w["estimators"][0]["networks"][0]["weights"]["b2"] = serde_json::Value::Null);
        assert!(e.to_string().contains("b2"), "{e}");
        assert!(matches!(
            IntegratedModel::from_json("not json", "x.json"),
            Err(IntegratedError::Parse { .. })
        ));
        // A wheel's estimator without its wheel, or with one vestim does not know.
        let fz = v["estimators"]
            .as_array()
            .unwrap()
            .iter()
            .position(|e| e["spec"]["name"] == "fz_fl")
            .unwrap();
        let e = edit(&|w| w["estimators"][fz]["spec"]["wheel"] = serde_json::Value::Null);
        assert!(e.to_string().contains("names no wheel"), "{e}");
        let e = edit(&|w| w["estimators"][fz]["spec"]["wheel"] = "FL".into());
        assert!(
            e.to_string().contains("\"FL\" is none of fl, fr, rl, rr"),
            "{e}"
        );
        // An envelope that cannot score the estimator's inputs.
        assert!(v["estimators"][fz]["envelope"].is_object());
        let e = edit(&|w| w["estimators"][fz]["envelope"]["inputs"] = 0.into());
        assert!(e.to_string().contains("envelope has 0 inputs"), "{e}");
        let e = edit(&|w| w["estimators"][fz]["envelope"]["radius"] = (-1.0).into());
        assert!(e.to_string().contains("radius -1"), "{e}");
        let e = edit(&|w| {
            w["estimators"][fz]["envelope"]["points"]
                .as_array_mut()
                .unwrap()
                .pop();
        });
        assert!(e.to_string().contains("not a whole number"), "{e}");
    }
}
