//! Diagnosis: fault models, calibration, detection, isolation, the campaign.
mod faults;
mod pipeline;
mod residual;
mod tune;
