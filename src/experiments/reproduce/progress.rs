//! The stages of a reproduction and the events a caller can show while it runs.

use crate::experiments::scan::ScanProgress;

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
    /// The other training set: trained and judged beside the first.
    Compare,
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
            Stage::Compare => "compare",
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
