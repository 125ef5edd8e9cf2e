//! vestim: neural-network virtual sensors for cars.
//!
//! The library follows the data: vehicle parameters and manoeuvres (`assets/`) feed a
//! full-vehicle simulator; its logs become datasets; batched BFGS trains one-hidden-layer
//! networks through a [`engine::GradientEngine`] (CPU reference or wgpu); the trained
//! estimators are evaluated against the paper's physical formulas. Pure maths has no I/O
//! and no GPU; file formats and the GPU sit at the edges.

pub mod engine;
pub mod fsio;
pub mod log;
pub mod nn;
pub mod sim;
pub mod vehicle;
