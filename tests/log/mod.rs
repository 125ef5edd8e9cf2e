//! Integration tests of `log`.

mod csv;
mod mdf;
