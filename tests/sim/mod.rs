//! Integration tests of `sim`.

mod manoeuvre_fuzz;
mod manoeuvres;
