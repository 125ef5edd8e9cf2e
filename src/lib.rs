//! vestim: neural-network virtual sensors for cars.
//!
//! The library follows the data: vehicle parameters and manoeuvres (`assets/`) feed a
//! full-vehicle simulator; its logs become datasets; batched BFGS trains one-hidden-layer
//! networks through a [`engine::GradientEngine`] (CPU reference or wgpu); the trained
//! estimators are evaluated against the paper's physical formulas. Pure maths has no I/O
//! and no GPU; file formats and the GPU sit at the edges.

pub mod data;
pub mod diagnose;
pub mod engine;
pub mod estimators;
pub mod experiments;
pub mod export;
pub mod fsio;
#[cfg(feature = "gpu")]
pub mod gpu;
pub mod log;
pub mod metrics;
pub mod nn;
pub mod optim;
pub mod plot;
pub mod report;
pub mod resources;
pub mod rng;
pub mod setting;
pub mod sim;
pub mod simd;
pub mod toml_file;
pub mod training;
pub mod vehicle;
