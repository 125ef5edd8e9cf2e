//! Integration tests of `training`.

mod fit;
