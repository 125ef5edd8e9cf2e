//! Batched network training with MATLAB trainbfg's stopping rules.
//!
//! Each [`TrainJob`] is one network (shape, initial parameters, training samples, optional
//! validation samples) minimising its training mean squared error with [`Bfgs`]; all jobs
//! advance together through the lock-step driver ([`super::batch`]), one engine call per round.
//! An epoch is one BFGS iteration. As in trainbfg (MATLAB Neural Network Toolbox; defaults in
//! [`TrainSettings::default`]) a job stops at the first of
//!
//! - `epochs` iterations ([`StopReason::Epochs`]),
//! - training loss `<= goal` ([`StopReason::Goal`]),
//! - gradient 2-norm `<= min_grad` ([`StopReason::MinGrad`]),
//! - `max_fail` consecutive epochs whose validation loss is above the best so far
//!   ([`StopReason::Validation`]),
//! - no further decrease possible ([`StopReason::NoProgress`], BFGS's repeated line-search
//!   failure),
//!
//! and returns the parameters of the epoch with the lowest validation loss (the last epoch
//! without a validation set). The validation loss of an epoch is evaluated (loss only) in the
//! same engine call as the first line-search trial of the next epoch.
//!
//! The optimiser starts from `H0 = I` and, unlike [`BfgsSettings::default`], does not rescale
//! it to `(y's / y'y) I` after the first step: on the trainer benchmark (BENCHMARKS.md,
//! "Trainer") the rescaled runs needed 25-40% more evaluations to reach the same loss, because
//! the first (steepest-descent) step measures the stiff directions of the network's Hessian and
//! the rescaling shrinks `H0` along all the flat ones. Networks are trained on inputs and
//! outputs normalised to `[-1, 1]`, where the identity has the right scale.
//! [`TrainSettings::with_initial_scaling`] turns the rescaling back on.

use super::batch::{self, Job};
use super::bfgs::{Bfgs, BfgsSettings, BfgsStats, BfgsStatus, BfgsStop};
use super::line_search::{LineSearchSettings, SettingError};
use crate::engine::{EngineError, Evaluation, GradientEngine, Request, SamplesId};
use crate::nn::Layout;

/// Stopping rules and optimiser settings; every setter validates its value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainSettings {
    epochs: usize,
    goal: f64,
    min_grad: f64,
    max_fail: usize,
    bfgs: BfgsSettings,
}

impl Default for TrainSettings {
    /// trainbfg's defaults: 1000 epochs, goal 0, min_grad 1e-6, max_fail 6; the Moré-Thuente
    /// line search with c1 = 1e-4, c2 = 0.9; `H0 = I` without rescaling (see the module docs).
    fn default() -> Self {
        Self {
            epochs: 1000,
            goal: 0.0,
            min_grad: 1e-6,
            max_fail: 6,
            bfgs: BfgsSettings::default().with_initial_scaling(false),
        }
    }
}

impl TrainSettings {
    /// Most epochs (BFGS iterations); 0 evaluates the initial network only.
    pub fn with_epochs(mut self, epochs: usize) -> Self {
        self.epochs = epochs;
        self
    }

    /// Stop when the training loss is at most `goal` (finite, `>= 0`).
    pub fn with_goal(mut self, goal: f64) -> Result<Self, SettingError> {
        if !(goal >= 0.0 && goal.is_finite()) {
            return Err(SettingError::new("goal", goal, "a finite value >= 0"));
        }
        self.goal = goal;
        Ok(self)
    }

    /// Stop when the gradient's 2-norm is at most `min_grad` (finite, `>= 0`).
    pub fn with_min_grad(mut self, min_grad: f64) -> Result<Self, SettingError> {
        if !(min_grad >= 0.0 && min_grad.is_finite()) {
            return Err(SettingError::new(
                "min_grad",
                min_grad,
                "a finite value >= 0",
            ));
        }
        self.min_grad = min_grad;
        Ok(self)
    }

    /// Stop after this many consecutive validation failures (at least 1).
    pub fn with_max_fail(mut self, max_fail: usize) -> Result<Self, SettingError> {
        if max_fail == 0 {
            return Err(SettingError::new("max_fail", max_fail, "at least 1"));
        }
        self.max_fail = max_fail;
        Ok(self)
    }

    /// Line search settings.
    pub fn with_line_search(mut self, ls: LineSearchSettings) -> Self {
        self.bfgs = self.bfgs.with_line_search(ls);
        self
    }

    /// Rescale `H0` to `(y's / y'y) I` before the first BFGS update (off by default; see the
    /// module docs).
    pub fn with_initial_scaling(mut self, on: bool) -> Self {
        self.bfgs = self.bfgs.with_initial_scaling(on);
        self
    }

    /// The epoch limit.
    pub fn epochs(&self) -> usize {
        self.epochs
    }

    /// The loss goal.
    pub fn goal(&self) -> f64 {
        self.goal
    }

    /// The gradient tolerance.
    pub fn min_grad(&self) -> f64 {
        self.min_grad
    }

    /// The validation-failure limit.
    pub fn max_fail(&self) -> usize {
        self.max_fail
    }

    fn bfgs(&self) -> BfgsSettings {
        self.bfgs
            .with_max_iterations(self.epochs)
            .with_gtol(self.min_grad)
            .expect("min_grad was validated by its setter")
    }
}

/// One network to train.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainJob {
    /// Shape.
    pub layout: Layout,
    /// Initial parameters, `layout.len()` values.
    pub params: Vec<f64>,
    /// Training samples (resident in the engine).
    pub train: SamplesId,
    /// Validation samples for early stopping, if any.
    pub validation: Option<SamplesId>,
}

/// Why a job stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StopReason {
    /// The epoch limit.
    Epochs,
    /// The loss goal.
    Goal,
    /// The gradient tolerance.
    MinGrad,
    /// `max_fail` validation failures in a row.
    Validation,
    /// No lower loss can be found along the BFGS or the steepest-descent direction: a minimum
    /// at working precision.
    NoProgress,
    /// The loss or gradient of the initial network is not finite.
    NonFinite,
    /// Stopped from outside before any other reason ([`Trainer::finish`] early).
    Interrupted,
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            StopReason::Epochs => "maximum epoch reached",
            StopReason::Goal => "performance goal met",
            StopReason::MinGrad => "minimum gradient reached",
            StopReason::Validation => "validation stop",
            StopReason::NoProgress => {
                "no further decrease possible (converged at working precision)"
            }
            StopReason::NonFinite => "initial loss or gradient is not finite",
            StopReason::Interrupted => "interrupted",
        })
    }
}

/// The outcome of one job.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainResult {
    /// The kept parameters (best validation epoch, or the last epoch without validation).
    pub params: Vec<f64>,
    /// The epoch they come from.
    pub best_epoch: usize,
    /// Epochs run.
    pub epochs: usize,
    /// Why it stopped.
    pub stop: StopReason,
    /// Training loss after each epoch, epoch 0 (the initial network) first.
    pub loss: Vec<f64>,
    /// Validation loss after each epoch (empty without validation).
    pub validation_loss: Vec<f64>,
    /// Loss-and-gradient evaluations of the training set.
    pub evaluations: usize,
    /// Gradient 2-norm at the last epoch.
    pub gradient_norm: f64,
    /// The optimiser's counters (skipped updates, resets, line-search warnings).
    pub stats: BfgsStats,
}

impl TrainResult {
    /// Training loss of the kept parameters.
    pub fn loss_at_best(&self) -> f64 {
        self.loss.get(self.best_epoch).copied().unwrap_or(f64::NAN)
    }
}

/// A training run that cannot start or continue.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// A job's parameters do not fit its shape.
    #[error("training job {job}: {got} initial parameters for a {inputs}-{hidden}-1 network, which has {expected}")]
    Params {
        /// Job index.
        job: usize,
        /// Inputs.
        inputs: usize,
        /// Hidden units.
        hidden: usize,
        /// Expected count.
        expected: usize,
        /// Given count.
        got: usize,
    },
    /// The engine failed.
    #[error(transparent)]
    Engine(#[from] EngineError),
}

/// What one network is doing, for progress reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NetworkProgress {
    /// Epochs completed.
    pub epoch: usize,
    /// Training loss at the last epoch (NaN before the first evaluation).
    pub loss: f64,
    /// Validation loss of the last validated epoch.
    pub validation_loss: Option<f64>,
    /// Gradient 2-norm at the last epoch.
    pub gradient_norm: f64,
    /// Set once the network stopped.
    pub stop: Option<StopReason>,
}

/// A snapshot after a round.
#[derive(Debug, Clone, Copy)]
pub struct Progress<'a> {
    /// Rounds (engine calls) so far.
    pub round: usize,
    /// Networks still training.
    pub active: usize,
    /// Every network, in job order.
    pub networks: &'a [NetworkProgress],
}

#[derive(Debug, Clone)]
struct Member {
    layout: Layout,
    train: SamplesId,
    validation: Option<SamplesId>,
    goal: f64,
    max_fail: usize,
    bfgs: Bfgs,
    loss: Vec<f64>,
    validation_loss: Vec<f64>,
    best: Option<(f64, usize, Vec<f64>)>,
    fails: usize,
    /// Parameters and epoch waiting for their validation loss.
    pending: Option<(usize, Vec<f64>)>,
    /// A stop decided at an epoch whose validation loss is still to come.
    stop_after_validation: Option<StopReason>,
    stop: Option<StopReason>,
}

impl Member {
    fn wants_training(&self) -> bool {
        self.stop.is_none() && self.stop_after_validation.is_none() && self.bfgs.stopped().is_none()
    }

    fn progress(&self) -> NetworkProgress {
        NetworkProgress {
            epoch: self.loss.len().saturating_sub(1),
            loss: self.loss.last().copied().unwrap_or(f64::NAN),
            validation_loss: self.validation_loss.last().copied(),
            gradient_norm: self.bfgs.gradient_norm(),
            stop: self.stop,
        }
    }

    fn validated(&mut self, epoch: usize, params: Vec<f64>, v: f64) {
        self.validation_loss.push(v);
        let improved = self.best.as_ref().is_none_or(|(b, _, _)| v < *b);
        if improved {
            self.best = Some((v, epoch, params));
            self.fails = 0;
        } else if self.best.as_ref().is_some_and(|(b, _, _)| v > *b) || !v.is_finite() {
            // trainbfg counts a failure when the validation loss rises; an equal loss neither
            // counts nor resets.
            self.fails += 1;
        }
        if self.fails >= self.max_fail {
            self.stop = Some(StopReason::Validation);
        } else if let Some(r) = self.stop_after_validation.take() {
            self.stop = Some(r);
        }
    }

    fn iterated(&mut self) {
        let f = self.bfgs.f();
        self.loss.push(f);
        let epoch = self.loss.len() - 1;
        let reason = if f <= self.goal {
            Some(StopReason::Goal)
        } else {
            match self.bfgs.stopped() {
                None => None,
                Some(BfgsStop::Gradient) => Some(StopReason::MinGrad),
                Some(BfgsStop::MaxIterations) => Some(StopReason::Epochs),
                Some(BfgsStop::LineSearch) => Some(StopReason::NoProgress),
                Some(BfgsStop::NonFiniteStart) => Some(StopReason::NonFinite),
            }
        };
        if self.validation.is_some() {
            self.pending = Some((epoch, self.bfgs.x().to_vec()));
            self.stop_after_validation = reason;
        } else {
            self.stop = reason;
        }
    }

    fn result(self) -> TrainResult {
        let epochs = self.loss.len().saturating_sub(1);
        let (params, best_epoch) = match self.best {
            Some((_, e, p)) => (p, e),
            None => (self.bfgs.x().to_vec(), epochs),
        };
        TrainResult {
            params,
            best_epoch,
            epochs,
            stop: self.stop.unwrap_or(StopReason::Interrupted),
            loss: self.loss,
            validation_loss: self.validation_loss,
            evaluations: self.bfgs.stats().evaluations,
            gradient_norm: self.bfgs.gradient_norm(),
            stats: self.bfgs.stats(),
        }
    }
}

impl Job for Member {
    fn requests<'a>(&'a self, out: &mut Vec<Request<'a>>) {
        if self.stop.is_some() {
            return;
        }
        if let (Some((_, p)), Some(v)) = (&self.pending, self.validation) {
            out.push(Request {
                layout: self.layout,
                samples: v,
                params: p,
                gradient: false,
            });
        }
        if self.wants_training() {
            out.push(Request {
                layout: self.layout,
                samples: self.train,
                params: self.bfgs.point(),
                gradient: true,
            });
        }
    }

    fn receive(&mut self, evaluations: Vec<Evaluation>) {
        let had_training = self.wants_training();
        let mut it = evaluations.into_iter();
        if let Some((epoch, params)) = self.pending.take() {
            let v = it
                .next()
                .expect("the driver returns one evaluation per request")
                .loss;
            self.validated(epoch, params, v);
            if self.stop.is_some() {
                return;
            }
        }
        if had_training {
            let e = it
                .next()
                .expect("the driver returns one evaluation per request");
            let status = self
                .bfgs
                .tell(e.loss, &e.gradient)
                .expect("the driver checked the gradient length");
            match status {
                BfgsStatus::Evaluate => {}
                BfgsStatus::Iterate => self.iterated(),
                BfgsStatus::Stopped(s) => {
                    let reason = match s {
                        BfgsStop::NonFiniteStart => StopReason::NonFinite,
                        _ => StopReason::NoProgress,
                    };
                    if self.loss.is_empty() {
                        self.loss.push(e.loss);
                    }
                    // Any validation of the last epoch was taken above.
                    self.stop = Some(reason);
                }
            }
        }
    }

    fn is_finished(&self) -> bool {
        self.stop.is_some()
    }
}

/// A batch of networks training together, advanced one engine call at a time.
///
/// Use [`train`] to run to the end; drive [`Trainer::round`] yourself to interleave other work
/// (an interrupt check, a switch to another engine after a device failure: a failed round
/// changes nothing and can be repeated).
#[derive(Debug, Clone)]
pub struct Trainer {
    members: Vec<Member>,
    rounds: usize,
    snapshot: Vec<NetworkProgress>,
}

impl Trainer {
    /// A trainer for `jobs`, checking each job's parameter count.
    pub fn new(jobs: Vec<TrainJob>, settings: &TrainSettings) -> Result<Self, TrainError> {
        let bfgs_settings = settings.bfgs();
        let mut members = Vec::with_capacity(jobs.len());
        for (k, job) in jobs.into_iter().enumerate() {
            if job.params.len() != job.layout.len() {
                return Err(TrainError::Params {
                    job: k,
                    inputs: job.layout.inputs,
                    hidden: job.layout.hidden,
                    expected: job.layout.len(),
                    got: job.params.len(),
                });
            }
            let bfgs =
                Bfgs::new(job.params, bfgs_settings).expect("a layout has at least one parameter");
            members.push(Member {
                layout: job.layout,
                train: job.train,
                validation: job.validation,
                goal: settings.goal,
                max_fail: settings.max_fail,
                bfgs,
                loss: Vec::new(),
                validation_loss: Vec::new(),
                best: None,
                fails: 0,
                pending: None,
                stop_after_validation: None,
                stop: None,
            });
        }
        let snapshot = members.iter().map(Member::progress).collect();
        Ok(Self {
            members,
            rounds: 0,
            snapshot,
        })
    }

    /// One engine call for every unfinished network; returns how many took part (0 when all
    /// have finished).
    pub fn round(&mut self, engine: &mut dyn GradientEngine) -> Result<usize, TrainError> {
        let active = batch::round(engine, &mut self.members)?;
        if active > 0 {
            self.rounds += 1;
            for (s, m) in self.snapshot.iter_mut().zip(&self.members) {
                *s = m.progress();
            }
        }
        Ok(active)
    }

    /// Whether every network has stopped.
    pub fn is_finished(&self) -> bool {
        self.members.iter().all(|m| m.stop.is_some())
    }

    /// The state after the last round.
    pub fn progress(&self) -> Progress<'_> {
        Progress {
            round: self.rounds,
            active: self.members.iter().filter(|m| m.stop.is_none()).count(),
            networks: &self.snapshot,
        }
    }

    /// The results, in job order; networks still training end with
    /// [`StopReason::Interrupted`] and their best parameters so far.
    pub fn finish(self) -> Vec<TrainResult> {
        self.members.into_iter().map(Member::result).collect()
    }
}

/// Trains every job to its stop, calling `progress` after each round.
///
/// ```
/// use vestim::engine::{cpu::CpuEngine, GradientEngine, Samples};
/// use vestim::nn::{init, Layout};
/// use vestim::optim::train::{train, TrainJob, TrainSettings};
/// use vestim::rng::Rng;
/// let mut engine = CpuEngine::new();
/// let x: Vec<f64> = (0..50).map(|k| k as f64 / 25.0 - 1.0).collect();
/// let y: Vec<f64> = x.iter().map(|v| (2.0 * v).sin()).collect();
/// let id = engine.add_samples(&Samples::new(1, x, y).unwrap()).unwrap();
/// let layout = Layout::new(1, 5).unwrap();
/// let params = init::nguyen_widrow(&layout, &mut Rng::seed_from_u64(1));
/// let jobs = vec![TrainJob { layout, params, train: id, validation: None }];
/// let results = train(&mut engine, jobs, &TrainSettings::default().with_epochs(200), &mut |_| {})
///     .unwrap();
/// assert!(results[0].loss_at_best() < 1e-4);
/// ```
pub fn train(
    engine: &mut dyn GradientEngine,
    jobs: Vec<TrainJob>,
    settings: &TrainSettings,
    progress: &mut dyn FnMut(&Progress<'_>),
) -> Result<Vec<TrainResult>, TrainError> {
    let mut trainer = Trainer::new(jobs, settings)?;
    while trainer.round(engine)? > 0 {
        progress(&trainer.progress());
    }
    Ok(trainer.finish())
}
