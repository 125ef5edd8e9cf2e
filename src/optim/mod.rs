//! Optimisation: a Moré-Thuente line search and dense BFGS written as reverse-communication
//! state machines, a lock-step driver that evaluates every pending request of many optimisers
//! in one engine call, and a trainer with MATLAB trainbfg's stopping rules on top.

pub mod batch;
pub mod bfgs;
pub mod line_search;
pub mod train;

pub use bfgs::{Bfgs, BfgsSettings, BfgsStatus, BfgsStop};
pub use line_search::{LineSearchSettings, MoreThuente, SettingError};
pub use train::{train, Progress, StopReason, TrainJob, TrainResult, TrainSettings, Trainer};
