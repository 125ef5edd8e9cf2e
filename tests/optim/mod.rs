//! Integration tests of `optim`.

mod bfgs;
mod train;
