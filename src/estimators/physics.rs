//! The paper's physical formulas as baselines for the networks (Khaled et al., "Vehicle
//! Variable Estimation in Diagnostic Context", §2; the load transfer as in Kiencke and
//! Nielsen, "Automotive Control Systems", 2000).
//!
//! Signs follow ISO 8855 (x forward, y left, z up): `ax > 0` when accelerating, `ay > 0`
//! when the acceleration points to the left (a left turn), a positive yaw rate turns left.
//! Per-wheel arrays are in [`Wheel::ALL`] order: FL, FR, RL, RR.
//! [`Physics::baseline_for`] maps a target channel of a [`Log`] (`fz_*`, `slip_*`,
//! `yaw_rate`) to its formula evaluated on the log's own input channels.
//!
//! # Eq. 1: quasi-static vertical forces
//!
//! With `l` the wheelbase, `l_F` / `l_R` the distances from the CoG to the front / rear axle,
//! `h` the CoG height and `b_F` / `b_R` the track widths, the axle loads after longitudinal
//! load transfer are
//!
//! ```text
//! F_R = m (l_F g + h a_x) / l          F_F = m (l_R g - h a_x) / l
//! ```
//!
//! and each axle's load moves to the outer wheel in proportion to `h a_y / (b g)`:
//!
//! ```text
//! F_RL = F_R / 2 - F_R h a_y / (b_R g)     F_RR = F_R / 2 + F_R h a_y / (b_R g)
//! F_FL = F_F / 2 - F_F h a_y / (b_F g)     F_FR = F_F / 2 + F_F h a_y / (b_F g)
//! ```
//!
//! `F_RL` is exactly the paper's eq. 1; the others follow by symmetry. The four sum to `m g`
//! for any accelerations (with `l = l_F + l_R`). No clamping: past wheel lift the formula
//! goes negative, which is where it stops describing the car.
//!
//! # Eq. 3: slip with the static radius
//!
//! `s = 1 - r_stat w / v = (v - r_stat w) / v` with `v` the CoG longitudinal speed (positive
//! when the wheel turns slower than the car moves: braking). Near standstill the quotient is
//! meaningless, so the denominator is `max(|v|, v_floor)` ([`Physics::slip_speed_floor`],
//! default [`Physics::DEFAULT_SLIP_SPEED_FLOOR`], the floor of the logged slip channels,
//! [`channels::slip_definition`]). The logged slip uses each wheel's own centre speed; the
//! baseline, like the paper, only knows the CoG speed, so it errs in turns.
//!
//! # Eq. 4: yaw rate from the rear wheel speeds
//!
//! Each rear wheel runs on a circle about the turn centre: `dpsi/dt = r_stat w_RL / R_RL =
//! r_stat w_RR / R_RR`. The two circles differ in radius by the rear track, `R_RR - R_RL =
//! b_R` (the right wheel is outside in a left turn), so subtracting gives the kinematic
//! relation used here:
//!
//! ```text
//! dpsi/dt = r_stat,R (w_RR - w_RL) / b_R
//! ```
//!
//! It needs no turn radius; it ignores longitudinal slip of the driven rear wheels.

use crate::log::channels::{self, Quantity, Wheel};
use crate::log::{Log, LogError};
use crate::vehicle::VehicleParams;
use serde::{Deserialize, Serialize};

/// The vehicle parameters the formulas need (SI units).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BaselineParams {
    /// Vehicle mass \[kg\].
    pub mass: f64,
    /// CoG to front axle \[m\].
    pub lf: f64,
    /// CoG to rear axle \[m\].
    pub lr: f64,
    /// Wheelbase \[m\]; must equal `lf + lr` (within 1 mm).
    pub wheelbase: f64,
    /// CoG height \[m\].
    pub h_cog: f64,
    /// Front track width \[m\].
    pub track_front: f64,
    /// Rear track width \[m\].
    pub track_rear: f64,
    /// Static tire radius, front \[m\].
    pub r_stat_front: f64,
    /// Static tire radius, rear \[m\].
    pub r_stat_rear: f64,
    /// Gravitational acceleration \[m/s^2\].
    pub g: f64,
}

impl BaselineParams {
    /// Round E30-like numbers (1300 kg, 2.57 m wheelbase, 0.52 m CoG height, ...), not the
    /// vehicle file's: a valid set for examples and tests, where any valid set must satisfy
    /// the formulas' identities.
    pub const EXAMPLE: BaselineParams = BaselineParams {
        mass: 1300.0,
        lf: 1.2,
        lr: 1.37,
        wheelbase: 2.57,
        h_cog: 0.52,
        track_front: 1.407,
        track_rear: 1.415,
        r_stat_front: 0.295,
        r_stat_rear: 0.297,
        g: 9.81,
    };
}

impl From<&VehicleParams> for BaselineParams {
    /// The formulas' view of a vehicle: its geometry and mass, and the static loaded tire
    /// radius of each axle ([`VehicleParams::r_stat_front`], [`VehicleParams::r_stat_rear`]:
    /// free radius minus the static deflection), as the paper's eq. 3 and 4 use it.
    fn from(v: &VehicleParams) -> Self {
        BaselineParams {
            mass: v.mass,
            lf: v.lf,
            lr: v.lr,
            wheelbase: v.wheelbase,
            h_cog: v.h_cog,
            track_front: v.track_front,
            track_rear: v.track_rear,
            r_stat_front: v.r_stat_front(),
            r_stat_rear: v.r_stat_rear(),
            g: v.g,
        }
    }
}

/// Parameters or data the formulas cannot use.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PhysicsError {
    /// A parameter that is not finite and positive.
    #[error("baseline parameter {name} = {value} must be finite and > 0; check the vehicle file")]
    BadParameter {
        /// The field.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// `lf + lr` differs from the wheelbase.
    #[error("lf + lr = {sum} m but the wheelbase is {wheelbase} m; they must agree within 1 mm")]
    Wheelbase {
        /// `lf + lr`.
        sum: f64,
        /// The wheelbase given.
        wheelbase: f64,
    },
    /// Input series of different lengths.
    #[error(
        "input {name} has {len} samples but {first} has {expected}; pass channels of the same log"
    )]
    LengthMismatch {
        /// The first input's name.
        first: &'static str,
        /// Its length.
        expected: usize,
        /// The offending input.
        name: &'static str,
        /// Its length.
        len: usize,
    },
    /// A NaN or infinite input.
    #[error("input {name} sample {index} is {value}; clean or drop that sample")]
    NonFinite {
        /// The input.
        name: &'static str,
        /// Sample index.
        index: usize,
        /// The value.
        value: f64,
    },
}

/// The three baselines with validated parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Physics {
    params: BaselineParams,
    slip_speed_floor: f64,
}

impl Physics {
    /// Speed below which slip's denominator is held (0.1 m/s, as the logged slip).
    pub const DEFAULT_SLIP_SPEED_FLOOR: f64 = 0.1;

    /// Checks `params` (all positive and finite, `lf + lr` = wheelbase).
    pub fn new(params: BaselineParams) -> Result<Self, PhysicsError> {
        let p = &params;
        for (name, value) in [
            ("mass", p.mass),
            ("lf", p.lf),
            ("lr", p.lr),
            ("wheelbase", p.wheelbase),
            ("h_cog", p.h_cog),
            ("track_front", p.track_front),
            ("track_rear", p.track_rear),
            ("r_stat_front", p.r_stat_front),
            ("r_stat_rear", p.r_stat_rear),
            ("g", p.g),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(PhysicsError::BadParameter { name, value });
            }
        }
        if (p.lf + p.lr - p.wheelbase).abs() > 1e-3 {
            return Err(PhysicsError::Wheelbase {
                sum: p.lf + p.lr,
                wheelbase: p.wheelbase,
            });
        }
        Ok(Physics {
            params,
            slip_speed_floor: Self::DEFAULT_SLIP_SPEED_FLOOR,
        })
    }

    /// The same baselines with another slip speed floor (`> 0` and finite).
    pub fn with_slip_speed_floor(mut self, v_floor: f64) -> Result<Self, PhysicsError> {
        if !(v_floor.is_finite() && v_floor > 0.0) {
            return Err(PhysicsError::BadParameter {
                name: "slip_speed_floor",
                value: v_floor,
            });
        }
        self.slip_speed_floor = v_floor;
        Ok(self)
    }

    /// The parameters.
    pub fn params(&self) -> &BaselineParams {
        &self.params
    }

    /// The slip speed floor \[m/s\].
    pub fn slip_speed_floor(&self) -> f64 {
        self.slip_speed_floor
    }

    /// The static radius of a wheel's axle \[m\].
    pub fn r_stat(&self, wheel: Wheel) -> f64 {
        if wheel.is_front() {
            self.params.r_stat_front
        } else {
            self.params.r_stat_rear
        }
    }

    /// Eq. 1: vertical forces \[N\] of FL, FR, RL, RR from `ax`, `ay` \[m/s^2\].
    pub fn fz(&self, ax: f64, ay: f64) -> [f64; 4] {
        let p = &self.params;
        let l = p.lf + p.lr;
        let rear = p.mass * (p.lf * p.g + p.h_cog * ax) / l;
        let front = p.mass * (p.lr * p.g - p.h_cog * ax) / l;
        let shift_f = front * p.h_cog * ay / (p.track_front * p.g);
        let shift_r = rear * p.h_cog * ay / (p.track_rear * p.g);
        [
            front / 2.0 - shift_f,
            front / 2.0 + shift_f,
            rear / 2.0 - shift_r,
            rear / 2.0 + shift_r,
        ]
    }

    /// Eq. 1 over whole channels: one series per wheel (FL, FR, RL, RR).
    pub fn fz_series(&self, ax: &[f64], ay: &[f64]) -> Result<[Vec<f64>; 4], PhysicsError> {
        check(&[("ax", ax), ("ay", ay)])?;
        let mut out: [Vec<f64>; 4] = Default::default();
        for (a, b) in ax.iter().zip(ay) {
            for (o, f) in out.iter_mut().zip(self.fz(*a, *b)) {
                o.push(f);
            }
        }
        Ok(out)
    }

    /// Eq. 3: slip \[-\] of `wheel` spinning at `omega` \[rad/s\] while the CoG moves at `vx`
    /// \[m/s\]: `(vx - r_stat omega) / max(|vx|, v_floor)`.
    pub fn slip(&self, wheel: Wheel, vx: f64, omega: f64) -> f64 {
        (vx - self.r_stat(wheel) * omega) / vx.abs().max(self.slip_speed_floor)
    }

    /// Eq. 3 over whole channels.
    pub fn slip_series(
        &self,
        wheel: Wheel,
        vx: &[f64],
        omega: &[f64],
    ) -> Result<Vec<f64>, PhysicsError> {
        check(&[("vx", vx), ("omega", omega)])?;
        Ok(vx
            .iter()
            .zip(omega)
            .map(|(v, w)| self.slip(wheel, *v, *w))
            .collect())
    }

    /// Eq. 4: yaw rate \[rad/s\] from the rear wheel spin speeds \[rad/s\]:
    /// `r_stat,R (omega_rr - omega_rl) / b_R`.
    pub fn yaw_rate(&self, omega_rl: f64, omega_rr: f64) -> f64 {
        self.params.r_stat_rear * (omega_rr - omega_rl) / self.params.track_rear
    }

    /// Eq. 4 over whole channels.
    pub fn yaw_rate_series(
        &self,
        omega_rl: &[f64],
        omega_rr: &[f64],
    ) -> Result<Vec<f64>, PhysicsError> {
        check(&[("omega_rl", omega_rl), ("omega_rr", omega_rr)])?;
        Ok(omega_rl
            .iter()
            .zip(omega_rr)
            .map(|(l, r)| self.yaw_rate(*l, *r))
            .collect())
    }

    /// The physical baseline for target channel `target` evaluated on `log`'s channels:
    /// `fz_<w>` by eq. 1 from `ax`, `ay`; `slip_<w>` by eq. 3 from `vx`, `omega_<w>`;
    /// `yaw_rate` by eq. 4 from `omega_rl`, `omega_rr`. `Ok(None)` for a target without a
    /// formula (lateral forces, sideslip).
    pub fn baseline_for(&self, target: &str, log: &Log) -> Result<Option<Vec<f64>>, BaselineError> {
        if target == channels::YAW_RATE {
            let l = log.column(channels::OMEGA_RL)?;
            let r = log.column(channels::OMEGA_RR)?;
            return Ok(Some(self.yaw_rate_series(l, r)?));
        }
        for w in Wheel::ALL {
            if target == channels::wheel(Quantity::Fz, w) {
                let (ax, ay) = (log.column(channels::AX)?, log.column(channels::AY)?);
                let mut all = self.fz_series(ax, ay)?;
                return Ok(Some(std::mem::take(&mut all[w.index()])));
            }
            if target == channels::wheel(Quantity::Slip, w) {
                let vx = log.column(channels::VX)?;
                let omega = log.column(channels::wheel(Quantity::Omega, w))?;
                return Ok(Some(self.slip_series(w, vx, omega)?));
            }
        }
        Ok(None)
    }
}

/// A baseline that cannot be evaluated on a log.
#[derive(Debug, thiserror::Error)]
pub enum BaselineError {
    /// An input channel is missing from the log.
    #[error(transparent)]
    Log(#[from] LogError),
    /// The formula refused its inputs.
    #[error(transparent)]
    Physics(#[from] PhysicsError),
}

fn check(inputs: &[(&'static str, &[f64])]) -> Result<(), PhysicsError> {
    let (first, base) = inputs[0];
    for &(name, s) in inputs {
        if s.len() != base.len() {
            return Err(PhysicsError::LengthMismatch {
                first,
                expected: base.len(),
                name,
                len: s.len(),
            });
        }
        if let Some((index, &value)) = s.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(PhysicsError::NonFinite { name, index, value });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The example parameters (any valid set must satisfy the identities).
    fn e30() -> Physics {
        Physics::new(BaselineParams::EXAMPLE).unwrap()
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()))
    }

    proptest! {
        #[test]
        fn the_four_loads_sum_to_the_weight(ax in -12.0..12.0_f64, ay in -12.0..12.0_f64) {
            let p = e30();
            let f = p.fz(ax, ay);
            prop_assert!(close(f.iter().sum::<f64>(), 1300.0 * 9.81));
        }

        #[test]
        fn loads_are_left_right_symmetric(ax in -12.0..12.0_f64, ay in -12.0..12.0_f64) {
            let p = e30();
            let [fl, fr, rl, rr] = p.fz(ax, ay);
            let [ml_fl, ml_fr, ml_rl, ml_rr] = p.fz(ax, -ay);
            prop_assert!(close(fl, ml_fr) && close(fr, ml_fl) && close(rl, ml_rr) && close(rr, ml_rl));
        }

        #[test]
        fn load_transfer_matches_moment_balance(ax in -12.0..12.0_f64, ay in -12.0..12.0_f64) {
            // Pitch: the rear axle gains m h ax / l. Roll: each axle's right-minus-left
            // difference times half its track sums to m h ay (the roll moment) when the
            // tracks are equal; with unequal tracks each axle carries its share.
            let p = e30();
            let q = p.params;
            let [fl, fr, rl, rr] = p.fz(ax, ay);
            let [sfl, sfr, srl, srr] = p.fz(0.0, 0.0);
            let l = q.lf + q.lr;
            prop_assert!(close(rl + rr - (srl + srr), q.mass * q.h_cog * ax / l));
            let front = fl + fr;
            let rear = rl + rr;
            prop_assert!(close((fr - fl) * q.track_front, 2.0 * front * q.h_cog * ay / q.g));
            prop_assert!(close((rr - rl) * q.track_rear, 2.0 * rear * q.h_cog * ay / q.g));
            prop_assert!(close(sfl, sfr) && close(srl, srr));
        }

        #[test]
        fn pure_rolling_has_no_slip(v in 0.5..60.0_f64) {
            let p = e30();
            for w in Wheel::ALL {
                let omega = v / p.r_stat(w);
                prop_assert!(p.slip(w, v, omega).abs() < 1e-12);
                // A locked wheel slides fully, a wheel spinning twice too fast has slip -1.
                prop_assert!(close(p.slip(w, v, 0.0), 1.0));
                prop_assert!(close(p.slip(w, v, 2.0 * omega), -1.0));
            }
        }

        #[test]
        fn yaw_rate_recovers_a_kinematic_circle(radius in 5.0..500.0_f64, r_dot in -1.5..1.5_f64) {
            // Rear axle centre on a circle of `radius` (positive: left turn); each rear
            // wheel runs on radius R -/+ b_R / 2 at yaw rate r_dot.
            let p = e30();
            let b = p.params.track_rear;
            let r = p.r_stat(Wheel::RL);
            let w_rl = r_dot * (radius - b / 2.0) / r;
            let w_rr = r_dot * (radius + b / 2.0) / r;
            prop_assert!(close(p.yaw_rate(w_rl, w_rr), r_dot));
        }
    }

    #[test]
    fn the_built_in_e30_gives_valid_baselines() {
        let v = VehicleParams::e30_325i();
        let p = Physics::new(BaselineParams::from(&v)).unwrap();
        let f = p.fz(0.0, 0.0);
        assert!(close(f.iter().sum::<f64>(), v.mass * v.g));
        for (a, b) in f.iter().zip(v.static_wheel_loads()) {
            assert!(close(*a, b));
        }
        assert!(p.r_stat(Wheel::FL) < v.tire.radius && p.r_stat(Wheel::RR) < v.tire.radius);
    }

    #[test]
    fn static_loads_follow_the_axle_distances() {
        let p = e30();
        let q = p.params;
        let [fl, fr, rl, rr] = p.fz(0.0, 0.0);
        assert!(close(fl + fr, q.mass * q.g * q.lr / q.wheelbase));
        assert!(close(rl + rr, q.mass * q.g * q.lf / q.wheelbase));
        // Accelerating loads the rear; a left turn loads the right wheels.
        let acc = p.fz(3.0, 0.0);
        assert!(acc[2] > rl && acc[0] < fl);
        let left = p.fz(0.0, 4.0);
        assert!(left[1] > left[0] && left[3] > left[2]);
    }

    #[test]
    fn a_straight_line_has_no_yaw_rate() {
        let p = e30();
        let w = [50.0, 60.0, 70.0];
        assert_eq!(p.yaw_rate_series(&w, &w).unwrap(), vec![0.0; 3]);
    }

    #[test]
    fn slip_stays_finite_at_standstill() {
        let p = e30();
        assert_eq!(p.slip(Wheel::RR, 0.0, 0.0), 0.0);
        let s = p.slip(Wheel::RR, 0.0, 1.0);
        assert!(s.is_finite());
        assert!(close(
            s,
            -p.r_stat(Wheel::RR) / Physics::DEFAULT_SLIP_SPEED_FLOOR
        ));
        let p2 = p.with_slip_speed_floor(2.0).unwrap();
        assert!(close(p2.slip(Wheel::RR, 1.0, 0.0), 0.5));
        assert!(p.with_slip_speed_floor(0.0).is_err());
    }

    #[test]
    fn series_match_the_pointwise_formulas() {
        let p = e30();
        let ax = [0.0, 1.0, -2.0];
        let ay = [0.5, -3.0, 2.0];
        let f = p.fz_series(&ax, &ay).unwrap();
        for i in 0..3 {
            let one = p.fz(ax[i], ay[i]);
            for w in 0..4 {
                assert_eq!(f[w][i], one[w]);
            }
        }
        let s = p
            .slip_series(Wheel::FL, &[10.0, 20.0], &[33.0, 60.0])
            .unwrap();
        assert_eq!(
            s,
            vec![p.slip(Wheel::FL, 10.0, 33.0), p.slip(Wheel::FL, 20.0, 60.0)]
        );
    }

    #[test]
    fn bad_parameters_and_inputs_are_refused() {
        let good = *e30().params();
        let e = Physics::new(BaselineParams { mass: -1.0, ..good }).unwrap_err();
        assert_eq!(
            e,
            PhysicsError::BadParameter {
                name: "mass",
                value: -1.0
            }
        );
        assert!(matches!(
            Physics::new(BaselineParams {
                h_cog: f64::NAN,
                ..good
            }),
            Err(PhysicsError::BadParameter { name: "h_cog", .. })
        ));
        assert!(matches!(
            Physics::new(BaselineParams {
                wheelbase: 2.7,
                ..good
            }),
            Err(PhysicsError::Wheelbase { .. })
        ));
        let p = e30();
        assert_eq!(
            p.fz_series(&[1.0, 2.0], &[1.0]).unwrap_err().to_string(),
            "input ay has 1 samples but ax has 2; pass channels of the same log"
        );
        assert!(matches!(
            p.yaw_rate_series(&[1.0], &[f64::NAN]),
            Err(PhysicsError::NonFinite {
                name: "omega_rr",
                index: 0,
                ..
            })
        ));
        assert_eq!(p.r_stat(Wheel::FR), p.params().r_stat_front);
        assert_eq!(p.r_stat(Wheel::RL), p.params().r_stat_rear);
    }

    #[test]
    fn baselines_are_found_by_target_channel() {
        use crate::log::ChannelInfo;
        let p = e30();
        let names = [
            channels::AX,
            channels::AY,
            channels::VX,
            channels::OMEGA_FL,
            channels::OMEGA_FR,
            channels::OMEGA_RL,
            channels::OMEGA_RR,
        ];
        let info = names.iter().map(|n| ChannelInfo::new(n, "", "")).collect();
        let cols = vec![
            vec![1.0, -2.0],
            vec![3.0, 0.5],
            vec![20.0, 25.0],
            vec![67.0, 84.0],
            vec![68.0, 85.0],
            vec![66.0, 83.0],
            vec![69.0, 86.0],
        ];
        let log = Log::from_columns(info, cols.clone()).unwrap();
        for w in Wheel::ALL {
            let fz = p
                .baseline_for(channels::wheel(Quantity::Fz, w), &log)
                .unwrap()
                .unwrap();
            assert_eq!(
                fz,
                vec![p.fz(1.0, 3.0)[w.index()], p.fz(-2.0, 0.5)[w.index()]]
            );
            let s = p
                .baseline_for(channels::wheel(Quantity::Slip, w), &log)
                .unwrap()
                .unwrap();
            assert_eq!(s[1], p.slip(w, 25.0, cols[3 + w.index()][1]));
        }
        let yaw = p.baseline_for(channels::YAW_RATE, &log).unwrap().unwrap();
        assert_eq!(yaw[0], p.yaw_rate(66.0, 69.0));
        assert!(p.baseline_for(channels::FY_FL, &log).unwrap().is_none());
        let without_ax = Log::from_columns(
            vec![ChannelInfo::new(channels::AY, "", "")],
            vec![vec![0.0, 1.0]],
        )
        .unwrap();
        let err = p.baseline_for(channels::FZ_RL, &without_ax).unwrap_err();
        assert!(err.to_string().contains("`ax`"), "{err}");
    }
}
