//! A whole scan in one folder, as `vestim scan` and `vestim reproduce` run it: open or resume
//! the results, train what is missing on a gradient engine, and, once every job of an
//! unsharded scan is done, write the summary and plots.

use super::plan::ScanPlan;
use super::run::{self, ChunkTrainer, RunError, RunOptions, RunReport, ScanProgress};
use super::store::{self, OutputError, ScanFiles};
use super::summary::EstimatorSummary;
use super::table::{ScanConfig, TableError};
use super::train::{EngineTrainer, ScanTrainError};
use crate::data::dataset::{self, DatasetConfig, DatasetError, LabelledLog};
use crate::data::TrainingSet;
use crate::engine::GradientEngine;
use crate::estimators::spec::EstimatorSpec;
use crate::fsio::WriteError;
use crate::nn::{Arch, Init};
use crate::optim::train::TrainSettings;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// What to do when the folder holds a scan with other settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OtherSettings {
    /// Refuse (the folder is the user's: never mix or lose results).
    Refuse,
    /// Delete its results and start afresh (the folder is the caller's own output).
    StartAfresh,
}

/// A scan to run: the data, the plan and how to train.
#[derive(Debug, Clone)]
pub struct Session<'a> {
    /// One dataset per estimator of the plan.
    pub datasets: &'a [TrainingSet],
    /// The jobs.
    pub plan: ScanPlan,
    /// Training settings of every network.
    pub settings: TrainSettings,
    /// Plain MLP or cascade, for every network of the scan.
    pub arch: Arch,
    /// Shard, chunk size and persist interval.
    pub run: RunOptions,
    /// Least time between two harvests of finished networks while a batch trains.
    pub checkpoint: Duration,
    /// The size rule's tolerance (0.05: within 5 % of the best median).
    pub tolerance: f64,
    /// What to do with a folder that holds a scan with other settings.
    pub other_settings: OtherSettings,
}

/// Something the caller may show while a scan runs.
#[derive(Debug, Clone, PartialEq)]
pub enum SessionEvent {
    /// A line for the user (resuming, starting afresh).
    Note(String),
    /// The runner progressed.
    Progress(ScanProgress),
}

/// How a scan ended.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The scan's description.
    pub config: ScanConfig,
    /// Its results and description files.
    pub files: ScanFiles,
    /// What the runner did.
    pub report: RunReport,
    /// The trainer's description (engine and settings).
    pub trainer: String,
    /// When the whole scan is done: the summaries and the summary and plot files written.
    pub finished: Option<(Vec<EstimatorSummary>, Vec<PathBuf>)>,
}

/// Why a scan could not run.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// The folder's results cannot be opened.
    #[error(transparent)]
    Open(#[from] TableError),
    /// An old result file could not be removed.
    #[error(transparent)]
    Remove(#[from] WriteError),
    /// The trainer could not start.
    #[error(transparent)]
    Trainer(#[from] ScanTrainError),
    /// Training failed.
    #[error(transparent)]
    Run(#[from] RunError<ScanTrainError>),
    /// The summary or plots could not be written.
    #[error("writing the scan summary and plots: {0}")]
    Output(#[from] OutputError),
}

/// The initialisation of every scanned network.
const INIT: Init = Init::NguyenWidrow;

/// Opens or resumes `session` in `dir`, trains what is missing on `engine` (polling `stop`
/// between rounds), and writes the summary and plots once the whole scan is done.
pub fn run_in(
    dir: &Path,
    engine: &mut dyn GradientEngine,
    session: Session<'_>,
    events: &mut dyn FnMut(SessionEvent),
    stop: &dyn Fn() -> bool,
) -> Result<Outcome, SessionError> {
    let shard = session.run.shard;
    let mut config = ScanConfig::new(
        session.plan,
        shard,
        EngineTrainer::ERROR_METRIC,
        EngineTrainer::settings_text(&session.settings, INIT, session.arch, session.datasets),
    );
    // Results of different engines are never mixed in one table (resume and merge check it).
    config.settings.insert(
        store::ENGINE_SETTING.into(),
        store::engine_identity(&engine.name()),
    );
    let files = ScanFiles::new(dir, shard);
    let mut table = match store::open(dir, &config) {
        Err(TableError::Incompatible { why, .. })
            if session.other_settings == OtherSettings::StartAfresh =>
        {
            events(SessionEvent::Note(format!(
                "{} holds a scan with other settings ({why}); starting the scan afresh",
                dir.display()
            )));
            for f in [&files.csv, &files.json] {
                remove_if_there(f)?;
            }
            store::open(dir, &config)?.0
        }
        Err(e) => return Err(e.into()),
        Ok((table, store::Opened::Resumed(n))) => {
            events(SessionEvent::Note(format!(
                "resuming {}: {n} networks already trained",
                files.csv.display()
            )));
            table
        }
        Ok((table, store::Opened::Fresh)) => table,
    };
    let mut trainer = EngineTrainer::new(engine, session.datasets, session.settings)?
        .with_init(INIT)
        .with_arch(session.arch)
        .with_checkpoint(session.checkpoint);
    let report = run::run(
        &mut table,
        &mut trainer,
        session.run,
        &mut |t| t.write_csv(&files.csv),
        &mut |p| events(SessionEvent::Progress(p)),
        stop,
    )?;
    let trainer = trainer.describe();
    let finished = if report.interrupted || !shard.is_whole() {
        None
    } else {
        Some(store::write_outputs(
            dir,
            &config,
            &table,
            session.tolerance,
        )?)
    };
    Ok(Outcome {
        config,
        files,
        report,
        trainer,
        finished,
    })
}

fn remove_if_there(path: &Path) -> Result<(), WriteError> {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(WriteError {
            path: path.to_path_buf(),
            source: e,
        }),
        _ => Ok(()),
    }
}

/// The scan datasets of catalogue estimators, as [`crate::estimators::train`] trains them
/// from `train`, with test errors on `test`.
pub fn catalogue_datasets(
    specs: &[EstimatorSpec],
    train: &[LabelledLog<'_>],
    test: Option<LabelledLog<'_>>,
    cfg: &DatasetConfig,
) -> Result<Vec<TrainingSet>, DatasetError> {
    specs
        .iter()
        .map(|spec| dataset::build_with_test(spec, train, test, cfg))
        .collect()
}
