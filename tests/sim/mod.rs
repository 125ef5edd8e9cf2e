//! Integration tests of `sim`.

mod manoeuvres;
