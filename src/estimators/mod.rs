//! Virtual sensors and what they are measured against: the paper's physical formulas as
//! baselines ([`physics`]).

pub mod evaluate;
pub mod greybox;
pub mod integrated;
pub mod kalman;
pub mod kalman_fit;
pub mod physics;
pub mod reference;
pub mod spec;
pub mod train;
