//! From raw columns to a saved-ready [`Model`]: normalise, split, initialise, train, test.
//!
//! This is the paper's workflow for one estimator, as MATLAB's `train` runs it for a
//! `feedforwardnet` with `trainbfg`: `mapminmax` on inputs and output, `dividerand` into
//! training, validation and test parts (70/15/15 by default), Nguyen-Widrow initial weights,
//! BFGS until a stopping rule fires, the best-validation weights kept. Every random draw comes
//! from the seed: the split from stream 0 of [`Rng::for_stream`], the initial weights from
//! stream 1.

use super::line_search::SettingError;
use super::train::{self, Progress, TrainError, TrainJob, TrainResult, TrainSettings};
use crate::engine::{EngineError, GradientEngine, Request, Samples, SamplesError};
use crate::nn::model::{fingerprint, Channel, Model, ModelError, TrainingInfo};
use crate::nn::{Init, Layout, LayoutError, Mlp, NormError, Normalization};
use crate::rng::Rng;

/// Shares of the samples for training, validation and test (MATLAB's `dividerand` ratios).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Division {
    train: f64,
    validation: f64,
    test: f64,
}

impl Default for Division {
    /// 70% training, 15% validation, 15% test (MATLAB's defaults).
    fn default() -> Self {
        Self {
            train: 0.7,
            validation: 0.15,
            test: 0.15,
        }
    }
}

impl Division {
    /// Ratios (not necessarily summing to 1; they are normalised), each finite and `>= 0`,
    /// with a positive training share.
    pub fn new(train: f64, validation: f64, test: f64) -> Result<Self, SettingError> {
        for (name, v) in [
            ("train ratio", train),
            ("validation ratio", validation),
            ("test ratio", test),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(SettingError::new(name, v, "a finite value >= 0"));
            }
        }
        if train <= 0.0 {
            return Err(SettingError::new("train ratio", train, "a value > 0"));
        }
        Ok(Self {
            train,
            validation,
            test,
        })
    }

    /// Everything for training: no early stopping, no test set.
    pub fn all_training() -> Self {
        Self {
            train: 1.0,
            validation: 0.0,
            test: 0.0,
        }
    }

    /// Sample counts `[train, validation, test]` for `n` samples, rounded as `dividerand`
    /// does (validation and test rounded, training the rest), keeping at least one training
    /// sample.
    pub fn counts(&self, n: usize) -> [usize; 3] {
        let total = self.train + self.validation + self.test;
        let mut val = (self.validation / total * n as f64).round() as usize;
        let mut test = (self.test / total * n as f64).round() as usize;
        while val + test >= n && val + test > 0 {
            if test >= val && test > 0 {
                test -= 1;
            } else {
                val -= 1;
            }
        }
        [n - val - test, val, test]
    }
}

/// Sample indices of the three parts.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Split {
    /// Training samples.
    pub train: Vec<usize>,
    /// Validation samples.
    pub validation: Vec<usize>,
    /// Test samples.
    pub test: Vec<usize>,
}

/// A random division of `0..n` (MATLAB `dividerand`): a seeded permutation cut by
/// [`Division::counts`]; each part is sorted.
pub fn divide_random(n: usize, division: &Division, rng: &mut Rng) -> Split {
    let [nt, nv, _] = division.counts(n);
    let mut idx: Vec<usize> = (0..n).collect();
    rng.shuffle(&mut idx);
    let mut test = idx.split_off(nt + nv);
    let mut validation = idx.split_off(nt);
    let mut train = idx;
    train.sort_unstable();
    validation.sort_unstable();
    test.sort_unstable();
    Split {
        train,
        validation,
        test,
    }
}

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
            seed: 0,
            init: Init::NguyenWidrow,
            division: Division::default(),
            normalize: true,
            train: TrainSettings::default(),
        })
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
    /// Normalisation impossible.
    #[error(transparent)]
    Norm(#[from] NormError),
    /// Training failed.
    #[error(transparent)]
    Train(#[from] TrainError),
    /// The engine failed.
    #[error(transparent)]
    Engine(#[from] EngineError),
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
    let layout = Layout::new(ni, settings.hidden)?;
    // Checks shape and finiteness of the raw data with sample numbers in the messages.
    Samples::new(ni, data.x.to_vec(), data.y.to_vec())?;
    let normalization = if settings.normalize {
        Some(Normalization::fit(ni, data.x, data.y)?)
    } else {
        None
    };
    let (x, y) = match &normalization {
        Some(n) => (n.apply_inputs(data.x)?, n.apply_output(data.y)),
        None => (data.x.to_vec(), data.y.to_vec()),
    };
    let split = divide_random(
        data.y.len(),
        &settings.division,
        &mut Rng::for_stream(settings.seed, 0),
    );
    let subset = |idx: &[usize]| -> Result<Option<Samples>, SamplesError> {
        if idx.is_empty() {
            return Ok(None);
        }
        let xs = idx
            .iter()
            .flat_map(|&k| x[k * ni..(k + 1) * ni].iter().copied())
            .collect();
        let ys = idx.iter().map(|&k| y[k]).collect();
        Samples::new(ni, xs, ys).map(Some)
    };
    let train_set =
        subset(&split.train)?.ok_or_else(|| FitError::Data("no training samples".into()))?;
    let train_id = engine.add_samples(&train_set)?;
    let validation_id = match subset(&split.validation)? {
        Some(s) => Some(engine.add_samples(&s)?),
        None => None,
    };
    let test_id = match subset(&split.test)? {
        Some(s) => Some(engine.add_samples(&s)?),
        None => None,
    };
    let params = settings
        .init
        .draw(&layout, &mut Rng::for_stream(settings.seed, 1));
    let job = TrainJob {
        layout,
        params,
        train: train_id,
        validation: validation_id,
    };
    let result = train::train(engine, vec![job], &settings.train, progress)?
        .pop()
        .expect("one result per job");
    let test_loss = match test_id {
        Some(id) => Some(
            engine.evaluate(&[Request {
                layout,
                samples: id,
                params: &result.params,
                gradient: false,
            }])?[0]
                .loss,
        ),
        None => None,
    };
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
    let model = Model::new(
        data.inputs.to_vec(),
        data.output.clone(),
        normalization,
        Mlp::new(layout, result.params.clone()).map_err(ModelError::from)?,
        Some(info),
    )?;
    Ok(Fitted {
        model,
        result,
        test_loss,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_follow_dividerand_and_keep_a_training_sample() {
        let d = Division::default();
        assert_eq!(d.counts(100), [70, 15, 15]);
        // 0.15 * 10 = 1.5 rounds to 2 for validation and test alike.
        assert_eq!(d.counts(10), [6, 2, 2]);
        for n in 1..40 {
            let c = d.counts(n);
            assert_eq!(c.iter().sum::<usize>(), n);
            assert!(c[0] >= 1);
        }
        assert_eq!(Division::all_training().counts(9), [9, 0, 0]);
        assert!(Division::new(0.0, 0.5, 0.5).is_err());
        assert!(Division::new(1.0, -0.1, 0.0).is_err());
    }

    #[test]
    fn the_split_is_a_seeded_partition() {
        let s = divide_random(50, &Division::default(), &mut Rng::seed_from_u64(3));
        let mut all: Vec<usize> = s
            .train
            .iter()
            .chain(&s.validation)
            .chain(&s.test)
            .copied()
            .collect();
        all.sort_unstable();
        assert_eq!(all, (0..50).collect::<Vec<_>>());
        assert_eq!(
            s,
            divide_random(50, &Division::default(), &mut Rng::seed_from_u64(3))
        );
        assert_ne!(
            s,
            divide_random(50, &Division::default(), &mut Rng::seed_from_u64(4))
        );
    }
}
