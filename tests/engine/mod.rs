//! Integration tests of `engine`.

mod cpu;
