//! Integration tests of `nn`.

mod model;
mod properties;
