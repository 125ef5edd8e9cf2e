//! Integration tests of `estimators`.

mod kalman;
mod physics;
mod pipeline;
