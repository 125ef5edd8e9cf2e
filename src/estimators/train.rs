//! Training every estimator of the catalogue in one lock-step batch.
//!
//! [`train_estimators`] assembles each estimator's data from the training manoeuvres
//! ([`crate::data::dataset::build`]: sample filter, trimming, validation blocks), fits the
//! `mapminmax` normalisation of inputs and target on its training and validation samples, and
//! trains `restarts` Nguyen-Widrow initialisations per estimator (each from its own seeded
//! stream, so adding an estimator or a restart changes no other network's start), all
//! `estimators x restarts` networks together, through the one training workflow
//! ([`crate::training`]): one engine call per round for the whole batch, so a GPU engine sees
//! one large job instead of many small ones. Per estimator either the restart with the
//! lowest validation loss is kept, or all restarts as an averaged ensemble ([`RestartUse`]).
//! The result is an [`IntegratedModel`].
//!
//! The slip networks train on the simulated vertical force; why, see
//! [`super::integrated`].
//!
//! # Choosing between candidates
//!
//! Where the [`ArchPlan`] leaves a choice (`auto`), every candidate of an estimator (plain MLP,
//! cascade, grey-box, the physical structure alone) is trained from the same starts, and one
//! is kept by [`choice_scores`]: on the validation blocks of the training logs alone, or, with
//! held-in logs (driving that is neither trained on nor a test:
//! [`crate::experiments::training_set::TrainingSet::held_in`]), on the worst ratio to the best
//! candidate over the validation blocks and each held-in log. The validation blocks come from
//! the same manoeuvres as the training samples, and there the networks win by a little; what
//! the estimators are for is driving they were not trained on, where a network extrapolates
//! and a physical structure does not. Measured on the paper's training set, seed 1
//! (`vestim --backend cpu train-estimators --arch auto --seed 1`), rear-left Fz, RMSE in N:
//!
//! | candidate | validation blocks | bends at 45 km/h (held-in, nominal car) | worst ratio |
//! |---|---|---|---|
//! | plain MLP | 126.3 | 213 | 2.29 |
//! | cascade | 125.7 | 271 | 2.91 |
//! | grey-box | 126.1 | 231 | 2.49 |
//! | eq. 1's structure alone | 131.0 | 93 | 1.13 |
//!
//! The structure alone is 4 % worse on the validation blocks and more than twice as good
//! in the braked bend. Kept by this rule for every Fz estimator of seeds 1-5 (but fz_fl on one
//! seed), it gives the double lane change's max error 4.93 % and the cease manoeuvre's total
//! error 2.12 % (rear left; the plain networks 6.99 % and 2.95 %, medians over seeds 1-5,
//! `vestim --backend cpu reproduce`). For the yaw rate the grey-box wins (validation 0.0022 rad/s against the plain
//! network's 0.0093; worst held-in ratio 2.39 against 6.32). On a held-in run with a heavier
//! or lighter car every Fz candidate errs alike (ax and ay cannot show the load), so its
//! ratios are near 1 and it decides nothing: each log is judged on its own, not pooled.
//!
//! With the body's dynamics (`physics+lp`, `greybox+lp`: eq. 1's terms and `ax`, `ay` through
//! a second-order low-pass, [`EstimatorSpec::with_dynamics`]) the rule keeps one of the two for
//! every Fz estimator of seeds 1-5, and the double lane change's max error falls to 3.50 %, the
//! cease manoeuvre's total error to 1.24 % and the lane change's under eq. 5 noise to 1.29 %
//! (rear left, medians over seeds 1-5, `vestim --backend cpu reproduce`; 4.93, 2.12 and 2.32 %
//! with the static structure): the gear shifts, the pitch as the car brakes to a stop and the
//! slalom's roll that a static map of `(ax, ay)` misses are the sprung body's lag, and the
//! filter also passes less of the inputs' white noise.

use super::greybox::LinearPhysics;
use super::integrated::ArchScore;
use super::integrated::{
    EstimatorChannels, IntegratedError, IntegratedModel, LogRmse, TrainedEstimator,
    TrainingMetadata, TrainingSummary,
};
use super::spec::{ArchChoice, ArchPlan, Candidate, EstimatorSpec, Extension};
use crate::data::dataset::{self, DatasetConfig, DatasetError, DatasetReport, LabelledLog};
use crate::engine::{EngineError, GradientEngine, Samples};
use crate::nn::model::fingerprint;
use crate::nn::{Arch, Init, Mlp, TrainingInfo};
use crate::optim::train::{TrainResult, TrainSettings};
use crate::rng::{stream_seed, Rng};
use crate::training::{Event, NormPolicy, Start, Which, WorkflowError, Workspace};
use serde::{Deserialize, Serialize};
use std::ops::ControlFlow;

/// What becomes of an estimator's restarts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RestartUse {
    /// Keep the restart with the lowest validation error (one network per estimator, as the
    /// paper).
    Best,
    /// Keep every restart and average their outputs (Hansen and Salamon, "Neural network
    /// ensembles", IEEE PAMI 12(10), 1990). Inside the training data the restarts agree; where
    /// a test manoeuvre leaves it (braking in a turn on the cease manoeuvre, a clutch shunt in
    /// the double lane change) each extrapolates differently and the mean is far tamer than
    /// most members: over six single networks the cease Fz total error ranged 3.3 to 8.7 %
    /// (rear left), their mean had 3.6 %.
    Ensemble,
}

/// How to train.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// Master seed: validation blocks and initial weights derive from it.
    pub seed: u64,
    /// Most BFGS iterations per network.
    pub epochs: usize,
    /// Consecutive validation failures that stop a network (trainbfg's `max_fail`).
    pub max_fail: usize,
    /// Gradient 2-norm at which a network stops (trainbfg's `min_grad`).
    pub min_grad: f64,
    /// Initialisations per estimator (`>= 1`).
    pub restarts: usize,
    /// Whether the best restart or all of them (averaged) are kept.
    pub use_restarts: RestartUse,
    /// Trimming and validation split.
    pub dataset: DatasetConfig,
    /// The vehicle the logs come from (name or file), recorded in the model.
    pub vehicle: Option<String>,
    /// Each estimator's network architecture, or `auto` to train plain and cascade networks
    /// from the same starts and keep the one that validates better.
    #[serde(default)]
    pub arch: ArchPlan,
}

impl TrainConfig {
    /// 1000 epochs (trainbfg's default), `max_fail` 100, `min_grad` 1e-6, 3 restarts kept as
    /// an ensemble, the dataset defaults; all seeded by `seed`. The one definition of the
    /// training defaults: `vestim train-estimators` and `vestim reproduce` both use it.
    ///
    /// `max_fail` is far above trainbfg's 6: the validation blocks are whole seconds of driving
    /// with events of their own (a brake application, a launch), so the validation error
    /// fluctuates from epoch to epoch while the network still improves. The network kept is
    /// the best-validation epoch in any case. Chosen on validation data only (the ensemble's
    /// MSE on the normalised validation blocks of the training manoeuvres, never the test
    /// manoeuvres): the median over seeds 1-5 of each estimator's validation MSE, as the
    /// geometric mean over the 14 estimators relative to `max_fail` 20, with the CPU engine's
    /// training time of one seed (`vestim --backend cpu train-estimators --seed S --max-fail
    /// M`, 2-core host shared with other builds, load 2-4):
    ///
    /// | `max_fail` | validation MSE vs 20 | seconds per seed |
    /// |---|---|---|
    /// | 20 | 1 | 2.8-3.2 |
    /// | 50 | 0.51 | 6.3-9.1 |
    /// | 100 | 0.36 | 9.1-12.3 |
    /// | 200 | 0.30 | 14.5-25.6 |
    ///
    /// The Fz networks are the same with any of them (within 1 %); slip, Fy and sideslip gain
    /// most (slip 2 to 10 times lower from 20 to 100). 200 validates 17 % better than 100 at
    /// twice the time, which five seeds of the quick `reproduce` cannot afford within its two
    /// minutes on a 2-core machine; 100 is the default, `--max-fail 200` trains longer.
    pub fn new(seed: u64) -> Self {
        TrainConfig {
            seed,
            epochs: 1000,
            max_fail: 100,
            min_grad: 1e-6,
            restarts: 3,
            use_restarts: RestartUse::Ensemble,
            dataset: DatasetConfig::new(seed),
            vehicle: None,
            arch: ArchPlan::default(),
        }
    }
}

/// Where a training run is, after each engine round.
#[derive(Debug, Clone, PartialEq)]
pub enum TrainProgress {
    /// The datasets are assembled: one report per estimator.
    Datasets(Vec<DatasetReport>),
    /// One round of the batch is done.
    Round {
        /// Engine calls so far.
        round: usize,
        /// Networks still training.
        active: usize,
        /// Networks in the batch.
        networks: usize,
        /// Sum over networks of epochs done (a stopped network counts as `epochs`), for a
        /// progress bar of length `networks * epochs`.
        epochs_done: usize,
        /// `networks * epochs`.
        epochs_total: usize,
    },
}

/// A training run that cannot be done.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// An estimator's data could not be assembled.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// Normalisation or samples could not be built.
    #[error("estimator {estimator}: {reason}")]
    Data {
        /// The estimator.
        estimator: String,
        /// What went wrong.
        reason: String,
    },
    /// A setting out of range.
    #[error("training setting: {0}")]
    Setting(String),
    /// The engine failed.
    #[error(transparent)]
    Engine(#[from] EngineError),
    /// Normalisation, the engine or the trainer failed.
    #[error(transparent)]
    Workflow(#[from] WorkflowError),
    /// The trained estimators do not form a valid model.
    #[error(transparent)]
    Model(#[from] IntegratedError),
}

/// The mean squared error, on normalised samples, of the mean of `mlps`' outputs.
fn mean_mse(mlps: &[Mlp], samples: &Samples) -> Result<f64, String> {
    let mut sum = vec![0.0; samples.len()];
    for m in mlps {
        let out = m.outputs(samples.x()).map_err(|e| e.to_string())?;
        sum.iter_mut().zip(out).for_each(|(a, b)| *a += b);
    }
    let k = mlps.len() as f64;
    Ok(sum
        .iter()
        .zip(samples.y())
        .map(|(s, y)| (s / k - y).powi(2))
        .sum::<f64>()
        / samples.len() as f64)
}

/// The smallest validation loss of a result (its training loss at the kept epoch without
/// validation data).
fn score(r: &TrainResult) -> f64 {
    let v = r
        .validation_loss
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(f64::INFINITY, f64::min);
    if v.is_finite() {
        v
    } else {
        r.loss_at_best()
    }
}

/// Trains `specs` on `logs` in one batch on `engine` (see the module documentation).
pub fn train_estimators(
    specs: &[EstimatorSpec],
    logs: &[LabelledLog<'_>],
    cfg: &TrainConfig,
    engine: &mut dyn GradientEngine,
    progress: &mut dyn FnMut(&TrainProgress),
) -> Result<IntegratedModel, TrainError> {
    let mut models =
        train_estimators_over_seeds(specs, logs, &[], cfg, &[cfg.seed], engine, progress)?;
    Ok(models.remove(0))
}

/// Trains `specs` on `logs` once per seed of `seeds`, every seed's networks in one lock-step
/// batch on `engine` (`seeds x estimators x restarts` networks), and returns one model per
/// seed, in the order of `seeds`. Each seed `s` trains exactly as [`train_estimators`] with
/// `cfg.seed = s` (its own validation blocks and initial weights; `cfg.seed` itself is not
/// used): a network's training does not depend on the rest of its batch. Where `cfg.arch`
/// leaves a choice, `held_in` (logs that are neither trained on nor tests; may be empty) take
/// part in it ([`choose_candidate`]).
pub fn train_estimators_over_seeds(
    specs: &[EstimatorSpec],
    logs: &[LabelledLog<'_>],
    held_in: &[LabelledLog<'_>],
    cfg: &TrainConfig,
    seeds: &[u64],
    engine: &mut dyn GradientEngine,
    progress: &mut dyn FnMut(&TrainProgress),
) -> Result<Vec<IntegratedModel>, TrainError> {
    train_candidates_over_seeds(specs, logs, held_in, cfg, seeds, engine, progress)?
        .iter()
        .map(Candidates::chosen)
        .collect()
}

/// One seed's trained estimators with every candidate architecture of each ([`ArchPlan`]):
/// the chosen model and, where every estimator was trained as it, the model of one
/// architecture (the paper's configuration is [`Arch::Mlp`]) come from the same batch.
#[derive(Debug, Clone)]
pub struct Candidates {
    /// Per estimator, its candidates in [`super::spec::ArchChoice::candidates`] order.
    estimators: Vec<Vec<TrainedEstimator>>,
    metadata: TrainingMetadata,
}

impl Candidates {
    /// Per estimator the candidate that validates best ([`choice_scores`]), recording every
    /// candidate's figures.
    pub fn chosen(&self) -> Result<IntegratedModel, TrainError> {
        let estimators = self
            .estimators
            .iter()
            .map(|c| choose_candidate(c.clone()))
            .collect();
        Ok(IntegratedModel::new(estimators, self.metadata.clone())?)
    }

    /// Per estimator the candidate that validates best ([`choice_scores`]) among those that
    /// `plan` allows it (all of them where it allows none that was trained).
    pub fn chosen_by(&self, plan: &ArchPlan) -> Result<IntegratedModel, TrainError> {
        let estimators = self
            .estimators
            .iter()
            .map(|c| {
                let allowed: Vec<TrainedEstimator> = c
                    .iter()
                    .filter(|t| {
                        plan.choice(&t.spec)
                            .candidates_for(&t.spec)
                            .iter()
                            .any(|c| c.name() == t.structure())
                    })
                    .cloned()
                    .collect();
                choose_candidate(if allowed.is_empty() {
                    c.clone()
                } else {
                    allowed
                })
            })
            .collect();
        Ok(IntegratedModel::new(estimators, self.metadata.clone())?)
    }

    /// Every candidate trained for the estimator `name`, in
    /// [`super::spec::ArchChoice::candidates`] order (none for a name not trained).
    pub fn of_estimator(&self, name: &str) -> &[TrainedEstimator] {
        self.estimators
            .iter()
            .find(|c| c.first().is_some_and(|t| t.spec.name == name))
            .map_or(&[], Vec::as_slice)
    }

    /// Every estimator as `arch`, if each was trained as it.
    pub fn of_arch(&self, arch: Arch) -> Option<Result<IntegratedModel, TrainError>> {
        let estimators: Option<Vec<TrainedEstimator>> = self
            .estimators
            .iter()
            .map(|c| {
                c.iter()
                    .find(|t| t.spec.arch == arch && t.physics.is_none())
                    .cloned()
            })
            .collect();
        let mut metadata = self.metadata.clone();
        if let Some(s) = metadata.settings.get_mut("arch") {
            *s = serde_json::to_value(ArchPlan::all(match arch {
                Arch::Mlp => ArchChoice::Mlp,
                Arch::Cascade => ArchChoice::Cascade,
            }))
            .expect("a plan serialises");
        }
        estimators.map(|e| Ok(IntegratedModel::new(e, metadata)?))
    }
}

/// [`train_estimators_over_seeds`], keeping every candidate architecture of each estimator.
pub fn train_candidates_over_seeds(
    specs: &[EstimatorSpec],
    logs: &[LabelledLog<'_>],
    held_in: &[LabelledLog<'_>],
    cfg: &TrainConfig,
    seeds: &[u64],
    engine: &mut dyn GradientEngine,
    progress: &mut dyn FnMut(&TrainProgress),
) -> Result<Vec<Candidates>, TrainError> {
    if cfg.restarts == 0 {
        return Err(TrainError::Setting("restarts must be at least 1".into()));
    }
    if seeds.is_empty() {
        return Err(TrainError::Setting("give at least one seed".into()));
    }
    if let Some((i, s)) = seeds
        .iter()
        .enumerate()
        .find(|(i, s)| seeds[..*i].contains(s))
    {
        return Err(TrainError::Setting(format!(
            "seed {s} is listed twice (position {}); give each seed once",
            i + 1
        )));
    }
    let settings = TrainSettings::default()
        .with_epochs(cfg.epochs)
        .with_max_fail(cfg.max_fail)
        .and_then(|s| s.with_min_grad(cfg.min_grad))
        .map_err(|e| TrainError::Setting(e.to_string()))?;
    let configs: Vec<TrainConfig> = seeds
        .iter()
        .map(|&seed| {
            let mut c = cfg.clone();
            c.seed = seed;
            c.dataset.split.seed = seed;
            c
        })
        .collect();
    // The raw sets: seed x estimator (set `j * specs.len() + k`), then, where the plan's
    // candidates read inputs beyond the paper's (the speed, [`EstimatorSpec::with_speed`]; the
    // low-passed accelerations, [`EstimatorSpec::with_dynamics`], whose filters are fitted on
    // each seed's training samples; the front loads, [`EstimatorSpec::with_loads`], read from
    // the Fz structures fitted on them), the same samples with them, appended; `set_spec` and
    // `extended_sets` say which is which.
    let mut sets = Vec::with_capacity(seeds.len() * specs.len());
    let mut reports = Vec::with_capacity(sets.capacity());
    let mut fingerprints = Vec::with_capacity(sets.capacity());
    let mut set_spec: Vec<EstimatorSpec> = Vec::with_capacity(sets.capacity());
    // The front Fz estimators, whose structures give the yaw rate's loads (both or neither).
    let front: Option<[&EstimatorSpec; 2]> = ["fz_fl", "fz_fr"]
        .map(|n| specs.iter().find(|s| s.name == n && s.takes_dynamics()))
        .into_iter()
        .collect::<Option<Vec<_>>>()
        .map(|v| [v[0], v[1]]);
    let extensions = |spec: &EstimatorSpec,
                      c: &TrainConfig|
     -> Result<Vec<(Extension, EstimatorSpec)>, TrainError> {
        let cands = cfg.arch.choice(spec).candidates_for(spec);
        let wants = |k: Extension| cands.iter().any(|c| c.extension == Some(k));
        let mut out = Vec::new();
        if let Some(s) = spec.with_speed().filter(|_| wants(Extension::Speed)) {
            out.push((Extension::Speed, s));
        }
        if spec.takes_dynamics() && wants(Extension::Dynamics) {
            out.push((Extension::Dynamics, dynamic_spec(spec, logs, &c.dataset)?));
        }
        if let Some(s) = spec
            .with_loads()
            .filter(|_| wants(Extension::Loads) && front.is_some())
        {
            out.push((Extension::Loads, s));
        }
        Ok(out)
    };
    let mut extra: Vec<(usize, Extension, EstimatorSpec)> = Vec::new();
    for c in &configs {
        let built = specs
            .iter()
            .map(|s| dataset::build(s, logs, &c.dataset))
            .collect::<Result<Vec<_>, _>>()?;
        if reports.is_empty() {
            progress(&TrainProgress::Datasets(
                built.iter().map(|d| d.report.clone()).collect(),
            ));
        }
        for (d, spec) in built.into_iter().zip(specs) {
            for (k, s) in extensions(spec, c)? {
                extra.push((sets.len(), k, s));
            }
            fingerprints.push(fingerprint(d.set.width(), &d.set.train.x, &d.set.train.y));
            sets.push(d.set);
            reports.push(d.report);
            set_spec.push(spec.clone());
        }
    }
    // Per raw set, its extended sets: the kind, the set's index and its samples of each
    // held-in log. The loads spec reads the training and held-in logs with the front Fz
    // structures' estimates in place of the simulated forces: the fit and the choice see what
    // it reads at run time.
    let mut extended: Vec<Vec<(Extension, usize, Vec<HeldInSamples>)>> =
        vec![Vec::new(); sets.len()];
    for (base, kind, spec) in &extra {
        let j = base / specs.len();
        let c = &configs[j];
        let (d, held) = if *kind == Extension::Loads {
            // The front Fz estimators' dynamic specs: this seed's, where its Fz candidates
            // chose them already, else chosen now by the same rule.
            let dynamic = |fz: &EstimatorSpec| -> Result<EstimatorSpec, TrainError> {
                match extra.iter().find(|(b, k, s)| {
                    b / specs.len() == j && *k == Extension::Dynamics && s.name == fz.name
                }) {
                    Some((_, _, s)) => Ok(s.clone()),
                    None => dynamic_spec(fz, logs, &c.dataset),
                }
            };
            let [fl, fr] = front.expect("loads are asked for only with both front Fz estimators");
            let (train_logs, held_logs) = logs_with_loads(
                spec,
                [dynamic(fl)?, dynamic(fr)?],
                logs,
                held_in,
                &c.dataset,
            )?;
            let train: Vec<LabelledLog<'_>> = train_logs
                .iter()
                .map(|(label, log)| LabelledLog { label, log })
                .collect();
            let held: Vec<LabelledLog<'_>> = held_logs
                .iter()
                .map(|(label, log)| LabelledLog { label, log })
                .collect();
            (
                dataset::build(
                    spec,
                    &train,
                    &DatasetConfig {
                        trim: None,
                        ..c.dataset
                    },
                )?,
                held_in_of(&cfg.arch, spec, &held)?,
            )
        } else {
            (
                dataset::build(spec, logs, &c.dataset)?,
                held_in_of(&cfg.arch, spec, held_in)?,
            )
        };
        extended[*base].push((*kind, sets.len(), held));
        fingerprints.push(fingerprint(d.set.width(), &d.set.train.x, &d.set.train.y));
        sets.push(d.set);
        reports.push(d.report);
        set_spec.push(spec.clone());
    }
    // Grey-box candidates: the physical structure fitted by least squares on the training
    // samples, and a set whose targets are what it leaves (appended after the raw sets).
    let raw_sets = sets.len();
    // (The residual set's index, where a network learns it; the fit.)
    let mut physics: Vec<Option<(Option<usize>, LinearPhysics)>> = vec![None; raw_sets];
    for set in 0..raw_sets {
        let spec = &set_spec[set];
        let extension = spec.extension();
        let candidates: Vec<Candidate> = cfg
            .arch
            .choice(spec)
            .candidates_for(spec)
            .into_iter()
            .filter(|c| c.extension == extension)
            .collect();
        let wanted = candidates.iter().any(|c| c.greybox);
        let residual_wanted = candidates.iter().any(|c| c.greybox && c.network);
        let Some((terms, describe)) = LinearPhysics::structure(spec).filter(|_| wanted) else {
            continue;
        };
        let raw = &sets[set];
        let p = LinearPhysics::fit(describe, terms, raw.width(), &raw.train.x, &raw.train.y)
            .map_err(|e| TrainError::Data {
                estimator: spec.name.clone(),
                reason: e.to_string(),
            })?;
        if !residual_wanted {
            physics[set] = Some((None, p));
            continue;
        }
        let mut residual = raw.clone();
        for part in [
            &mut residual.train,
            &mut residual.validation,
            &mut residual.test,
        ] {
            let base = p.values(&part.x, raw.width());
            part.y.iter_mut().zip(base).for_each(|(y, b)| *y -= b);
        }
        physics[set] = Some((Some(sets.len()), p));
        sets.push(residual);
    }
    // Per estimator, its samples of each held-in log (only where there is a choice to make).
    let held_base: Vec<Vec<HeldInSamples>> = specs
        .iter()
        .map(|s| held_in_of(&cfg.arch, s, held_in))
        .collect::<Result<_, DatasetError>>()?;
    let validation: Vec<crate::data::Part> = sets[..raw_sets]
        .iter()
        .map(|s| s.validation.clone())
        .collect();
    let workspace = Workspace::new(engine, sets, NormPolicy::Learning)?;

    // Per seed x estimator, its candidates: the candidate, the raw set it reads, the
    // workspace set it trains on, its physical structure, and the range of its restarts in
    // `starts`. Candidates of one estimator start from the same streams (a cascade draws the
    // plain network's weights, then its direct weights).
    type Group = Vec<(
        Candidate,
        usize,
        usize,
        Option<LinearPhysics>,
        std::ops::Range<usize>,
    )>;
    let mut starts = Vec::new();
    let mut candidates: Vec<Group> = Vec::new();
    for c in &configs {
        for spec in specs {
            let base = candidates.len();
            let stream = stream_seed(c.seed, &spec.name);
            let mut group: Group = Vec::new();
            for cand in cfg.arch.choice(spec).candidates_for(spec) {
                let raw = match cand.extension {
                    None => base,
                    Some(k) => match extended[base].iter().find(|(e, ..)| *e == k) {
                        Some(&(_, s, _)) => s,
                        None => continue,
                    },
                };
                let (on, p) = match (cand.greybox, &physics[raw]) {
                    (true, Some((residual, p))) => (residual.unwrap_or(raw), Some(p.clone())),
                    _ => (raw, None),
                };
                let first = starts.len();
                // The structure alone trains no network: it keeps the raw set.
                if !cand.network {
                    group.push((cand, raw, raw, p, first..first));
                    continue;
                }
                for r in 0..cfg.restarts {
                    starts.push(Start {
                        set: on,
                        hidden: spec.hidden,
                        arch: cand.arch,
                        init: Init::NguyenWidrow,
                        rng: Rng::for_stream(stream, r as u64),
                    });
                }
                group.push((cand, raw, on, p, first..starts.len()));
            }
            candidates.push(group);
        }
    }
    let networks = starts.len();
    let epochs_total = networks * cfg.epochs;
    let results = workspace.train(engine, &starts, &settings, None, &mut |e| {
        let Event::Round(p) = e else {
            return ControlFlow::Continue(());
        };
        let epochs_done = p
            .networks
            .iter()
            .map(|n| {
                if n.stop.is_some() {
                    cfg.epochs
                } else {
                    n.epoch.min(cfg.epochs)
                }
            })
            .sum();
        progress(&TrainProgress::Round {
            round: p.round,
            active: p.active,
            networks,
            epochs_done,
            epochs_total,
        });
        ControlFlow::Continue(())
    })?;

    let engine_name = engine.name();
    let mut models = Vec::with_capacity(seeds.len());
    for (j, c) in configs.iter().enumerate() {
        let mut estimators = Vec::with_capacity(specs.len());
        for (k, held_base) in held_base.iter().enumerate() {
            let set = j * specs.len() + k;
            let mut kept: Vec<TrainedEstimator> = Vec::new();
            for (cand, raw, on, p, range) in &candidates[set] {
                let mut spec = set_spec[*raw].clone();
                spec.arch = cand.arch;
                let report = reports[*raw].clone();
                let mut t = match p {
                    Some(p) if !cand.network => {
                        physics_estimator(&workspace, *on, &spec, report, p.clone())?
                    }
                    _ => {
                        let mut t = kept_estimator(
                            &workspace,
                            *on,
                            &spec,
                            report,
                            &results[range.clone()],
                            c,
                            &fingerprints[*raw],
                            &engine_name,
                        )?;
                        t.physics = p.clone();
                        t
                    }
                };
                let held =
                    match cand.extension {
                        None => held_base,
                        Some(k) => &extended[set]
                            .iter()
                            .find(|(e, ..)| *e == k)
                            .expect(
                                "a candidate trained on an extended set has its held-in samples",
                            )
                            .2,
                    };
                t.training.validation_rmse = validation_rmse(&t, &validation[*raw])?;
                t.training.held_in_rmse = held_in_rmse(&t, held)?;
                // The target's range over the training and validation samples: what its
                // normalisation was fitted on.
                t.training.full_scale = workspace
                    .normalization(*raw)
                    .map(|n| n.output.max - n.output.min);
                kept.push(t);
            }
            estimators.push(kept);
        }
        let metadata = TrainingMetadata {
            vestim_version: env!("CARGO_PKG_VERSION").into(),
            seed: c.seed,
            epochs: c.epochs,
            engine: engine_name.clone(),
            trained_on: logs.iter().map(|l| l.label.to_string()).collect(),
            vehicle: c.vehicle.clone(),
            settings: serde_json::to_value(c).expect("a config always serialises"),
        };
        models.push(Candidates {
            estimators,
            metadata,
        });
    }
    Ok(models)
}

/// RMSE of the estimator's estimate on raw sample-major inputs `x` against `y`, in the
/// target's unit: comparable between candidates whatever their networks learned (a grey-box
/// network learns a residual, normalised on its own range).
fn rmse(t: &TrainedEstimator, x: &[f64], y: &[f64]) -> Result<f64, TrainError> {
    let est = t.predict(x).map_err(|e| TrainError::Data {
        estimator: t.spec.name.clone(),
        reason: e.to_string(),
    })?;
    let mse =
        est.iter().zip(y).map(|(a, b)| (a - b).powi(2)).sum::<f64>() / est.len().max(1) as f64;
    Ok(mse.sqrt())
}

/// [`rmse`] on the validation samples (`None` without any).
fn validation_rmse(
    t: &TrainedEstimator,
    validation: &crate::data::Part,
) -> Result<Option<f64>, TrainError> {
    if validation.is_empty() {
        return Ok(None);
    }
    rmse(t, &validation.x, &validation.y).map(Some)
}

/// One held-in log's label and an estimator's samples of it (sample-major inputs, targets).
type HeldInSamples = (String, Vec<f64>, Vec<f64>);

/// [`rmse`] on the estimator's samples of each held-in log.
fn held_in_rmse(
    t: &TrainedEstimator,
    held_in: &[HeldInSamples],
) -> Result<Vec<LogRmse>, TrainError> {
    held_in
        .iter()
        .map(|(log, x, y)| {
            let est = t.predict(x).map_err(|e| TrainError::Data {
                estimator: t.spec.name.clone(),
                reason: e.to_string(),
            })?;
            // A candidate whose estimate is not finite there has no error to compare (the
            // choice counts it as the worst); the others have both.
            let (rmse, median_abs) = match (
                crate::metrics::rmse(y, &est),
                crate::metrics::median_abs_error(y, &est),
            ) {
                (Ok(r), Ok(m)) => (r, m),
                _ => (f64::NAN, f64::NAN),
            };
            Ok(LogRmse {
                log: log.clone(),
                rmse,
                median_abs: Some(median_abs),
            })
        })
        .collect()
}

/// The share of an estimator's full scale below which the choice between candidates does not
/// tell errors apart ([`choice_scores`]): 0.1 %, a fiftieth of the paper's tightest band
/// (5 % of the peak) and a twenty-fifth of the yaw rate's 2.5 % band (both of the peak, which
/// is about half the range).
///
/// Why a floor at all: on a held-in run that drives straight (the velocity profile on friction
/// 0.7) the yaw rate and the sideslip are near 0, and every candidate's median error there is
/// 2e-5 to 3e-4 rad/s (0.001-0.02 deg/s, far below any gyro's resolution), while the others
/// are 1e-3 to 2e-2 rad/s. The ratio to the smallest of those near-zeros was up to 7 and
/// decided the yaw rate's choice on seeds 2-5 (`vestim --backend cpu train-estimators --arch
/// auto --seeds 5`: the structure with vx kept on 3 seeds, the grey-box with vx on 2, each
/// choice flipped by a few 1e-5 rad/s of straight driving). With the floor the structure with
/// vx is kept on every seed, the sideslip's choice moves on two seeds, and every Fz, Fy and
/// slip choice is the same as without it; the same choices hold for a floor from 0.05 % to
/// 0.2 % (at 0.5 % the floor is above most held-in errors and flattens what they tell).
pub const RESOLUTION: f64 = 1e-3;

/// An estimator's samples of each held-in log, where `arch` leaves it a choice (none
/// otherwise). A held-in log may have none of an estimator's samples (no steering on a
/// straight run for Fy): it then says nothing about that estimator.
fn held_in_of(
    arch: &ArchPlan,
    spec: &EstimatorSpec,
    held_in: &[LabelledLog<'_>],
) -> Result<Vec<HeldInSamples>, DatasetError> {
    let mut sets = Vec::new();
    if !arch.leaves_choice(spec) {
        return Ok(sets);
    }
    for log in held_in {
        match dataset::extract(spec, *log) {
            Ok(e) => sets.push((log.label.to_string(), e.sample_major(), e.target)),
            Err(DatasetError::NoSamples { .. }) => {}
            Err(e) => return Err(e),
        }
    }
    Ok(sets)
}

/// Labelled logs, owned.
type OwnedLogs = Vec<(String, crate::log::Log)>;

/// The training and held-in logs as the loads spec ([`EstimatorSpec::with_loads`]) reads them
/// at run time: its channels, with `fz_fl` and `fz_fr` the estimates of the front Fz
/// structures with the body's dynamics (`front`: their specs from [`dynamic_spec`], the
/// structures fitted here by least squares on the training blocks of `dataset`, the same
/// split the estimators train on) instead of the simulated forces. The yaw rate's fit then
/// weighs the loads as the Fz estimators give them, and its validation blocks and held-in runs
/// judge it so; at run time it reads the Fz estimators the integrated model holds.
fn logs_with_loads(
    spec: &EstimatorSpec,
    front: [EstimatorSpec; 2],
    logs: &[LabelledLog<'_>],
    held_in: &[LabelledLog<'_>],
    dataset: &DatasetConfig,
) -> Result<(OwnedLogs, OwnedLogs), TrainError> {
    use crate::data::features::{column, Feature};
    let mut fits = Vec::with_capacity(2);
    for dynamic in front {
        let d = dataset::build(&dynamic, logs, dataset)?;
        let (terms, describe) =
            LinearPhysics::structure(&dynamic).expect("the dynamic Fz spec has a structure");
        let p = LinearPhysics::fit(
            describe,
            terms,
            d.set.width(),
            &d.set.train.x,
            &d.set.train.y,
        )
        .map_err(|e| TrainError::Data {
            estimator: dynamic.name.clone(),
            reason: e.to_string(),
        })?;
        fits.push((dynamic, p));
    }
    let mut channels = spec.channels();
    if !channels.iter().any(|c| c == "t") {
        channels.push("t".into());
    }
    let feature_err = |estimator: &str| {
        let estimator = estimator.to_string();
        move |e| DatasetError::Feature {
            estimator,
            source: Box::new(e),
        }
    };
    let convert = |l: &LabelledLog<'_>| -> Result<(String, crate::log::Log), TrainError> {
        let mut infos = Vec::with_capacity(channels.len());
        let mut cols = Vec::with_capacity(channels.len());
        for c in &channels {
            let logged =
                column(l.log, c, &Feature::channel(c), l.label).map_err(feature_err(&spec.name))?;
            let col = match fits.iter().find(|(d, _)| d.target == *c) {
                Some((dynamic, p)) => {
                    // The structure on the log's inputs, sample-major.
                    let inputs: Vec<Vec<f64>> = dynamic
                        .inputs
                        .iter()
                        .map(|f| f.evaluate(l.log, l.label))
                        .collect::<Result<_, _>>()
                        .map_err(feature_err(&dynamic.name))?;
                    let x: Vec<f64> = (0..l.log.len())
                        .flat_map(|r| inputs.iter().map(move |v| v[r]))
                        .collect();
                    p.values(&x, inputs.len())
                }
                None => logged.to_vec(),
            };
            let k = l.log.index_of(c).expect("the column was found");
            infos.push(l.log.channels()[k].clone());
            cols.push(col);
        }
        let log = crate::log::Log::from_columns(infos, cols).map_err(|e| TrainError::Data {
            estimator: spec.name.clone(),
            reason: e.to_string(),
        })?;
        Ok((l.label.to_string(), log))
    };
    let train = logs.iter().map(convert).collect::<Result<_, _>>()?;
    let held = held_in.iter().map(convert).collect::<Result<_, _>>()?;
    Ok((train, held))
}

/// `spec` with the low-passed accelerations of [`EstimatorSpec::with_dynamics`], each filter
/// chosen from [`super::greybox::low_pass_grid`] (the frequencies that every training log's
/// time step allows) as the pair whose structure
/// ([`LinearPhysics::structure`]) fits the training samples of `dataset` (its training
/// blocks, untrimmed: never the validation blocks, which judge the candidates) by least
/// squares best ([`super::greybox::best_pair`]).
fn dynamic_spec(
    spec: &EstimatorSpec,
    logs: &[LabelledLog<'_>],
    dataset: &DatasetConfig,
) -> Result<EstimatorSpec, TrainError> {
    use crate::data::features::{Feature, LOW_PASS_STEP_LIMIT};
    let fail = |reason: String| TrainError::Data {
        estimator: spec.name.clone(),
        reason,
    };
    let step = logs
        .iter()
        .filter_map(|l| l.log.column("t").ok())
        .flat_map(|t| t.windows(2).map(|w| w[1] - w[0]))
        .fold(0.0, f64::max);
    let grid: Vec<(f64, f64)> = super::greybox::low_pass_grid()
        .into_iter()
        .filter(|(w, _)| step * w <= LOW_PASS_STEP_LIMIT)
        .collect();
    if grid.is_empty() {
        return Err(fail(format!(
            "the training logs step by up to {step} s, too long for the body's low-pass filters \
             (at most {:.4} s); resample them, or train without `+lp`",
            LOW_PASS_STEP_LIMIT / super::greybox::LOW_PASS_FREQUENCIES[0]
        )));
    }
    let mut wide = spec.clone();
    for channel in ["ax", "ay"] {
        for &(w, z) in &grid {
            wide.inputs.push(Feature::low_pass(channel, w, z));
        }
    }
    let untrimmed = DatasetConfig {
        trim: None,
        ..*dataset
    };
    let d = dataset::build(&wide, logs, &untrimmed)?;
    let width = wide.inputs.len();
    let part = &d.set.train;
    let column = |k: usize| -> Vec<f64> { part.x.chunks_exact(width).map(|r| r[k]).collect() };
    let (ax, ay) = (column(0), column(1));
    let axay: Vec<f64> = ax.iter().zip(&ay).map(|(a, b)| a * b).collect();
    let fixed = vec![vec![1.0; ax.len()], ax, ay, axay];
    let g = grid.len();
    let a: Vec<Vec<f64>> = (0..g).map(|i| column(2 + i)).collect();
    let b: Vec<Vec<f64>> = (0..g).map(|j| column(2 + g + j)).collect();
    let (i, j) = super::greybox::best_pair(&fixed, &a, &b, &part.y)
        .ok_or_else(|| fail("no low-pass pair gives a finite least-squares fit".into()))?;
    Ok(spec
        .with_dynamics(grid[i], grid[j])
        .expect("dynamic_spec is called for estimators that take dynamics"))
}

/// The physical structure alone as an estimator: no network, the raw set `set`'s channels
/// and normalisation, and the envelope of its training and validation inputs.
fn physics_estimator(
    workspace: &Workspace,
    set: usize,
    spec: &EstimatorSpec,
    report: DatasetReport,
    p: LinearPhysics,
) -> Result<TrainedEstimator, TrainError> {
    let err = |reason: String| TrainError::Data {
        estimator: spec.name.clone(),
        reason,
    };
    let raw = workspace.set(set);
    let norm = workspace
        .normalization(set)
        .cloned()
        .ok_or_else(|| err("the catalogue's sets are normalised".into()))?;
    // Its loss as the networks' is measured: MSE on the normalised target.
    let normalised_mse = |part: &crate::data::Part| {
        let est = p.values(&part.x, raw.width());
        let n = est.len().max(1) as f64;
        est.iter()
            .zip(&part.y)
            .map(|(e, y)| (norm.output.apply(*e) - norm.output.apply(*y)).powi(2))
            .sum::<f64>()
            / n
    };
    let train_loss = normalised_mse(&raw.train);
    let validation_loss = (!raw.validation.is_empty()).then(|| normalised_mse(&raw.validation));
    let envelope = learned_envelope(workspace, set).map_err(|e| err(e.to_string()))?;
    Ok(TrainedEstimator {
        spec: spec.clone(),
        networks: Vec::new(),
        envelope: Some(envelope),
        dataset: report,
        training: TrainingSummary {
            stop_reason: "least squares (no network)".into(),
            epochs: 0,
            train_loss,
            validation_loss,
            restart: 0,
            restarts: 0,
            members: 0,
            candidates: Vec::new(),
            validation_rmse: None,
            held_in_rmse: Vec::new(),
            full_scale: None,
        },
        physics: Some(p),
        channels: Some(EstimatorChannels {
            inputs: raw.inputs.clone(),
            output: raw.target.clone(),
            normalization: norm,
        }),
    })
}

/// The candidate that validates best, recording every candidate's figures in its training
/// summary. Without held-in figures: the lowest validation RMSE (the first on a tie, or
/// without validation data). With them: the smallest worst ratio to the best candidate over
/// the validation blocks and each held-in log ([`choice_scores`]), so that a candidate must
/// hold where the training drove and on every kind of driving it did not see. The validation
/// blocks alone favour whatever fits the training manoeuvres most closely; a residual network
/// that gains 1-5 % there can cost a factor of two on driving the training never saw (see the
/// module documentation).
fn choose_candidate(mut kept: Vec<TrainedEstimator>) -> TrainedEstimator {
    let mut scores: Vec<ArchScore> = kept
        .iter()
        .map(|t| ArchScore {
            candidate: t.structure().to_string(),
            validation_rmse: t.training.validation_rmse,
            held_in_rmse: t.training.held_in_rmse.clone(),
            score: None,
        })
        .collect();
    let scale = kept
        .iter()
        .filter_map(|t| t.training.full_scale)
        .filter(|s| s.is_finite())
        .fold(0.0, f64::max);
    let loss = choice_scores(&scores, RESOLUTION * scale);
    for (s, l) in scores.iter_mut().zip(&loss) {
        s.score = l.is_finite().then_some(*l);
    }
    let best = (0..kept.len())
        .min_by(|&a, &b| loss[a].total_cmp(&loss[b]))
        .expect("at least one candidate");
    let mut chosen = kept.swap_remove(best);
    if scores.len() > 1 {
        chosen.training.candidates = scores;
    }
    chosen
}

/// What [`choose_candidate`] minimises, per candidate. Where every candidate has an error on
/// each of the same held-in logs: the largest of its ratios to the best candidate,
/// `max(v / v_min, h_1 / h_1min, ..., h_L / h_Lmin)` over the validation RMSE `v` (where every
/// candidate has one) and the held-in errors `h_l` ([`LogRmse::judged`]: the median absolute
/// error). Each held-in log is a condition of its own (a speed, a road, a load): on one where
/// every candidate errs alike (an estimator of ax and ay cannot see a heavier car) all ratios
/// are near 1 and it decides nothing, where one candidate extrapolates badly its ratio shows
/// it. Otherwise: the validation RMSE.
///
/// Why the median on held-in logs, not the RMSE: every held-in run brakes and accelerates in
/// bends, and on friction 0.6 at 45 km/h the wheels lock and spin (slip up to 0.68). There no
/// estimator of the wheel speeds can know the yaw rate: every yaw-rate candidate errs by
/// 0.05-0.18 rad/s against 0.002-0.02 rad/s elsewhere (seed 1), and the RMSE of each run is
/// those few hundred samples. Which candidate fails least there (a clamped network) said
/// nothing about how it holds on the rest of the run, and decided the choice. The median
/// judges the bulk of each run; the validation RMSE still judges every training sample.
///
/// Errors below `floor` (in the target's unit, [`RESOLUTION`] of its full scale; 0 for none)
/// count as `floor`: two candidates that both err less than that are equally good there. The
/// floor applies to the ratios only: without held-in logs the validation RMSE decides as it
/// is.
pub(crate) fn choice_scores(scores: &[ArchScore], floor: f64) -> Vec<f64> {
    let labels =
        |s: &ArchScore| -> Vec<String> { s.held_in_rmse.iter().map(|h| h.log.clone()).collect() };
    let first = scores.first().map(labels).unwrap_or_default();
    let held = !first.is_empty() && scores.iter().all(|s| labels(s) == first);
    let validated = scores.iter().all(|s| s.validation_rmse.is_some());
    if !held {
        // A missing or NaN validation error counts as the worst.
        return scores
            .iter()
            .map(|s| match s.validation_rmse {
                Some(v) if !v.is_nan() => v,
                _ => f64::INFINITY,
            })
            .collect();
    }
    // a / m, with 0 / 0 = 1 (two exact fits are equally good).
    let ratio = |a: f64, m: f64| if a == m { 1.0 } else { a / m };
    let best = |f: &dyn Fn(&ArchScore) -> f64| scores.iter().map(f).fold(f64::INFINITY, f64::min);
    let vmin = best(&|s| {
        s.validation_rmse
            .filter(|v| !v.is_nan())
            .unwrap_or(f64::INFINITY)
    });
    // A held-in error that is not finite counts as the worst; one below the floor as it.
    let judged = |h: &LogRmse| {
        let v = h.judged();
        if v.is_finite() {
            v.max(floor)
        } else {
            f64::INFINITY
        }
    };
    let hmin: Vec<f64> = (0..first.len())
        .map(|l| best(&|s| judged(&s.held_in_rmse[l])))
        .collect();

    scores
        .iter()
        .map(|s| {
            let start = match s.validation_rmse.filter(|_| validated) {
                Some(v) if v.is_nan() => f64::INFINITY,
                Some(v) => ratio(v.max(floor), vmin.max(floor)),
                None => 1.0,
            };
            let r = s
                .held_in_rmse
                .iter()
                .zip(&hmin)
                .fold(start, |r, (h, m)| r.max(ratio(judged(h), *m)));
            if r.is_nan() {
                f64::INFINITY
            } else {
                r
            }
        })
        .collect()
}

/// The envelope of what an estimator learned from: workspace set `set`'s training and
/// validation samples, in its normalised input space.
fn learned_envelope(
    workspace: &Workspace,
    set: usize,
) -> Result<crate::nn::Envelope, crate::nn::envelope::EnvelopeError> {
    let train = workspace
        .samples(set, Which::Train)
        .expect("a workspace set has training samples");
    let mut learned = train.x().to_vec();
    if let Some(v) = workspace.samples(set, Which::Validation) {
        learned.extend_from_slice(v.x());
    }
    crate::nn::Envelope::fit(
        train.inputs(),
        &learned,
        crate::nn::envelope::DEFAULT_POINTS,
    )
}

/// What is kept of one estimator's restarts (`group`, trained on workspace set `set`).
#[allow(clippy::too_many_arguments)]
fn kept_estimator(
    workspace: &Workspace,
    set: usize,
    spec: &EstimatorSpec,
    report: DatasetReport,
    group: &[TrainResult],
    cfg: &TrainConfig,
    fingerprint: &str,
    engine_name: &str,
) -> Result<TrainedEstimator, TrainError> {
    let (restart, best) = group
        .iter()
        .enumerate()
        .min_by(|a, b| score(a.1).total_cmp(&score(b.1)))
        .expect("restarts >= 1");
    let err = |reason: String| TrainError::Data {
        estimator: spec.name.clone(),
        reason,
    };
    let layout = workspace.layout(set, spec.hidden, spec.arch)?;
    let members: Vec<(usize, &TrainResult)> = match cfg.use_restarts {
        RestartUse::Best => vec![(restart, best)],
        RestartUse::Ensemble => group.iter().enumerate().collect(),
    };
    let (_, _, _, n_train, n_val) = report.totals();
    let mut networks = Vec::with_capacity(members.len());
    let mut mlps = Vec::with_capacity(members.len());
    for (r, res) in &members {
        let mlp = Mlp::new(layout, res.params.clone()).map_err(|e| err(e.to_string()))?;
        let info = TrainingInfo {
            data_fingerprint: fingerprint.to_string(),
            seed: cfg.seed,
            init: format!("nguyen-widrow (restart {r} of {})", cfg.restarts),
            engine: engine_name.to_string(),
            samples: [n_train, n_val, 0],
            epochs: res.epochs,
            best_epoch: res.best_epoch,
            evaluations: res.evaluations,
            stop_reason: res.stop.to_string(),
            loss: res.loss.clone(),
            validation_loss: res.validation_loss.clone(),
            test_loss: None,
        };
        mlps.push(mlp.clone());
        networks.push(
            workspace
                .model(set, mlp, Some(info))
                .map_err(|e| err(e.to_string()))?,
        );
    }
    let train = workspace
        .samples(set, Which::Train)
        .expect("a workspace set has training samples");
    let train_loss = mean_mse(&mlps, train).map_err(&err)?;
    let validation_loss = match workspace.samples(set, Which::Validation) {
        Some(v) => Some(mean_mse(&mlps, v).map_err(&err)?),
        None => None,
    };
    let envelope = learned_envelope(workspace, set).map_err(|e| err(e.to_string()))?;
    Ok(TrainedEstimator {
        spec: spec.clone(),
        networks,
        envelope: Some(envelope),
        dataset: report,
        training: TrainingSummary {
            stop_reason: best.stop.to_string(),
            epochs: best.epochs,
            train_loss,
            validation_loss,
            restart,
            restarts: cfg.restarts,
            members: members.len(),
            candidates: Vec::new(),
            validation_rmse: None,
            held_in_rmse: Vec::new(),
            full_scale: None,
        },
        physics: None,
        channels: None,
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::data::dataset::tests::two_logs;
    use crate::engine::cpu::CpuEngine;
    use crate::estimators::spec::{catalogue, CatalogueConfig};
    use crate::log::{channels, Log};

    /// A smooth synthetic drive with every catalogue channel, whose targets are known
    /// functions of the networks' inputs (no simulator involved): `n` samples at 10 ms.
    #[allow(clippy::needless_range_loop)]
    pub(crate) fn synthetic_log(n: usize, phase: f64) -> Log {
        let infos = channels::catalogue();
        let mut cols = vec![vec![0.0; n]; infos.len()];
        let idx = |name: &str| infos.iter().position(|c| c.name == name).unwrap();
        for i in 0..n {
            let t = i as f64 * 0.01;
            let ax = 2.0 * (0.31 * t + phase).sin();
            let ay = 4.0 * (0.53 * t + 1.0 + phase).sin();
            let vx = 15.0 + 5.0 * (0.2 * t + phase).sin();
            let delta_sw = 0.12 * ay + 0.02 * (1.3 * t).sin();
            let yaw = ay / vx;
            let mut set = |name: &str, v: f64| cols[idx(name)][i] = v;
            set("t", t);
            set("ax", ax);
            set("ay", ay);
            set("vx", vx);
            set("delta_sw", delta_sw);
            set("yaw_rate", yaw);
            set("beta", 0.002 * ay - 0.5 * yaw / vx);
            for (k, w) in ["fl", "fr", "rl", "rr"].into_iter().enumerate() {
                let (front, left) = (k < 2, k % 2 == 0);
                let fz = 3200.0
                    + if front { -250.0 } else { 250.0 } * ax
                    + if left { -350.0 } else { 350.0 } * ay;
                let slip = 0.01 * ax * (1.0 + fz / 8000.0);
                let r = 0.3 - fz * 2e-6;
                set(&format!("fz_{w}"), fz);
                set(&format!("fy_{w}"), 0.25 * fz * ay / 4.0 + 30.0 * delta_sw);
                set(&format!("slip_{w}"), slip);
                set(
                    &format!("omega_{w}"),
                    vx * (1.0 - slip) / r + if left { -yaw } else { yaw },
                );
            }
        }
        Log::from_columns(infos, cols).unwrap()
    }

    /// A small catalogue (fz_fl, slip_fl, yaw_rate) with few hidden units, for fast tests.
    pub(crate) fn small_specs() -> Vec<EstimatorSpec> {
        catalogue(&CatalogueConfig::default())
            .into_iter()
            .filter(|s| ["fz_fl", "slip_fl", "yaw_rate", "fy_fr"].contains(&s.name.as_str()))
            .map(|mut s| {
                s.hidden = 6;
                s
            })
            .collect()
    }

    pub(crate) fn small_model(epochs: usize) -> (IntegratedModel, Log) {
        let (a, b) = (synthetic_log(3000, 0.0), synthetic_log(2000, 2.0));
        let logs = two_logs(&a, &b);
        let cfg = TrainConfig {
            epochs,
            restarts: 2,
            ..TrainConfig::new(5)
        };
        let mut engine = CpuEngine::new();
        let mut rounds = 0;
        let mut saw_datasets = false;
        let model = train_estimators(&small_specs(), &logs, &cfg, &mut engine, &mut |p| match p {
            TrainProgress::Datasets(r) => saw_datasets = r.len() == 4,
            TrainProgress::Round {
                epochs_done,
                epochs_total,
                ..
            } => {
                assert!(epochs_done <= epochs_total);
                rounds += 1;
            }
        })
        .unwrap();
        assert!(saw_datasets && rounds > 0);
        (model, synthetic_log(1500, 4.0))
    }

    #[test]
    fn every_network_learns_far_better_than_a_constant() {
        let (model, test) = small_model(150);
        assert_eq!(model.estimators().len(), 4);
        let out = model
            .run(
                LabelledLog {
                    label: "test",
                    log: &test,
                },
                super::super::integrated::FzSource::Logged,
            )
            .unwrap();
        for e in model.estimators() {
            let ex = dataset::extract(
                &e.spec,
                LabelledLog {
                    label: "test",
                    log: &test,
                },
            )
            .unwrap();
            let est = dataset::select_rows(out.get(&e.spec.name).unwrap(), &ex.rows);
            let mean = ex.target.iter().sum::<f64>() / ex.len() as f64;
            let sse = |f: &dyn Fn(usize) -> f64| -> f64 {
                (0..ex.len()).map(|i| (f(i) - ex.target[i]).powi(2)).sum()
            };
            let net = sse(&|i| est[i]);
            let constant = sse(&|_| mean);
            assert!(
                net < 0.05 * constant,
                "{}: {net} vs constant {constant}",
                e.spec.name
            );
            assert!(e.training.restart < 2 && e.training.restarts == 2);
            assert!(e.training.validation_loss.is_some());
        }
    }

    #[test]
    fn training_is_reproducible_from_the_seed() {
        let (a, _) = small_model(20);
        let (b, _) = small_model(20);
        assert_eq!(a.to_json(), b.to_json());
    }

    #[test]
    fn an_ensemble_keeps_every_restart_and_best_keeps_one() {
        let (a, b) = (synthetic_log(2000, 0.0), synthetic_log(1500, 2.0));
        let logs = two_logs(&a, &b);
        let specs: Vec<EstimatorSpec> = small_specs().into_iter().take(1).collect();
        let run = |keep| {
            let cfg = TrainConfig {
                epochs: 30,
                restarts: 3,
                use_restarts: keep,
                ..TrainConfig::new(9)
            };
            train_estimators(&specs, &logs, &cfg, &mut CpuEngine::new(), &mut |_| {}).unwrap()
        };
        let (ens, best) = (run(RestartUse::Ensemble), run(RestartUse::Best));
        let (e, b1) = (&ens.estimators()[0], &best.estimators()[0]);
        assert_eq!((e.networks.len(), e.training.members), (3, 3));
        assert_eq!((b1.networks.len(), b1.training.members), (1, 1));
        // The best network is one of the ensemble's members.
        assert!(e.networks.contains(&b1.networks[0]));
        // Inside the training range the estimate is the mean of the members.
        let x = [0.3, -1.0];
        let mean: f64 = e
            .networks
            .iter()
            .map(|m| m.predict(&x).unwrap()[0])
            .sum::<f64>()
            / 3.0;
        assert!((e.predict(&x).unwrap()[0] - mean).abs() < 1e-9);
    }

    #[test]
    fn zero_restarts_are_refused() {
        let a = synthetic_log(500, 0.0);
        let cfg = TrainConfig {
            restarts: 0,
            ..TrainConfig::new(1)
        };
        let e = train_estimators(
            &small_specs(),
            &[LabelledLog {
                label: "a",
                log: &a,
            }],
            &cfg,
            &mut CpuEngine::new(),
            &mut |_| {},
        )
        .unwrap_err();
        assert!(matches!(e, TrainError::Setting(_)), "{e}");
    }

    #[test]
    fn auto_trains_every_candidate_and_keeps_the_one_that_validates_best() {
        // The synthetic Fz is exactly eq. 1's structure: its least-squares fit recovers it, so
        // the structure alone or with a residual network that adds (almost) nothing must win
        // on validation.
        let (a, b) = (synthetic_log(2000, 0.0), synthetic_log(1500, 2.0));
        let logs = two_logs(&a, &b);
        let specs: Vec<EstimatorSpec> = small_specs()
            .into_iter()
            .filter(|s| s.variable == crate::estimators::spec::Variable::Fz)
            .collect();
        assert!(!specs.is_empty());
        let cfg = TrainConfig {
            epochs: 40,
            restarts: 2,
            arch: ArchPlan::all(ArchChoice::Auto),
            ..TrainConfig::new(3)
        };
        let seeds = [3, 4];
        let run = || {
            train_candidates_over_seeds(
                &specs,
                &logs,
                &[],
                &cfg,
                &seeds,
                &mut CpuEngine::new(),
                &mut |_| {},
            )
            .unwrap()
        };
        let cands = run();
        assert_eq!(cands.len(), 2);
        for c in &cands {
            let chosen = c.chosen().unwrap();
            let paper = c.of_arch(Arch::Mlp).unwrap().unwrap();
            let cascade = c.of_arch(Arch::Cascade).unwrap().unwrap();
            for ((e, p), k) in chosen
                .estimators()
                .iter()
                .zip(paper.estimators())
                .zip(cascade.estimators())
            {
                assert!(
                    ["greybox", "physics", "greybox+lp", "physics+lp"].contains(&e.structure()),
                    "{}: {}",
                    e.spec.name,
                    e.structure()
                );
                assert_eq!(p.structure(), "mlp");
                assert_eq!(k.structure(), "cascade");
                let names: Vec<&str> = e
                    .training
                    .candidates
                    .iter()
                    .map(|s| s.candidate.as_str())
                    .collect();
                assert_eq!(
                    names,
                    [
                        "mlp",
                        "cascade",
                        "greybox",
                        "physics",
                        "greybox+lp",
                        "physics+lp"
                    ]
                );
                // Without held-in logs nothing is judged on them.
                assert!(e
                    .training
                    .candidates
                    .iter()
                    .all(|s| s.held_in_rmse.is_empty()));
                let rmse = |t: &TrainedEstimator| t.training.validation_rmse.unwrap();
                assert!(rmse(e) <= rmse(p) && rmse(e) <= rmse(k));
                // The least-squares structure is eq. 1's with the synthetic car's numbers.
                let ph = e.physics.as_ref().unwrap();
                assert!((ph.coef[0] - 3200.0).abs() < 1.0, "{:?}", ph.coef);
                assert!(
                    rmse(e) < 0.1 * rmse(p).max(1.0),
                    "{} vs {}",
                    rmse(e),
                    rmse(p)
                );
            }
        }
        // The same run again gives the same models.
        let again = run();
        assert_eq!(
            cands[0].chosen().unwrap().to_json(),
            again[0].chosen().unwrap().to_json()
        );
    }

    fn score(candidate: &str, v: f64, h: &[f64]) -> ArchScore {
        ArchScore {
            candidate: candidate.into(),
            validation_rmse: Some(v),
            held_in_rmse: h
                .iter()
                .enumerate()
                .map(|(l, &rmse)| LogRmse {
                    log: format!("log {l}"),
                    rmse,
                    median_abs: None,
                })
                .collect(),
            score: None,
        }
    }

    #[test]
    fn held_in_logs_are_judged_by_the_median_error_and_a_non_finite_one_is_the_worst() {
        let with = |candidate: &str, v: f64, rmse: f64, median: f64| ArchScore {
            candidate: candidate.into(),
            validation_rmse: Some(v),
            held_in_rmse: vec![LogRmse {
                log: "bends".into(),
                rmse,
                median_abs: Some(median),
            }],
            score: None,
        };
        // `a` fails worse in a few locked-wheel samples (RMSE 3 against 1) but holds twice as
        // well over the rest of the run (median 1 against 2): `a` wins.
        let s = [with("a", 1.0, 3.0, 1.0), with("b", 1.0, 1.0, 2.0)];
        let c = choice_scores(&s, 0.0);
        assert_eq!(c, [1.0, 2.0]);
        // Without medians (older files) the RMSE decides.
        let mut old = s.clone();
        old.iter_mut()
            .for_each(|c| c.held_in_rmse[0].median_abs = None);
        assert_eq!(choice_scores(&old, 0.0), [3.0, 1.0]);
        // A candidate whose estimate was not finite on a held-in log is the worst.
        let s = [with("a", 1.0, f64::NAN, f64::NAN), with("b", 1.5, 1.0, 1.0)];
        let c = choice_scores(&s, 0.0);
        assert!(c[0].is_infinite() && c[1] == 1.5, "{c:?}");
        // So is one whose validation error is NaN, with held-in logs or without (a NaN
        // computed at run time has its sign bit set on x86, and total_cmp puts it first).
        let s = [with("a", -f64::NAN, 1.0, 1.0), with("b", 1.5, 1.0, 1.0)];
        let c = choice_scores(&s, 0.0);
        assert!(c[0].is_infinite() && c[1] == 1.0, "{c:?}");
        let s = [score("a", -f64::NAN, &[]), score("b", 1.5, &[])];
        assert_eq!(choice_scores(&s, 0.0), [f64::INFINITY, 1.5]);
    }

    #[test]
    fn the_choice_with_held_in_logs_takes_the_smallest_worst_ratio() {
        // Validation alone: the lowest validation RMSE.
        let s = [score("a", 1.0, &[]), score("b", 1.02, &[])];
        assert_eq!(choice_scores(&s, 0.0), [1.0, 1.02]);
        // A candidate 2 % worse on validation but best held-in (by 12 %) wins: ratios
        // max(1, 1.12) against max(1.02, 1).
        let s = [score("a", 1.0, &[1.12]), score("b", 1.02, &[1.0])];
        let c = choice_scores(&s, 0.0);
        assert!(
            (c[0] - 1.12).abs() < 1e-12 && (c[1] - 1.02).abs() < 1e-12,
            "{c:?}"
        );
        // One that is best held-in but four times worse on validation loses.
        let s = [score("a", 1.0, &[1.5]), score("b", 4.0, &[1.0])];
        let c = choice_scores(&s, 0.0);
        assert!(c[0] < c[1], "{c:?}");
        // Each log counts on its own: a log where both err alike (a car heavier than any
        // estimator of ax and ay can see) does not hide one where `a` errs twice as much.
        let s = [
            score("a", 1.0, &[2.0, 640.0]),
            score("b", 1.03, &[1.0, 641.0]),
        ];
        let c = choice_scores(&s, 0.0);
        assert!(
            (c[0] - 2.0).abs() < 1e-12 && (c[1] - 1.03).abs() < 1e-12,
            "{c:?}"
        );
        // The ratios do not depend on the unit.
        let k = 1000.0;
        let t = [
            score("a", k, &[2.0 * k, 640.0 * k]),
            score("b", 1.03 * k, &[k, 641.0 * k]),
        ];
        assert_eq!(choice_scores(&t, 0.0), c);
        // A candidate without held-in figures: validation alone for all.
        let s = [score("a", 1.0, &[3.0]), score("b", 2.0, &[])];
        assert_eq!(choice_scores(&s, 0.0), [1.0, 2.0]);
        // Without validation data (`--validation 0`) the held-in logs alone decide.
        let mut s = [score("a", 1.0, &[3.0]), score("b", 2.0, &[1.0])];
        s.iter_mut().for_each(|c| c.validation_rmse = None);
        assert_eq!(choice_scores(&s, 0.0), [3.0, 1.0]);
        // Two exact fits: equally good, and better than any other.
        let s = [
            score("a", 0.0, &[0.0]),
            score("b", 0.0, &[0.0]),
            score("c", 1.0, &[1.0]),
        ];
        let c = choice_scores(&s, 0.0);
        assert_eq!(&c[..2], [1.0, 1.0]);
        assert!(c[2] > 1.0, "{c:?}");
    }

    #[test]
    fn errors_below_the_floor_are_not_told_apart() {
        // A straight held-in run where the target is near 0: `b` errs 7 times less there
        // (2e-5 against 1.4e-4), `a` is better on validation and on a bend.
        let s = [
            score("a", 0.0025, &[1.2e-3, 1.4e-4]),
            score("b", 0.0015, &[3.3e-3, 2e-5]),
        ];
        let c = choice_scores(&s, 0.0);
        assert!(c[0] > c[1], "the near-zeros decide: {c:?}");
        // With a floor above both near-zeros, what the other logs tell decides.
        let c = choice_scores(&s, 7.5e-4);
        assert!((c[0] - 0.0025 / 0.0015).abs() < 1e-12, "{c:?}");
        assert!((c[1] - 3.3e-3 / 1.2e-3).abs() < 1e-12, "{c:?}");
        assert!(c[0] < c[1], "{c:?}");
        // Both below it on every log: equal; a NaN is still the worst whatever the floor.
        let s = [score("a", 1e-5, &[1e-6]), score("b", 2e-5, &[3e-6])];
        assert_eq!(choice_scores(&s, 1e-3), [1.0, 1.0]);
        let s = [score("a", f64::NAN, &[1e-6]), score("b", 2e-5, &[3e-6])];
        assert_eq!(choice_scores(&s, 1e-3), [f64::INFINITY, 1.0]);
        // A floor below every error changes nothing; the floor scales with the unit.
        let s = [score("a", 1.0, &[2.0]), score("b", 1.5, &[1.0])];
        assert_eq!(choice_scores(&s, 0.0), choice_scores(&s, 0.5));
        let k = 1000.0;
        let t = [score("a", k, &[2.0 * k]), score("b", 1.5 * k, &[k])];
        assert_eq!(choice_scores(&t, 0.5 * k), choice_scores(&s, 0.5));
    }

    /// Every `auto` candidate of the small catalogue's estimators that `keep` selects, trained
    /// on two logs made by `make` (1500 and 1200 samples) and judged on a third (800), one
    /// restart for `epochs`, with `seed`.
    fn auto_on_two_logs_and_one_held_in(
        make: &dyn Fn(usize, f64) -> Log,
        epochs: usize,
        seed: u64,
        keep: impl Fn(&EstimatorSpec) -> bool,
    ) -> Vec<Candidates> {
        let (a, b) = (make(1500, 0.0), make(1200, 2.0));
        let held = make(800, 5.0);
        let logs = two_logs(&a, &b);
        let held_in = [LabelledLog {
            label: "held",
            log: &held,
        }];
        let specs: Vec<EstimatorSpec> = small_specs().into_iter().filter(keep).collect();
        let cfg = TrainConfig {
            epochs,
            restarts: 1,
            arch: ArchPlan::all(ArchChoice::Auto),
            ..TrainConfig::new(seed)
        };
        train_candidates_over_seeds(
            &specs,
            &logs,
            &held_in,
            &cfg,
            &[seed],
            &mut CpuEngine::new(),
            &mut |_| {},
        )
        .unwrap()
    }

    #[test]
    fn the_dynamic_structure_finds_the_lag_of_a_sprung_load() {
        use crate::data::features::Feature;
        // A front-left load with a part that follows ay through the body's low-pass (12 rad/s,
        // damping 0.3, a point of the grid), and ay with a fast component that shows the lag:
        // the dynamic structure finds that filter and fits what the static one cannot.
        let lagged = |n: usize, phase: f64| {
            let log = synthetic_log(n, phase);
            let replace = |log: &Log, name: &str, col: Vec<f64>| {
                let cols = (0..log.channels().len())
                    .map(|i| {
                        if log.channels()[i].name == name {
                            col.clone()
                        } else {
                            log.column_at(i).to_vec()
                        }
                    })
                    .collect();
                Log::from_columns(log.channels().to_vec(), cols).unwrap()
            };
            let t = log.column("t").unwrap().to_vec();
            let ay: Vec<f64> = log
                .column("ay")
                .unwrap()
                .iter()
                .zip(&t)
                .map(|(a, t)| a + 1.5 * (8.0 * t + phase).sin())
                .collect();
            let log = replace(&log, "ay", ay);
            let lp = Feature::low_pass("ay", 12.0, 0.3)
                .evaluate(&log, "x")
                .unwrap();
            let (ax, ay) = (log.column("ax").unwrap(), log.column("ay").unwrap());
            let fz: Vec<f64> = (0..n)
                .map(|r| 3200.0 - 250.0 * ax[r] - 200.0 * ay[r] - 150.0 * lp[r])
                .collect();
            replace(&log, "fz_fl", fz)
        };
        let c = auto_on_two_logs_and_one_held_in(&lagged, 10, 1, |s| s.name == "fz_fl");
        let chosen = c[0].chosen().unwrap();
        let e = &chosen.estimators()[0];
        assert!(e.spec.has_dynamics(), "{}", e.structure());
        assert_eq!(e.spec.inputs[3], Feature::low_pass("ay", 12.0, 0.3));
        let rmse = |name: &str| {
            e.training
                .candidates
                .iter()
                .find(|s| s.candidate == name)
                .unwrap()
                .validation_rmse
                .unwrap()
        };
        // The lagged part is 150 N times the lag of a 1.5 m/s^2 swing at 8 rad/s.
        assert!(rmse("physics+lp") < 1e-6 * 3200.0, "{}", rmse("physics+lp"));
        assert!(rmse("physics") > 10.0, "{}", rmse("physics"));
    }

    #[test]
    fn the_yaw_rate_structure_with_the_speed_input_fits_what_the_loaded_radius_adds() {
        // Free-rolling wheels whose rolling radius shrinks with their load: the left-right
        // wheel-speed difference carries a term in ay vx beside the yaw rate, which the
        // structure with vx fits and the paper's inputs cannot.
        let rolling = |n: usize, phase: f64| {
            let log = synthetic_log(n, phase);
            let cols: Vec<Vec<f64>> = (0..log.channels().len())
                .map(|i| {
                    let name = log.channels()[i].name.as_str();
                    let Some(w) = name.strip_prefix("omega_") else {
                        return log.column_at(i).to_vec();
                    };
                    let c = |n: &str| log.column(n).unwrap();
                    let (vx, yaw, fz) = (c("vx"), c("yaw_rate"), c(&format!("fz_{w}")));
                    let side = if w.ends_with('l') { -0.7 } else { 0.7 };
                    (0..n)
                        .map(|r| (vx[r] + side * yaw[r]) / (0.3 - 2e-6 * fz[r]))
                        .collect()
                })
                .collect();
            Log::from_columns(log.channels().to_vec(), cols).unwrap()
        };
        let c = auto_on_two_logs_and_one_held_in(&rolling, 20, 3, |s| s.name == "yaw_rate");
        let chosen = c[0].chosen().unwrap();
        let scores = &chosen.estimators()[0].training.candidates;
        let names: Vec<&str> = scores.iter().map(|s| s.candidate.as_str()).collect();
        assert_eq!(
            names,
            [
                "mlp",
                "cascade",
                "greybox",
                "physics",
                "greybox+vx",
                "physics+vx"
            ]
        );
        let v = |n: &str| {
            scores
                .iter()
                .find(|s| s.candidate == n)
                .unwrap()
                .validation_rmse
                .unwrap()
        };
        assert!(
            v("physics+vx") < 0.2 * v("physics"),
            "{} vs {}",
            v("physics+vx"),
            v("physics")
        );
        assert!(scores.iter().all(|s| s.held_in_rmse.len() == 1));
        // Chosen by name, the speed structure reads vx as its fourth input, and the file reads
        // back and estimates the same.
        let m = c[0]
            .chosen_by(&ArchPlan::all(ArchChoice::PhysicsSpeed))
            .unwrap();
        let e = &m.estimators()[0];
        assert_eq!(e.structure(), "physics+vx");
        assert!(e.spec.has_speed() && e.spec.inputs.len() == 4);
        let names: Vec<&str> = e.input_channels().iter().map(|c| c.name.as_str()).collect();
        assert_eq!(
            names,
            ["omega_fl-omega_fr", "omega_fl-omega_rl", "ay", "vx"]
        );
        assert_eq!(e.physics.as_ref().unwrap().terms[3], [2, 3]);
        let x = [0.1, -0.2, 3.0, 20.0];
        let back = IntegratedModel::from_json(&m.to_json(), "mem").unwrap();
        assert_eq!(
            back.estimators()[0].predict(&x).unwrap(),
            e.predict(&x).unwrap()
        );
        // The paper's configuration is still the plain network on the paper's inputs.
        let paper = c[0].of_arch(Arch::Mlp).unwrap().unwrap();
        assert_eq!(paper.estimators()[0].spec.inputs.len(), 3);
    }

    #[test]
    fn held_in_logs_take_part_in_the_choice_and_the_physics_candidate_has_no_network() {
        let c = auto_on_two_logs_and_one_held_in(&synthetic_log, 30, 2, |s| {
            s.variable == crate::estimators::spec::Variable::Fz
        });
        let chosen = c[0].chosen().unwrap();
        for e in chosen.estimators() {
            let scores = &e.training.candidates;
            assert_eq!(scores.len(), 6);
            assert!(
                scores
                    .iter()
                    .all(|s| s.held_in_rmse.len() == 1 && s.held_in_rmse[0].log == "held"),
                "{scores:?}"
            );
            let scale = e
                .training
                .full_scale
                .expect("a chosen candidate's full scale");
            assert!(scale > 0.0, "{scale}");
            let best = choice_scores(scores, RESOLUTION * scale)
                .iter()
                .enumerate()
                .min_by(|a, b| a.1.total_cmp(b.1))
                .unwrap()
                .0;
            assert_eq!(e.structure(), scores[best].candidate);
        }
        // The physics candidate: no network, the structure's estimate, its channels, and a
        // model file that reads back and estimates the same.
        let only = c[0].chosen_by(&ArchPlan::all(ArchChoice::Physics)).unwrap();
        let e = &only.estimators()[0];
        assert_eq!((e.structure(), e.networks.len()), ("physics", 0));
        assert_eq!(e.unit(), "N");
        let x = [1.0, 2.0, -3.0, 0.5];
        let p = e.physics.as_ref().unwrap().values(&x, 2);
        assert_eq!(e.predict(&x).unwrap(), p);
        let a = e.assess(&x).unwrap();
        assert_eq!(a.spread, [0.0, 0.0]);
        assert!(a.envelope.iter().all(|v| v.is_finite()));
        let back = IntegratedModel::from_json(&only.to_json(), "mem").unwrap();
        assert_eq!(back.estimators()[0].predict(&x).unwrap(), p);
        // A file whose estimator has neither networks nor the structure's channels, or
        // channels other than its spec's, is refused on reading.
        let mut v: serde_json::Value = serde_json::from_str(&only.to_json()).unwrap();
        let channels = v["estimators"][0]
            .as_object_mut()
            .unwrap()
            .remove("channels")
            .unwrap();
        let e = IntegratedModel::from_json(&v.to_string(), "mem").unwrap_err();
        assert!(e.to_string().contains("has no network"), "{e}");
        v["estimators"][0]["channels"] = channels;
        v["estimators"][0]["channels"]["inputs"][0]["name"] = "vx".into();
        let e = IntegratedModel::from_json(&v.to_string(), "mem").unwrap_err();
        assert!(
            e.to_string()
                .contains("its structure's inputs are [vx, ay]"),
            "{e}"
        );
    }
}
