//! Integration tests of `data`.

mod pipeline;
