//! Integration tests of `nn`.

mod model;
pub mod model_fuzz;
mod properties;
