//! Integration tests of `experiments`.

mod reproduce;
mod robustness;
mod scan;
