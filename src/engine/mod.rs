//! Gradient engines: evaluate the mean-squared-error loss of many networks, and its gradient,
//! in one call.
//!
//! The optimiser never knows which engine it talks to, and an engine never knows the optimiser:
//! the only contract is [`GradientEngine`]. Two implementations exist: the f64 CPU reference
//! ([`cpu`]) and the f32 wgpu engine (`gpu`, with the `gpu` feature), which must agree with it.
//!
//! The loss of a network with parameters `p` (laid out as in [`crate::nn::layout`]) on a sample
//! set `(x_n, y_n)`, `n = 1..N`, is the mean squared error
//!
//! ```text
//! L(p) = (1/N) sum_n (net_p(x_n) - y_n)^2
//! ```
//!
//! and the gradient is `dL/dp` in the same layout as `p`.

pub mod cpu;
pub mod fallback;
#[cfg(feature = "gpu")]
pub mod gpu;
pub mod select;

pub use fallback::FallbackEngine;
#[cfg(feature = "gpu")]
pub use gpu::GpuEngine;
pub use select::{open_engine, Backend, OpenedEngine};

use crate::nn::Layout;

/// Handle of a sample set made resident in an engine by [`GradientEngine::add_samples`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SamplesId(pub usize);

/// A set of training samples: `n` inputs vectors of `inputs` values each and one target each.
///
/// The values are whatever the network sees (usually already normalised to [-1, 1]); an engine
/// applies no scaling of its own.
#[derive(Debug, Clone, PartialEq)]
pub struct Samples {
    inputs: usize,
    x: Vec<f64>,
    y: Vec<f64>,
}

/// A sample set that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SamplesError {
    /// No samples at all.
    #[error("a sample set needs at least one sample")]
    Empty,
    /// Zero inputs per sample.
    #[error("a sample needs at least one input")]
    NoInputs,
    /// `x.len()` is not `inputs * y.len()`.
    #[error("{x_len} input values do not make {n} samples of {inputs} inputs")]
    Shape {
        x_len: usize,
        n: usize,
        inputs: usize,
    },
    /// A NaN or infinite value.
    #[error("sample {sample} has a non-finite {what}; clean or drop that row before training")]
    NonFinite { sample: usize, what: &'static str },
}

impl Samples {
    /// Samples from sample-major inputs `x` (`x[n * inputs + i]`) and targets `y`.
    pub fn new(inputs: usize, x: Vec<f64>, y: Vec<f64>) -> Result<Self, SamplesError> {
        if inputs == 0 {
            return Err(SamplesError::NoInputs);
        }
        if y.is_empty() {
            return Err(SamplesError::Empty);
        }
        if x.len() != inputs * y.len() {
            return Err(SamplesError::Shape {
                x_len: x.len(),
                n: y.len(),
                inputs,
            });
        }
        if let Some(k) = x.iter().position(|v| !v.is_finite()) {
            return Err(SamplesError::NonFinite {
                sample: k / inputs,
                what: "input",
            });
        }
        if let Some(n) = y.iter().position(|v| !v.is_finite()) {
            return Err(SamplesError::NonFinite {
                sample: n,
                what: "target",
            });
        }
        Ok(Self { inputs, x, y })
    }

    /// Inputs per sample.
    pub fn inputs(&self) -> usize {
        self.inputs
    }

    /// Number of samples `N`.
    pub fn len(&self) -> usize {
        self.y.len()
    }

    /// Never true for a constructed set.
    pub fn is_empty(&self) -> bool {
        self.y.is_empty()
    }

    /// All inputs, sample-major.
    pub fn x(&self) -> &[f64] {
        &self.x
    }

    /// Inputs of sample `n`.
    pub fn x_row(&self, n: usize) -> &[f64] {
        &self.x[n * self.inputs..(n + 1) * self.inputs]
    }

    /// All targets.
    pub fn y(&self) -> &[f64] {
        &self.y
    }
}

/// One network to evaluate in a batch.
#[derive(Debug, Clone, Copy)]
pub struct Request<'a> {
    /// The network's shape; `layout.inputs` must equal the sample set's inputs.
    pub layout: Layout,
    /// Which resident sample set to evaluate on.
    pub samples: SamplesId,
    /// Parameters, `layout.len()` values.
    pub params: &'a [f64],
    /// Whether the gradient is wanted (`false`: loss only, e.g. a line-search trial).
    pub gradient: bool,
}

/// Loss and (when requested) gradient of one [`Request`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Evaluation {
    /// Mean squared error.
    pub loss: f64,
    /// `dL/dp` in parameter layout, or empty when the request asked for the loss only.
    pub gradient: Vec<f64>,
}

/// Why an engine could not evaluate a batch.
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    /// A request names a sample set this engine does not hold.
    #[error(
        "request {request} names sample set {samples:?}, which was never added to this engine"
    )]
    UnknownSamples { request: usize, samples: SamplesId },
    /// Inputs of network and samples differ.
    #[error("request {request}: the network has {network} inputs but its samples have {samples}")]
    InputMismatch {
        request: usize,
        network: usize,
        samples: usize,
    },
    /// Parameter vector of the wrong length.
    #[error("request {request}: expected {expected} parameters for {layout:?}, got {got}")]
    ParamLength {
        request: usize,
        layout: Layout,
        expected: usize,
        got: usize,
    },
    /// The device failed (lost, out of memory, validation); the caller may fall back to the CPU.
    #[error("the GPU failed: {0}. Re-run with `--backend cpu` to train on the CPU engine")]
    Device(String),
    /// Anything an engine reports that is not one of the above.
    #[error("{0}")]
    Other(String),
}

/// Evaluates loss and gradient for a batch of networks.
///
/// Implementations must be deterministic: the same requests give bit-identical results.
pub trait GradientEngine {
    /// A short human-readable name ("cpu (2 threads)", "gpu: NVIDIA H100", ...).
    fn name(&self) -> String;

    /// Makes a sample set resident (uploaded once) and returns its handle.
    fn add_samples(&mut self, samples: &Samples) -> Result<SamplesId, EngineError>;

    /// Evaluates every request; the result has one [`Evaluation`] per request, in order.
    fn evaluate(&mut self, requests: &[Request<'_>]) -> Result<Vec<Evaluation>, EngineError>;

    /// Batched inference: the outputs of one network (in the units it works in) for the
    /// sample-major inputs `x` (`x[n * I + i]`, as [`Samples::x`]), one per sample.
    ///
    /// The default is the f64 forward pass of [`crate::nn::Mlp::outputs`], which the CPU engine
    /// uses; the GPU engine runs the training kernels' forward pass on the device, in f32.
    fn predict(
        &mut self,
        layout: Layout,
        params: &[f64],
        x: &[f64],
    ) -> Result<Vec<f64>, EngineError> {
        let mlp = crate::nn::Mlp::new(layout, params.to_vec())
            .map_err(|e| EngineError::Other(e.to_string()))?;
        mlp.outputs(x)
            .map_err(|e| EngineError::Other(e.to_string()))
    }
}

/// A saved model applied to raw inputs on `engine`: its normalisation, the engine's
/// [`GradientEngine::predict`], and the output mapped back to the target's unit.
pub fn predict_model(
    engine: &mut dyn GradientEngine,
    model: &crate::nn::Model,
    x: &[f64],
) -> Result<Vec<f64>, EngineError> {
    let layout = model.network.layout();
    if !x.len().is_multiple_of(layout.inputs) {
        return Err(EngineError::Other(format!(
            "{} input values do not make whole samples of {} inputs",
            x.len(),
            layout.inputs
        )));
    }
    let params = model.network.params();
    match &model.normalization {
        None => engine.predict(layout, params, x),
        Some(n) => {
            let u = n
                .apply_inputs(x)
                .map_err(|e| EngineError::Other(e.to_string()))?;
            Ok(n.reverse_output(&engine.predict(layout, params, &u)?))
        }
    }
}

/// Checks a batch against the engine's sample sets (their input counts, by id); engines call this
/// before doing any work so that every engine reports the same errors.
pub fn validate_requests(
    requests: &[Request<'_>],
    inputs_of: impl Fn(SamplesId) -> Option<usize>,
) -> Result<(), EngineError> {
    for (k, r) in requests.iter().enumerate() {
        let inputs = inputs_of(r.samples).ok_or(EngineError::UnknownSamples {
            request: k,
            samples: r.samples,
        })?;
        if inputs != r.layout.inputs {
            return Err(EngineError::InputMismatch {
                request: k,
                network: r.layout.inputs,
                samples: inputs,
            });
        }
        if r.params.len() != r.layout.len() {
            return Err(EngineError::ParamLength {
                request: k,
                layout: r.layout,
                expected: r.layout.len(),
                got: r.params.len(),
            });
        }
    }
    Ok(())
}
