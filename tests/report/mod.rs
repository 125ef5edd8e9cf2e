//! Integration tests of `report`.

mod figures;
