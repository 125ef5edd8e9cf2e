//! One-hidden-layer perceptrons: the parameter layout shared by every engine.

pub mod layout;

pub use layout::{Layout, LayoutError};
