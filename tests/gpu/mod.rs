//! Integration tests of `gpu`.

mod engine;
mod roundtrip;
mod train;
