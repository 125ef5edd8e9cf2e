//! `vestim reproduce`: the paper's study end to end, from the built-in car to the written
//! report.
//!
//! 1. **Simulate** the built-in BMW 325i (E30) through the training set's runs
//!    ([`ReproduceConfig::training_set`]; the paper's slalom and velocity profile, the advanced
//!    PID driver, by default), the other set's ([`ReproduceConfig::compare_set`], into
//!    `logs/SET/`), the test manoeuvres (double lane change; cease manoeuvre, driven by the
//!    primitives), and the double lane change under each untrained condition
//!    ([`super::robustness::conditions`]). Logs go to `logs/`.
//! 2. **Train** every estimator of the catalogue once per training seed
//!    ([`ReproduceConfig::seeds`], 5 by default), all seeds' networks in one lock-step batch
//!    ([`crate::estimators::train::train_estimators_over_seeds`]) on the given engine (the GPU
//!    when there is one); the first seed's integrated model goes to `estimators.json`, every
//!    seed's to `estimators.seed-S.json`.
//! 3. **Evaluate** every seed's model on the double lane change and the cease manoeuvre against
//!    the physical baselines ([`crate::estimators::evaluate`]); every figure from here on is
//!    the median over the seeds with its minimum and maximum
//!    ([`crate::estimators::evaluate::EvalTable::over_seeds`]): `evaluation.csv`.
//! 4. **Robustness**: the paper's eq. 5 at 20 % on every measured input, the noise sweep
//!    (0-50 %, every noise model) and the untrained conditions ([`super::robustness`]):
//!    `robustness.csv`, `noise-sweep.csv`.
//! 5. **Scan** the hidden size of one estimator per family ([`super::scan`]), resumable in
//!    `scan/`.
//! 6. **Compare** training sets: the other set ([`ReproduceConfig::compare_set`]; the extended
//!    one when the estimators train on the paper's, [`super::training_set`]) is trained on the
//!    first [`ReproduceConfig::compare_seeds`] seeds, and both sets' models of those seeds are
//!    judged side by side on Table 3's figures and every test's total errors against the
//!    physical baselines: `training-sets.csv`, `training-sets.json`.
//! 7. **Report**: every figure (`figures/`), `report.md` and a self-contained `report.html`
//!    ([`super::report`]), with the paper's numbers beside vestim's.
//!
//! Every step is seeded from [`ReproduceConfig::seed`]; nothing in the written files depends
//! on the clock, so the same seed (on the same engine) gives the same files, byte for byte.
//! Timings are returned ([`Outputs::timings`]) for the caller to print or store apart.

//!
//! The module's files: [`config`] (what to run), [`progress`] (stages and events), [`stages`]
//! (simulate, train, evaluate, robustness, scan), [`csv`] (the robustness CSV files),
//! [`report_text`] (the report, section by section), [`paper`] (the paper's figures and
//! claims), [`error`].

mod best;
mod compare;
mod config;
mod csv;
mod envelope;
mod error;
mod kalman;
mod paper;
mod progress;
mod report_text;
mod stages;

pub use crate::experiments::study::{CEASE, DLC, TRAINING};
pub use config::{ReproduceConfig, FAMILY_REPRESENTATIVES};
pub use error::ReproduceError;
pub use progress::{Event, Stage};
pub use stages::seed_model_path;

use crate::engine::GradientEngine;
use crate::estimators::evaluate::EvalTable;
use crate::estimators::reference::{Reference, ReferenceParams};
use crate::vehicle::VehicleParams;
use report_text::Study;
use stages::{Setup, Sink};
use std::path::{Path, PathBuf};
use std::time::Instant;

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
    let setup = Setup::new(cfg)?;
    let mut sink = Sink {
        out,
        files: Vec::new(),
        progress,
    };

    (sink.progress)(Event::Stage(Stage::Simulate));
    let logs = stages::simulate(cfg, &setup.specs, &car, &mut sink)?;
    lap(Stage::Simulate, &mut timings)?;

    (sink.progress)(Event::Stage(Stage::Train));
    let trained = stages::train(&setup, &logs, engine, &mut sink)?;
    lap(Stage::Train, &mut timings)?;

    (sink.progress)(Event::Stage(Stage::Evaluate));
    let reference = Reference::new(ReferenceParams::from_vehicle(&car))?;
    let tests = stages::evaluate(&trained, &reference, &logs, &mut sink)?;
    lap(Stage::Evaluate, &mut timings)?;

    (sink.progress)(Event::Stage(Stage::Robustness));
    let robust = stages::robustness(cfg, &trained, &reference, (&logs, &tests), &mut sink)?;
    lap(Stage::Robustness, &mut timings)?;

    let best = best::evaluate(&trained, &reference, &logs, robust.eq5_seed)?;

    (sink.progress)(Event::Stage(Stage::Scan));
    let scanned = stages::scan(&setup, &logs, engine, &mut sink, stop)?;
    lap(Stage::Scan, &mut timings)?;

    (sink.progress)(Event::Stage(Stage::Compare));
    let comparison = compare::compare(&setup, &logs, &trained, &reference, engine, &mut sink)?;
    lap(Stage::Compare, &mut timings)?;

    (sink.progress)(Event::Stage(Stage::Report));
    let results = (&logs, &tests, &robust, &scanned);
    let model = trained.first();
    let mut study = Study::new(cfg, &car, &setup.specs, model, results, engine.name());
    study.best = best.as_ref();
    let mut files = sink.files;
    let mut doc = study.document(out, &mut files)?;
    if let Some(b) = &best {
        let mut paper: Vec<(String, &EvalTable)> = vec![
            ("double lane change".into(), &tests.dlc.table),
            ("cease".into(), &tests.cease.table),
        ];
        for (c, e) in &robust.conditions {
            paper.push((c.name.clone(), &e.table));
        }
        b.section(&mut doc, &paper, out, &mut files)?;
    }
    let tested = (&logs, &tests, &robust);
    kalman::section(&mut doc, &car, &setup.specs, tested, out, &mut files)?;
    envelope::section(&mut doc, model, &logs, out, &mut files)?;
    if let Some(c) = &comparison {
        c.section(
            &mut doc,
            &report_text::seeds_text(&c.seeds, study.first_seed()),
            cfg.seeds.len(),
        );
    }
    if model.estimators().iter().any(|e| e.spec.name == "yaw_rate") {
        let items = super::diagnosis::report_section(
            model,
            &trained.gyro_candidates,
            &out.join("figures"),
            Path::new("figures"),
            cfg.seed,
        );
        let (items, diagnosed) = items.map_err(|e| ReproduceError::Diagnosis(e.to_string()))?;
        doc.items.extend(items);
        if let Some(m) = diagnosed {
            let p = out.join("estimators-diagnosed.json");
            crate::fsio::atomic_write_bytes(&p, m.to_json().as_bytes())?;
            files.push(p);
        }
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
