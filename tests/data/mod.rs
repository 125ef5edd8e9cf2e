//! Integration tests of `data`.

mod csv_fuzz;
mod pipeline;
