//! The vehicle: parameters, tires, engine and driveline, and the full-vehicle model.
//!
//! Pure maths, no I/O except [`VehicleParams::load`]. Start with [`VehicleParams::e30_325i`]
//! (or [`VehicleParams::load`]), build a [`Vehicle`] and call [`Vehicle::step`] at [`DT`]; the
//! closed-loop drivers and manoeuvres live in [`crate::sim`].

pub mod drivetrain;
pub mod fastmath;
pub mod lanes;
pub mod model;
pub mod params;
pub mod tire;

pub use model::{Inputs, Outputs, State, Vehicle, DT, SLIP_SPEED_FLOOR};
pub use params::{
    AeroParams, AxleParams, BrakeParams, DrivelineParams, EngineParams, SteeringParams, TireParams,
    VehicleError, VehicleParams,
};
pub use tire::{Pacejka87, TireModel};
