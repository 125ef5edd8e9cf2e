//! Integration tests of `estimators`.

mod physics;
mod pipeline;
