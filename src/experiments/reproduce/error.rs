//! Why a reproduction failed.

use crate::data::dataset::DatasetError;
use crate::estimators::evaluate::EvaluateError;
use crate::estimators::train::TrainError;
use crate::experiments::report::ReportError;
use crate::experiments::robustness::RobustnessError;
use crate::experiments::scan::session::SessionError;
use crate::experiments::study::{StudyLogError, UnknownEstimator};
use crate::fsio::WriteError;
use crate::plot::PlotError;

/// Why a run failed.
#[derive(Debug, thiserror::Error)]
pub enum ReproduceError {
    /// A log could not be simulated or read.
    #[error(transparent)]
    Logs(#[from] StudyLogError),
    /// An estimator name that is not in the catalogue.
    #[error(transparent)]
    UnknownEstimator(#[from] UnknownEstimator),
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
    /// The scan's plan or training settings are invalid.
    #[error("hidden-size scan: {0}")]
    ScanSetup(String),
    /// The diagnosis campaign failed.
    #[error("evaluation over seeds: {0}")]
    Seeds(String),
    /// The diagnosis campaign failed.
    #[error("diagnosis: {0}")]
    Diagnosis(String),
    /// The Kalman filter baseline failed.
    #[error("Kalman filter baseline: {0}")]
    Kalman(String),
    /// The envelope section failed.
    #[error("envelope section: {0}")]
    Envelope(String),
    /// The scan failed.
    #[error("hidden-size scan: {0}")]
    Scan(#[from] SessionError),
    /// The baselines' parameters are invalid.
    #[error("physical baselines: {0}")]
    Physics(#[from] crate::estimators::physics::PhysicsError),
    /// A file could not be written.
    #[error(transparent)]
    Write(#[from] WriteError),
    /// The integrated estimator could not be exported (C, ONNX, FMU).
    #[error(transparent)]
    Export(#[from] crate::export::ExportError),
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

/// Wraps a plotting failure with the figure's name.
pub(super) fn plot_err(name: &str) -> impl FnOnce(PlotError) -> ReproduceError {
    let name = name.to_string();
    move |source| ReproduceError::Plot { name, source }
}
