//! Integration tests of `vehicle`.

mod physics;
