//! Integration tests of `estimators`.

mod evaluate;
pub(crate) mod kalman;
mod physics;
mod pipeline;
