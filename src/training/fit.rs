//! `vestim train`: one network from raw columns to a saved-ready [`Model`]: normalise, split,
//! initialise, train, test.
//!
//! This is the paper's workflow for one estimator, as MATLAB's `train` runs it for a
//! `feedforwardnet` with `trainbfg`: `mapminmax` on inputs and output (fitted on every sample,
//! [`NormPolicy::All`]), `dividerand` into training, validation and test parts (70/15/15 by
//! default, [`crate::data::divide`]), Nguyen-Widrow initial weights, BFGS until a stopping
//! rule fires, the best-validation weights kept. Every random draw comes from the seed: the
//! split from stream 0 of [`Rng::for_stream`], the initial weights from stream 1.

use super::{NormPolicy, Start, WorkflowError, Workspace};
use crate::data::divide::{divide_random, Division};
use crate::data::{Part, TrainingSet};
use crate::engine::{GradientEngine, Samples, SamplesError};
use crate::nn::model::{fingerprint, Channel, Model, ModelError, TrainingInfo};
use crate::nn::{Arch, Init, Layout, LayoutError, Mlp};
use crate::optim::train::{Progress, TrainResult, TrainSettings};
use crate::rng::Rng;
use crate::setting::SettingError;
use std::ops::ControlFlow;

/// Raw data for one estimator: sample-major inputs and targets with their channels.
#[derive(Debug, Clone, Copy)]
pub struct Data<'a> {
    /// Input channels, in network input order.
    pub inputs: &'a [Channel],
    /// The target channel.
    pub output: &'a Channel,
    /// Inputs, `inputs.len()` values per sample.
    pub x: &'a [f64],
    /// Targets.
    pub y: &'a [f64],
}

/// Settings of [`fit`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitSettings {
    hidden: usize,
    arch: Arch,
    seed: u64,
    init: Init,
    division: Division,
    normalize: bool,
    train: TrainSettings,
}

impl FitSettings {
    /// A network with `hidden` tanh units (`1..=MAX_HIDDEN`), seed 0, Nguyen-Widrow weights,
    /// the 70/15/15 division, normalisation, trainbfg's stopping rules.
    pub fn new(hidden: usize) -> Result<Self, LayoutError> {
        Layout::new(1, hidden)?;
        Ok(Self {
            hidden,
            arch: Arch::Mlp,
            seed: 0,
            init: Init::NguyenWidrow,
            division: Division::default(),
            normalize: true,
            train: TrainSettings::default(),
        })
    }

    /// The architecture: the paper's plain MLP (the default) or a cascade.
    pub fn with_arch(mut self, arch: Arch) -> Self {
        self.arch = arch;
        self
    }

    /// Seed of the split and the initial weights.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// Initialisation; a uniform scale must be finite and positive.
    pub fn with_init(mut self, init: Init) -> Result<Self, SettingError> {
        if let Init::Uniform { scale } = init {
            if !(scale > 0.0 && scale.is_finite()) {
                return Err(SettingError::new("init scale", scale, "a finite value > 0"));
            }
        }
        self.init = init;
        Ok(self)
    }

    /// The division into training, validation and test samples.
    pub fn with_division(mut self, division: Division) -> Self {
        self.division = division;
        self
    }

    /// Whether to normalise inputs and output to [-1, 1] (`mapminmax`).
    pub fn with_normalization(mut self, normalize: bool) -> Self {
        self.normalize = normalize;
        self
    }

    /// Stopping rules.
    pub fn with_train(mut self, train: TrainSettings) -> Self {
        self.train = train;
        self
    }

    /// Hidden units.
    pub fn hidden(&self) -> usize {
        self.hidden
    }

    /// The architecture.
    pub fn arch(&self) -> Arch {
        self.arch
    }

    /// The seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }
}

/// Data that cannot be fitted.
#[derive(Debug, thiserror::Error)]
pub enum FitError {
    /// Wrong number of inputs.
    #[error(transparent)]
    Layout(#[from] LayoutError),
    /// Shape or values of the data.
    #[error(transparent)]
    Samples(#[from] SamplesError),
    /// Normalisation, training or the engine failed.
    #[error(transparent)]
    Workflow(#[from] WorkflowError),
    /// The model could not be assembled.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// Other data problems.
    #[error("{0}")]
    Data(String),
}

/// A trained model with its training record.
#[derive(Debug, Clone)]
pub struct Fitted {
    /// The model (normalisation, weights, metadata).
    pub model: Model,
    /// The trainer's record.
    pub result: TrainResult,
    /// Test loss (normalised units) of the kept weights, if there is a test set.
    pub test_loss: Option<f64>,
}

/// Normalises, splits, initialises and trains one network on `data` (see the module docs).
pub fn fit(
    engine: &mut dyn GradientEngine,
    data: &Data<'_>,
    settings: &FitSettings,
    progress: &mut dyn FnMut(&Progress<'_>),
) -> Result<Fitted, FitError> {
    let ni = data.inputs.len();
    let layout = Layout::with_arch(ni, settings.hidden, settings.arch)?;
    // Checks shape and finiteness of the raw data with sample numbers in the messages.
    Samples::new(ni, data.x.to_vec(), data.y.to_vec())?;
    let split = divide_random(
        data.y.len(),
        &settings.division,
        &mut Rng::for_stream(settings.seed, 0),
    );
    if split.train.is_empty() {
        return Err(FitError::Data("no training samples".into()));
    }
    let part = |rows: &[usize]| Part::gather(ni, data.x, data.y, rows);
    let set = TrainingSet {
        name: data.output.name.clone(),
        inputs: data.inputs.to_vec(),
        target: data.output.clone(),
        train: part(&split.train),
        validation: part(&split.validation),
        test: part(&split.test),
    };
    let policy = if settings.normalize {
        NormPolicy::All
    } else {
        NormPolicy::None
    };
    let mut workspace = Workspace::new(engine, vec![set], policy)?;
    let start = Start {
        set: 0,
        hidden: settings.hidden,
        arch: settings.arch,
        init: settings.init,
        rng: Rng::for_stream(settings.seed, 1),
    };
    let result = workspace
        .train(engine, &[start], &settings.train, None, &mut |e| {
            if let super::Event::Round(p) = e {
                progress(p);
            }
            ControlFlow::Continue(())
        })?
        .pop()
        .expect("one result per start");
    let test_loss = workspace.test_loss(engine, 0, layout, &result.params)?;
    let info = TrainingInfo {
        data_fingerprint: fingerprint(ni, data.x, data.y),
        seed: settings.seed,
        init: match settings.init {
            Init::NguyenWidrow => "nguyen-widrow".to_string(),
            Init::Uniform { scale } => format!("uniform({scale})"),
        },
        engine: engine.name(),
        samples: [split.train.len(), split.validation.len(), split.test.len()],
        epochs: result.epochs,
        best_epoch: result.best_epoch,
        evaluations: result.evaluations,
        stop_reason: result.stop.to_string(),
        loss: result.loss.clone(),
        validation_loss: result.validation_loss.clone(),
        test_loss,
    };
    let mlp = Mlp::new(layout, result.params.clone()).map_err(ModelError::from)?;
    let model = workspace.model(0, mlp, Some(info))?;
    Ok(Fitted {
        model,
        result,
        test_loss,
    })
}
