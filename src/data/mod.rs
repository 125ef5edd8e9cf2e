//! From logs to training data: trimming redundant stretches, the validation split and input
//! noise (all seeded through [`crate::rng::Rng`]).
//!
//! These are pure functions over channel columns (`&[f64]`, as `vestim::log::Log::column`
//! returns them), so they apply equally to simulated logs and to measured CSVs with the same
//! channel names.

pub mod dataset;
pub mod features;
pub mod noise;
pub mod split;
pub mod trim;
