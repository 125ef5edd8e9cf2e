//! From logs to training data: what a network learns from a log (recipes), trimming redundant
//! stretches, both kinds of split (time blocks of a manoeuvre, the random division of a table),
//! input noise (all seeded through [`crate::rng::Rng`]), and the one carrier of a network's
//! samples ([`TrainingSet`]).
//!
//! These are pure functions over channel columns (`&[f64]`, as `vestim::log::Log::column`
//! returns them), so they apply equally to simulated logs and to measured CSVs with the same
//! channel names.

pub mod dataset;
pub mod divide;
pub mod features;
pub mod noise;
pub mod recipe;
pub mod set;
pub mod split;
pub mod trim;

pub use recipe::{Recipe, SampleFilter};
pub use set::{Part, TrainingSet};
