//! Diagnosis: fault models, calibration, detection, isolation, the campaign.
mod campaign;
mod faults;
pub(crate) mod pipeline;
mod residual;
mod tune;
