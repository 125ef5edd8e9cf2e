//! Integration tests of `nn`.

mod model;
