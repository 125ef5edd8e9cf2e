//! Integration tests of `cli`.

mod adapters;
mod bad_input;
mod diagnose;
mod estimators;
mod predict;
mod simulate;
mod train;
mod training_sets;
