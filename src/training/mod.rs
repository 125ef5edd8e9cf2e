//! The one training workflow: every network vestim trains goes through here.
//!
//! `vestim train` (one network on any table, [`fit`]), the estimator catalogue
//! ([`crate::estimators::train`]) and hidden-size scans ([`crate::experiments::scan`]) differ
//! only in how they choose their samples and their starting points. All three then:
//!
//! 1. hand their data as [`TrainingSet`]s (physical units, named channels) to
//!    [`Workspace::new`], which fits the `mapminmax` normalisation by the [`NormPolicy`] the
//!    caller names, normalises every part and makes the training and validation samples
//!    resident in the [`GradientEngine`];
//! 2. describe each network as a [`Start`] (which set, how many hidden units, which
//!    initialisation from which seeded stream);
//! 3. train every start in one lock-step batch with [`Workspace::train`] (one engine call per
//!    round for the whole batch), optionally reporting networks as they finish;
//! 4. judge the kept weights in physical units ([`Workspace::rmse`]) and turn them into model
//!    files ([`Workspace::model`]).
//!
//! The optimiser ([`crate::optim`]) knows nothing of data sets, normalisation or model files;
//! the data module knows nothing of engines.

pub mod fit;

use crate::data::{Part, TrainingSet};
use crate::engine::{EngineError, GradientEngine, Request, Samples, SamplesError, SamplesId};
use crate::nn::model::{Model, ModelError, TrainingInfo};
use crate::nn::{Arch, Init, Layout, LayoutError, Mlp, NormError, Normalization};
use crate::optim::train::{
    Progress, StopReason, TrainError, TrainJob, TrainResult, TrainSettings, Trainer,
};
use crate::rng::Rng;
use std::ops::ControlFlow;
use std::time::{Duration, Instant};

/// Which samples the `mapminmax` normalisation (inputs and target to `[-1, 1]`) is fitted on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NormPolicy {
    /// None: the network works on raw values.
    None,
    /// Training and validation samples together, the samples the network learns from. The
    /// catalogue and the scans use it: their test samples are other manoeuvres, which the
    /// network must not have seen in any form.
    Learning,
    /// Every sample, test included: MATLAB's `train` normalises the whole table before
    /// `dividerand` cuts it, and `vestim train` does the same.
    All,
}

impl NormPolicy {
    /// A sentence for descriptions and reports.
    pub fn describe(self) -> &'static str {
        match self {
            NormPolicy::None => "none (raw values)",
            NormPolicy::Learning => "mapminmax to [-1, 1], fitted on training and validation",
            NormPolicy::All => "mapminmax to [-1, 1], fitted on every sample",
        }
    }
}

/// One part of a set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Which {
    /// The training samples.
    Train,
    /// The validation samples.
    Validation,
    /// The test samples.
    Test,
}

impl Which {
    fn index(self) -> usize {
        match self {
            Which::Train => 0,
            Which::Validation => 1,
            Which::Test => 2,
        }
    }

    fn name(self) -> &'static str {
        match self {
            Which::Train => "training set",
            Which::Validation => "validation set",
            Which::Test => "test set",
        }
    }
}

/// Why a set cannot be trained on, or training cannot go on.
#[derive(Debug, thiserror::Error)]
pub enum WorkflowError {
    /// A set's samples are malformed or cannot be normalised.
    #[error("{set}: {why}")]
    Data {
        /// The set's name.
        set: String,
        /// What is wrong.
        why: String,
    },
    /// A start names a set that does not exist.
    #[error("a network was asked to train on data set {index}, but there are {sets}")]
    NoSet {
        /// The start's set index.
        index: usize,
        /// The number of sets.
        sets: usize,
    },
    /// A hidden size out of range.
    #[error("{set}: {source}")]
    Layout {
        /// The set's name.
        set: String,
        /// Why.
        #[source]
        source: LayoutError,
    },
    /// The engine failed.
    #[error(transparent)]
    Engine(#[from] EngineError),
    /// The trainer refused the batch.
    #[error(transparent)]
    Train(#[from] TrainError),
    /// The trained weights do not make a valid model.
    #[error(transparent)]
    Model(#[from] ModelError),
}

/// One set, normalised and resident in the engine.
#[derive(Debug, Clone)]
struct Resident {
    set: TrainingSet,
    norm: Option<Normalization>,
    /// Normalised inputs and targets of the training, validation and test parts (`None` when
    /// a part is empty).
    samples: [Option<Samples>; 3],
    /// Engine ids of the training, validation and (once asked for) test samples.
    ids: [Option<SamplesId>; 3],
}

/// A network to train: on which set, how large, and from which starting point.
#[derive(Debug, Clone)]
pub struct Start {
    /// Index of the set in the workspace.
    pub set: usize,
    /// Hidden units.
    pub hidden: usize,
    /// Plain MLP or cascade.
    pub arch: Arch,
    /// How the initial weights are drawn.
    pub init: Init,
    /// The seeded stream they are drawn from.
    pub rng: Rng,
}

/// What [`Workspace::train`] reports while it trains.
#[derive(Debug)]
pub enum Event<'a> {
    /// One engine round is done and networks are still training.
    Round(&'a Progress<'a>),
    /// Start `index` stopped on its own (not interrupted); reported once per network, at a
    /// harvest or at the end.
    Finished {
        /// The start's index.
        index: usize,
        /// Its result (kept weights: the best validation epoch).
        result: &'a TrainResult,
    },
}

/// Data sets made ready for an engine (see the module documentation).
#[derive(Debug, Clone)]
pub struct Workspace {
    sets: Vec<Resident>,
    policy: NormPolicy,
}

impl Workspace {
    /// Normalises every set by `policy` and makes its training and validation samples resident
    /// in `engine`, in set order. A set needs at least one training sample.
    pub fn new(
        engine: &mut dyn GradientEngine,
        sets: Vec<TrainingSet>,
        policy: NormPolicy,
    ) -> Result<Self, WorkflowError> {
        let mut resident = Vec::with_capacity(sets.len());
        for set in sets {
            let bad = |why: String| WorkflowError::Data {
                set: set.name.clone(),
                why,
            };
            let width = set.width();
            let parts = [&set.train, &set.validation, &set.test];
            for (part, which) in parts
                .iter()
                .zip([Which::Train, Which::Validation, Which::Test])
            {
                if part.x.len() != width * part.y.len() {
                    return Err(bad(format!(
                        "{}: {} input values for {} samples of {width} inputs",
                        which.name(),
                        part.x.len(),
                        part.y.len()
                    )));
                }
            }
            if set.train.is_empty() {
                return Err(bad("no training samples".into()));
            }
            let fitted_on = match policy {
                NormPolicy::None => None,
                NormPolicy::Learning => Some(set.learning_samples()),
                NormPolicy::All => Some(set.all_samples()),
            };
            let norm = match fitted_on {
                Some(Part { x, y }) => Some(
                    Normalization::fit(width, &x, &y).map_err(|e: NormError| bad(e.to_string()))?,
                ),
                None => None,
            };
            let mut samples: [Option<Samples>; 3] = [None, None, None];
            for (k, which) in [Which::Train, Which::Validation, Which::Test]
                .into_iter()
                .enumerate()
            {
                let part = parts[k];
                if part.is_empty() {
                    continue;
                }
                let (x, y) = match &norm {
                    Some(n) => (
                        n.apply_inputs(&part.x)
                            .map_err(|e| bad(format!("{}: {e}", which.name())))?,
                        n.apply_output(&part.y),
                    ),
                    None => (part.x.clone(), part.y.clone()),
                };
                samples[k] = Some(
                    Samples::new(width, x, y)
                        .map_err(|e: SamplesError| bad(format!("{}: {e}", which.name())))?,
                );
            }
            let mut ids = [None, None, None];
            for k in 0..2 {
                if let Some(s) = &samples[k] {
                    ids[k] = Some(engine.add_samples(s)?);
                }
            }
            resident.push(Resident {
                set,
                norm,
                samples,
                ids,
            });
        }
        Ok(Self {
            sets: resident,
            policy,
        })
    }

    /// The normalisation policy the workspace was built with.
    pub fn policy(&self) -> NormPolicy {
        self.policy
    }

    /// Number of sets.
    pub fn len(&self) -> usize {
        self.sets.len()
    }

    /// Whether there is no set.
    pub fn is_empty(&self) -> bool {
        self.sets.is_empty()
    }

    /// Set `k` as given.
    pub fn set(&self, k: usize) -> &TrainingSet {
        &self.sets[k].set
    }

    /// The index of the set named `name`.
    pub fn find(&self, name: &str) -> Option<usize> {
        self.sets.iter().position(|r| r.set.name == name)
    }

    /// Set `k`'s normalisation (`None` under [`NormPolicy::None`]).
    pub fn normalization(&self, k: usize) -> Option<&Normalization> {
        self.sets[k].norm.as_ref()
    }

    /// Set `k`'s normalised samples of one part, `None` if that part is empty.
    pub fn samples(&self, k: usize, which: Which) -> Option<&Samples> {
        self.sets[k].samples[which.index()].as_ref()
    }

    /// The network shape of a start on set `k`.
    pub fn layout(&self, k: usize, hidden: usize, arch: Arch) -> Result<Layout, WorkflowError> {
        let r = self.resident(k)?;
        Layout::with_arch(r.set.width(), hidden, arch).map_err(|source| WorkflowError::Layout {
            set: r.set.name.clone(),
            source,
        })
    }

    fn resident(&self, k: usize) -> Result<&Resident, WorkflowError> {
        self.sets.get(k).ok_or(WorkflowError::NoSet {
            index: k,
            sets: self.sets.len(),
        })
    }

    /// The trainer's job for `start`: its initial weights drawn from its own stream, its set's
    /// resident training and validation samples.
    pub fn job(&self, start: &Start) -> Result<TrainJob, WorkflowError> {
        let layout = self.layout(start.set, start.hidden, start.arch)?;
        let r = self.resident(start.set)?;
        let mut rng = start.rng.clone();
        Ok(TrainJob {
            layout,
            params: start.init.draw(&layout, &mut rng),
            train: r.ids[0].expect("every set has training samples"),
            validation: r.ids[1],
        })
    }

    /// Trains every start in one lock-step batch and returns one result per start, in order.
    ///
    /// `events` hears of every round and of every network that stopped on its own. With a
    /// `checkpoint`, networks that stopped are reported while the batch still trains, at most
    /// once per `checkpoint` (a copy of the trainer is finished for them); without one they
    /// are reported at the end. When `events` breaks, training stops after reporting the
    /// networks that had finished; the others come back [`StopReason::Interrupted`].
    pub fn train(
        &self,
        engine: &mut dyn GradientEngine,
        starts: &[Start],
        settings: &TrainSettings,
        checkpoint: Option<Duration>,
        events: &mut dyn FnMut(Event<'_>) -> ControlFlow<()>,
    ) -> Result<Vec<TrainResult>, WorkflowError> {
        let jobs = starts
            .iter()
            .map(|s| self.job(s))
            .collect::<Result<Vec<_>, _>>()?;
        let mut trainer = Trainer::new(jobs, settings)?;
        let mut reported = vec![false; starts.len()];
        let mut last_harvest = Instant::now();
        loop {
            let active = trainer.round(engine)?;
            if active == 0 {
                break;
            }
            let progress = trainer.progress();
            let mut flow = events(Event::Round(&progress));
            if let Some(every) = checkpoint {
                let stopped_unreported = progress
                    .networks
                    .iter()
                    .zip(&reported)
                    .any(|(n, r)| n.stop.is_some() && !r);
                if flow.is_continue()
                    && stopped_unreported
                    && progress.active > 0
                    && last_harvest.elapsed() >= every
                {
                    let results = trainer.clone().finish();
                    flow = report(&results, &mut reported, events);
                    last_harvest = Instant::now();
                }
            }
            if flow.is_break() {
                break;
            }
        }
        let results = trainer.finish();
        let _ = report(&results, &mut reported, events);
        Ok(results)
    }

    /// The root-mean-square error, in the target's unit, of `mlp` on one part of set `k`
    /// (computed in f64 from the weights, whichever engine trained them); NaN for an empty part.
    pub fn rmse(&self, k: usize, which: Which, mlp: &Mlp) -> f64 {
        let r = &self.sets[k];
        let Some(samples) = &r.samples[which.index()] else {
            return f64::NAN;
        };
        let targets = match which {
            Which::Train => &r.set.train.y,
            Which::Validation => &r.set.validation.y,
            Which::Test => &r.set.test.y,
        };
        let Ok(out) = mlp.outputs(samples.x()) else {
            return f64::NAN;
        };
        let se: f64 = out
            .iter()
            .zip(targets)
            .map(|(&o, &t)| {
                let e = match &r.norm {
                    Some(n) => n.output.reverse(o),
                    None => o,
                } - t;
                e * e
            })
            .sum();
        (se / targets.len() as f64).sqrt()
    }

    /// The engine's loss (normalised units) of `params` on set `k`'s test samples, which are
    /// made resident the first time; `None` without test samples.
    pub fn test_loss(
        &mut self,
        engine: &mut dyn GradientEngine,
        k: usize,
        layout: Layout,
        params: &[f64],
    ) -> Result<Option<f64>, WorkflowError> {
        let r = &mut self.sets[k];
        let Some(samples) = &r.samples[2] else {
            return Ok(None);
        };
        let id = match r.ids[2] {
            Some(id) => id,
            None => {
                let id = engine.add_samples(samples)?;
                r.ids[2] = Some(id);
                id
            }
        };
        let e = engine.evaluate(&[Request {
            layout,
            samples: id,
            params,
            gradient: false,
        }])?;
        Ok(Some(e[0].loss))
    }

    /// A model file's content for weights trained on set `k`: its channels, its normalisation
    /// and the network.
    pub fn model(
        &self,
        k: usize,
        mlp: Mlp,
        info: Option<TrainingInfo>,
    ) -> Result<Model, WorkflowError> {
        let r = self.resident(k)?;
        Ok(Model::new(
            r.set.inputs.clone(),
            r.set.target.clone(),
            r.norm.clone(),
            mlp,
            info,
        )?)
    }
}

/// Reports the networks of `results` that stopped on their own and were not reported yet.
fn report(
    results: &[TrainResult],
    reported: &mut [bool],
    events: &mut dyn FnMut(Event<'_>) -> ControlFlow<()>,
) -> ControlFlow<()> {
    let mut flow = ControlFlow::Continue(());
    for (index, result) in results.iter().enumerate() {
        if reported[index] || result.stop == StopReason::Interrupted {
            continue;
        }
        reported[index] = true;
        if events(Event::Finished { index, result }).is_break() {
            flow = ControlFlow::Break(());
        }
    }
    flow
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::cpu::CpuEngine;
    use crate::nn::model::Channel;

    fn set(name: &str, n: usize, shift: f64) -> TrainingSet {
        let ch = |n: &str| Channel {
            name: n.into(),
            unit: "m".into(),
        };
        let part = |from: usize, to: usize| {
            let x: Vec<f64> = (from..to)
                .map(|k| (k as f64 * 0.37).sin() * 3.0 + shift)
                .collect();
            let y = x.iter().map(|v| 10.0 * v * v).collect();
            Part::new(x, y)
        };
        TrainingSet {
            name: name.into(),
            inputs: vec![ch("a")],
            target: ch("y"),
            train: part(0, n),
            validation: part(n, n + n / 4),
            test: part(n + n / 4, n + n / 2),
        }
    }

    #[test]
    fn the_policy_decides_what_the_normalisation_sees() {
        let mut engine = CpuEngine::new();
        let s = set("y", 80, 0.0);
        let mut range = |policy| {
            let w = Workspace::new(&mut engine, vec![s.clone()], policy).unwrap();
            w.normalization(0)
                .map(|n| (n.inputs[0].min, n.inputs[0].max))
        };
        let all = s.all_samples();
        let learn = s.learning_samples();
        let min = |p: &Part| p.x.iter().copied().fold(f64::INFINITY, f64::min);
        assert_eq!(range(NormPolicy::None), None);
        assert_eq!(range(NormPolicy::Learning).unwrap().0, min(&learn));
        assert_eq!(range(NormPolicy::All).unwrap().0, min(&all));
    }

    #[test]
    fn harvests_report_each_network_once_and_results_do_not_depend_on_them() {
        let run = |checkpoint| {
            let mut engine = CpuEngine::new();
            let w = Workspace::new(
                &mut engine,
                vec![set("p", 120, 0.0), set("q", 90, 1.0)],
                NormPolicy::Learning,
            )
            .unwrap();
            let starts: Vec<Start> = (0..4)
                .map(|k| Start {
                    set: k % 2,
                    hidden: 2 + k,
                    arch: Arch::ALL[k % 2],
                    init: Init::NguyenWidrow,
                    rng: Rng::seed_from_u64(k as u64),
                })
                .collect();
            let settings = TrainSettings::default().with_epochs(15);
            let mut finished = Vec::new();
            let results = w
                .train(&mut engine, &starts, &settings, checkpoint, &mut |e| {
                    if let Event::Finished { index, .. } = e {
                        finished.push(index);
                    }
                    ControlFlow::Continue(())
                })
                .unwrap();
            finished.sort_unstable();
            assert_eq!(finished, vec![0, 1, 2, 3]);
            let rmse: Vec<f64> = results
                .iter()
                .zip(&starts)
                .map(|(r, s)| {
                    let mlp =
                        Mlp::new(w.layout(s.set, s.hidden, s.arch).unwrap(), r.params.clone())
                            .unwrap();
                    w.rmse(s.set, Which::Test, &mlp)
                })
                .collect();
            (
                results.iter().map(|r| r.params.clone()).collect::<Vec<_>>(),
                rmse,
            )
        };
        let (a, ra) = run(None);
        let (b, rb) = run(Some(Duration::ZERO));
        assert_eq!(a, b);
        assert_eq!(ra, rb);
        assert!(ra.iter().all(|e| e.is_finite() && *e > 0.0));
    }

    #[test]
    fn malformed_sets_are_named() {
        let mut engine = CpuEngine::new();
        let mut s = set("bad", 20, 0.0);
        s.validation.x.pop();
        let e = Workspace::new(&mut engine, vec![s], NormPolicy::Learning).unwrap_err();
        assert!(e.to_string().contains("bad: validation set"), "{e}");
        let mut s = set("empty", 20, 0.0);
        s.train = Part::default();
        let e = Workspace::new(&mut engine, vec![s], NormPolicy::Learning).unwrap_err();
        assert!(e.to_string().contains("no training samples"), "{e}");
    }
}
