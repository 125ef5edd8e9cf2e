//! The scan's trainer: every job of a chunk becomes one network in one lock-step batch of
//! [`crate::optim::train::Trainer`] on any [`GradientEngine`] (the CPU reference or the GPU).
//!
//! Each estimator's data is normalised once (MATLAB `mapminmax` to `[-1, 1]`, fitted on the
//! training and validation samples together, as MATLAB does before dividing them) and made resident in the engine; a network's initial weights are drawn
//! (Nguyen-Widrow by default) from its job seed alone, so a network trains to the same result
//! whatever else is in its batch. Errors are reported as the RMSE in the target's unit,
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
use crate::engine::{EngineError, GradientEngine, Samples, SamplesError, SamplesId};
use crate::nn::{Init, Layout, Mlp, Normalization};
use crate::optim::train::{StopReason, TrainJob, TrainResult, TrainSettings, Trainer};
use crate::rng::Rng;
use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::time::{Duration, Instant};

/// One estimator's samples for a scan, in physical units, sample-major.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanDataset {
    /// Estimator name (the plan's).
    pub name: String,
    /// Inputs per sample.
    pub inputs: usize,
    /// Training inputs.
    pub train_x: Vec<f64>,
    /// Training targets.
    pub train_y: Vec<f64>,
    /// Validation inputs (early stopping).
    pub val_x: Vec<f64>,
    /// Validation targets.
    pub val_y: Vec<f64>,
    /// Test inputs and targets (a manoeuvre never trained on), if any.
    pub test: Option<(Vec<f64>, Vec<f64>)>,
    /// The target's unit, for the error label.
    pub unit: String,
}

impl ScanDataset {
    /// Fingerprints of the training, validation and test samples (FNV-1a of the values, as in
    /// the model files), for the scan's description: a resumed scan must see the same data.
    pub fn fingerprints(&self) -> String {
        let fp = crate::nn::model::fingerprint;
        let test = match &self.test {
            Some((x, y)) => fp(self.inputs, x, y),
            None => "none".into(),
        };
        format!(
            "train {} validation {} test {}",
            fp(self.inputs, &self.train_x, &self.train_y),
            fp(self.inputs, &self.val_x, &self.val_y),
            test
        )
    }
}

/// Why a scan dataset cannot be built from a log.
#[derive(Debug, thiserror::Error)]
pub enum ScanDataError {
    /// A channel the log does not have.
    #[error(transparent)]
    Log(#[from] crate::log::LogError),
    /// The validation split failed.
    #[error("validation split of {name}: {source}")]
    Split {
        /// The dataset.
        name: String,
        /// Why.
        #[source]
        source: crate::data::split::SplitError,
    },
    /// No inputs, or too many.
    #[error("{name}: a network takes 1 to {max} inputs, got {got}")]
    Inputs {
        /// The dataset.
        name: String,
        /// Inputs given.
        got: usize,
        /// The maximum.
        max: usize,
    },
}

impl ScanDataset {
    /// A dataset from any log (a simulated one, or a CSV a user brings): `inputs` and
    /// `target` are channel names; training and validation samples come from `train` by the
    /// block split `split` ([`crate::data::split`]); `test`, if given, is judged whole.
    pub fn from_logs(
        name: &str,
        train: &crate::log::Log,
        test: Option<&crate::log::Log>,
        inputs: &[&str],
        target: &str,
        split: &crate::data::split::SplitSpec,
    ) -> Result<Self, ScanDataError> {
        if inputs.is_empty() || inputs.len() > crate::nn::layout::MAX_INPUTS {
            return Err(ScanDataError::Inputs {
                name: name.into(),
                got: inputs.len(),
                max: crate::nn::layout::MAX_INPUTS,
            });
        }
        let columns = |log: &crate::log::Log| -> Result<(Vec<f64>, Vec<f64>), ScanDataError> {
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
            crate::data::split::split(y.len(), split).map_err(|source| ScanDataError::Split {
                name: name.into(),
                source,
            })?;
        let ni = inputs.len();
        let pick = |rows: &[usize]| -> (Vec<f64>, Vec<f64>) {
            let xs = rows
                .iter()
                .flat_map(|&r| x[r * ni..(r + 1) * ni].iter().copied())
                .collect();
            (xs, rows.iter().map(|&r| y[r]).collect())
        };
        let (train_x, train_y) = pick(&s.train());
        let (val_x, val_y) = pick(&s.validation());
        let unit = train
            .channels()
            .iter()
            .find(|c| c.name == target)
            .map(|c| c.unit.clone())
            .unwrap_or_default();
        Ok(Self {
            name: name.into(),
            inputs: ni,
            train_x,
            train_y,
            val_x,
            val_y,
            test: test.map(columns).transpose()?,
            unit,
        })
    }
}

impl ScanDataset {
    /// An estimator's dataset as [`crate::estimators::train`] trains it: its inputs and target
    /// from the training manoeuvres, filtered, trimmed and split into training and validation
    /// blocks ([`crate::data::dataset::build`]), and its test samples from `test` (filtered
    /// alone: test manoeuvres are never trimmed or split).
    pub fn for_estimator(
        spec: &crate::estimators::spec::EstimatorSpec,
        train: &[crate::data::dataset::LabelledLog<'_>],
        test: Option<crate::data::dataset::LabelledLog<'_>>,
        cfg: &crate::data::dataset::DatasetConfig,
    ) -> Result<Self, crate::data::dataset::DatasetError> {
        let d = crate::data::dataset::build(spec, train, cfg)?;
        let test = match test {
            Some(t) => {
                let ex = crate::data::dataset::extract(spec, t)?;
                Some((ex.sample_major(), ex.target))
            }
            None => None,
        };
        Ok(Self {
            name: spec.name.clone(),
            inputs: d.inputs,
            train_x: d.train_x,
            train_y: d.train_y,
            val_x: d.val_x,
            val_y: d.val_y,
            test,
            unit: d.target_unit,
        })
    }
}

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
    /// The trainer refused the batch.
    #[error(transparent)]
    Train(#[from] crate::optim::train::TrainError),
}

struct Prepared {
    inputs: usize,
    norm: Normalization,
    train: SamplesId,
    validation: SamplesId,
    /// Normalised inputs and raw targets of the training, validation and test sets.
    sets: [(Vec<f64>, Vec<f64>); 2],
    test: Option<(Vec<f64>, Vec<f64>)>,
}

/// A [`ChunkTrainer`] over a gradient engine; see the module documentation.
pub struct EngineTrainer<'e> {
    engine: &'e mut dyn GradientEngine,
    settings: TrainSettings,
    init: Init,
    checkpoint: Duration,
    data: BTreeMap<String, Prepared>,
}

impl<'e> EngineTrainer<'e> {
    /// Normalises every dataset and makes it resident in `engine`.
    pub fn new(
        engine: &'e mut dyn GradientEngine,
        datasets: &[ScanDataset],
        settings: TrainSettings,
    ) -> Result<Self, ScanTrainError> {
        let mut data = BTreeMap::new();
        for d in datasets {
            let bad = |why: String| ScanTrainError::Data {
                estimator: d.name.clone(),
                why,
            };
            if d.val_y.is_empty() {
                return Err(bad(
                    "no validation samples; a scan needs a validation split for early stopping"
                        .into(),
                ));
            }
            // MATLAB's convention (and `estimators::train`'s): mapminmax is fitted on all the
            // data the network learns from, training and validation together.
            let all_x: Vec<f64> = d.train_x.iter().chain(&d.val_x).copied().collect();
            let all_y: Vec<f64> = d.train_y.iter().chain(&d.val_y).copied().collect();
            let norm =
                Normalization::fit(d.inputs, &all_x, &all_y).map_err(|e| bad(e.to_string()))?;
            let normed = |x: &[f64], y: &[f64], what: &str| {
                if x.len() != d.inputs * y.len() {
                    return Err(bad(format!(
                        "{what}: {} input values for {} samples of {} inputs",
                        x.len(),
                        y.len(),
                        d.inputs
                    )));
                }
                let xn = norm
                    .apply_inputs(x)
                    .map_err(|e| bad(format!("{what}: {e}")))?;
                Ok((xn, y.to_vec()))
            };
            let train = normed(&d.train_x, &d.train_y, "training set")?;
            let val = normed(&d.val_x, &d.val_y, "validation set")?;
            let test = match &d.test {
                Some((x, y)) => Some(normed(x, y, "test set")?),
                None => None,
            };
            let samples = |(x, y): &(Vec<f64>, Vec<f64>), what: &str| {
                Samples::new(d.inputs, x.clone(), norm.apply_output(y))
                    .map_err(|e: SamplesError| bad(format!("{what}: {e}")))
            };
            let train_id = engine.add_samples(&samples(&train, "training set")?)?;
            let val_id = engine.add_samples(&samples(&val, "validation set")?)?;
            data.insert(
                d.name.clone(),
                Prepared {
                    inputs: d.inputs,
                    norm,
                    train: train_id,
                    validation: val_id,
                    sets: [train, val],
                    test,
                },
            );
        }
        Ok(Self {
            engine,
            settings,
            init: Init::NguyenWidrow,
            checkpoint: Duration::from_secs(30),
            data,
        })
    }

    /// Uses `init` for initial weights instead of Nguyen-Widrow.
    pub fn with_init(mut self, init: Init) -> Self {
        self.init = init;
        self
    }

    /// Least time between two harvests of finished networks while a batch trains (zero
    /// harvests after every round in which a network stopped).
    pub fn with_checkpoint(mut self, every: Duration) -> Self {
        self.checkpoint = every;
        self
    }

    /// Everything that changes a scan's numbers, as text for its description: the training
    /// settings, the initialisation, and per estimator its unit (`unit:NAME`) and the
    /// fingerprints of its data (`data:NAME`).
    pub fn settings_text(
        settings: &TrainSettings,
        init: Init,
        datasets: &[ScanDataset],
    ) -> BTreeMap<String, String> {
        let mut s = BTreeMap::new();
        s.insert("epochs".into(), settings.epochs().to_string());
        s.insert("goal".into(), format!("{:e}", settings.goal()));
        s.insert("min_grad".into(), format!("{:e}", settings.min_grad()));
        s.insert("max_fail".into(), settings.max_fail().to_string());
        s.insert("init".into(), format!("{init:?}"));
        s.insert(
            "normalisation".into(),
            "mapminmax to [-1, 1], fitted on training and validation".into(),
        );
        for d in datasets {
            s.insert(format!("unit:{}", d.name), d.unit.clone());
            s.insert(format!("data:{}", d.name), d.fingerprints());
        }
        s
    }

    /// The error metric's name written in scan descriptions.
    pub const ERROR_METRIC: &'static str = "RMSE";

    fn outcome(&self, job: &Job, r: &TrainResult) -> (usize, JobOutcome) {
        let p = &self.data[&job.key.estimator];
        let layout =
            Layout::new(p.inputs, job.key.hidden).expect("validated when the job was built");
        // A network with a non-finite weight (a diverged run) has no error to report.
        let net = Mlp::new(layout, r.params.clone()).ok();
        let rmse = |(x, y): &(Vec<f64>, Vec<f64>)| -> f64 {
            let Some(out) = net.as_ref().and_then(|n| n.outputs(x).ok()) else {
                return f64::NAN;
            };
            let se: f64 = out
                .iter()
                .zip(y)
                .map(|(&o, &t)| {
                    let e = p.norm.output.reverse(o) - t;
                    e * e
                })
                .sum();
            (se / y.len() as f64).sqrt()
        };
        (
            layout.len(),
            JobOutcome {
                train_error: rmse(&p.sets[0]),
                validation_error: rmse(&p.sets[1]),
                test_error: p.test.as_ref().map(rmse),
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
        let mut batch = Vec::with_capacity(jobs.len());
        for job in jobs {
            let p = self
                .data
                .get(&job.key.estimator)
                .ok_or_else(|| ScanTrainError::NoData(job.key.estimator.clone()))?;
            let layout =
                Layout::new(p.inputs, job.key.hidden).map_err(|e| ScanTrainError::Data {
                    estimator: job.key.estimator.clone(),
                    why: e.to_string(),
                })?;
            let params = self.init.draw(&layout, &mut Rng::seed_from_u64(job.seed));
            batch.push(TrainJob {
                layout,
                params,
                train: p.train,
                validation: Some(p.validation),
            });
        }
        let mut trainer = Trainer::new(batch, &self.settings)?;
        let mut reported = vec![false; jobs.len()];
        let mut last_harvest = Instant::now();
        // Reports the networks of `results` that stopped on their own and were not reported.
        let report = |this: &Self,
                      results: &[TrainResult],
                      reported: &mut [bool],
                      events: &mut dyn FnMut(TrainEvent) -> ControlFlow<()>|
         -> ControlFlow<()> {
            let mut flow = ControlFlow::Continue(());
            for (k, r) in results.iter().enumerate() {
                if reported[k] || r.stop == StopReason::Interrupted {
                    continue;
                }
                reported[k] = true;
                let (parameters, outcome) = this.outcome(&jobs[k], r);
                if events(TrainEvent::Finished {
                    index: k,
                    parameters,
                    outcome,
                })
                .is_break()
                {
                    flow = ControlFlow::Break(());
                }
            }
            flow
        };
        loop {
            let active = trainer.round(&mut *self.engine)?;
            if active == 0 {
                break;
            }
            let progress = trainer.progress();
            let stopped_unreported = progress
                .networks
                .iter()
                .zip(&reported)
                .any(|(n, r)| n.stop.is_some() && !r);
            let mut flow = events(TrainEvent::Round {
                round: progress.round,
                active: progress.active,
            });
            if flow.is_continue()
                && stopped_unreported
                && progress.active > 0
                && last_harvest.elapsed() >= self.checkpoint
            {
                let results = trainer.clone().finish();
                flow = report(self, &results, &mut reported, events);
                last_harvest = Instant::now();
            }
            if flow.is_break() {
                let results = trainer.finish();
                let _ = report(self, &results, &mut reported, events);
                return Ok(());
            }
        }
        let results = trainer.finish();
        let _ = report(self, &results, &mut reported, events);
        Ok(())
    }
}
