//! Integration tests of `experiments`.

mod kalman;
mod reproduce;
mod robustness;
mod scan;
mod training_set;
