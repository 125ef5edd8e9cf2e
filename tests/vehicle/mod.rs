//! Integration tests of `vehicle`.

mod params_fuzz;
mod physics;
