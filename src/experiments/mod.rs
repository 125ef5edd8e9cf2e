//! Experiments on trained estimators: hidden-size scans, robustness tests, and the report that
//! puts vestim's numbers beside the paper's.

pub mod diagnosis;
pub mod evaluation;
pub mod figures;
pub mod kalman;
pub mod report;
pub mod reproduce;
pub mod robustness;
pub mod scan;
pub mod study;
pub mod training_set;
