//! The one carrier of a network's data on its way to training: named input and target
//! channels with their units, and the training, validation and test samples in physical units.
//!
//! Every way of training (`vestim train` on a table, the estimator catalogue, hidden-size
//! scans) builds a [`TrainingSet`] and hands it to [`crate::training`]; how the samples were
//! chosen (a random division, time blocks of manoeuvres, a separate test log) stays with the
//! caller.

use crate::data::split::SplitSpec;
use crate::log::Log;
use crate::nn::layout::MAX_INPUTS;
use crate::nn::model::{fingerprint, Channel};

/// Samples of one part of a data set, sample-major: `x` holds `inputs` values per sample.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Part {
    /// Inputs, sample after sample.
    pub x: Vec<f64>,
    /// Targets, one per sample.
    pub y: Vec<f64>,
}

impl Part {
    /// A part from sample-major inputs and targets.
    pub fn new(x: Vec<f64>, y: Vec<f64>) -> Self {
        Self { x, y }
    }

    /// The samples of sample-major `x`, `y` (with `inputs` values per sample) at `rows`.
    pub fn gather(inputs: usize, x: &[f64], y: &[f64], rows: &[usize]) -> Self {
        Self {
            x: rows
                .iter()
                .flat_map(|&r| x[r * inputs..(r + 1) * inputs].iter().copied())
                .collect(),
            y: rows.iter().map(|&r| y[r]).collect(),
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.y.len()
    }

    /// Whether the part has no sample.
    pub fn is_empty(&self) -> bool {
        self.y.is_empty()
    }
}

/// A network's data: what it reads and estimates, and its samples (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingSet {
    /// Name of the network (an estimator's, or the target's).
    pub name: String,
    /// Input channels, in network input order, with their units.
    pub inputs: Vec<Channel>,
    /// The target channel and its unit.
    pub target: Channel,
    /// Samples the optimiser fits.
    pub train: Part,
    /// Samples that stop training early (may be empty).
    pub validation: Part,
    /// Samples never trained on, judged after training (may be empty).
    pub test: Part,
}

impl TrainingSet {
    /// Inputs per sample.
    pub fn width(&self) -> usize {
        self.inputs.len()
    }

    /// Training and validation samples together (what the `mapminmax` normalisation of the
    /// catalogue and the scans is fitted on), training first.
    pub fn learning_samples(&self) -> Part {
        self.joined(&[&self.train, &self.validation])
    }

    /// Every sample, training, validation then test.
    pub fn all_samples(&self) -> Part {
        self.joined(&[&self.train, &self.validation, &self.test])
    }

    fn joined(&self, parts: &[&Part]) -> Part {
        Part {
            x: parts.iter().flat_map(|p| p.x.iter().copied()).collect(),
            y: parts.iter().flat_map(|p| p.y.iter().copied()).collect(),
        }
    }

    /// Fingerprints of the training, validation and test samples (FNV-1a of the values, as in
    /// the model files): a resumed scan must see the same data.
    pub fn fingerprints(&self) -> String {
        let fp = |p: &Part| fingerprint(self.width(), &p.x, &p.y);
        let test = if self.test.is_empty() {
            "none".into()
        } else {
            fp(&self.test)
        };
        format!(
            "train {} validation {} test {}",
            fp(&self.train),
            fp(&self.validation),
            test
        )
    }
}

/// Why a training set cannot be built from logs.
#[derive(Debug, thiserror::Error)]
pub enum FromLogsError {
    /// A channel the log does not have.
    #[error(transparent)]
    Log(#[from] crate::log::LogError),
    /// The validation split failed.
    #[error("validation split of {name}: {source}")]
    Split {
        /// The set.
        name: String,
        /// Why.
        #[source]
        source: crate::data::split::SplitError,
    },
    /// No inputs, or too many.
    #[error("{name}: a network takes 1 to {max} inputs, got {got}")]
    Inputs {
        /// The set.
        name: String,
        /// Inputs given.
        got: usize,
        /// The maximum.
        max: usize,
    },
}

impl TrainingSet {
    /// A set from any log (a simulated one, or a CSV a user brings): `inputs` and `target` are
    /// channel names; training and validation samples come from `train` by the block split
    /// `split` ([`crate::data::split`]); `test`, if given, is judged whole. Units come from the
    /// logs' headers (empty when a header gives none).
    pub fn from_logs(
        name: &str,
        train: &Log,
        test: Option<&Log>,
        inputs: &[&str],
        target: &str,
        split: &SplitSpec,
    ) -> Result<Self, FromLogsError> {
        if inputs.is_empty() || inputs.len() > MAX_INPUTS {
            return Err(FromLogsError::Inputs {
                name: name.into(),
                got: inputs.len(),
                max: MAX_INPUTS,
            });
        }
        let columns = |log: &Log| -> Result<(Vec<f64>, Vec<f64>), FromLogsError> {
            let cols = inputs
                .iter()
                .map(|c| log.column(c))
                .collect::<Result<Vec<_>, _>>()?;
            let y = log.column(target)?.to_vec();
            let x = (0..y.len())
                .flat_map(|n| cols.iter().map(move |c| c[n]))
                .collect();
            Ok((x, y))
        };
        let (x, y) = columns(train)?;
        let s =
            crate::data::split::split(y.len(), split).map_err(|source| FromLogsError::Split {
                name: name.into(),
                source,
            })?;
        let ni = inputs.len();
        let channel = |c: &str| Channel {
            name: c.into(),
            unit: train
                .channels()
                .iter()
                .find(|i| i.name == c)
                .map(|i| i.unit.clone())
                .unwrap_or_default(),
        };
        let test = match test {
            Some(log) => {
                let (x, y) = columns(log)?;
                Part::new(x, y)
            }
            None => Part::default(),
        };
        Ok(Self {
            name: name.into(),
            inputs: inputs.iter().map(|c| channel(c)).collect(),
            target: channel(target),
            train: Part::gather(ni, &x, &y, &s.train()),
            validation: Part::gather(ni, &x, &y, &s.validation()),
            test,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gather_picks_whole_samples_and_the_joins_keep_the_order() {
        let x = [0.0, 10.0, 1.0, 11.0, 2.0, 12.0];
        let y = [100.0, 101.0, 102.0];
        let p = Part::gather(2, &x, &y, &[2, 0]);
        assert_eq!(p.x, vec![2.0, 12.0, 0.0, 10.0]);
        assert_eq!(p.y, vec![102.0, 100.0]);
        let ch = |n: &str| Channel {
            name: n.into(),
            unit: String::new(),
        };
        let set = TrainingSet {
            name: "y".into(),
            inputs: vec![ch("a"), ch("b")],
            target: ch("y"),
            train: p.clone(),
            validation: Part::gather(2, &x, &y, &[1]),
            test: Part::default(),
        };
        assert_eq!(set.learning_samples().y, vec![102.0, 100.0, 101.0]);
        assert_eq!(set.all_samples(), set.learning_samples());
        assert!(set.fingerprints().ends_with("test none"));
    }
}
