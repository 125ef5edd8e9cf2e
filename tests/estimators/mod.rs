//! Integration tests of `estimators`.

mod evaluate;
mod physics;
mod pipeline;
