//! The stages of a reproduction before the report: simulate, train, evaluate, robustness and
//! the hidden-size scan. Each writes its own files into the output folder and returns what
//! the later stages and the report need.

use super::csv;
use super::{Event, ReproduceConfig, ReproduceError};
use crate::data::noise::NoiseModel;
use crate::engine::GradientEngine;
use crate::estimators::evaluate::{EvalOptions, EvalTable, Evaluation};
use crate::estimators::integrated::IntegratedModel;
use crate::estimators::reference::Reference;
use crate::estimators::spec::EstimatorSpec;
use crate::estimators::spec::{ArchChoice, ArchPlan};
use crate::estimators::train::{train_candidates_over_seeds, TrainConfig, TrainProgress};
use crate::experiments::evaluation;
use crate::experiments::robustness::{self, Condition, DegradationRow, SweepPoint};
use crate::experiments::scan::session::{self, OtherSettings, Session, SessionEvent};
use crate::experiments::scan::{self, EstimatorSummary, RunOptions, ScanConfig, ScanPlan};
use crate::experiments::study::{self, Run, CEASE, DLC};
use crate::experiments::training_set::{TrainingRun, TrainingSet};
use crate::fsio;
use crate::nn::Arch;
use crate::optim::train::TrainSettings;
use crate::sim::SimOptions;
use crate::vehicle::VehicleParams;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Where the stages write and report: the output folder, the files written so far, and the
/// caller's progress callback.
pub(super) struct Sink<'a> {
    /// The output folder.
    pub out: &'a Path,
    /// Every file written, in order.
    pub files: Vec<PathBuf>,
    /// The caller's progress callback.
    pub progress: &'a mut dyn FnMut(Event),
}

/// What is trained: the configuration, the chosen estimators and their training settings.
pub(super) struct Setup<'a> {
    /// The run's configuration.
    pub cfg: &'a ReproduceConfig,
    /// The estimators trained.
    pub specs: Vec<EstimatorSpec>,
    /// How they are trained.
    pub train_cfg: TrainConfig,
}

/// The simulated logs.
pub(super) struct Logs {
    /// The training set's runs, in its order (labelled by the runs' names).
    pub train: Vec<Run>,
    /// The other training set's runs (empty without a comparison), in its order; a run that
    /// simulates the same as one of the training set's is simulated once.
    pub compare_train: Vec<Run>,
    /// The held-in runs ([`TrainingSet::held_in`]) the best configuration's candidates are
    /// chosen on (empty without a best configuration); not written to `logs/`.
    pub held_in: Vec<Run>,
    /// The double lane change.
    pub dlc: Run,
    /// The cease manoeuvre.
    pub cease: Run,
    /// The double lane change under each untrained condition.
    pub conditions: Vec<(Condition, Run)>,
}

/// Simulates every manoeuvre and condition with `car`, and the held-in runs where the best
/// configuration leaves one of `specs` a choice, and writes the logs (not the held-in runs) to
/// `out/logs`.
pub(super) fn simulate(
    cfg: &ReproduceConfig,
    specs: &[EstimatorSpec],
    car: &VehicleParams,
    sink: &mut Sink<'_>,
) -> Result<Logs, ReproduceError> {
    let nominal = SimOptions::default();
    let train = simulate_set(&cfg.training_set, car, &[], sink)?;
    let compare_train = match &cfg.compare_set {
        Some(set) => {
            let known: Vec<(&TrainingRun, &Run)> =
                cfg.training_set.runs.iter().zip(&train).collect();
            simulate_set(set, car, &known, sink)?
        }
        None => Vec::new(),
    };
    // Only where the best configuration leaves some estimator a choice.
    let choice = specs.iter().any(|s| cfg.best_arch.leaves_choice(s));
    let held_in = if choice {
        simulate_set(&cfg.training_set.held_in(), car, &[], sink)?
    } else {
        Vec::new()
    };
    let mut sim = |car: &VehicleParams, manoeuvre: &str, options: &SimOptions, label: &str| {
        let mut report = |fraction| {
            (sink.progress)(Event::Simulate {
                name: label.to_string(),
                fraction,
            })
        };
        study::simulate_builtin(car, manoeuvre, options, label, &mut report)
    };
    let dlc = sim(car, DLC, &nominal, DLC)?;
    let cease = sim(car, CEASE, &nominal, CEASE)?;
    let mut conditions = Vec::new();
    if cfg.conditions {
        for c in robustness::conditions(car) {
            let r = sim(&c.vehicle, DLC, &c.options, &format!("{DLC} ({})", c.name))?;
            conditions.push((c, r));
        }
    }
    let logs = Logs {
        train,
        compare_train,
        held_in,
        dlc,
        cease,
        conditions,
    };
    for (name, r) in logs.named() {
        let p = sink.out.join("logs").join(format!("{name}.csv"));
        r.log.write_csv(&p)?;
        sink.files.push(p);
    }
    // The other set's own runs go to logs/SET/ (its runs equal to the training set's are there
    // already).
    if let Some(set) = &cfg.compare_set {
        for (run, r) in set.runs.iter().zip(&logs.compare_train) {
            let written = cfg
                .training_set
                .runs
                .iter()
                .any(|t| t.name == run.name && t.same_simulation(run));
            if !written {
                let p = sink
                    .out
                    .join("logs")
                    .join(&set.name)
                    .join(format!("{}.csv", run.name));
                r.log.write_csv(&p)?;
                sink.files.push(p);
            }
        }
    }
    Ok(logs)
}

/// Simulates every run of `set` with `car`; a run that simulates the same as one of `known`
/// takes its log.
fn simulate_set(
    set: &TrainingSet,
    car: &VehicleParams,
    known: &[(&TrainingRun, &Run)],
    sink: &mut Sink<'_>,
) -> Result<Vec<Run>, ReproduceError> {
    let mut out = Vec::with_capacity(set.runs.len());
    for run in &set.runs {
        if let Some((_, r)) = known.iter().find(|(k, _)| k.same_simulation(run)) {
            out.push(Run {
                label: run.name.clone(),
                log: r.log.clone(),
            });
            continue;
        }
        let one = TrainingSet {
            runs: vec![run.clone()],
            ..set.clone()
        };
        let progress = &mut sink.progress;
        let mut runs = one.simulate(car, &mut |name, fraction| {
            progress(Event::Simulate {
                name: name.to_string(),
                fraction,
            })
        })?;
        out.push(runs.remove(0));
    }
    Ok(out)
}

impl Logs {
    /// Every log with its file name: the manoeuvre's name, `double_lane_change-CONDITION` for
    /// the conditions.
    fn named(&self) -> Vec<(String, &Run)> {
        let mut named: Vec<(String, &Run)> =
            self.train.iter().map(|r| (r.label.clone(), r)).collect();
        named.push((DLC.to_string(), &self.dlc));
        named.push((CEASE.to_string(), &self.cease));
        for (c, r) in &self.conditions {
            named.push((format!("{DLC}-{}", c.name), r));
        }
        named
    }
}

impl<'a> Setup<'a> {
    /// The estimators `cfg` names, trained as `cfg` says.
    pub(super) fn new(cfg: &'a ReproduceConfig) -> Result<Self, ReproduceError> {
        Ok(Setup {
            cfg,
            specs: study::select_estimators(&cfg.estimators)?,
            train_cfg: TrainConfig {
                epochs: cfg.epochs,
                max_fail: cfg.max_fail,
                restarts: cfg.restarts,
                vehicle: Some("e30_325i (built-in)".into()),
                // The paper configuration (plain MLPs) and the best one come from one batch:
                // plain networks for every estimator, the other candidates where the best may use them.
                arch: if cfg.best_arch == ArchPlan::default() {
                    ArchPlan::default()
                } else {
                    ArchPlan::all(ArchChoice::Auto)
                },
                ..TrainConfig::new(cfg.seed)
            },
        })
    }
}

/// The trained models, one per seed.
pub(super) struct Trained {
    /// Each seed with its model, in the order of [`ReproduceConfig::seeds`]: the paper
    /// configuration (plain MLPs).
    pub models: Vec<(u64, IntegratedModel)>,
    /// The best configuration's models ([`ReproduceConfig::best_arch`]), when it is not the
    /// paper configuration.
    pub best: Option<Vec<(u64, IntegratedModel)>>,
    /// The first seed's yaw-rate estimators, every candidate the best configuration trained
    /// (empty where it trains one): the diagnosis keeps the one that finds gyro faults best
    /// on held-in logs ([`crate::experiments::diagnosis::choose_gyro_sensor`]).
    pub gyro_candidates: Vec<crate::estimators::integrated::TrainedEstimator>,
}

impl Trained {
    /// The first seed's model: the one exported, drawn and diagnosed.
    pub fn first(&self) -> &IntegratedModel {
        &self.models[0].1
    }
}

/// The file of one seed's model beside `path` (`estimators.json` -> `estimators.seed-3.json`).
pub fn seed_model_path(path: &Path, seed: u64) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "estimators".into());
    let name = match path.extension() {
        Some(ext) => format!("{stem}.seed-{seed}.{}", ext.to_string_lossy()),
        None => format!("{stem}.seed-{seed}"),
    };
    path.with_file_name(name)
}

/// The report's event for a training round (none for the dataset reports).
pub(super) fn train_event(p: &TrainProgress) -> Option<Event> {
    match p {
        TrainProgress::Round {
            round,
            active,
            networks,
            ..
        } => Some(Event::Train {
            round: *round,
            active: *active,
            networks: *networks,
        }),
        TrainProgress::Datasets(_) => None,
    }
}

/// Trains `specs` on the training logs, every seed's networks in one batch, and writes
/// `out/estimators.json` (the first seed's model, exported to `out/export`) and, with more
/// than one seed, every seed's model as `out/estimators.seed-S.json`.
pub(super) fn train(
    setup: &Setup<'_>,
    logs: &Logs,
    engine: &mut dyn GradientEngine,
    sink: &mut Sink<'_>,
) -> Result<Trained, ReproduceError> {
    let train_logs = study::labelled(&logs.train);
    let held_in = study::labelled(&logs.held_in);
    let (specs, train_cfg) = (&setup.specs, &setup.train_cfg);
    let seeds = &setup.cfg.seeds;
    let progress = &mut sink.progress;
    let candidates = train_candidates_over_seeds(
        specs,
        &train_logs,
        &held_in,
        train_cfg,
        seeds,
        engine,
        &mut |p| {
            if let Some(e) = train_event(p) {
                progress(e)
            }
        },
    )?;
    let paper = candidates
        .iter()
        .map(|c| {
            c.of_arch(Arch::Mlp)
                .expect("plain networks are always trained")
        })
        .collect::<Result<Vec<_>, _>>()?;
    let best = if setup.cfg.best_arch == ArchPlan::default() {
        None
    } else {
        let best = candidates
            .iter()
            .map(|c| c.chosen_by(&setup.cfg.best_arch))
            .collect::<Result<Vec<_>, _>>()?;
        Some(seeds.iter().copied().zip(best).collect())
    };
    let gyro_candidates = match (&best, candidates.first()) {
        (Some(_), Some(c)) => c.of_estimator("yaw_rate").to_vec(),
        _ => Vec::new(),
    };
    let trained = Trained {
        models: seeds.iter().copied().zip(paper).collect(),
        best,
        gyro_candidates: if gyro_candidates.len() > 1 {
            gyro_candidates
        } else {
            Vec::new()
        },
    };
    let model_path = sink.out.join("estimators.json");
    fsio::atomic_write_bytes(&model_path, trained.first().to_json().as_bytes())?;
    sink.files.extend(crate::export::export_all(
        trained.first(),
        &model_path,
        &sink.out.join("export"),
    )?);
    sink.files.push(model_path.clone());
    if let Some(best) = &trained.best {
        let p = sink.out.join("estimators-best.json");
        fsio::atomic_write_bytes(&p, best[0].1.to_json().as_bytes())?;
        sink.files.push(p);
    }
    if trained.models.len() > 1 {
        for (seed, m) in &trained.models {
            let p = seed_model_path(&model_path, *seed);
            fsio::atomic_write_bytes(&p, m.to_json().as_bytes())?;
            sink.files.push(p);
        }
    }
    Ok(trained)
}

/// The evaluations on the two test manoeuvres: medians over seeds, with the first seed's
/// series for the figures.
pub(super) struct Tests {
    /// On the double lane change.
    pub dlc: Evaluation,
    /// On the cease manoeuvre.
    pub cease: Evaluation,
}

/// Evaluates every seed's model on `log` and combines the tables over the seeds; the series
/// are the first seed's.
pub(super) fn evaluate_over_seeds(
    trained: &Trained,
    log: &dyn Fn(&IntegratedModel, u64) -> Result<Evaluation, ReproduceError>,
) -> Result<Evaluation, ReproduceError> {
    let evals = trained
        .models
        .iter()
        .map(|(s, m)| Ok((*s, log(m, *s)?)))
        .collect::<Result<Vec<_>, ReproduceError>>()?;
    let tables: Vec<(u64, &EvalTable)> = evals.iter().map(|(s, e)| (*s, &e.table)).collect();
    let table = EvalTable::over_seeds(&tables).map_err(|e| ReproduceError::Seeds(e.to_string()))?;
    let series = evals
        .into_iter()
        .next()
        .expect("one seed at least")
        .1
        .series;
    Ok(Evaluation { table, series })
}

/// Evaluates every seed's model on the double lane change and the cease manoeuvre, and writes
/// `out/evaluation.csv` (medians over seeds with their ranges).
pub(super) fn evaluate(
    trained: &Trained,
    reference: &Reference,
    logs: &Logs,
    sink: &mut Sink<'_>,
) -> Result<Tests, ReproduceError> {
    let opts = EvalOptions::default();
    let on = |run: &Run| {
        evaluate_over_seeds(trained, &|m, _| {
            Ok(crate::estimators::evaluate::evaluate(
                m,
                reference,
                run.labelled(),
                &opts,
            )?)
        })
    };
    let tests = Tests {
        dlc: on(&logs.dlc)?,
        cease: on(&logs.cease)?,
    };
    let both = evaluation::combined(&[&tests.dlc, &tests.cease]);
    let path = sink.out.join("evaluation.csv");
    sink.files
        .push(evaluation::write_metrics_csv(&path, &both)?);
    Ok(tests)
}

/// The seed of the eq. 5 noise draw (Fig. 11): one draw for every seed's model and every stage
/// that judges eq. 5 (robustness, the best configuration, the comparison of training sets).
pub(super) fn eq5_seed(cfg: &ReproduceConfig) -> u64 {
    scan::job_seed(cfg.seed, "eq5", 0, 0)
}

/// What the robustness tests found.
pub(super) struct Robustness {
    /// The double lane change with the paper's eq. 5 noise on every input.
    pub eq5: Evaluation,
    /// The seed of that noise.
    pub eq5_seed: u64,
    /// The noise sweep.
    pub sweep: Vec<SweepPoint>,
    /// The double lane change under each untrained condition.
    pub conditions: Vec<(Condition, Evaluation)>,
    /// Every estimator's total error under each test, against the nominal one.
    pub degradation: Vec<DegradationRow>,
    /// The tests' names, in the order of [`DegradationRow::tests`].
    pub test_names: Vec<String>,
}

/// Runs eq. 5, the noise sweep and the untrained conditions, and writes `out/robustness.csv`
/// and `out/noise-sweep.csv`.
pub(super) fn robustness(
    cfg: &ReproduceConfig,
    trained: &Trained,
    reference: &Reference,
    (logs, tests): (&Logs, &Tests),
    sink: &mut Sink<'_>,
) -> Result<Robustness, ReproduceError> {
    let opts = EvalOptions::default();
    let dlc = logs.dlc.labelled();
    // The same noise for every seed's model: the seeds differ only in training.
    let eq5_seed = eq5_seed(cfg);
    let eq5 = evaluate_over_seeds(trained, &|m, _| {
        Ok(robustness::evaluate_noisy(
            m,
            reference,
            dlc,
            &NoiseModel::PAPER_EQ5,
            eq5_seed,
            &opts,
        )?)
    })?;
    let models: Vec<&IntegratedModel> = trained.models.iter().map(|(_, m)| m).collect();
    let sweep = robustness::sweep(&models, reference, dlc, &cfg.sweep, &opts, &mut |d, t| {
        (sink.progress)(Event::Sweep { done: d, total: t })
    })?;
    let conditions = logs
        .conditions
        .iter()
        .map(|(c, r)| {
            let e = evaluate_over_seeds(trained, &|m, _| {
                Ok(crate::estimators::evaluate::evaluate(
                    m,
                    reference,
                    r.labelled(),
                    &opts,
                )?)
            })?;
            Ok((c.clone(), e))
        })
        .collect::<Result<Vec<_>, ReproduceError>>()?;
    let mut named: Vec<(String, &EvalTable)> = vec![
        ("changed driver (cease)".into(), &tests.cease.table),
        ("eq. 5 noise 20 %".into(), &eq5.table),
    ];
    for (c, e) in &conditions {
        named.push((c.name.clone(), &e.table));
    }
    let tables: Vec<&EvalTable> = named.iter().map(|(_, t)| *t).collect();
    let degradation = robustness::degradation(&tests.dlc.table, &tables);
    let test_names: Vec<String> = named.iter().map(|(n, _)| n.clone()).collect();
    let out = sink.out;
    let files = &mut sink.files;
    files.push(csv::write_degradation(
        &out.join("robustness.csv"),
        &degradation,
        &test_names,
    )?);
    files.push(csv::write_sweep(&out.join("noise-sweep.csv"), &sweep)?);
    Ok(Robustness {
        eq5,
        eq5_seed,
        sweep,
        conditions,
        degradation,
        test_names,
    })
}

/// What the scan found: its description and summaries (none when nothing was scanned).
#[derive(Default)]
pub(super) struct Scanned {
    /// Per scanned estimator.
    pub summaries: Vec<EstimatorSummary>,
    /// The scan's description.
    pub config: Option<ScanConfig>,
}

/// Scans the hidden size of the configured estimators that are trained, resumably in
/// `out/scan` (a scan there with other settings is replaced: the folder is this command's own
/// output), on the same data as the estimators.
pub(super) fn scan(
    setup: &Setup<'_>,
    logs: &Logs,
    engine: &mut dyn GradientEngine,
    sink: &mut Sink<'_>,
    stop: &dyn Fn() -> bool,
) -> Result<Scanned, ReproduceError> {
    let (cfg, specs, train_cfg) = (setup.cfg, &setup.specs, &setup.train_cfg);
    let scanned: Vec<EstimatorSpec> = cfg
        .scan_estimators
        .iter()
        .filter_map(|n| specs.iter().find(|s| &s.name == n).cloned())
        .collect();
    if scanned.is_empty() {
        return Ok(Scanned::default());
    }
    let setup = |e: &dyn std::fmt::Display| ReproduceError::ScanSetup(e.to_string());
    let train_logs = study::labelled(&logs.train);
    let datasets = session::catalogue_datasets(
        &scanned,
        &train_logs,
        Some(logs.dlc.labelled()),
        &train_cfg.dataset,
    )?;
    let names = scanned.iter().map(|s| s.name.clone()).collect();
    let session = Session {
        datasets: &datasets,
        plan: ScanPlan::new(names, cfg.scan_hidden.clone(), cfg.scan_restarts, cfg.seed)
            .map_err(|e| setup(&e))?,
        settings: TrainSettings::default()
            .with_epochs(cfg.scan_epochs)
            .with_max_fail(cfg.scan_max_fail)
            .map_err(|e| setup(&e))?,
        arch: crate::nn::Arch::Mlp,
        run: RunOptions::default(),
        checkpoint: Duration::from_secs(10),
        tolerance: cfg.tolerance,
        other_settings: OtherSettings::StartAfresh,
    };
    let progress = &mut sink.progress;
    let outcome = session::run_in(
        &sink.out.join("scan"),
        engine,
        session,
        &mut |e| match e {
            SessionEvent::Note(n) => progress(Event::Note(n)),
            SessionEvent::Progress(p) => progress(Event::Scan(p)),
        },
        stop,
    )?;
    let Some((summaries, written)) = outcome.finished else {
        return Err(ReproduceError::Interrupted("scan"));
    };
    sink.files.push(outcome.files.csv);
    sink.files.extend(written);
    Ok(Scanned {
        summaries,
        config: Some(outcome.config),
    })
}
