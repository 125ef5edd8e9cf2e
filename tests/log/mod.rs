//! Integration tests of `log`.

mod csv;
