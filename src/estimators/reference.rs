//! Physical references for the two estimators that the paper gives no formula for: the lateral
//! tire forces and the body sideslip angle. They play the role that eq. 1, 3 and 4
//! ([`super::physics`]) play for the others: the answer a vehicle engineer would compute from
//! the same measurements and the vehicle's parameters, so that a network has something to beat.
//!
//! Signs follow ISO 8855 (x forward, y left, z up), wheels FL, FR, RL, RR.
//!
//! # Lateral forces: quasi-static axle split, shared by load (eq. 2)
//!
//! Without yaw acceleration, the lateral force balance `m a_y = F_yF + F_yR` and the yaw moment
//! balance `l_F F_yF = l_R F_yR` give each axle's share (Mitschke and Wallentowitz, "Dynamik der
//! Kraftfahrzeuge", 2004, single-track model in steady state):
//!
//! ```text
//! F_yF = m a_y l_R / l          F_yR = m a_y l_F / l
//! ```
//!
//! Each axle's force is shared between its wheels in proportion to their vertical forces from
//! eq. 1, i.e. both wheels use the same friction coefficient `mu_y = F_y / F_z` (the paper's
//! eq. 2): `F_y,w = F_y,axle F_z,w / (F_z,left + F_z,right)`. It assumes steady cornering (no
//! yaw acceleration), small road-wheel angles (wheel frame = body frame) and equal friction
//! use on an axle; it cannot know the toe-in's remnant forces of the paper's §2.2.
//!
//! # Sideslip: linear single-track model in steady state
//!
//! With the rear axle's cornering stiffness `c_R` (both tires, N/rad), the rear slip angle is
//! `alpha_R = F_yR / c_R = m l_F a_y / (l c_R)` and the kinematics of the rear axle give
//! `alpha_R = l_R yaw_rate / v_x - beta`, so (Rajamani, "Vehicle Dynamics and Control", 2012,
//! §3.3)
//!
//! ```text
//! beta = l_R yaw_rate / v_x - m l_F a_y / (l c_R)
//! ```
//!
//! It assumes the linear tire range (small slip angles), steady state and a dry road whose
//! stiffness is `c_R`; below [`Reference::min_speed`] it returns 0.
//!
//! # Slip: eq. 3 with the load-dependent effective rolling radius
//!
//! Eq. 3 with the static loaded radius ([`Physics::slip`]) mistakes the tire's rolling radius
//! for its loaded radius: a radial tire rolls on a radius much closer to the free one (the belt
//! hardly stretches), so the wheel turns slower than `v / r_stat` and the formula reads a slip
//! of a few percent where there is none. [`Reference::slip_loaded`] uses what a user with the
//! tire's data sheet knows: the free radius `r0`, the vertical stiffness `k_z`, the MF-Swift
//! effective-radius coefficients of the tire (`BREFF`, `DREFF`, `FREFF`; typical values are
//! published with MF-Tyre, [`RollingRadius::TYPICAL`]) and the wheel's load from eq. 1:
//!
//! ```text
//! F_z = eq. 1 (a_x, a_y)      delta = F_z / k_z      delta_ref = m g / (4 k_z)
//! rho = delta / delta_ref     r_e = r0 - delta_ref (FREFF rho + DREFF atan(BREFF rho))
//! s = (v_x - r_e omega) / max(|v_x|, v_floor)
//! ```
//!
//! It still only knows the CoG speed (it errs in turns) and eq. 1's quasi-static loads.

use super::physics::{BaselineParams, Physics, PhysicsError};
use crate::log::channels::Wheel;
use crate::vehicle::params::RollingRadius;
use crate::vehicle::VehicleParams;
use serde::{Deserialize, Serialize};

/// The parameters of the references: the baselines' and the rear axle cornering stiffness.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ReferenceParams {
    /// Mass, geometry and radii (as for eq. 1, 3, 4).
    pub baseline: BaselineParams,
    /// Cornering stiffness of the rear axle, both tires together, at the static load [N/rad].
    pub cornering_stiffness_rear: f64,
    /// The tire's effective rolling radius against its load, for the loaded-radius eq. 3
    /// ([`Reference::slip_loaded`]); `None` leaves that baseline out.
    pub rolling: Option<TireRolling>,
}

/// What a tire's data sheet says about its effective rolling radius: free radius, vertical
/// stiffness and the MF-Swift coefficients (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TireRolling {
    /// Free (unloaded) radius \[m\].
    pub free_radius: f64,
    /// Vertical stiffness \[N/m\].
    pub vertical_stiffness: f64,
    /// `BREFF` \[-\].
    pub breff: f64,
    /// `DREFF` \[-\].
    pub dreff: f64,
    /// `FREFF` \[-\].
    pub freff: f64,
}

impl ReferenceParams {
    /// The parameters of a vehicle: its mass, geometry and static radii, and the rear axle's
    /// cornering stiffness `2 BCD_y` of its Magic Formula tire at the static rear wheel load.
    pub fn from_vehicle(v: &VehicleParams) -> Self {
        let rear_load = v.static_wheel_loads()[2];
        ReferenceParams {
            baseline: BaselineParams::from(v),
            cornering_stiffness_rear: 2.0 * v.tire.pacejka.coefficients(rear_load).ky,
            rolling: Some(TireRolling {
                free_radius: v.tire.radius,
                vertical_stiffness: v.tire.vertical_stiffness,
                breff: v.tire.rolling_radius.b,
                dreff: v.tire.rolling_radius.d,
                freff: v.tire.rolling_radius.f,
            }),
        }
    }
}

/// The validated references.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    physics: Physics,
    c_rear: f64,
    min_speed: f64,
    rolling: Option<TireRolling>,
}

impl Reference {
    /// Speed below which the sideslip reference returns 0 [m/s].
    pub const DEFAULT_MIN_SPEED: f64 = 1.0;

    /// Checks the parameters (as [`Physics::new`], and a finite positive stiffness).
    pub fn new(params: ReferenceParams) -> Result<Self, PhysicsError> {
        let physics = Physics::new(params.baseline)?;
        let c = params.cornering_stiffness_rear;
        if !(c.is_finite() && c > 0.0) {
            return Err(PhysicsError::BadParameter {
                name: "cornering_stiffness_rear",
                value: c,
            });
        }
        if let Some(t) = &params.rolling {
            for (name, value) in [
                ("free_radius", t.free_radius),
                ("vertical_stiffness", t.vertical_stiffness),
            ] {
                if !(value.is_finite() && value > 0.0) {
                    return Err(PhysicsError::BadParameter { name, value });
                }
            }
            for (name, value) in [("breff", t.breff), ("dreff", t.dreff), ("freff", t.freff)] {
                if !(value.is_finite() && value >= 0.0) {
                    return Err(PhysicsError::BadParameter { name, value });
                }
            }
        }
        Ok(Reference {
            physics,
            c_rear: c,
            min_speed: Self::DEFAULT_MIN_SPEED,
            rolling: params.rolling,
        })
    }

    /// The eq. 1 / 3 / 4 baselines with the same parameters.
    pub fn physics(&self) -> &Physics {
        &self.physics
    }

    /// Speed below which [`Reference::beta`] returns 0 [m/s].
    pub fn min_speed(&self) -> f64 {
        self.min_speed
    }

    /// Lateral forces \[N\] of FL, FR, RL, RR from `ax`, `ay` \[m/s^2\].
    pub fn fy(&self, ax: f64, ay: f64) -> [f64; 4] {
        let p = self.physics.params();
        let l = p.lf + p.lr;
        let front = p.mass * ay * p.lr / l;
        let rear = p.mass * ay * p.lf / l;
        let fz = self.physics.fz(ax, ay);
        let share = |own: f64, other: f64| {
            let sum = own + other;
            if sum.abs() > f64::MIN_POSITIVE {
                own / sum
            } else {
                0.5
            }
        };
        [
            front * share(fz[0], fz[1]),
            front * share(fz[1], fz[0]),
            rear * share(fz[2], fz[3]),
            rear * share(fz[3], fz[2]),
        ]
    }

    /// Whether the loaded-radius eq. 3 is available (the tire's rolling data are known).
    pub fn has_loaded_radius(&self) -> bool {
        self.rolling.is_some()
    }

    /// The effective rolling radius \[m\] of a tire carrying `fz` \[N\] (see the module
    /// documentation); `None` without the tire's rolling data.
    pub fn rolling_radius(&self, fz: f64) -> Option<f64> {
        let t = self.rolling?;
        let p = self.physics.params();
        let defl_ref = p.mass * p.g / (4.0 * t.vertical_stiffness);
        let shape = RollingRadius {
            b: t.breff,
            d: t.dreff,
            f: t.freff,
        };
        Some(shape.radius(t.free_radius, fz / t.vertical_stiffness, defl_ref))
    }

    /// Eq. 3 with the load-dependent effective rolling radius at eq. 1's load: slip \[-\] of
    /// `wheel` spinning at `omega` \[rad/s\] while the CoG moves at `vx` \[m/s\] with
    /// accelerations `ax`, `ay` \[m/s^2\]; `None` without the tire's rolling data.
    pub fn slip_loaded(&self, wheel: Wheel, vx: f64, omega: f64, ax: f64, ay: f64) -> Option<f64> {
        let fz = self.physics.fz(ax, ay)[wheel.index()];
        let r = self.rolling_radius(fz)?;
        Some((vx - r * omega) / vx.abs().max(self.physics.slip_speed_floor()))
    }

    /// Body sideslip angle \[rad\] from `ay` \[m/s^2\], `yaw_rate` \[rad/s\] and `vx` \[m/s\].
    pub fn beta(&self, ay: f64, yaw_rate: f64, vx: f64) -> f64 {
        if vx.abs() < self.min_speed {
            return 0.0;
        }
        let p = self.physics.params();
        let l = p.lf + p.lr;
        p.lr * yaw_rate / vx - p.mass * p.lf * ay / (l * self.c_rear)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn reference() -> Reference {
        Reference::new(ReferenceParams {
            baseline: BaselineParams::EXAMPLE,
            cornering_stiffness_rear: 100_000.0,
            rolling: None,
        })
        .unwrap()
    }

    proptest! {
        #[test]
        fn lateral_forces_balance_mass_times_ay_and_the_yaw_moment(
            ax in -8.0..8.0_f64, ay in -8.0..8.0_f64,
        ) {
            let r = reference();
            let p = r.physics().params();
            let f = r.fy(ax, ay);
            let total: f64 = f.iter().sum();
            prop_assert!((total - p.mass * ay).abs() <= 1e-9 * (1.0 + total.abs()));
            let moment = p.lf * (f[0] + f[1]) - p.lr * (f[2] + f[3]);
            prop_assert!(moment.abs() <= 1e-9 * p.mass * 10.0);
            // Each wheel uses its axle's friction coefficient (eq. 2).
            let fz = r.physics().fz(ax, ay);
            if fz.iter().all(|v| *v > 100.0) {
                let mu = |i: usize| f[i] / fz[i];
                prop_assert!((mu(0) - mu(1)).abs() < 1e-9 && (mu(2) - mu(3)).abs() < 1e-9);
            }
        }

        #[test]
        fn sideslip_matches_the_single_track_rear_axle(
            v in 3.0..40.0_f64, radius in 20.0..500.0_f64,
        ) {
            // Steady circle: yaw rate v/R, ay = v^2/R; the rear slip angle from the force
            // balance, and beta from the rear axle kinematics.
            let r = reference();
            let p = r.physics().params();
            let (yaw, ay) = (v / radius, v * v / radius);
            let alpha_r = p.mass * ay * p.lf / p.wheelbase / 100_000.0;
            let beta = r.beta(ay, yaw, v);
            prop_assert!((p.lr * yaw / v - beta - alpha_r).abs() < 1e-12);
        }
    }

    #[test]
    fn the_e30s_parameters_make_a_valid_reference() {
        let v = VehicleParams::e30_325i();
        let p = ReferenceParams::from_vehicle(&v);
        let r = Reference::new(p).unwrap();
        // Static loads sum to the weight; the rear stiffness is two tires' BCD (about 50 kN/rad
        // each for the 1987 tire near 3 kN).
        let fz = r.physics().fz(0.0, 0.0);
        assert!((fz.iter().sum::<f64>() - v.mass * v.g).abs() < 1e-6);
        assert!((60_000.0..140_000.0).contains(&p.cornering_stiffness_rear));
    }

    #[test]
    fn sideslip_is_kinematic_at_low_speed_and_vanishes_at_standstill() {
        let r = reference();
        let p = *r.physics().params();
        // Slow, tight turn: the tire part is negligible, beta ~ l_R / R > 0 in a left turn.
        let (v, radius) = (1.5, 20.0);
        let b = r.beta(v * v / radius, v / radius, v);
        assert!((b - p.lr / radius).abs() < 0.02 * p.lr / radius);
        assert_eq!(r.beta(1.0, 0.5, 0.0), 0.0);
        assert!(matches!(
            Reference::new(ReferenceParams {
                baseline: p,
                cornering_stiffness_rear: 0.0,
                rolling: None,
            }),
            Err(PhysicsError::BadParameter { .. })
        ));
    }
}
