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
use crate::estimators::train::{train_estimators, TrainConfig, TrainProgress};
use crate::experiments::evaluation;
use crate::experiments::robustness::{self, Condition, DegradationRow, SweepPoint};
use crate::experiments::scan::session::{self, OtherSettings, Session, SessionEvent};
use crate::experiments::scan::{self, EstimatorSummary, RunOptions, ScanConfig, ScanPlan};
use crate::experiments::study::{self, Run, CEASE, DLC, TRAINING};
use crate::fsio;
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
    /// The training manoeuvres, in [`TRAINING`] order.
    pub train: Vec<Run>,
    /// The double lane change.
    pub dlc: Run,
    /// The cease manoeuvre.
    pub cease: Run,
    /// The double lane change under each untrained condition.
    pub conditions: Vec<(Condition, Run)>,
}

/// Simulates every manoeuvre and condition with `car`, and writes the logs to `out/logs`.
pub(super) fn simulate(
    cfg: &ReproduceConfig,
    car: &VehicleParams,
    sink: &mut Sink<'_>,
) -> Result<Logs, ReproduceError> {
    let mut sim = |car: &VehicleParams, manoeuvre: &str, options: &SimOptions, label: &str| {
        let mut report = |fraction| {
            (sink.progress)(Event::Simulate {
                name: label.to_string(),
                fraction,
            })
        };
        study::simulate_builtin(car, manoeuvre, options, label, &mut report)
    };
    let nominal = SimOptions::default();
    let train = TRAINING
        .iter()
        .map(|m| sim(car, m, &nominal, m))
        .collect::<Result<Vec<_>, _>>()?;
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
        dlc,
        cease,
        conditions,
    };
    for (name, r) in logs.named() {
        let p = sink.out.join("logs").join(format!("{name}.csv"));
        r.log.write_csv(&p)?;
        sink.files.push(p);
    }
    Ok(logs)
}

impl Logs {
    /// Every log with its file name: the manoeuvre's name, `double_lane_change-CONDITION` for
    /// the conditions.
    fn named(&self) -> Vec<(String, &Run)> {
        let mut named: Vec<(String, &Run)> = TRAINING
            .iter()
            .map(|s| s.to_string())
            .zip(&self.train)
            .collect();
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
                seed: cfg.seed,
                epochs: cfg.epochs,
                max_fail: cfg.max_fail,
                restarts: cfg.restarts,
                vehicle: Some("e30_325i (built-in)".into()),
                ..TrainConfig::new(cfg.seed)
            },
        })
    }
}

/// Trains `specs` on the training logs in one batch, and writes `out/estimators.json`.
pub(super) fn train(
    setup: &Setup<'_>,
    logs: &Logs,
    engine: &mut dyn GradientEngine,
    sink: &mut Sink<'_>,
) -> Result<IntegratedModel, ReproduceError> {
    let train_logs = study::labelled(&logs.train);
    let (specs, train_cfg) = (&setup.specs, &setup.train_cfg);
    let progress = &mut sink.progress;
    let model = train_estimators(specs, &train_logs, train_cfg, engine, &mut |p| {
        if let TrainProgress::Round {
            round,
            active,
            networks,
            ..
        } = p
        {
            progress(Event::Train {
                round: *round,
                active: *active,
                networks: *networks,
            })
        }
    })?;
    let model_path = sink.out.join("estimators.json");
    fsio::atomic_write_bytes(&model_path, model.to_json().as_bytes())?;
    sink.files.extend(crate::export::export_all(
        &model,
        &model_path,
        &sink.out.join("export"),
    )?);
    sink.files.push(model_path);
    Ok(model)
}

/// The evaluations on the two test manoeuvres.
pub(super) struct Tests {
    /// On the double lane change.
    pub dlc: Evaluation,
    /// On the cease manoeuvre.
    pub cease: Evaluation,
}

/// Evaluates `model` on the double lane change and the cease manoeuvre, and writes
/// `out/evaluation.csv`.
pub(super) fn evaluate(
    model: &IntegratedModel,
    reference: &Reference,
    logs: &Logs,
    sink: &mut Sink<'_>,
) -> Result<Tests, ReproduceError> {
    let opts = EvalOptions::default();
    let [dlc, cease] = [&logs.dlc, &logs.cease]
        .map(|r| crate::estimators::evaluate::evaluate(model, reference, r.labelled(), &opts));
    let tests = Tests {
        dlc: dlc?,
        cease: cease?,
    };
    let both = evaluation::combined(&[&tests.dlc, &tests.cease]);
    let path = sink.out.join("evaluation.csv");
    sink.files
        .push(evaluation::write_metrics_csv(&path, &both)?);
    Ok(tests)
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
    model: &IntegratedModel,
    reference: &Reference,
    (logs, tests): (&Logs, &Tests),
    sink: &mut Sink<'_>,
) -> Result<Robustness, ReproduceError> {
    let opts = EvalOptions::default();
    let dlc = logs.dlc.labelled();
    let eq5_seed = scan::job_seed(cfg.seed, "eq5", 0, 0);
    let eq5 = robustness::evaluate_noisy(
        model,
        reference,
        dlc,
        &NoiseModel::PAPER_EQ5,
        eq5_seed,
        &opts,
    )?;
    let sweep = robustness::sweep(model, reference, dlc, &cfg.sweep, &opts, &mut |d, t| {
        (sink.progress)(Event::Sweep { done: d, total: t })
    })?;
    let conditions = logs
        .conditions
        .iter()
        .map(|(c, r)| {
            let e = crate::estimators::evaluate::evaluate(model, reference, r.labelled(), &opts)?;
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
            .with_max_fail(cfg.max_fail)
            .map_err(|e| setup(&e))?,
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
