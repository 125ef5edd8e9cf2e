//! Saved models: a trained network with everything needed to apply it to raw data, as
//! versioned JSON.
//!
//! ```json
//! {
//!   "format": "vestim-mlp",
//!   "version": 1,
//!   "inputs": [{ "name": "ax", "unit": "m/s^2" }, { "name": "ay", "unit": "m/s^2" }],
//!   "output": { "name": "fz_fl", "unit": "N" },
//!   "hidden": 19,
//!   "normalization": { "inputs": [{ "min": -9.1, "max": 8.7 }, ...], "output": { ... } },
//!   "weights": { "w1": [[..I values..], ..H rows..], "b1": [..H..], "w2": [..H..], "b2": 0.1 },
//!   "training": { "data_fingerprint": "fnv1a64:...", "seed": 1, "stop_reason": "...", ... }
//! }
//! ```
//!
//! `w1[h][i]` is the weight from input `i` to hidden unit `h` (the [`Layout`] order, written
//! as rows for readability). A cascade network ([`Arch::Cascade`]) has one more field,
//! `"skip": [..I..]`, its direct input-to-output weights; files without it are plain MLPs. `normalization` is absent (`null`) for a network that works on raw
//! values. Loading checks the format name, the version, every shape and that every weight is
//! finite, and says which field is wrong. Files are written through
//! [`crate::fsio::atomic_write`].

use super::layout::{Arch, Layout, LayoutError};
use super::mlp::{Mlp, MlpError};
use super::norm::{NormError, Normalization};
use crate::fsio::{self, WriteError};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Value of the `format` field.
pub const FORMAT: &str = "vestim-mlp";
/// The version this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;

/// A named signal and its unit (`""` when unknown).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Channel {
    /// Column name, e.g. `ax`.
    pub name: String,
    /// Unit, e.g. `m/s^2`.
    #[serde(default)]
    pub unit: String,
}

impl Channel {
    /// A channel.
    pub fn new(name: &str, unit: &str) -> Self {
        Self {
            name: name.to_string(),
            unit: unit.to_string(),
        }
    }
}

/// How a model was trained (informational; not needed to apply it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingInfo {
    /// [`fingerprint`] of the training data (raw inputs and targets of every sample used).
    pub data_fingerprint: String,
    /// Seed of the split and the initial weights.
    pub seed: u64,
    /// Initialisation, e.g. `nguyen-widrow`.
    pub init: String,
    /// Engine that computed the gradients.
    pub engine: String,
    /// Samples in the training, validation and test parts.
    pub samples: [usize; 3],
    /// Epochs (BFGS iterations) run.
    pub epochs: usize,
    /// Epoch whose weights were kept (the best validation epoch when there is a validation set).
    pub best_epoch: usize,
    /// Loss and gradient evaluations of the training set.
    pub evaluations: usize,
    /// Why training stopped, in words.
    pub stop_reason: String,
    /// Training mean squared error (on normalised outputs) after each epoch, epoch 0 first.
    pub loss: Vec<f64>,
    /// Validation mean squared error after each epoch (empty without a validation set).
    pub validation_loss: Vec<f64>,
    /// Test mean squared error of the kept weights, if there was a test set.
    pub test_loss: Option<f64>,
}

/// A trained estimator: a network plus the names, units and normalisation that make it
/// applicable to raw data.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    /// Input channels, in network input order.
    pub inputs: Vec<Channel>,
    /// The estimated channel.
    pub output: Channel,
    /// Normalisation of inputs and output, if the network works on normalised values.
    pub normalization: Option<Normalization>,
    /// The network.
    pub network: Mlp,
    /// Training metadata.
    pub training: Option<TrainingInfo>,
}

/// A model that cannot be built, written or read.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The file cannot be read.
    #[error("cannot read model file {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// Not JSON, or JSON of the wrong structure.
    #[error("{path} is not a valid vestim model file: {source}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The parser's message, with line and column.
        #[source]
        source: serde_json::Error,
    },
    /// JSON, but not a vestim model.
    #[error("{path} is not a vestim model: its \"format\" is {found:?}, expected \"{FORMAT}\"")]
    Format {
        /// The file.
        path: PathBuf,
        /// The format field found (empty when missing).
        found: String,
    },
    /// A model from another version of vestim.
    #[error(
        "{path} is a version {found} model; this vestim reads version {FORMAT_VERSION}. \
         Retrain the model or use the vestim release that wrote it"
    )]
    Version {
        /// The file.
        path: PathBuf,
        /// The version found.
        found: u64,
    },
    /// Arrays whose sizes do not fit together.
    #[error("{path}: {what}")]
    Shape {
        /// The file (empty for an in-memory model).
        path: PathBuf,
        /// Which field is wrong and how.
        what: String,
    },
    /// A weight or normalisation value that is NaN, infinite or missing (`null`).
    #[error("{path}: {field} is NaN, infinite or null; the model file is damaged, retrain it")]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// The field, e.g. `weights.w1[3][1]`.
        field: String,
    },
    /// Bad shape.
    #[error("{path}: {source}")]
    Layout {
        /// The file.
        path: PathBuf,
        /// The shape error.
        #[source]
        source: LayoutError,
    },
    /// Bad normalisation.
    #[error("{path}: {source}")]
    Norm {
        /// The file.
        path: PathBuf,
        /// The normalisation error.
        #[source]
        source: NormError,
    },
    /// Bad network.
    #[error(transparent)]
    Mlp(#[from] MlpError),
    /// Data that does not fit the model.
    #[error("{0}")]
    Data(String),
    /// The file cannot be written.
    #[error(transparent)]
    Write(#[from] WriteError),
}

#[derive(Deserialize)]
struct Header {
    format: Option<String>,
    version: Option<serde_json::Value>,
}

#[derive(Serialize, Deserialize)]
struct File {
    format: String,
    version: u32,
    inputs: Vec<Channel>,
    output: Channel,
    hidden: usize,
    normalization: Option<NormFile>,
    weights: Weights,
    training: Option<TrainingInfo>,
}

#[derive(Serialize, Deserialize)]
struct Range {
    min: Option<f64>,
    max: Option<f64>,
}

#[derive(Serialize, Deserialize)]
struct NormFile {
    inputs: Vec<Range>,
    output: Range,
}

#[derive(Serialize, Deserialize)]
struct Weights {
    w1: Vec<Vec<Option<f64>>>,
    b1: Vec<Option<f64>>,
    w2: Vec<Option<f64>>,
    b2: Option<f64>,
    /// A cascade's direct input-to-output weights (one per input); absent for a plain MLP.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    skip: Option<Vec<Option<f64>>>,
}

impl Model {
    /// A model; checks that names, normalisation and network agree in their input counts.
    pub fn new(
        inputs: Vec<Channel>,
        output: Channel,
        normalization: Option<Normalization>,
        network: Mlp,
        training: Option<TrainingInfo>,
    ) -> Result<Self, ModelError> {
        let m = Self {
            inputs,
            output,
            normalization,
            network,
            training,
        };
        m.check(Path::new(""))?;
        Ok(m)
    }

    fn check(&self, path: &Path) -> Result<(), ModelError> {
        let ni = self.network.layout().inputs;
        let shape = |what: String| ModelError::Shape {
            path: path.to_path_buf(),
            what,
        };
        if self.inputs.len() != ni {
            return Err(shape(format!(
                "{} input names for a network with {ni} inputs",
                self.inputs.len()
            )));
        }
        if let Some(n) = &self.normalization {
            if n.inputs.len() != ni {
                return Err(shape(format!(
                    "normalization has {} input ranges for a network with {ni} inputs",
                    n.inputs.len()
                )));
            }
            let norm = |source| ModelError::Norm {
                path: path.to_path_buf(),
                source,
            };
            for (i, r) in n.inputs.iter().enumerate() {
                r.validate(&format!("input {i}")).map_err(norm)?;
            }
            n.output.validate("the output").map_err(norm)?;
        }
        Ok(())
    }

    /// The estimate for sample-major raw inputs (`inputs.len()` values per sample).
    pub fn predict(&self, x: &[f64]) -> Result<Vec<f64>, ModelError> {
        let ni = self.inputs.len();
        if !x.len().is_multiple_of(ni) {
            return Err(ModelError::Data(format!(
                "{} input values do not make whole samples of {ni} inputs",
                x.len()
            )));
        }
        match &self.normalization {
            None => Ok(self.network.outputs(x)?),
            Some(n) => {
                let u = n
                    .apply_inputs(x)
                    .map_err(|e| ModelError::Data(e.to_string()))?;
                Ok(n.reverse_output(&self.network.outputs(&u)?))
            }
        }
    }

    /// The model as pretty-printed JSON (see the module docs).
    pub fn to_json(&self) -> Result<String, ModelError> {
        let layout = self.network.layout();
        let p = self.network.params();
        if let Some(k) = p.iter().position(|v| !v.is_finite()) {
            return Err(ModelError::NonFinite {
                path: PathBuf::new(),
                field: format!("parameter {k}"),
            });
        }
        let some = |v: &[f64]| v.iter().map(|&x| Some(x)).collect::<Vec<_>>();
        let range = |m: &super::norm::MinMax| Range {
            min: Some(m.min),
            max: Some(m.max),
        };
        let file = File {
            format: FORMAT.to_string(),
            version: FORMAT_VERSION,
            inputs: self.inputs.clone(),
            output: self.output.clone(),
            hidden: layout.hidden,
            normalization: self.normalization.as_ref().map(|n| NormFile {
                inputs: n.inputs.iter().map(range).collect(),
                output: range(&n.output),
            }),
            weights: Weights {
                w1: p[..layout.b1()]
                    .chunks_exact(layout.inputs)
                    .map(some)
                    .collect(),
                b1: some(&p[layout.b1()..layout.w2()]),
                w2: some(&p[layout.w2()..layout.b2()]),
                b2: Some(p[layout.b2()]),
                skip: (layout.arch == Arch::Cascade).then(|| some(&p[layout.skip()..])),
            },
            training: self.training.clone(),
        };
        serde_json::to_string_pretty(&file).map_err(|source| ModelError::Json {
            path: PathBuf::new(),
            source,
        })
    }

    /// Parses a model from JSON text; `path` names its origin in errors.
    pub fn from_json(text: &str, path: &Path) -> Result<Self, ModelError> {
        let p = || path.to_path_buf();
        let header: Header =
            serde_json::from_str(text).map_err(|source| ModelError::Json { path: p(), source })?;
        let found = header.format.unwrap_or_default();
        if found != FORMAT {
            return Err(ModelError::Format { path: p(), found });
        }
        match header.version.as_ref().and_then(|v| v.as_u64()) {
            Some(v) if v == u64::from(FORMAT_VERSION) => {}
            Some(v) => {
                return Err(ModelError::Version {
                    path: p(),
                    found: v,
                })
            }
            None => {
                return Err(ModelError::Shape {
                    path: p(),
                    what: match &header.version {
                        None => format!(
                            "\"version\" is missing; a model file has \"version\": {FORMAT_VERSION}"
                        ),
                        Some(v) => format!(
                            "\"version\" must be the whole number {FORMAT_VERSION}, found {v}"
                        ),
                    },
                })
            }
        }
        let file: File =
            serde_json::from_str(text).map_err(|source| ModelError::Json { path: p(), source })?;
        let ni = file.inputs.len();
        let nh = file.hidden;
        let w = &file.weights;
        let arch = if w.skip.is_some() {
            Arch::Cascade
        } else {
            Arch::Mlp
        };
        let layout = Layout::with_arch(ni, nh, arch)
            .map_err(|source| ModelError::Layout { path: p(), source })?;
        let shape = |what: String| ModelError::Shape { path: p(), what };
        if let Some(skip) = &w.skip {
            if skip.len() != ni {
                return Err(shape(format!(
                    "weights.skip has {} values, expected one per input ({ni})",
                    skip.len()
                )));
            }
        }
        if w.w1.len() != nh {
            return Err(shape(format!(
                "weights.w1 has {} rows, expected one per hidden unit ({nh})",
                w.w1.len()
            )));
        }
        if let Some((h, row)) = w.w1.iter().enumerate().find(|(_, r)| r.len() != ni) {
            return Err(shape(format!(
                "weights.w1[{h}] has {} values, expected one per input ({ni})",
                row.len()
            )));
        }
        for (name, v) in [("b1", &w.b1), ("w2", &w.w2)] {
            if v.len() != nh {
                return Err(shape(format!(
                    "weights.{name} has {} values, expected {nh}",
                    v.len()
                )));
            }
        }
        let finite = |v: Option<f64>, field: String| match v {
            Some(x) if x.is_finite() => Ok(x),
            _ => Err(ModelError::NonFinite { path: p(), field }),
        };
        let mut params = Vec::with_capacity(layout.len());
        for (h, row) in w.w1.iter().enumerate() {
            for (i, &v) in row.iter().enumerate() {
                params.push(finite(v, format!("weights.w1[{h}][{i}]"))?);
            }
        }
        for (name, v) in [("b1", &w.b1), ("w2", &w.w2)] {
            for (h, &x) in v.iter().enumerate() {
                params.push(finite(x, format!("weights.{name}[{h}]"))?);
            }
        }
        params.push(finite(w.b2, "weights.b2".to_string())?);
        for (i, &x) in w.skip.iter().flatten().enumerate() {
            params.push(finite(x, format!("weights.skip[{i}]"))?);
        }
        let normalization = match &file.normalization {
            None => None,
            Some(n) => {
                if n.inputs.len() != ni {
                    return Err(shape(format!(
                        "normalization.inputs has {} ranges, expected one per input ({ni})",
                        n.inputs.len()
                    )));
                }
                let range = |r: &Range, field: &str| -> Result<super::norm::MinMax, ModelError> {
                    Ok(super::norm::MinMax {
                        min: finite(r.min, format!("{field}.min"))?,
                        max: finite(r.max, format!("{field}.max"))?,
                    })
                };
                let inputs = n
                    .inputs
                    .iter()
                    .enumerate()
                    .map(|(i, r)| range(r, &format!("normalization.inputs[{i}]")))
                    .collect::<Result<Vec<_>, _>>()?;
                Some(Normalization {
                    inputs,
                    output: range(&n.output, "normalization.output")?,
                })
            }
        };
        let model = Self {
            inputs: file.inputs,
            output: file.output,
            normalization,
            network: Mlp::new(layout, params)?,
            training: file.training,
        };
        model.check(path)?;
        Ok(model)
    }

    /// Writes the model to `path` atomically.
    pub fn save(&self, path: &Path) -> Result<(), ModelError> {
        let text = self.to_json()?;
        fsio::atomic_write_bytes(path, text.as_bytes())?;
        Ok(())
    }

    /// Reads and checks a model file.
    pub fn load(path: &Path) -> Result<Self, ModelError> {
        let text = std::fs::read_to_string(path).map_err(|source| ModelError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_json(&text, path)
    }
}

/// A fingerprint of a data set (64-bit FNV-1a over the input count, the sample count and the
/// bits of every value; Fowler, Noll and Vo), written `fnv1a64:<16 hex digits>`: two runs on
/// the same data have the same fingerprint, a changed value changes it.
pub fn fingerprint(inputs: usize, x: &[f64], y: &[f64]) -> String {
    const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0100_0000_01b3;
    let mut h = OFFSET;
    let mut feed = |word: u64| {
        for b in word.to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(PRIME);
        }
    };
    feed(inputs as u64);
    feed(y.len() as u64);
    for v in x.iter().chain(y) {
        feed(v.to_bits());
    }
    format!("fnv1a64:{h:016x}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::norm::MinMax;

    fn sample_model() -> Model {
        let layout = Layout::new(2, 3).unwrap();
        let params: Vec<f64> = (0..layout.len())
            .map(|k| (k as f64 * 0.37).sin() / 3.0)
            .collect();
        Model::new(
            vec![Channel::new("ax", "m/s^2"), Channel::new("ay", "")],
            Channel {
                name: "fz_fl".into(),
                unit: "N".into(),
            },
            Some(Normalization {
                inputs: vec![
                    MinMax {
                        min: -8.0,
                        max: 9.0,
                    },
                    MinMax { min: 2.0, max: 2.0 },
                ],
                output: MinMax {
                    min: 1000.0,
                    max: 6000.0,
                },
            }),
            Mlp::new(layout, params).unwrap(),
            None,
        )
        .unwrap()
    }

    #[test]
    fn json_round_trip_is_exact() {
        let m = sample_model();
        let back = Model::from_json(&m.to_json().unwrap(), Path::new("m.json")).unwrap();
        assert_eq!(back, m);
    }

    #[test]
    fn predict_applies_normalisation_both_ways() {
        let m = sample_model();
        let x = [1.0, 2.0, -3.0, 2.0];
        let n = m.normalization.as_ref().unwrap();
        let pred = m.predict(&x).unwrap();
        for (k, row) in x.chunks(2).enumerate() {
            let u = [n.inputs[0].apply(row[0]), n.inputs[1].apply(row[1])];
            let expected = n.output.reverse(m.network.output(&u).unwrap());
            assert_eq!(pred[k], expected);
        }
        assert!(m.predict(&[1.0, 2.0, 3.0]).is_err());
    }

    #[test]
    fn fingerprints_see_every_value() {
        let a = fingerprint(1, &[1.0, 2.0], &[3.0, 4.0]);
        assert_eq!(a, fingerprint(1, &[1.0, 2.0], &[3.0, 4.0]));
        assert_ne!(a, fingerprint(1, &[1.0, 2.0], &[3.0, 4.000_000_1]));
        assert_ne!(a, fingerprint(2, &[1.0, 2.0], &[3.0]));
        assert!(a.starts_with("fnv1a64:") && a.len() == 8 + 16);
    }
}
