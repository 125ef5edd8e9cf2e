//! Virtual sensors and what they are measured against: the paper's physical formulas as
//! baselines ([`physics`]).

pub mod physics;
