//! Integration tests of `cli`.

mod adapters;
mod estimators;
mod predict;
mod simulate;
mod train;
