//! Integration tests of `estimators`.

pub(crate) mod kalman;
mod physics;
mod pipeline;
