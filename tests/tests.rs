//! vestim's integration tests: one crate (linked once), with folders that mirror `src/`.
//! The CLI tests drive the real binary.

mod common;

mod cli;
mod data;
mod diagnose;
mod engine;
mod estimators;
mod experiments;
mod export;
#[cfg(feature = "gpu")]
mod gpu;
mod log;
mod metrics;
mod nn;
mod optim;
mod report;
mod sim;
mod training;
mod vehicle;
