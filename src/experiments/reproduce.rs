//! `vestim reproduce`: the paper's study end to end, from the built-in car to the written
//! report.
//!
//! 1. **Simulate** the built-in BMW 325i (E30) through the training manoeuvres (slalom,
//!    velocity profile; the advanced PID driver) and the test manoeuvres (double lane change;
//!    cease manoeuvre, driven by the primitives), and the double lane change under each
//!    untrained condition ([`super::robustness::conditions`]). Logs go to `logs/`.
//! 2. **Train** every estimator of the catalogue in one lock-step batch
//!    ([`crate::estimators::train`]) on the given engine (the GPU when there is one); the
//!    integrated model goes to `estimators.json`.
//! 3. **Evaluate** on the double lane change and the cease manoeuvre against the physical
//!    baselines ([`crate::estimators::evaluate`]): `evaluation.csv`.
//! 4. **Robustness**: the paper's eq. 5 at 20 % on every measured input, the noise sweep
//!    (0-50 %, every noise model) and the untrained conditions ([`super::robustness`]):
//!    `robustness.csv`, `noise-sweep.csv`.
//! 5. **Scan** the hidden size of one estimator per family ([`super::scan`]), resumable in
//!    `scan/`.
//! 6. **Report**: every figure (`figures/`), `report.md` and a self-contained `report.html`
//!    ([`super::report`]), with the paper's numbers beside vestim's.
//!
//! Every step is seeded from [`ReproduceConfig::seed`]; nothing in the written files depends
//! on the clock, so the same seed (on the same engine) gives the same files, byte for byte.
//! Timings are returned ([`Outputs::timings`]) for the caller to print or store apart.

use super::figures;
use super::report::{Document, Item, ReportError};
use super::robustness::{self, Condition, DegradationRow, RobustnessError, SweepPoint, SweepSpec};
use super::scan::{
    self, store, train::EngineTrainer, EstimatorSummary, RunOptions, ScanConfig, ScanPlan,
    ScanProgress, Shard,
};
use crate::data::dataset::{DatasetError, LabelledLog};
use crate::data::noise::{NoiseKind, NoiseModel};
use crate::engine::GradientEngine;
use crate::estimators::evaluate::{
    self, paper_comparison, EvalOptions, EvalTable, EvaluateError, Evaluation, Method, PaperRow,
    Segment,
};
use crate::estimators::integrated::IntegratedModel;
use crate::estimators::reference::{Reference, ReferenceParams};
use crate::estimators::spec::{self, CatalogueConfig, EstimatorSpec};
use crate::estimators::train::{train_estimators, TrainConfig, TrainError, TrainProgress};
use crate::fsio::{self, WriteError};
use crate::log::Log;
use crate::metrics;
use crate::optim::train::TrainSettings;
use crate::plot::{Bars, PlotError};
use crate::report::table::{fmt_sig, Table};
use crate::sim::{self, Manoeuvre, SimError, SimOptions};
use crate::vehicle::VehicleParams;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The training manoeuvres (the paper's §3.1).
pub const TRAINING: [&str; 2] = ["slalom", "velocity_profile"];
/// The double lane change (§3.2.1), the test manoeuvre.
pub const DLC: &str = "double_lane_change";
/// The cease manoeuvre (§3.2.2), the changed-driver test.
pub const CEASE: &str = "cease";

/// What to run.
#[derive(Debug, Clone, PartialEq)]
pub struct ReproduceConfig {
    /// Master seed of every random draw.
    pub seed: u64,
    /// Estimators to train (catalogue names); empty trains the whole catalogue.
    pub estimators: Vec<String>,
    /// Most BFGS epochs of the main estimators.
    pub epochs: usize,
    /// Restarts of the main estimators (kept as an averaged ensemble).
    pub restarts: usize,
    /// Validation failures in a row that stop a network.
    pub max_fail: usize,
    /// Estimators whose hidden size is scanned (empty: no scan).
    pub scan_estimators: Vec<String>,
    /// Hidden sizes scanned.
    pub scan_hidden: Vec<usize>,
    /// Restarts per scanned size.
    pub scan_restarts: usize,
    /// Most epochs of a scanned network.
    pub scan_epochs: usize,
    /// The noise sweep.
    pub sweep: SweepSpec,
    /// Whether to simulate and evaluate the untrained conditions.
    pub conditions: bool,
    /// The scan's size rule tolerance (0.05: within 5 % of the best median).
    pub tolerance: f64,
    /// Whether this is the full run (for the report's wording).
    pub full: bool,
}

impl ReproduceConfig {
    /// The quick default: the whole catalogue trained as in the paper (trainbfg's 1000 epochs,
    /// 3 restarts), the noise sweep at every 10 % with 3 draws, and a scan of every third size
    /// up to 60 plus the paper's (23 sizes, 3 restarts, 500 epochs) of one estimator per
    /// family; well under a minute on two CPU cores (see the README for measured times).
    pub fn quick(seed: u64) -> Self {
        let mut scan_hidden: Vec<usize> = (1..=60).step_by(3).collect();
        scan_hidden.extend([19, 37, 40, 53, 60]);
        scan_hidden.sort_unstable();
        scan_hidden.dedup();
        Self {
            seed,
            estimators: Vec::new(),
            epochs: 1000,
            restarts: 3,
            max_fail: 20,
            scan_estimators: FAMILY_REPRESENTATIVES.map(String::from).to_vec(),
            scan_hidden,
            scan_restarts: 3,
            scan_epochs: 500,
            sweep: SweepSpec {
                kinds: NoiseKind::ALL.to_vec(),
                levels: (0..=5).map(|k| k as f64 * 0.1).collect(),
                seeds: 3,
                seed,
            },
            conditions: true,
            tolerance: 0.05,
            full: false,
        }
    }

    /// The complete study: 5 restarts for the main estimators, the scan of every size 1..60
    /// with 10 restarts and 1000 epochs, the noise sweep at every 5 % with 5 draws.
    pub fn full(seed: u64) -> Self {
        Self {
            restarts: 5,
            scan_hidden: (1..=60).collect(),
            scan_restarts: 10,
            scan_epochs: 1000,
            sweep: SweepSpec::full(5, seed),
            full: true,
            ..Self::quick(seed)
        }
    }
}

/// The stages, in order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Simulating the manoeuvres.
    Simulate,
    /// Training the estimators.
    Train,
    /// Evaluating them.
    Evaluate,
    /// Robustness tests.
    Robustness,
    /// The hidden-size scan.
    Scan,
    /// Figures and report.
    Report,
}

impl Stage {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Simulate => "simulate",
            Stage::Train => "train",
            Stage::Evaluate => "evaluate",
            Stage::Robustness => "robustness",
            Stage::Scan => "scan",
            Stage::Report => "report",
        }
    }
}

/// Where a run is.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// A stage starts.
    Stage(Stage),
    /// A simulation progressed.
    Simulate {
        /// The run (manoeuvre and condition).
        name: String,
        /// Fraction done.
        fraction: f64,
    },
    /// A training round finished.
    Train {
        /// Rounds so far.
        round: usize,
        /// Networks still training.
        active: usize,
        /// Networks in the batch.
        networks: usize,
    },
    /// Noise-sweep evaluations done of total.
    Sweep {
        /// Done.
        done: usize,
        /// Total.
        total: usize,
    },
    /// The scan progressed.
    Scan(ScanProgress),
    /// Something the user should know (printed on its own line).
    Note(String),
}

/// Why a run failed.
#[derive(Debug, thiserror::Error)]
pub enum ReproduceError {
    /// A simulation failed.
    #[error("simulating {name}: {source}")]
    Simulate {
        /// The run.
        name: String,
        /// Why (boxed: a simulation error is large).
        #[source]
        source: Box<SimError>,
    },
    /// A built-in manoeuvre is missing.
    #[error("built-in manoeuvre {name}: {source}")]
    Manoeuvre {
        /// The manoeuvre.
        name: String,
        /// Why.
        #[source]
        source: sim::ManoeuvreError,
    },
    /// An estimator name that is not in the catalogue.
    #[error("estimator {0:?} is not in the catalogue; the names are {1}")]
    UnknownEstimator(String, String),
    /// Training failed.
    #[error(transparent)]
    Train(#[from] TrainError),
    /// Evaluation failed.
    #[error(transparent)]
    Evaluate(#[from] EvaluateError),
    /// A robustness test failed.
    #[error(transparent)]
    Robustness(#[from] RobustnessError),
    /// A scan dataset could not be built.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// The scan failed.
    #[error("hidden-size scan: {0}")]
    Scan(String),
    /// The diagnosis campaign failed.
    #[error("diagnosis: {0}")]
    Diagnosis(String),
    /// The baselines' parameters are invalid.
    #[error("physical baselines: {0}")]
    Physics(#[from] crate::estimators::physics::PhysicsError),
    /// A file could not be written.
    #[error(transparent)]
    Write(#[from] WriteError),
    /// A log could not be written.
    #[error(transparent)]
    Log(#[from] crate::log::LogError),
    /// A figure could not be drawn.
    #[error("figure {name}: {source}")]
    Plot {
        /// The figure.
        name: String,
        /// Why.
        #[source]
        source: PlotError,
    },
    /// The report could not be written.
    #[error(transparent)]
    Report(#[from] ReportError),
    /// Stopped from outside (Ctrl-C); the scan resumes on the next run.
    #[error("interrupted at the {0} stage; run the same command again (the scan resumes where it stopped)")]
    Interrupted(&'static str),
}

/// What a run wrote, and how long each stage took.
#[derive(Debug, Clone, PartialEq)]
pub struct Outputs {
    /// `report.md`.
    pub report_md: PathBuf,
    /// `report.html`.
    pub report_html: PathBuf,
    /// Every other file written, in order.
    pub files: Vec<PathBuf>,
    /// Seconds per stage, in order.
    pub timings: Vec<(Stage, f64)>,
    /// The engine's name.
    pub engine: String,
}

/// A simulated run: its label and log.
struct Run {
    label: String,
    log: Log,
}

fn simulate(
    car: &VehicleParams,
    manoeuvre: &str,
    options: &SimOptions,
    label: &str,
    progress: &mut dyn FnMut(Event),
) -> Result<Run, ReproduceError> {
    let m = Manoeuvre::builtin(manoeuvre).map_err(|source| ReproduceError::Manoeuvre {
        name: manoeuvre.into(),
        source,
    })?;
    let log = sim::simulate_with(car, &m, options, &mut |p| {
        progress(Event::Simulate {
            name: label.to_string(),
            fraction: p.fraction(),
        })
    })
    .map_err(|source| ReproduceError::Simulate {
        name: label.into(),
        source: Box::new(source),
    })?;
    Ok(Run {
        label: label.into(),
        log,
    })
}

fn labelled(r: &Run) -> LabelledLog<'_> {
    LabelledLog {
        log: &r.log,
        label: &r.label,
    }
}

/// The catalogue's specs named in `names` (all when empty), in catalogue order.
fn select(names: &[String]) -> Result<Vec<EstimatorSpec>, ReproduceError> {
    let all = spec::catalogue(&CatalogueConfig::default());
    if names.is_empty() {
        return Ok(all);
    }
    let list = || {
        all.iter()
            .map(|s| s.name.clone())
            .collect::<Vec<_>>()
            .join(", ")
    };
    for n in names {
        if spec::find(&all, n).is_none() {
            return Err(ReproduceError::UnknownEstimator(n.clone(), list()));
        }
    }
    Ok(all
        .into_iter()
        .filter(|s| names.contains(&s.name))
        .collect())
}

/// Runs the whole study into `out` (see the module documentation). `stop` is polled by the
/// scan; an interruption leaves the scan resumable and returns [`ReproduceError::Interrupted`].
pub fn reproduce(
    cfg: &ReproduceConfig,
    engine: &mut dyn GradientEngine,
    out: &Path,
    progress: &mut dyn FnMut(Event),
    stop: &dyn Fn() -> bool,
) -> Result<Outputs, ReproduceError> {
    let mut timings = Vec::new();
    let mut files = Vec::new();
    let mut clock = Instant::now();
    // Records a stage's time; stops the run there when asked to (between stages, nothing is
    // half done; the scan itself stops between networks and resumes).
    let mut lap = |stage: Stage, timings: &mut Vec<(Stage, f64)>| {
        timings.push((stage, clock.elapsed().as_secs_f64()));
        clock = Instant::now();
        if stop() {
            Err(ReproduceError::Interrupted(stage.name()))
        } else {
            Ok(())
        }
    };
    let car = VehicleParams::e30_325i();
    let specs = select(&cfg.estimators)?;

    // 1. Simulate.
    progress(Event::Stage(Stage::Simulate));
    let nominal = SimOptions::default();
    let mut train_runs = Vec::new();
    for m in TRAINING {
        train_runs.push(simulate(&car, m, &nominal, m, progress)?);
    }
    let dlc = simulate(&car, DLC, &nominal, DLC, progress)?;
    let cease = simulate(&car, CEASE, &nominal, CEASE, progress)?;
    let conditions: Vec<(Condition, Run)> = if cfg.conditions {
        robustness::conditions(&car)
            .into_iter()
            .map(|c| {
                let label = format!("{DLC} ({})", c.name);
                let r = simulate(&c.vehicle, DLC, &c.options, &label, progress)?;
                Ok((c, r))
            })
            .collect::<Result<_, ReproduceError>>()?
    } else {
        Vec::new()
    };
    for (name, r) in TRAINING
        .iter()
        .map(|s| s.to_string())
        .zip(&train_runs)
        .chain([(DLC.to_string(), &dlc), (CEASE.to_string(), &cease)])
        .chain(
            conditions
                .iter()
                .map(|(c, r)| (format!("{DLC}-{}", c.name), r)),
        )
    {
        let p = out.join("logs").join(format!("{name}.csv"));
        r.log.write_csv(&p)?;
        files.push(p);
    }
    lap(Stage::Simulate, &mut timings)?;

    // 2. Train.
    progress(Event::Stage(Stage::Train));
    let train_cfg = TrainConfig {
        seed: cfg.seed,
        epochs: cfg.epochs,
        max_fail: cfg.max_fail,
        restarts: cfg.restarts,
        vehicle: Some("e30_325i (built-in)".into()),
        ..TrainConfig::new(cfg.seed)
    };
    let logs: Vec<LabelledLog<'_>> = train_runs.iter().map(labelled).collect();
    let model = train_estimators(&specs, &logs, &train_cfg, engine, &mut |p| {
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
    let model_path = out.join("estimators.json");
    fsio::atomic_write_bytes(&model_path, model.to_json().as_bytes())?;
    files.push(model_path);
    lap(Stage::Train, &mut timings)?;

    // 3. Evaluate.
    progress(Event::Stage(Stage::Evaluate));
    let reference = Reference::new(ReferenceParams::from_vehicle(&car))?;
    let opts = EvalOptions::default();
    let eval_dlc = evaluate::evaluate(&model, &reference, labelled(&dlc), &opts)?;
    let eval_cease = evaluate::evaluate(&model, &reference, labelled(&cease), &opts)?;
    let mut both = eval_dlc.table.clone();
    both.rows.extend(eval_cease.table.rows.iter().cloned());
    files.push(write_eval_csv(&out.join("evaluation.csv"), &both)?);
    lap(Stage::Evaluate, &mut timings)?;

    // 4. Robustness.
    progress(Event::Stage(Stage::Robustness));
    let eq5_seed = scan::job_seed(cfg.seed, "eq5", 0, 0);
    let eq5 = robustness::evaluate_noisy(
        &model,
        &reference,
        labelled(&dlc),
        &NoiseModel::PAPER_EQ5,
        eq5_seed,
        &opts,
    )?;
    let sweep = robustness::sweep(
        &model,
        &reference,
        labelled(&dlc),
        &cfg.sweep,
        &opts,
        &mut |d, t| progress(Event::Sweep { done: d, total: t }),
    )?;
    let cond_evals: Vec<(Condition, Evaluation)> = conditions
        .iter()
        .map(|(c, r)| {
            Ok((
                c.clone(),
                evaluate::evaluate(&model, &reference, labelled(r), &opts)?,
            ))
        })
        .collect::<Result<_, ReproduceError>>()?;
    let mut tests: Vec<(String, &EvalTable)> = vec![
        ("changed driver (cease)".into(), &eval_cease.table),
        ("eq. 5 noise 20 %".into(), &eq5.table),
    ];
    for (c, e) in &cond_evals {
        tests.push((c.name.clone(), &e.table));
    }
    let test_tables: Vec<&EvalTable> = tests.iter().map(|(_, t)| *t).collect();
    let degradation = robustness::degradation(&eval_dlc.table, &test_tables);
    let test_names: Vec<String> = tests.iter().map(|(n, _)| n.clone()).collect();
    files.push(write_degradation_csv(
        &out.join("robustness.csv"),
        &degradation,
        &test_names,
    )?);
    files.push(write_sweep_csv(&out.join("noise-sweep.csv"), &sweep)?);
    lap(Stage::Robustness, &mut timings)?;

    // 5. Scan.
    progress(Event::Stage(Stage::Scan));
    let scan_dir = out.join("scan");
    let mut summaries: Vec<EstimatorSummary> = Vec::new();
    let mut scan_config = None;
    let scan_names: Vec<String> = cfg
        .scan_estimators
        .iter()
        .filter(|n| specs.iter().any(|s| &s.name == *n))
        .cloned()
        .collect();
    if !scan_names.is_empty() {
        let mut datasets = Vec::new();
        for name in &scan_names {
            let spec = specs
                .iter()
                .find(|s| &s.name == name)
                .expect("filtered above");
            datasets.push(crate::data::dataset::build_with_test(
                spec,
                &logs,
                Some(labelled(&dlc)),
                &train_cfg.dataset,
            )?);
        }
        let plan = ScanPlan::new(
            scan_names.clone(),
            cfg.scan_hidden.clone(),
            cfg.scan_restarts,
            cfg.seed,
        )
        .map_err(|e| ReproduceError::Scan(e.to_string()))?;
        let settings = TrainSettings::default()
            .with_epochs(cfg.scan_epochs)
            .with_max_fail(cfg.max_fail)
            .map_err(|e| ReproduceError::Scan(e.to_string()))?;
        let init = crate::nn::Init::NguyenWidrow;
        let config = ScanConfig::new(
            plan,
            Shard::WHOLE,
            EngineTrainer::ERROR_METRIC,
            EngineTrainer::settings_text(&settings, init, &datasets),
        );
        let scan_files = store::ScanFiles::new(&scan_dir, Shard::WHOLE);
        let (mut table, _) = match store::open(&scan_dir, &config) {
            Ok(t) => t,
            Err(scan::TableError::Incompatible { why, .. }) => {
                // OUT/scan is this command's own output, like every other file in OUT: a run
                // with other options replaces it (a run with the same options resumes it).
                progress(Event::Note(format!(
                    "{} holds a scan with other settings ({why}); starting the scan afresh",
                    scan_dir.display()
                )));
                for f in [&scan_files.csv, &scan_files.json] {
                    if f.exists() {
                        std::fs::remove_file(f).map_err(|source| {
                            ReproduceError::Write(WriteError {
                                path: f.clone(),
                                source,
                            })
                        })?;
                    }
                }
                store::open(&scan_dir, &config).map_err(|e| ReproduceError::Scan(e.to_string()))?
            }
            Err(e) => return Err(ReproduceError::Scan(e.to_string())),
        };
        let csv = scan_files.csv.clone();
        let mut trainer = EngineTrainer::new(engine, &datasets, settings)
            .map_err(|e| ReproduceError::Scan(e.to_string()))?
            .with_checkpoint(Duration::from_secs(10));
        let report = scan::run(
            &mut table,
            &mut trainer,
            RunOptions::default(),
            &mut |t| t.write_csv(&csv),
            &mut |p| progress(Event::Scan(p)),
            stop,
        )
        .map_err(|e| ReproduceError::Scan(e.to_string()))?;
        if report.interrupted {
            return Err(ReproduceError::Interrupted("scan"));
        }
        let (s, written) = store::write_outputs(&scan_dir, &config, &table, cfg.tolerance)
            .map_err(|e| ReproduceError::Scan(e.to_string()))?;
        summaries = s;
        files.push(csv);
        files.extend(written);
        scan_config = Some(config);
    }
    lap(Stage::Scan, &mut timings)?;

    // 6. Figures and report.
    progress(Event::Stage(Stage::Report));
    let study = Study {
        cfg,
        car: &car,
        specs: &specs,
        model: &model,
        train_runs: &train_runs,
        dlc: &dlc,
        cease: &cease,
        eval_dlc: &eval_dlc,
        eval_cease: &eval_cease,
        eq5: &eq5,
        eq5_seed,
        sweep: &sweep,
        conditions: &cond_evals,
        degradation: &degradation,
        test_names: &test_names,
        summaries: &summaries,
        scan_config: scan_config.as_ref(),
        engine: engine.name(),
    };
    let mut doc = study.document(out, &mut files)?;
    if model.estimators().iter().any(|e| e.spec.name == "yaw_rate") {
        let items = super::diagnosis::report_section(
            &model,
            &out.join("figures"),
            Path::new("figures"),
            cfg.seed,
        );
        doc.items
            .extend(items.map_err(|e| ReproduceError::Diagnosis(e.to_string()))?);
    }
    let [report_md, report_html] = doc.write(out)?;
    // The report is written: a stop request now changes nothing.
    let _ = lap(Stage::Report, &mut timings);
    Ok(Outputs {
        report_md,
        report_html,
        files,
        timings,
        engine: engine.name(),
    })
}

fn num(v: f64) -> String {
    fmt_sig(v, 3)
}

fn opt(v: Option<f64>) -> String {
    v.map_or_else(|| "-".to_string(), num)
}

fn write_eval_csv(path: &Path, table: &EvalTable) -> Result<PathBuf, ReproduceError> {
    let mut t = Table::new(EvalTable::headers());
    for row in table.cells() {
        t.push_row(row).expect("cells match headers");
    }
    fsio::atomic_write_bytes(path, t.to_csv().as_bytes())?;
    Ok(path.to_path_buf())
}

fn write_degradation_csv(
    path: &Path,
    rows: &[DegradationRow],
    tests: &[String],
) -> Result<PathBuf, ReproduceError> {
    let mut headers = vec![
        "estimator".to_string(),
        "method".to_string(),
        "nominal_total_error_pct".to_string(),
    ];
    headers.extend(tests.iter().map(|t| format!("{t} total_error_pct")));
    let mut t = Table::new(headers);
    for r in rows {
        let mut cells = vec![
            r.estimator.clone(),
            r.method.name().to_string(),
            r.nominal.map_or(String::new(), |v| v.to_string()),
        ];
        cells.extend(
            r.tests
                .iter()
                .map(|v| v.map_or(String::new(), |v| v.to_string())),
        );
        t.push_row(cells).expect("one cell per header");
    }
    fsio::atomic_write_bytes(path, t.to_csv().as_bytes())?;
    Ok(path.to_path_buf())
}

fn write_sweep_csv(path: &Path, points: &[SweepPoint]) -> Result<PathBuf, ReproduceError> {
    let mut t = Table::new([
        "noise",
        "level",
        "estimator",
        "method",
        "total_error_pct",
        "max_error_pct",
    ]);
    let f = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
    for p in points {
        t.push_row([
            p.kind.name().to_string(),
            p.level.to_string(),
            p.estimator.clone(),
            p.method.name().to_string(),
            f(p.total_error_pct),
            f(p.max_error_pct),
        ])
        .expect("six cells");
    }
    fsio::atomic_write_bytes(path, t.to_csv().as_bytes())?;
    Ok(path.to_path_buf())
}

/// The estimator shown for each family in per-family figures and scans (the wheels the paper
/// shows: rear left for Fz, front left otherwise).
pub const FAMILY_REPRESENTATIVES: [&str; 5] = ["fz_rl", "fy_fl", "slip_fl", "yaw_rate", "beta"];

/// One of the paper's estimate-against-target figures.
struct PaperFigure {
    stem: &'static str,
    estimator: &'static str,
    title: &'static str,
    caption: &'static str,
}

/// Figs. 4-7 (double lane change), 9 (cease) and 11 (double lane change with eq. 5 noise).
const PAPER_FIGURES: [PaperFigure; 6] = [
    PaperFigure {
        stem: "fig4",
        estimator: "fz_rl",
        title: "Fig. 4: vertical force Fz, rear left, double lane change",
        caption: "Fig. 4: vertical force Fz, rear left wheel, double lane change (paper: max error 10 %)",
    },
    PaperFigure {
        stem: "fig5",
        estimator: "fy_fl",
        title: "Fig. 5: lateral force Fy, front left, double lane change",
        caption: "Fig. 5: lateral force Fy, front left wheel, while turning (paper: mean error 15.8 %)",
    },
    PaperFigure {
        stem: "fig6",
        estimator: "slip_fl",
        title: "Fig. 6: wheel slip, front left, double lane change",
        caption: "Fig. 6: wheel slip, front left wheel, the network reading the estimated Fz (paper: within +-6 %)",
    },
    PaperFigure {
        stem: "fig7",
        estimator: "yaw_rate",
        title: "Fig. 7: yaw rate, double lane change",
        caption: "Fig. 7: yaw rate (paper: within +-5 %)",
    },
    PaperFigure {
        stem: "fig9",
        estimator: "fz_rl",
        title: "Fig. 9: Fz rear left, cease manoeuvre (changed driver)",
        caption: "Fig. 9: Fz rear left on the cease manoeuvre, driven by the primitives instead of the advanced driver the networks were trained with (paper: total error 3.86 %)",
    },
    PaperFigure {
        stem: "fig11",
        estimator: "fz_rl",
        title: "Fig. 11: Fz rear left, double lane change, eq. 5 input error",
        caption: "Fig. 11: Fz rear left on the double lane change with eq. 5 noise (20 %) on its inputs (paper: total error 1.9 %)",
    },
];

/// Everything the report is written from.
struct Study<'a> {
    cfg: &'a ReproduceConfig,
    car: &'a VehicleParams,
    specs: &'a [EstimatorSpec],
    model: &'a IntegratedModel,
    train_runs: &'a [Run],
    dlc: &'a Run,
    cease: &'a Run,
    eval_dlc: &'a Evaluation,
    eval_cease: &'a Evaluation,
    eq5: &'a Evaluation,
    eq5_seed: u64,
    sweep: &'a [SweepPoint],
    conditions: &'a [(Condition, Evaluation)],
    degradation: &'a [DegradationRow],
    test_names: &'a [String],
    summaries: &'a [EstimatorSummary],
    scan_config: Option<&'a ScanConfig>,
    engine: String,
}

impl Study<'_> {
    fn has(&self, name: &str) -> bool {
        self.specs.iter().any(|s| s.name == name)
    }

    /// Writes the figures into `out/figures` and assembles the document.
    fn document(&self, out: &Path, files: &mut Vec<PathBuf>) -> Result<Document, ReproduceError> {
        let fig_dir = out.join("figures");
        let mut doc =
            Document::new("vestim: Vehicle Variable Estimation in Diagnostic Context, reproduced");
        doc.paragraph(format!(
            "This report was written by `vestim reproduce{}` with seed {}. It re-runs the study of Khaled et al., \"Vehicle Variable Estimation in Diagnostic Context\", on vestim's own simulator of the paper's car (a 1988 BMW 325i, E30: {:.0} kg, wheelbase {:.3} m, centre of gravity {:.2} m high) instead of veDyna, and extends it with the tests the paper leaves for future work. The same seed on the same engine gives the same report, byte for byte.",
            if self.cfg.full { " --full" } else { "" },
            self.cfg.seed,
            self.car.mass,
            self.car.wheelbase,
            self.car.h_cog,
        ));

        // Setup.
        doc.section("Setup");
        let mut runs = Table::new(["manoeuvre", "role", "samples (100 Hz)"]);
        for r in self.train_runs {
            runs.push_row([
                r.label.clone(),
                "training (advanced PID driver)".into(),
                r.log.len().to_string(),
            ])
            .expect("3 cells");
        }
        runs.push_row([
            self.dlc.label.clone(),
            "test".into(),
            self.dlc.log.len().to_string(),
        ])
        .expect("3 cells");
        runs.push_row([
            self.cease.label.clone(),
            "test: changed driver (primitives)".into(),
            self.cease.log.len().to_string(),
        ])
        .expect("3 cells");
        for (c, _) in self.conditions {
            runs.push_row([
                format!("{DLC} ({})", c.name),
                format!("test: {}", c.description),
                self.dlc.log.len().to_string(),
            ])
            .expect("3 cells");
        }
        doc.table("Table 1: simulated manoeuvres (paper: 4000 slalom, 5500 velocity profile, 2300 double lane change, 3200 cease samples).", runs);
        let mut nets = Table::new([
            "estimator",
            "inputs",
            "hidden",
            "training samples",
            "validation samples",
            "stop",
            "epochs",
        ]);
        for e in self.model.estimators() {
            let (_, _, _, tr, va) = e.dataset.totals();
            nets.push_row([
                e.spec.name.clone(),
                e.spec
                    .inputs
                    .iter()
                    .map(|f| f.name())
                    .collect::<Vec<_>>()
                    .join(", "),
                e.spec.hidden.to_string(),
                tr.to_string(),
                va.to_string(),
                e.training.stop_reason.clone(),
                e.training.epochs.to_string(),
            ])
            .expect("7 cells");
        }
        doc.table(
            format!(
                "Table 2: the estimators, trained together as one batch of {} networks ({} restarts each, whose outputs are averaged as an ensemble; at most {} BFGS epochs, early stopping after {} validation failures; stop and epochs are those of the restart best on validation) on {}.",
                self.specs.len() * self.cfg.restarts,
                self.cfg.restarts,
                self.cfg.epochs,
                self.cfg.max_fail,
                self.engine
            ),
            nets,
        );

        // The paper beside vestim.
        doc.section("The paper's numbers beside vestim's");
        // Each row with the evaluation its figure comes from.
        let mut rows: Vec<(PaperRow, &Evaluation)> =
            paper_comparison(&both(self.eval_dlc, self.eval_cease), DLC, CEASE)
                .into_iter()
                .map(|r| {
                    let eval = if r.manoeuvre == CEASE {
                        self.eval_cease
                    } else {
                        self.eval_dlc
                    };
                    (r, eval)
                })
                .collect();
        rows.push((self.eq5_row(), self.eq5));
        let mut t = Table::new(PaperRow::HEADERS);
        for (r, _) in &rows {
            t.push_row(r.cells(num)).expect("7 cells");
        }
        doc.table("Table 3: errors in % (max, mean or total error as the paper reports each; for the tolerance bands the share of samples inside the band). The paper shows one wheel per figure; vestim reports the rear left for Fz, the front left otherwise, and the worst of the four wheels.", t);
        let missed: Vec<String> = rows
            .iter()
            .filter(|(r, _)| r.met == Some(false))
            .map(|(r, eval)| {
                format!(
                    "{}: vestim {} % against the paper's {} %{}",
                    r.claim,
                    opt(r.vestim),
                    num(r.paper),
                    miss_detail(r, eval)
                )
            })
            .collect();
        if rows
            .iter()
            .any(|(r, _)| r.met.is_none() && r.vestim.is_some())
        {
            doc.paragraph("Fig. 6 is judged in percentage points of slip: the paper plots slip in % (\"the maximum slip is well below 10 %\"), and on a lane change at constant speed a front wheel rolls freely, so its slip peaks near 0.001 and a band of 6 % of that peak is narrower than a wheel-speed sensor resolves. The full-scale reading is shown for completeness and marked \"-\".");
        }
        if missed.is_empty() {
            doc.paragraph("Every figure the paper reports is matched or beaten.");
        } else {
            doc.paragraph("Not matched in this run:");
            doc.push(Item::List(missed));
        }
        if !self.summaries.is_empty() {
            let mut t = Table::new([
                "estimator",
                "paper H",
                "vestim chosen H",
                "best H",
                "median validation RMSE at chosen H",
            ]);
            for s in self.summaries {
                t.push_row([
                    s.estimator.clone(),
                    scan::paper_hidden(&s.estimator).map_or("-".into(), |h| h.to_string()),
                    s.chosen.map_or("-".into(), |h| h.to_string()),
                    s.best.map_or("-".into(), |h| h.to_string()),
                    s.chosen
                        .and_then(|h| s.size(h))
                        .map_or("-".into(), |z| num(z.validation.median)),
                ])
                .expect("5 cells");
            }
            doc.table(format!("Table 4: hidden sizes: the paper's choice and the smallest H whose median validation error is within {:.0} % of the best (scan below).", self.cfg.tolerance * 100.0), t);
        }

        // Figs. 4-7.
        doc.section("Estimation on the double lane change (Figs. 4-7)");
        for f in &PAPER_FIGURES[..4] {
            self.estimate_figure(&mut doc, files, &fig_dir, f, self.eval_dlc)?;
        }

        // Fig. 8.
        doc.section("The integrated estimator (Fig. 8)");
        let svg = fig_dir.join("fig8.svg");
        fsio::atomic_write_bytes(&svg, figures::integrated_svg(self.model).as_bytes())?;
        files.push(svg);
        doc.figure("figures/fig8.svg", "Fig. 8: the integrated estimator as trained: every measured input is read once, each network's output is an estimate, and the estimated vertical forces feed the slip networks. It is one file (estimators.json), run with `vestim estimate --model estimators.json --data log.csv`.");

        // Robustness.
        doc.section("Robustness: changed driver (Fig. 9)");
        self.estimate_figure(
            &mut doc,
            files,
            &fig_dir,
            &PAPER_FIGURES[4],
            self.eval_cease,
        )?;
        doc.section("Robustness: input errors (Figs. 10-11)");
        doc.paragraph("Every measured input (accelerations, steering-wheel angle, wheel speeds, speed, yaw rate) is multiplied by its own factor drawn uniformly from [0.8, 1.2], the paper's eq. 5; targets stay clean. The paper applies eq. 5 to the accelerations of the Fz network only; here every estimator gets it on all its inputs. Independent errors of 20 % on the four wheel speeds swamp their left-right differences (a fraction of a percent of the wheel speed in a lane change), so every estimate built on wheel-speed differences, the yaw-rate network and eq. 4 alike, cannot survive them.");
        let noisy = robustness::noisy_log(
            labelled(self.dlc),
            &["ay"],
            &NoiseModel::PAPER_EQ5,
            self.eq5_seed,
        )?;
        if let (Ok(t), Ok(clean), Ok(ay)) = (
            self.dlc.log.column("t"),
            self.dlc.log.column("ay"),
            noisy.column("ay"),
        ) {
            let stem = fig_dir.join("fig10");
            let title = "Fig. 10: lateral acceleration with 20 % input error (eq. 5)";
            let paths = figures::write_noisy_input(&stem, title, "ay [m/s^2]", t, clean, ay)
                .map_err(plot_err("fig10"))?;
            files.extend(paths);
            doc.figure(
                "figures/fig10.png",
                "Fig. 10: effect of 20 % inaccuracy (eq. 5) on ay.",
            );
        }
        self.estimate_figure(&mut doc, files, &fig_dir, &PAPER_FIGURES[5], self.eq5)?;
        self.sweep_section(&mut doc, files, &fig_dir)?;

        doc.section("Robustness: how far each estimator degrades");
        let mut headers = vec![
            "estimator".to_string(),
            "method".to_string(),
            "double lane change".to_string(),
        ];
        headers.extend(self.test_names.iter().cloned());
        let mut t = Table::new(headers);
        for r in self.degradation {
            let mut cells = vec![
                r.estimator.clone(),
                r.method.name().to_string(),
                opt(r.nominal),
            ];
            for (v, f) in r.tests.iter().zip(r.factors()) {
                cells.push(match (v, f) {
                    (Some(v), Some(f)) => format!("{} (x{})", num(*v), fmt_sig(f, 2)),
                    (Some(v), None) => num(*v),
                    _ => "-".into(),
                });
            }
            t.push_row(cells).expect("one cell per header");
        }
        let conds: Vec<String> = self
            .conditions
            .iter()
            .map(|(c, _)| format!("{}: {}", c.name, c.description))
            .collect();
        doc.table("Table 5: total error ||e - y|| / ||y|| in % on the double lane change, and under each test (in brackets: how many times the nominal error). The baselines keep the nominal car's parameters.", t);
        if !conds.is_empty() {
            doc.push(Item::List(conds));
        }
        let networks: Vec<&DegradationRow> = self
            .degradation
            .iter()
            .filter(|r| r.method == Method::Network)
            .collect();
        if !networks.is_empty() {
            let groups = networks.iter().map(|r| r.estimator.clone()).collect();
            let series = self
                .test_names
                .iter()
                .enumerate()
                .map(|(k, name)| {
                    let v = networks
                        .iter()
                        .map(|r| r.factors()[k].unwrap_or(f64::NAN))
                        .collect();
                    (name.clone(), v)
                })
                .collect();
            let stem = fig_dir.join("degradation");
            let bars = Bars {
                title: "How far each network degrades: error relative to the double lane change"
                    .into(),
                y_label: "total error / nominal total error [-]".into(),
                groups,
                series,
            };
            files.extend(figures::write_bars(&stem, bars).map_err(plot_err("degradation"))?);
            doc.figure(
                "figures/degradation.png",
                "Total error of every network under each robustness test, as a multiple of its total error on the nominal double lane change (1 = no degradation).",
            );
        }

        // Scans.
        if let Some(config) = self.scan_config {
            doc.section("Hidden-size scans");
            doc.paragraph(format!(
                "Every size in {} with {} restarts per size, all trained as one batch; the error is the RMSE in the target's unit, training and validation (early stopping's blocks of the training manoeuvres). The chosen size is the smallest H whose median validation error is within {:.0} % of the best median; the plot marks it and the paper's choice. `vestim scan` runs larger scans, resumable and in shards.",
                super::scan::table::compact(&config.plan.hidden),
                config.plan.restarts,
                self.cfg.tolerance * 100.0
            ));
            for s in self.summaries {
                doc.figure(
                    format!("scan/scan-{}.png", s.estimator),
                    format!(
                        "Scan of {}: chosen H = {}, paper H = {}.",
                        s.estimator,
                        s.chosen.map_or("-".into(), |h| h.to_string()),
                        scan::paper_hidden(&s.estimator).map_or("-".into(), |h| h.to_string())
                    ),
                );
            }
        }
        doc.section("Files");
        doc.paragraph("logs/*.csv (simulated manoeuvres), estimators.json (the integrated estimator), evaluation.csv (every metric for every estimator and baseline), robustness.csv, noise-sweep.csv, scan/ (scan table, summary and plots), figures/ (PNG and SVG).");
        Ok(doc)
    }

    /// The paper's Fig. 11 claim: Fz total error with eq. 5 noise on the inputs, 1.9 %.
    fn eq5_row(&self) -> PaperRow {
        let mut r = paper_comparison(&self.eq5.table, DLC, CEASE)
            .into_iter()
            .next()
            .expect("the comparison always has its rows");
        let pick = |est: &str, method: Method| {
            self.eq5
                .table
                .find(DLC, est, method, Segment::All)
                .and_then(|r| r.metrics.as_ref())
                .map(|m| m.total_error_pct)
        };
        let worst = self
            .eq5
            .table
            .rows
            .iter()
            .filter(|r| {
                r.estimator.starts_with("fz_")
                    && r.method == Method::Network
                    && r.segment == Segment::All
            })
            .filter_map(|r| r.metrics.as_ref().map(|m| m.total_error_pct))
            .reduce(f64::max);
        r.claim = "Fz total error with eq. 5 input error (Fig. 11)".into();
        r.figure = evaluate::Figure::TotalError;
        r.paper = 1.9;
        r.vestim = pick("fz_rl", Method::Network);
        r.vestim_worst = worst;
        r.baseline = pick("fz_rl", Method::Baseline);
        r.met = r.vestim.map(|v| v <= r.paper);
        r
    }

    fn estimate_figure(
        &self,
        doc: &mut Document,
        files: &mut Vec<PathBuf>,
        fig_dir: &Path,
        fig: &PaperFigure,
        eval: &Evaluation,
    ) -> Result<(), ReproduceError> {
        let PaperFigure {
            stem,
            estimator,
            title,
            caption,
        } = *fig;
        let Some(series) = eval
            .series
            .iter()
            .find(|s| s.estimator == estimator)
            .filter(|_| self.has(estimator))
        else {
            doc.paragraph(format!(
                "({caption}: not drawn, {estimator} was not trained in this configuration.)"
            ));
            return Ok(());
        };
        let baseline = eval
            .table
            .rows
            .iter()
            .find(|r| r.estimator == estimator && r.method == Method::Baseline)
            .map(|r| format!("baseline: {}", r.method_detail));
        let paths = figures::write_estimate(
            &fig_dir.join(stem),
            title,
            &format!("{estimator} [{}]", series.unit),
            series,
            baseline.as_deref(),
            &[],
        )
        .map_err(plot_err(stem))?;
        files.extend(paths);
        let metrics = eval
            .table
            .find(&eval.table.rows.first().map(|r| r.manoeuvre.clone()).unwrap_or_default(), estimator, Method::Network, Segment::All)
            .and_then(|r| r.metrics.as_ref())
            .map(|m| format!(" vestim: max error {} %, mean error {} %, total error {} %, within tolerance {} %.", num(m.max_error_pct), num(m.mean_error_pct), num(m.total_error_pct), num(m.within_pct)))
            .unwrap_or_default();
        doc.figure(
            format!("figures/{stem}.png"),
            format!("{caption}.{metrics}"),
        );
        Ok(())
    }

    fn sweep_section(
        &self,
        doc: &mut Document,
        files: &mut Vec<PathBuf>,
        fig_dir: &Path,
    ) -> Result<(), ReproduceError> {
        if self.sweep.is_empty() {
            return Ok(());
        }
        let spec = &self.cfg.sweep;
        let draws = spec.seeds.max(1);
        doc.section("Robustness: noise level sweep");
        doc.paragraph(format!(
            "The paper leaves \"an exhaustive study of the tolerance limit\" for future work. Each noise model disturbs every measured input at levels {} % ({draws} draw{} per level, median shown): eq. 5's uniform factor in [1 - L, 1 + L]; additive Gaussian noise of standard deviation L times the signal's RMS; a constant bias of L times the RMS; quantisation to a step of L times the RMS. One figure per estimator family; noise-sweep.csv has every estimator and baseline.",
            spec.levels.iter().map(|l| fmt_sig(l * 100.0, 2)).collect::<Vec<_>>().join(", "),
            if draws == 1 { "" } else { "s" },
        ));
        let levels_pct: Vec<f64> = spec.levels.iter().map(|l| l * 100.0).collect();
        let mut estimators: Vec<String> = Vec::new();
        for p in self.sweep {
            if !estimators.contains(&p.estimator) {
                estimators.push(p.estimator.clone());
            }
        }
        let shown: Vec<String> = FAMILY_REPRESENTATIVES
            .iter()
            .filter(|e| estimators.iter().any(|x| x == *e))
            .map(|e| e.to_string())
            .collect();
        for est in &shown {
            let lines: Vec<(String, Vec<f64>)> = spec
                .kinds
                .iter()
                .map(|&kind| {
                    let y = spec
                        .levels
                        .iter()
                        .map(|&l| {
                            self.sweep
                                .iter()
                                .find(|p| {
                                    p.kind == kind
                                        && p.level == l
                                        && &p.estimator == est
                                        && p.method == Method::Network
                                })
                                .and_then(|p| p.total_error_pct)
                                .unwrap_or(f64::NAN)
                        })
                        .collect();
                    (kind.name().replace('_', " "), y)
                })
                .collect();
            let name = format!("sweep-{est}");
            let title = format!("Noise sweep: {est} network, double lane change");
            let paths = figures::write_sweep(
                &fig_dir.join(&name),
                &title,
                "total error [%]",
                &levels_pct,
                &lines,
            )
            .map_err(plot_err(&name))?;
            files.extend(paths);
            doc.figure(
                format!("figures/{name}.png"),
                format!("Noise sweep of {est}: total error of the network against the noise level of each noise model (uniform factor: the paper's eq. 5)."),
            );
        }
        Ok(())
    }
}

/// Wraps a plotting failure with the figure's name.
fn plot_err(name: &str) -> impl FnOnce(PlotError) -> ReproduceError {
    let name = name.to_string();
    move |source| ReproduceError::Plot { name, source }
}

/// What the run's own data say about a figure it misses: for a tolerance band, how many
/// samples lie outside it, when, and by how much at most; for every figure, the physical
/// baseline's value on the same data. Empty when the series is not there.
fn miss_detail(r: &PaperRow, eval: &Evaluation) -> String {
    let mut out = String::new();
    let series = eval.series.iter().find(|s| s.estimator == r.estimator);
    let tolerance = eval
        .table
        .find(&r.manoeuvre, &r.estimator, Method::Network, Segment::All)
        .and_then(|row| row.metrics.as_ref())
        .map(|m| m.tolerance);
    if let (evaluate::Figure::Within, Some(s), Some(tol)) = (r.figure, series, tolerance) {
        if let Ok(excess) = metrics::band_excess(&s.target, &s.network, tol) {
            let outside: Vec<usize> = (0..excess.len()).filter(|&k| excess[k] > 0.0).collect();
            if let (Some(&first), Some(&last)) = (outside.first(), outside.last()) {
                let k =
                    outside
                        .iter()
                        .copied()
                        .fold(first, |w, k| if excess[k] > excess[w] { k } else { w });
                out.push_str(&format!(
                    ": {} of {} samples lie outside the band, between t = {} and {} s, by at most {} {} (the band's half-width there: {} {})",
                    outside.len(),
                    excess.len(),
                    fmt_sig(s.t[first], 3),
                    fmt_sig(s.t[last], 3),
                    fmt_sig(excess[k], 2),
                    s.unit,
                    fmt_sig(tol.half_width(s.target[k], metrics::peak(&s.target)), 2),
                    s.unit
                ));
            }
        }
    }
    if let Some(b) = r.baseline {
        out.push_str(&format!(
            "; the physical baseline has {} % on the same data",
            num(b)
        ));
    }
    out
}

fn both(a: &Evaluation, b: &Evaluation) -> EvalTable {
    let mut t = a.table.clone();
    t.rows.extend(b.table.rows.iter().cloned());
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimators::evaluate::{EstimateSeries, EvalRow, Figure};
    use crate::estimators::spec::Variable;
    use crate::metrics::Tolerance;

    /// A yaw-rate evaluation whose estimate leaves a +-5 %-of-peak band at two samples.
    fn yaw_case() -> (PaperRow, Evaluation) {
        let t: Vec<f64> = (0..100).map(|k| k as f64 * 0.01).collect();
        let target: Vec<f64> = t.iter().map(|s| 0.3 * (3.0 * s).sin()).collect();
        let mut network = target.clone();
        // Peak 0.3 rad/s, band +-0.015: 0.02 and 0.025 beyond the target at t = 0.40, 0.42 s.
        network[40] += 0.02;
        network[42] -= 0.025;
        let tolerance = Tolerance::Relative {
            fraction: 0.05,
            floor_fraction: 1.0,
        };
        let metrics = metrics::compute_with(&target, &network, tolerance).unwrap();
        let row = EvalRow {
            manoeuvre: DLC.into(),
            estimator: "yaw_rate".into(),
            variable: Variable::YawRate,
            method: Method::Network,
            method_detail: "network".into(),
            segment: Segment::All,
            unit: "rad/s".into(),
            metrics: Some(metrics),
            within_abs_pct: None,
        };
        let eval = Evaluation {
            table: EvalTable { rows: vec![row] },
            series: vec![EstimateSeries {
                estimator: "yaw_rate".into(),
                unit: "rad/s".into(),
                t,
                baseline: target.clone(),
                target,
                network,
                transient: vec![false; 100],
            }],
        };
        let paper = PaperRow {
            claim: "yaw rate within +-5 % (Fig. 7)".into(),
            manoeuvre: DLC.into(),
            variable: Variable::YawRate,
            figure: Figure::Within,
            estimator: "yaw_rate".into(),
            paper: 100.0,
            vestim: Some(metrics.within_pct),
            vestim_worst: Some(metrics.within_pct),
            baseline: Some(91.5),
            met: Some(false),
        };
        (paper, eval)
    }

    #[test]
    fn a_missed_band_says_how_many_samples_miss_when_and_by_how_much() {
        let (row, eval) = yaw_case();
        let text = miss_detail(&row, &eval);
        assert!(text.contains("2 of 100 samples"), "{text}");
        assert!(text.contains("between t = 0.400 and 0.420 s"), "{text}");
        assert!(text.contains("by at most 0.010 rad/s"), "{text}");
        assert!(text.contains("half-width there: 0.015 rad/s"), "{text}");
        assert!(
            text.ends_with("the physical baseline has 91.5 % on the same data"),
            "{text}"
        );
    }

    #[test]
    fn other_figures_and_missing_series_give_only_what_is_known() {
        let (mut row, mut eval) = yaw_case();
        row.figure = Figure::TotalError;
        assert_eq!(
            miss_detail(&row, &eval),
            "; the physical baseline has 91.5 % on the same data"
        );
        row.figure = Figure::Within;
        row.baseline = None;
        eval.series.clear();
        assert_eq!(miss_detail(&row, &eval), "");
    }
}
