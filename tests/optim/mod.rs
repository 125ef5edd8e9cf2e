//! Integration tests of `optim`.

mod bfgs;
mod fit;
mod train;
