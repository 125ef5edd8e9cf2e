//! Integration tests of `engine`.

mod cpu;
mod peers_problem;
