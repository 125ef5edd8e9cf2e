//! The channel catalogue: the names, units and meanings of everything the simulator logs.
//!
//! One definition of each channel name lives here; everybody else refers to the constants
//! (`channels::AX`, `channels::wheel(Quantity::Fz, Wheel::RL)`, ...) instead of spelling the
//! strings. Conventions (ISO 8855, SI units):
//! - x forward, y left, z up; yaw positive to the left (counter-clockwise seen from above);
//!   roll positive when the left side rises (right side down), pitch positive nose down.
//! - Body-frame accelerations `ax`, `ay`, `az` are what a three-axis accelerometer fixed to the
//!   sprung body at the static centre of gravity measures: the specific force (kinematic
//!   acceleration minus gravity) in the body axes, so `az` is about +9.81 m/s^2 at rest and a
//!   rolled body adds `g sin(roll)` to `ay`.
//! - Tire forces act on the car at the contact patch and are given in the wheel frame
//!   (x along the wheel heading, y to its left, z up).
//! - Wheel slip follows the paper's eq. 3, `s = 1 - r omega / v` (positive when braking), with
//!   `v` the wheel-centre speed along the wheel heading (see [`slip_definition`]).
//!
//! The catalogue has 56 channels, the number the paper logged.

use super::ChannelInfo;

/// Time since the start of the manoeuvre \[s\].
pub const T: &str = "t";
/// CoG position, ground frame, forward at the start \[m\].
pub const X: &str = "x";
/// CoG position, ground frame, left of the start \[m\].
pub const Y: &str = "y";
/// Vertical displacement of the sprung body at the CoG from its static height \[m\].
pub const Z: &str = "z";
/// Distance travelled by the CoG along its path \[m\].
pub const DISTANCE: &str = "distance";
/// Yaw angle (heading), ground frame \[rad\].
pub const PSI: &str = "psi";
/// Yaw rate \[rad/s\].
pub const YAW_RATE: &str = "yaw_rate";
/// Roll angle of the sprung body \[rad\].
pub const ROLL: &str = "roll";
/// Pitch angle of the sprung body \[rad\].
pub const PITCH: &str = "pitch";
/// Roll rate of the sprung body \[rad/s\].
pub const ROLL_RATE: &str = "roll_rate";
/// Pitch rate of the sprung body \[rad/s\].
pub const PITCH_RATE: &str = "pitch_rate";
/// Longitudinal CoG velocity in the heading frame \[m/s\].
pub const VX: &str = "vx";
/// Lateral CoG velocity in the heading frame \[m/s\].
pub const VY: &str = "vy";
/// CoG speed over ground \[m/s\].
pub const SPEED: &str = "speed";
/// Longitudinal accelerometer reading at the CoG, body frame \[m/s^2\].
pub const AX: &str = "ax";
/// Lateral accelerometer reading at the CoG, body frame \[m/s^2\].
pub const AY: &str = "ay";
/// Vertical accelerometer reading at the CoG, body frame (+9.81 at rest) \[m/s^2\].
pub const AZ: &str = "az";
/// Kinematic longitudinal CoG acceleration in the road plane, heading frame \[m/s^2\].
pub const AX_ROAD: &str = "ax_road";
/// Kinematic lateral CoG acceleration in the road plane, heading frame \[m/s^2\].
pub const AY_ROAD: &str = "ay_road";
/// Body sideslip angle atan2(vy, vx) \[rad\].
pub const BETA: &str = "beta";
/// Steering-wheel angle \[rad\].
pub const DELTA_SW: &str = "delta_sw";
/// Road-wheel steering angle, front left \[rad\].
pub const DELTA_FL: &str = "delta_fl";
/// Road-wheel steering angle, front right \[rad\].
pub const DELTA_FR: &str = "delta_fr";
/// Accelerator pedal position, 0..1 \[-\].
pub const THROTTLE: &str = "throttle";
/// Brake pedal position, 0..1 \[-\].
pub const BRAKE: &str = "brake";
/// Engaged gear, 0 = neutral, 1..5 \[-\].
pub const GEAR: &str = "gear";
/// Engine speed \[rad/s\].
pub const ENGINE_SPEED: &str = "engine_speed";
/// Engine brake torque at the crankshaft \[N m\].
pub const ENGINE_TORQUE: &str = "engine_torque";

/// Longitudinal tire force, wheel frame \[N\].
pub const FX_FL: &str = "fx_fl";
/// Longitudinal tire force, wheel frame \[N\].
pub const FX_FR: &str = "fx_fr";
/// Longitudinal tire force, wheel frame \[N\].
pub const FX_RL: &str = "fx_rl";
/// Longitudinal tire force, wheel frame \[N\].
pub const FX_RR: &str = "fx_rr";
/// Lateral tire force, wheel frame \[N\].
pub const FY_FL: &str = "fy_fl";
/// Lateral tire force, wheel frame \[N\].
pub const FY_FR: &str = "fy_fr";
/// Lateral tire force, wheel frame \[N\].
pub const FY_RL: &str = "fy_rl";
/// Lateral tire force, wheel frame \[N\].
pub const FY_RR: &str = "fy_rr";
/// Vertical tire force \[N\].
pub const FZ_FL: &str = "fz_fl";
/// Vertical tire force \[N\].
pub const FZ_FR: &str = "fz_fr";
/// Vertical tire force \[N\].
pub const FZ_RL: &str = "fz_rl";
/// Vertical tire force \[N\].
pub const FZ_RR: &str = "fz_rr";
/// Wheel slip, paper eq. 3 \[-\].
pub const SLIP_FL: &str = "slip_fl";
/// Wheel slip, paper eq. 3 \[-\].
pub const SLIP_FR: &str = "slip_fr";
/// Wheel slip, paper eq. 3 \[-\].
pub const SLIP_RL: &str = "slip_rl";
/// Wheel slip, paper eq. 3 \[-\].
pub const SLIP_RR: &str = "slip_rr";
/// Tire slip angle \[rad\].
pub const ALPHA_FL: &str = "alpha_fl";
/// Tire slip angle \[rad\].
pub const ALPHA_FR: &str = "alpha_fr";
/// Tire slip angle \[rad\].
pub const ALPHA_RL: &str = "alpha_rl";
/// Tire slip angle \[rad\].
pub const ALPHA_RR: &str = "alpha_rr";
/// Wheel spin speed \[rad/s\].
pub const OMEGA_FL: &str = "omega_fl";
/// Wheel spin speed \[rad/s\].
pub const OMEGA_FR: &str = "omega_fr";
/// Wheel spin speed \[rad/s\].
pub const OMEGA_RL: &str = "omega_rl";
/// Wheel spin speed \[rad/s\].
pub const OMEGA_RR: &str = "omega_rr";
/// Effective rolling radius \[m\].
pub const R_EFF_FL: &str = "r_eff_fl";
/// Effective rolling radius \[m\].
pub const R_EFF_FR: &str = "r_eff_fr";
/// Effective rolling radius \[m\].
pub const R_EFF_RL: &str = "r_eff_rl";
/// Effective rolling radius \[m\].
pub const R_EFF_RR: &str = "r_eff_rr";

/// One of the four wheels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Wheel {
    /// Front left.
    FL = 0,
    /// Front right.
    FR = 1,
    /// Rear left.
    RL = 2,
    /// Rear right.
    RR = 3,
}

impl Wheel {
    /// All four wheels in the order FL, FR, RL, RR (the order of every per-wheel array).
    pub const ALL: [Wheel; 4] = [Wheel::FL, Wheel::FR, Wheel::RL, Wheel::RR];

    /// The wheel's index 0..4 in per-wheel arrays.
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The channel-name suffix: `fl`, `fr`, `rl` or `rr`.
    pub const fn suffix(self) -> &'static str {
        match self {
            Wheel::FL => "fl",
            Wheel::FR => "fr",
            Wheel::RL => "rl",
            Wheel::RR => "rr",
        }
    }

    /// Parses a suffix (`fl`, `FR`, ...), case-insensitive.
    pub fn from_suffix(s: &str) -> Option<Wheel> {
        Wheel::ALL
            .into_iter()
            .find(|w| w.suffix().eq_ignore_ascii_case(s))
    }

    /// True for the front axle.
    pub const fn is_front(self) -> bool {
        matches!(self, Wheel::FL | Wheel::FR)
    }

    /// True for the left side.
    pub const fn is_left(self) -> bool {
        matches!(self, Wheel::FL | Wheel::RL)
    }
}

/// A per-wheel logged quantity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Quantity {
    /// Longitudinal tire force in the wheel frame \[N\].
    Fx,
    /// Lateral tire force in the wheel frame \[N\].
    Fy,
    /// Vertical tire force \[N\].
    Fz,
    /// Wheel slip, paper eq. 3 \[-\].
    Slip,
    /// Tire slip angle \[rad\].
    Alpha,
    /// Wheel spin speed \[rad/s\].
    Omega,
    /// Effective rolling radius \[m\].
    REff,
}

impl Quantity {
    /// All per-wheel quantities, in catalogue order.
    pub const ALL: [Quantity; 7] = [
        Quantity::Fx,
        Quantity::Fy,
        Quantity::Fz,
        Quantity::Slip,
        Quantity::Alpha,
        Quantity::Omega,
        Quantity::REff,
    ];

    /// The SI unit.
    pub const fn unit(self) -> &'static str {
        match self {
            Quantity::Fx | Quantity::Fy | Quantity::Fz => "N",
            Quantity::Slip => "-",
            Quantity::Alpha => "rad",
            Quantity::Omega => "rad/s",
            Quantity::REff => "m",
        }
    }

    const fn row(self) -> usize {
        match self {
            Quantity::Fx => 0,
            Quantity::Fy => 1,
            Quantity::Fz => 2,
            Quantity::Slip => 3,
            Quantity::Alpha => 4,
            Quantity::Omega => 5,
            Quantity::REff => 6,
        }
    }

    fn describe(self, w: Wheel) -> String {
        let wheel = match w {
            Wheel::FL => "front left",
            Wheel::FR => "front right",
            Wheel::RL => "rear left",
            Wheel::RR => "rear right",
        };
        match self {
            Quantity::Fx => format!("longitudinal tire force, wheel frame, {wheel}"),
            Quantity::Fy => format!("lateral tire force, wheel frame, {wheel}"),
            Quantity::Fz => format!("vertical tire force (load), {wheel}"),
            Quantity::Slip => format!("wheel slip 1 - r_eff omega / v (paper eq. 3), {wheel}"),
            Quantity::Alpha => format!("tire slip angle, positive gives positive Fy, {wheel}"),
            Quantity::Omega => format!("wheel spin speed, {wheel}"),
            Quantity::REff => format!("effective rolling radius, {wheel}"),
        }
    }
}

const WHEEL_NAMES: [[&str; 4]; 7] = [
    [FX_FL, FX_FR, FX_RL, FX_RR],
    [FY_FL, FY_FR, FY_RL, FY_RR],
    [FZ_FL, FZ_FR, FZ_RL, FZ_RR],
    [SLIP_FL, SLIP_FR, SLIP_RL, SLIP_RR],
    [ALPHA_FL, ALPHA_FR, ALPHA_RL, ALPHA_RR],
    [OMEGA_FL, OMEGA_FR, OMEGA_RL, OMEGA_RR],
    [R_EFF_FL, R_EFF_FR, R_EFF_RL, R_EFF_RR],
];

/// The channel name of a per-wheel quantity, e.g. `wheel(Quantity::Fz, Wheel::RL)` is `fz_rl`.
pub const fn wheel(q: Quantity, w: Wheel) -> &'static str {
    WHEEL_NAMES[q.row()][w as usize]
}

/// How the logged slip is computed (paper eq. 3), for documentation and tooltips.
pub const fn slip_definition() -> &'static str {
    "s = (v - r_eff*omega) / max(|v|, 1 m/s), v = wheel-centre speed along the wheel heading"
}

/// The vehicle-level channels: (name, unit, description), in log order.
const GLOBAL: [(&str, &str, &str); 28] = [
    (T, "s", "time since the start of the manoeuvre"),
    (X, "m", "CoG position, ground frame, forward at the start"),
    (
        Y,
        "m",
        "CoG position, ground frame, to the left at the start",
    ),
    (
        Z,
        "m",
        "sprung-body height change at the CoG from static (heave)",
    ),
    (DISTANCE, "m", "distance travelled by the CoG"),
    (PSI, "rad", "yaw angle (heading), positive to the left"),
    (YAW_RATE, "rad/s", "yaw rate"),
    (
        ROLL,
        "rad",
        "roll angle of the sprung body, positive right side down",
    ),
    (
        PITCH,
        "rad",
        "pitch angle of the sprung body, positive nose down",
    ),
    (ROLL_RATE, "rad/s", "roll rate of the sprung body"),
    (PITCH_RATE, "rad/s", "pitch rate of the sprung body"),
    (VX, "m/s", "longitudinal CoG velocity, heading frame"),
    (VY, "m/s", "lateral CoG velocity, heading frame"),
    (SPEED, "m/s", "CoG speed over ground"),
    (
        AX,
        "m/s^2",
        "accelerometer at the CoG, body x (specific force)",
    ),
    (
        AY,
        "m/s^2",
        "accelerometer at the CoG, body y (specific force, includes g*sin(roll))",
    ),
    (
        AZ,
        "m/s^2",
        "accelerometer at the CoG, body z (specific force, +9.81 at rest)",
    ),
    (
        AX_ROAD,
        "m/s^2",
        "kinematic CoG acceleration in the road plane, heading x",
    ),
    (
        AY_ROAD,
        "m/s^2",
        "kinematic CoG acceleration in the road plane, heading y",
    ),
    (BETA, "rad", "body sideslip angle atan2(vy, max(vx, 1 m/s))"),
    (
        DELTA_SW,
        "rad",
        "steering-wheel angle, positive to the left",
    ),
    (
        DELTA_FL,
        "rad",
        "road-wheel steer angle front left (Ackermann and toe included)",
    ),
    (
        DELTA_FR,
        "rad",
        "road-wheel steer angle front right (Ackermann and toe included)",
    ),
    (THROTTLE, "-", "accelerator pedal position 0..1"),
    (BRAKE, "-", "brake pedal position 0..1"),
    (GEAR, "-", "selected gear, 0 = neutral, 1..5"),
    (ENGINE_SPEED, "rad/s", "engine (crankshaft) speed"),
    (ENGINE_TORQUE, "N m", "engine torque at the crankshaft"),
];

/// Every channel the simulator logs, in log order: the 28 vehicle-level channels, then the
/// seven per-wheel quantities for FL, FR, RL, RR (`fx_fl, fx_fr, fx_rl, fx_rr, fy_fl, ...`).
pub fn catalogue() -> Vec<ChannelInfo> {
    let mut out: Vec<ChannelInfo> = GLOBAL
        .iter()
        .map(|&(n, u, d)| ChannelInfo::new(n, u, d))
        .collect();
    for q in Quantity::ALL {
        for w in Wheel::ALL {
            out.push(ChannelInfo::new(wheel(q, w), q.unit(), &q.describe(w)));
        }
    }
    out
}

/// The number of channels in [`catalogue`].
pub const COUNT: usize = GLOBAL.len() + 7 * 4;

/// The catalogue entry of a channel name, if it is one of vestim's channels.
pub fn describe(name: &str) -> Option<ChannelInfo> {
    if let Some(&(n, u, d)) = GLOBAL.iter().find(|(n, _, _)| *n == name) {
        return Some(ChannelInfo::new(n, u, d));
    }
    for q in Quantity::ALL {
        for w in Wheel::ALL {
            if wheel(q, w) == name {
                return Some(ChannelInfo::new(wheel(q, w), q.unit(), &q.describe(w)));
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    #[test]
    fn catalogue_names_are_unique_snake_case_and_counted() {
        let cat = catalogue();
        assert_eq!(cat.len(), COUNT);
        assert_eq!(COUNT, 56, "the paper logged 56 variables");
        let names: HashSet<&str> = cat.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names.len(), cat.len(), "duplicate channel names");
        for c in &cat {
            assert!(
                c.name
                    .chars()
                    .all(|ch| ch.is_ascii_lowercase() || ch.is_ascii_digit() || ch == '_'),
                "{} is not snake_case",
                c.name
            );
            assert!(
                !c.unit.is_empty() && !c.description.is_empty(),
                "{} lacks unit/description",
                c.name
            );
            assert_eq!(describe(&c.name).as_ref(), Some(c));
        }
        assert!(describe("no_such_channel").is_none());
    }

    #[test]
    fn wheel_names_follow_the_contract() {
        assert_eq!(wheel(Quantity::Fz, Wheel::RL), "fz_rl");
        assert_eq!(wheel(Quantity::REff, Wheel::FR), "r_eff_fr");
        assert_eq!(wheel(Quantity::Omega, Wheel::RR), OMEGA_RR);
        for w in Wheel::ALL {
            assert_eq!(Wheel::from_suffix(w.suffix()), Some(w));
            assert_eq!(Wheel::ALL[w.index()], w);
            for q in Quantity::ALL {
                assert_eq!(
                    wheel(q, w),
                    format!(
                        "{}_{}",
                        wheel(q, Wheel::FL).trim_end_matches("_fl"),
                        w.suffix()
                    )
                );
            }
        }
        assert_eq!(Wheel::from_suffix("Rl"), Some(Wheel::RL));
        assert!(Wheel::RL.is_left() && !Wheel::RL.is_front());
    }
}
