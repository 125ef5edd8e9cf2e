//! The scan's trainer: every job of a chunk becomes one network in one lock-step batch of
//! [`crate::optim::train::Trainer`] on any [`GradientEngine`] (the CPU reference or the GPU).
//!
//! Each estimator's data goes through the one training workflow ([`crate::training`]):
//! normalised once (MATLAB `mapminmax` to `[-1, 1]`, fitted on the training and validation
//! samples together, [`NormPolicy::Learning`]) and made resident in the engine; a network's
//! initial weights are drawn (Nguyen-Widrow by default) from its job seed alone, so a network
//! trains to the same result whatever else is in its batch. Errors are reported as the RMSE in the target's unit,
//! recomputed in f64 from the kept parameters (the best validation epoch), so CPU and GPU
//! training are judged by the same arithmetic.
//!
//! Finished networks are harvested while the batch still trains: at most every
//! [`EngineTrainer::with_checkpoint`] interval, when some network has stopped since the last
//! harvest, a copy of the trainer is finished and the stopped networks are reported. An
//! interruption reports every network that had stopped; the others are trained again, from
//! their seeds, on the next run.

use super::plan::Job;
use super::run::{ChunkTrainer, TrainEvent};
use super::table::JobOutcome;
use crate::data::TrainingSet;
use crate::engine::{EngineError, GradientEngine};
use crate::nn::{Arch, Init, Mlp};
use crate::optim::train::{StopReason, TrainResult, TrainSettings};
use crate::rng::Rng;
use crate::training::{Event, NormPolicy, Start, Which, WorkflowError, Workspace};
use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::time::Duration;

/// Why the scan trainer cannot start or continue.
#[derive(Debug, thiserror::Error)]
pub enum ScanTrainError {
    /// A dataset that cannot be trained on.
    #[error("scan data of {estimator}: {why}")]
    Data {
        /// The estimator.
        estimator: String,
        /// What is wrong.
        why: String,
    },
    /// A job names an estimator without data.
    #[error("no scan data for estimator {0}; pass its dataset to the trainer")]
    NoData(String),
    /// The engine failed.
    #[error(transparent)]
    Engine(#[from] EngineError),
    /// Normalisation or the trainer refused the data or the batch.
    #[error(transparent)]
    Workflow(#[from] WorkflowError),
}

/// A [`ChunkTrainer`] over a gradient engine; see the module documentation.
pub struct EngineTrainer<'e> {
    engine: &'e mut dyn GradientEngine,
    settings: TrainSettings,
    init: Init,
    arch: Arch,
    checkpoint: Duration,
    workspace: Workspace,
}

impl<'e> EngineTrainer<'e> {
    /// Normalises every dataset and makes it resident in `engine`.
    pub fn new(
        engine: &'e mut dyn GradientEngine,
        datasets: &[TrainingSet],
        settings: TrainSettings,
    ) -> Result<Self, ScanTrainError> {
        if let Some(d) = datasets.iter().find(|d| d.validation.is_empty()) {
            return Err(ScanTrainError::Data {
                estimator: d.name.clone(),
                why: "no validation samples; a scan needs a validation split for early stopping"
                    .into(),
            });
        }
        let workspace = Workspace::new(&mut *engine, datasets.to_vec(), NormPolicy::Learning)
            .map_err(|e| match e {
                WorkflowError::Data { set, why } => ScanTrainError::Data {
                    estimator: set,
                    why,
                },
                other => other.into(),
            })?;
        Ok(Self {
            engine,
            settings,
            init: Init::NguyenWidrow,
            arch: Arch::Mlp,
            checkpoint: Duration::from_secs(30),
            workspace,
        })
    }

    /// Uses `init` for initial weights instead of Nguyen-Widrow.
    pub fn with_init(mut self, init: Init) -> Self {
        self.init = init;
        self
    }

    /// Trains every network as `arch` (plain MLP by default).
    pub fn with_arch(mut self, arch: Arch) -> Self {
        self.arch = arch;
        self
    }

    /// Least time between two harvests of finished networks while a batch trains (zero
    /// harvests after every round in which a network stopped).
    pub fn with_checkpoint(mut self, every: Duration) -> Self {
        self.checkpoint = every;
        self
    }

    /// Everything that changes a scan's numbers, as text for its description: the training
    /// settings, the initialisation, the architecture (`arch`, written for a cascade only, so
    /// that scans of plain networks from before cascades existed still resume), and per
    /// estimator its unit (`unit:NAME`) and the fingerprints of its data (`data:NAME`).
    pub fn settings_text(
        settings: &TrainSettings,
        init: Init,
        arch: Arch,
        datasets: &[TrainingSet],
    ) -> BTreeMap<String, String> {
        let mut s = BTreeMap::new();
        if arch != Arch::Mlp {
            s.insert("arch".into(), arch.name().into());
        }
        s.insert("epochs".into(), settings.epochs().to_string());
        s.insert("goal".into(), format!("{:e}", settings.goal()));
        s.insert("min_grad".into(), format!("{:e}", settings.min_grad()));
        s.insert("max_fail".into(), settings.max_fail().to_string());
        s.insert("init".into(), format!("{init:?}"));
        s.insert(
            "normalisation".into(),
            NormPolicy::Learning.describe().into(),
        );
        for d in datasets {
            s.insert(format!("unit:{}", d.name), d.target.unit.clone());
            s.insert(format!("data:{}", d.name), d.fingerprints());
        }
        s
    }

    /// The error metric's name written in scan descriptions.
    pub const ERROR_METRIC: &'static str = "RMSE";
}

/// A finished network's row of the scan table: its size and its errors in the target's unit.
fn outcome(
    workspace: &Workspace,
    arch: Arch,
    set: usize,
    job: &Job,
    r: &TrainResult,
) -> (usize, JobOutcome) {
    {
        let layout = workspace
            .layout(set, job.key.hidden, arch)
            .expect("validated when the job was built");
        // A network with a non-finite weight (a diverged run) has no error to report.
        let net = Mlp::new(layout, r.params.clone()).ok();
        let rmse = |which| match &net {
            Some(n) => workspace.rmse(set, which, n),
            None => f64::NAN,
        };
        let test_error = workspace
            .samples(set, Which::Test)
            .map(|_| rmse(Which::Test));
        (
            layout.len(),
            JobOutcome {
                train_error: rmse(Which::Train),
                validation_error: rmse(Which::Validation),
                test_error,
                epochs: r.epochs,
                stop_reason: stop_name(r.stop).into(),
            },
        )
    }
}

/// The short name of a stop reason, as written in scan tables.
pub fn stop_name(s: StopReason) -> &'static str {
    match s {
        StopReason::Epochs => "epochs",
        StopReason::Goal => "goal",
        StopReason::MinGrad => "min_grad",
        StopReason::Validation => "validation",
        StopReason::NoProgress => "no_progress",
        StopReason::NonFinite => "non_finite",
        StopReason::Interrupted => "interrupted",
    }
}

impl ChunkTrainer for EngineTrainer<'_> {
    type Error = ScanTrainError;

    fn describe(&self) -> String {
        self.engine.name()
    }

    fn train(
        &mut self,
        jobs: &[Job],
        events: &mut dyn FnMut(TrainEvent) -> ControlFlow<()>,
    ) -> Result<(), ScanTrainError> {
        let mut starts = Vec::with_capacity(jobs.len());
        for job in jobs {
            let set = self
                .workspace
                .find(&job.key.estimator)
                .ok_or_else(|| ScanTrainError::NoData(job.key.estimator.clone()))?;
            self.workspace
                .layout(set, job.key.hidden, self.arch)
                .map_err(|e| ScanTrainError::Data {
                    estimator: job.key.estimator.clone(),
                    why: e.to_string(),
                })?;
            starts.push(Start {
                set,
                hidden: job.key.hidden,
                arch: self.arch,
                init: self.init,
                rng: Rng::seed_from_u64(job.seed),
            });
        }
        let Self {
            engine,
            settings,
            checkpoint,
            workspace,
            ..
        } = self;
        let workspace = &*workspace;
        let mut flow_events = |e: Event<'_>| match e {
            Event::Round(p) => events(TrainEvent::Round {
                round: p.round,
                active: p.active,
            }),
            Event::Finished { index, result } => {
                let (parameters, outcome) = outcome(
                    workspace,
                    starts[index].arch,
                    starts[index].set,
                    &jobs[index],
                    result,
                );
                events(TrainEvent::Finished {
                    index,
                    parameters,
                    outcome,
                })
            }
        };
        workspace.train(
            &mut **engine,
            &starts,
            settings,
            Some(*checkpoint),
            &mut flow_events,
        )?;
        Ok(())
    }
}
