//! Vehicle parameters: the data of one car, loaded from TOML and validated.
//!
//! The built-in car is the 1988 BMW 325i (E30) of `assets/vehicle/e30_325i.toml`, where every
//! value carries its unit and source (or is marked as an estimate). All fields are SI and
//! public: robustness studies change them directly (e.g. `p.mass *= 1.2`) or through
//! [`VehicleParams::scaled_load`], then [`VehicleParams::validate`] (which
//! [`crate::sim::simulate`] calls) checks the result.
//!
//! The file uses SI units throughout except engine speeds, which are in rpm as published
//! (`idle_rpm`, `max_rpm`, `full_load = [[rpm, N m], ...]`); they are converted on load.

use super::lanes::Real;
use super::tire::Pacejka87;
use serde::Deserialize;
use std::f64::consts::PI;
use std::path::Path;

/// The built-in parameter file (the binary works from any directory).
pub const E30_325I_TOML: &str = include_str!("../../assets/vehicle/e30_325i.toml");

/// A vehicle parameter file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum VehicleError {
    /// The file cannot be read, or its TOML is malformed.
    #[error(transparent)]
    File(#[from] crate::toml_file::TomlFileError),
    /// A value outside its physically sensible range, or inconsistent with others.
    #[error("{origin}: vehicle parameter `{key}` = {value} {unit} is invalid: {expected}")]
    Invalid {
        /// The file (or `built-in`, or `modified in code`).
        origin: String,
        /// The dotted key, e.g. `front.spring_rate`.
        key: String,
        /// The offending value.
        value: f64,
        /// Its unit.
        unit: String,
        /// What it must be, and how to fix it.
        expected: String,
    },
}

/// Suspension, wheel and alignment data of one axle (values per corner unless stated).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxleParams {
    /// Unsprung mass per corner (wheel, tire, brake, hub, half the links) \[kg\].
    pub unsprung_mass: f64,
    /// Spin inertia of one wheel with tire, brake disc and the driveline parts turning with it \[kg m^2\].
    pub wheel_inertia: f64,
    /// Suspension spring rate at the wheel \[N/m\].
    pub spring_rate: f64,
    /// Damper rate at the wheel (linear) \[N s/m\].
    pub damping: f64,
    /// Anti-roll bar rate at the wheel: force per metre of left-right deflection difference \[N/m\].
    pub anti_roll_rate: f64,
    /// Kinematic roll-centre height above the ground \[m\].
    pub roll_centre_height: f64,
    /// Fraction of this axle's longitudinal-force pitch moment carried by the links
    /// (anti-dive front, anti-squat/anti-lift rear; 0 = none, 1 = no pitch) \[-\].
    pub anti_pitch: f64,
    /// Static toe-in per wheel (positive points the wheel's front inwards) \[rad\].
    pub toe_in: f64,
    /// Roll steer: road-wheel steer angle per radian of suspension roll (body relative to
    /// the axle), positive in the
    /// understeering direction (front wheels steer out of the turn, rear wheels into it;
    /// Gillespie 1992, §8 "roll steer") \[rad/rad\].
    pub roll_understeer: f64,
    /// Compression travel from static before the bump stop \[m\].
    pub bump_travel: f64,
    /// Extension travel from static before the rebound stop \[m\].
    pub rebound_travel: f64,
    /// Rate of the bump and rebound stops beyond their travel \[N/m\].
    pub stop_rate: f64,
}

/// Tire data (the same tire on all four wheels).
#[derive(Debug, Clone, PartialEq)]
pub struct TireParams {
    /// Unloaded (free) radius \[m\].
    pub radius: f64,
    /// Vertical stiffness \[N/m\].
    pub vertical_stiffness: f64,
    /// Vertical damping \[N s/m\].
    pub vertical_damping: f64,
    /// Longitudinal relaxation length \[m\].
    pub relaxation_long: f64,
    /// Lateral relaxation length \[m\].
    pub relaxation_lat: f64,
    /// Longitudinal tire damping on the carcass deflection rate at standstill, faded out
    /// by 4 m/s (Pacejka 2006 §8.7, the MF-Tyre low-speed damping) \[N s/m\].
    pub low_speed_damping_long: f64,
    /// Lateral tire damping on the carcass deflection rate at standstill, faded out by 4 m/s \[N s/m\].
    pub low_speed_damping_lat: f64,
    /// Rolling-resistance coefficient at zero speed \[-\].
    pub rolling_resistance: f64,
    /// Speed-squared term of the rolling-resistance coefficient \[s^2/m^2\].
    pub rolling_resistance_v2: f64,
    /// Magic Formula coefficients (Bakker, Nyborg, Pacejka 1987 units).
    pub pacejka: Pacejka87,
    /// Load dependence of the effective rolling radius.
    pub rolling_radius: RollingRadius,
}

/// The effective rolling radius against the tire's deflection, as MF-Swift models it
/// (Pacejka 2012, "Tire and Vehicle Dynamics", 3rd ed., §9.2; the `BREFF`, `DREFF`, `FREFF`
/// entries of an MF-Tyre 6.1 file):
/// `r_e = r0 - delta_ref (f rho + d atan(b rho))` with `rho = delta / delta_ref` the deflection
/// relative to the one at the nominal load.
///
/// A radial tire's rolling radius changes far less with load than its loaded radius: the belt
/// hardly stretches, so near the nominal load `dr_e / d delta = f + d b / (1 + b^2 rho^2)` is
/// about 0.1 with the typical coefficients ([`RollingRadius::TYPICAL`]), where the older
/// geometric rule `r_e = r0 - delta / 3` (Jazar 2008 §3.3) gives 1/3. That slope sets how much a
/// cornering load transfer alone makes the outer wheels spin faster than the inner ones.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RollingRadius {
    /// `BREFF` \[-\]: how sharply the stiff low-deflection part bends over.
    pub b: f64,
    /// `DREFF` \[-\]: the height of that part, in units of the nominal deflection.
    pub d: f64,
    /// `FREFF` \[-\]: the slope far from zero deflection.
    pub f: f64,
}

impl RollingRadius {
    /// Typical passenger-car values, those of the 205/60 R15 example file shipped with
    /// MF-Tyre 6.1 (TNO): `BREFF = 8.386`, `DREFF = 0.25826`, `FREFF = 0.07394`.
    pub const TYPICAL: RollingRadius = RollingRadius {
        b: 8.386,
        d: 0.25826,
        f: 0.07394,
    };

    /// The effective rolling radius \[m\] of a tire of free radius `r0` \[m\] deflected by
    /// `deflection` \[m\] (clamped at 0: a tire in the air rolls on its free radius), where
    /// `nominal_deflection` \[m\] is its deflection at the nominal load.
    #[inline]
    pub fn radius(&self, r0: f64, deflection: f64, nominal_deflection: f64) -> f64 {
        self.radius_with(r0, deflection, nominal_deflection, f64::atan)
    }

    /// [`RollingRadius::radius`] with the arc tangent `atan`, of one deflection or of four
    /// wheels' in lanes (the simulator's step passes its polynomial `atan`).
    #[inline(always)]
    pub fn radius_with<T: Real>(
        &self,
        r0: f64,
        deflection: T,
        nominal_deflection: f64,
        atan: impl Fn(T) -> T,
    ) -> T {
        let k = T::splat;
        let n = k(nominal_deflection);
        let rho = deflection.max(k(0.0)) / n;
        k(r0) - n * (k(self.f) * rho + k(self.d) * atan(k(self.b) * rho))
    }
}

impl Default for RollingRadius {
    fn default() -> Self {
        Self::TYPICAL
    }
}

/// Engine data (M20B25 for the built-in car).
#[derive(Debug, Clone, PartialEq)]
pub struct EngineParams {
    /// Idle speed held by the idle governor \[rad/s\].
    pub idle_speed: f64,
    /// Rev-limiter speed (fuel cut above) \[rad/s\].
    pub max_speed: f64,
    /// Crankshaft, flywheel and clutch inertia \[kg m^2\].
    pub inertia: f64,
    /// Full-load torque curve: (speed \[rad/s\], torque \[N m\]), speeds increasing.
    pub full_load: Vec<(f64, f64)>,
    /// Motoring (drag) torque at zero speed \[N m\] (a positive number; it brakes).
    pub drag_torque: f64,
    /// Growth of the drag torque with speed \[N m s/rad\].
    pub drag_torque_slope: f64,
}

/// Gearbox, final drive and clutch.
#[derive(Debug, Clone, PartialEq)]
pub struct DrivelineParams {
    /// Forward gear ratios, first gear first \[-\].
    pub gears: Vec<f64>,
    /// Final-drive (differential) ratio \[-\].
    pub final_drive: f64,
    /// Mechanical efficiency from crankshaft to wheels \[-\].
    pub efficiency: f64,
    /// Torque the fully engaged clutch can carry \[N m\].
    pub clutch_capacity: f64,
}

/// Brakes.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BrakeParams {
    /// Total brake torque of all four wheels at full pedal \[N m\].
    pub max_torque: f64,
    /// Share of the brake torque on the front axle \[-\].
    pub front_share: f64,
    /// First-order time constant of the hydraulic pressure build-up \[s\].
    pub time_constant: f64,
}

/// Aerodynamics.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AeroParams {
    /// Drag coefficient \[-\].
    pub drag_coefficient: f64,
    /// Frontal area \[m^2\].
    pub frontal_area: f64,
    /// Air density \[kg/m^3\].
    pub air_density: f64,
}

/// Steering system.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SteeringParams {
    /// Overall ratio, steering-wheel angle over mean road-wheel angle \[-\].
    pub ratio: f64,
    /// Largest mean road-wheel angle (full lock) \[rad\].
    pub max_road_wheel_angle: f64,
    /// Ackermann fraction: 0 parallel steer, 1 full kinematic Ackermann \[-\].
    pub ackermann: f64,
}

/// Everything the model needs to know about one car, SI units.
///
/// `lf + lr` must equal `wheelbase` (checked by [`VehicleParams::validate`]); use
/// [`VehicleParams::set_front_weight_fraction`] to move the CoG consistently.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleParams {
    /// Human-readable name.
    pub name: String,
    /// Gravitational acceleration \[m/s^2\].
    pub g: f64,
    /// Total mass including driver \[kg\].
    pub mass: f64,
    /// Distance from the CoG to the front axle \[m\].
    pub lf: f64,
    /// Distance from the CoG to the rear axle \[m\].
    pub lr: f64,
    /// Wheelbase \[m\].
    pub wheelbase: f64,
    /// CoG height above the ground at rest \[m\].
    pub h_cog: f64,
    /// Front track \[m\].
    pub track_front: f64,
    /// Rear track \[m\].
    pub track_rear: f64,
    /// Overall width \[m\].
    pub width: f64,
    /// Overall length \[m\].
    pub length: f64,
    /// Front overhang, front axle to front bumper \[m\].
    pub front_overhang: f64,
    /// Roll inertia of the sprung mass about its CoG \[kg m^2\].
    pub inertia_roll: f64,
    /// Pitch inertia of the sprung mass about its CoG \[kg m^2\].
    pub inertia_pitch: f64,
    /// Yaw inertia of the whole car about its CoG \[kg m^2\].
    pub inertia_yaw: f64,
    /// Height of the sprung body's pitch axis above the ground \[m\].
    pub pitch_centre_height: f64,
    /// Front axle.
    pub front: AxleParams,
    /// Rear axle (driven).
    pub rear: AxleParams,
    /// Tires.
    pub tire: TireParams,
    /// Engine.
    pub engine: EngineParams,
    /// Gearbox, final drive, clutch.
    pub driveline: DrivelineParams,
    /// Brakes.
    pub brakes: BrakeParams,
    /// Aerodynamics.
    pub aero: AeroParams,
    /// Steering.
    pub steering: SteeringParams,
}

const RPM: f64 = PI / 30.0;

impl VehicleParams {
    /// The built-in 1988 BMW 325i (E30).
    pub fn e30_325i() -> Self {
        Self::from_toml_str(E30_325I_TOML, "built-in e30_325i.toml")
            .expect("the built-in vehicle file is valid (checked by the unit tests)")
    }

    /// Loads and validates a parameter file.
    pub fn load(path: &Path) -> Result<Self, VehicleError> {
        let text = crate::toml_file::read("vehicle", path)?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Parses and validates TOML text; `origin` names it in error messages.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, VehicleError> {
        let file: FileParams = crate::toml_file::parse(text, origin)?;
        let p = file.into_params();
        p.validate_as(origin)?;
        Ok(p)
    }

    /// Checks every value against a physically sensible range and the consistency of related
    /// values (`lf + lr = wheelbase`, gears decreasing, ...).
    pub fn validate(&self) -> Result<(), VehicleError> {
        self.validate_as("vehicle parameters")
    }

    fn validate_as(&self, origin: &str) -> Result<(), VehicleError> {
        let c = Checker { origin };
        c.range("g", self.g, 9.0, 10.5, "m/s^2")?;
        c.range("body.mass", self.mass, 300.0, 5000.0, "kg")?;
        c.range("dimensions.wheelbase", self.wheelbase, 1.5, 5.0, "m")?;
        // The file gives the axle loads as `body.front_weight_fraction` (lf and lr follow from
        // it): judge that, so the message names what the user wrote.
        c.range(
            "body.front_weight_fraction",
            self.front_weight_fraction(),
            0.2,
            0.8,
            "",
        )?;
        if (self.lf + self.lr - self.wheelbase).abs() > 1e-6 * self.wheelbase {
            return Err(c.invalid(
                "lf + lr",
                self.lf + self.lr,
                "m",
                &format!(
                    "must equal the wheelbase {} m; set lf and lr together",
                    self.wheelbase
                ),
            ));
        }
        c.range("dimensions.track_front", self.track_front, 0.8, 2.5, "m")?;
        c.range("dimensions.track_rear", self.track_rear, 0.8, 2.5, "m")?;
        c.range("body.h_cog", self.h_cog, 0.15, 1.5, "m")?;
        // A combination, not a range: the static stability factor track / (2 h_cog). Below 1
        // the car tips over before its tires slide on a dry road, which this model (tires on
        // the road, roll on springs) does not describe.
        let track = self.track_front.min(self.track_rear);
        let ssf = track / (2.0 * self.h_cog);
        if ssf < 1.0 {
            return Err(c.invalid(
                "body.h_cog",
                self.h_cog,
                "m",
                &format!(
                    "with a track of {track} m the static stability factor track / (2 h_cog) is {ssf:.3}, below 1: the car would roll over before its tires slide. Lower body.h_cog to at most {:.3} m or widen the track",
                    track / 2.0
                ),
            ));
        }
        c.range(
            "dimensions.width",
            self.width,
            self.track_front.max(self.track_rear),
            3.0,
            "m",
        )?;
        c.range(
            "dimensions.length",
            self.length,
            self.wheelbase + 0.2,
            8.0,
            "m",
        )?;
        c.range(
            "dimensions.front_overhang",
            self.front_overhang,
            0.0,
            self.length - self.wheelbase,
            "m",
        )?;
        c.range(
            "body.roll_inertia",
            self.inertia_roll,
            20.0,
            5000.0,
            "kg m^2",
        )?;
        c.range(
            "body.pitch_inertia",
            self.inertia_pitch,
            100.0,
            20000.0,
            "kg m^2",
        )?;
        c.range(
            "body.yaw_inertia",
            self.inertia_yaw,
            100.0,
            20000.0,
            "kg m^2",
        )?;
        c.range(
            "body.pitch_centre_height",
            self.pitch_centre_height,
            -0.5,
            self.h_cog,
            "m",
        )?;
        for (name, a, track) in [
            ("front", &self.front, self.track_front),
            ("rear", &self.rear, self.track_rear),
        ] {
            let k = |s: &str| format!("{name}.{s}");
            c.range(
                &k("unsprung_mass"),
                a.unsprung_mass,
                5.0,
                0.1 * self.mass,
                "kg",
            )?;
            c.range(&k("wheel_inertia"), a.wheel_inertia, 0.1, 10.0, "kg m^2")?;
            c.range(&k("spring_rate"), a.spring_rate, 5e3, 3e5, "N/m")?;
            c.range(&k("damping"), a.damping, 100.0, 2e4, "N s/m")?;
            c.range(&k("anti_roll_rate"), a.anti_roll_rate, 0.0, 2e5, "N/m")?;
            c.range(
                &k("roll_centre_height"),
                a.roll_centre_height,
                -0.2,
                self.h_cog - 0.05,
                "m",
            )?;
            c.range(&k("anti_pitch"), a.anti_pitch, 0.0, 1.0, "-")?;
            c.range(&k("toe_in"), a.toe_in, -0.02, 0.02, "rad")?;
            c.range(
                &k("roll_understeer"),
                a.roll_understeer,
                -0.3,
                0.3,
                "rad/rad",
            )?;
            c.range(&k("bump_travel"), a.bump_travel, 0.02, 0.3, "m")?;
            c.range(&k("rebound_travel"), a.rebound_travel, 0.02, 0.3, "m")?;
            c.range(&k("stop_rate"), a.stop_rate, 0.0, 1e7, "N/m")?;
            let _ = track;
        }
        let sprung = self.sprung_mass();
        if sprung < 0.6 * self.mass {
            return Err(c.invalid(
                "front/rear.unsprung_mass",
                self.mass - sprung,
                "kg",
                &format!("four corners weigh more than 40% of the car's {} kg; check the per-corner masses", self.mass),
            ));
        }
        let t = &self.tire;
        c.range("tire.radius", t.radius, 0.2, 0.5, "m")?;
        c.range(
            "tire.vertical_stiffness",
            t.vertical_stiffness,
            5e4,
            1e6,
            "N/m",
        )?;
        c.range(
            "tire.vertical_damping",
            t.vertical_damping,
            0.0,
            5000.0,
            "N s/m",
        )?;
        c.range("tire.relaxation_long", t.relaxation_long, 0.02, 2.0, "m")?;
        c.range("tire.rolling_radius.b", t.rolling_radius.b, 0.1, 50.0, "-")?;
        c.range("tire.rolling_radius.d", t.rolling_radius.d, 0.0, 1.0, "-")?;
        c.range("tire.rolling_radius.f", t.rolling_radius.f, 0.0, 1.0, "-")?;
        c.range("tire.relaxation_lat", t.relaxation_lat, 0.02, 2.0, "m")?;
        c.range(
            "tire.low_speed_damping_long",
            t.low_speed_damping_long,
            0.0,
            5e4,
            "N s/m",
        )?;
        c.range(
            "tire.low_speed_damping_lat",
            t.low_speed_damping_lat,
            0.0,
            5e4,
            "N s/m",
        )?;
        c.range(
            "tire.rolling_resistance",
            t.rolling_resistance,
            0.0,
            0.05,
            "-",
        )?;
        c.range(
            "tire.rolling_resistance_v2",
            t.rolling_resistance_v2,
            0.0,
            1e-4,
            "s^2/m^2",
        )?;
        c.range("tire.pacejka.lateral_c", t.pacejka.cy, 1.0, 2.0, "-")?;
        c.range("tire.pacejka.longitudinal_c", t.pacejka.cx, 1.0, 2.0, "-")?;
        let [sf, _, sr, _] = self.static_wheel_loads();
        let static_max = sf.max(sr);
        for fz in [0.25 * static_max, static_max, 3.0 * static_max] {
            let co = t.pacejka.coefficients(fz);
            for (key, v, what) in [
                ("tire.pacejka.a (D)", co.dy, "lateral peak force"),
                ("tire.pacejka.a (BCD)", co.ky, "cornering stiffness"),
                ("tire.pacejka.b (D)", co.dx, "longitudinal peak force"),
                ("tire.pacejka.b (BCD)", co.kx, "longitudinal slip stiffness"),
            ] {
                if !(v > 0.0 && v.is_finite()) {
                    return Err(c.invalid(
                        key,
                        v,
                        "N",
                        &format!(
                            "the {what} at Fz = {fz:.0} N must be positive; check the coefficients"
                        ),
                    ));
                }
            }
            if co.dy / fz > 2.5 || co.dx / fz > 2.5 {
                return Err(c.invalid(
                    "tire.pacejka",
                    co.dy.max(co.dx) / fz,
                    "-",
                    &format!("friction coefficient at Fz = {fz:.0} N is above 2.5; coefficients are in kN, deg and %"),
                ));
            }
        }
        let e = &self.engine;
        c.range("engine.idle_rpm", e.idle_speed / RPM, 400.0, 1500.0, "rpm")?;
        c.range(
            "engine.max_rpm",
            e.max_speed / RPM,
            e.idle_speed / RPM + 1000.0,
            12000.0,
            "rpm",
        )?;
        c.range("engine.inertia", e.inertia, 0.01, 2.0, "kg m^2")?;
        c.range("engine.drag_torque", e.drag_torque, 0.0, 200.0, "N m")?;
        c.range(
            "engine.drag_torque_per_krpm",
            e.drag_torque_slope * 1000.0 * RPM,
            0.0,
            100.0,
            "N m/krpm",
        )?;
        if e.full_load.len() < 3 {
            return Err(c.invalid(
                "engine.full_load",
                e.full_load.len() as f64,
                "points",
                "needs at least 3 [rpm, N m] points",
            ));
        }
        for (i, w) in e.full_load.windows(2).enumerate() {
            if w[1].0 <= w[0].0 {
                return Err(c.invalid(
                    &format!("engine.full_load[{}]", i + 1),
                    w[1].0 / RPM,
                    "rpm",
                    "engine speeds must increase from point to point",
                ));
            }
        }
        for (i, &(_, tq)) in e.full_load.iter().enumerate() {
            c.range(
                &format!("engine.full_load[{i}] torque"),
                tq,
                1.0,
                5000.0,
                "N m",
            )?;
        }
        let first = e.full_load[0].0;
        let last = e.full_load[e.full_load.len() - 1].0;
        if first > e.idle_speed || last < e.max_speed {
            return Err(c.invalid(
                "engine.full_load",
                first / RPM,
                "rpm",
                &format!(
                    "the curve must cover idle ({:.0} rpm) to max ({:.0} rpm); it spans {:.0} to {:.0} rpm",
                    e.idle_speed / RPM,
                    e.max_speed / RPM,
                    first / RPM,
                    last / RPM
                ),
            ));
        }
        let d = &self.driveline;
        if d.gears.is_empty() || d.gears.len() > 8 {
            return Err(c.invalid(
                "driveline.gears",
                d.gears.len() as f64,
                "gears",
                "give 1 to 8 forward ratios",
            ));
        }
        for (i, &g) in d.gears.iter().enumerate() {
            c.range(&format!("driveline.gears[{i}]"), g, 0.3, 6.0, "-")?;
            if i > 0 && g >= d.gears[i - 1] {
                return Err(c.invalid(
                    &format!("driveline.gears[{i}]"),
                    g,
                    "-",
                    "ratios must decrease from first gear up",
                ));
            }
        }
        c.range("driveline.final_drive", d.final_drive, 1.5, 8.0, "-")?;
        c.range("driveline.efficiency", d.efficiency, 0.5, 1.0, "-")?;
        let peak = e.full_load.iter().map(|p| p.1).fold(0.0, f64::max);
        c.range(
            "driveline.clutch_capacity",
            d.clutch_capacity,
            1.1 * peak,
            20.0 * peak,
            "N m",
        )?;
        let b = &self.brakes;
        c.range("brakes.max_torque", b.max_torque, 500.0, 30000.0, "N m")?;
        c.range("brakes.front_share", b.front_share, 0.3, 0.9, "-")?;
        c.range("brakes.time_constant", b.time_constant, 0.0, 0.5, "s")?;
        let a = &self.aero;
        c.range("aero.drag_coefficient", a.drag_coefficient, 0.1, 1.5, "-")?;
        c.range("aero.frontal_area", a.frontal_area, 0.5, 6.0, "m^2")?;
        c.range("aero.air_density", a.air_density, 0.5, 1.5, "kg/m^3")?;
        let s = &self.steering;
        c.range("steering.ratio", s.ratio, 5.0, 40.0, "-")?;
        c.range(
            "steering.max_road_wheel_angle",
            s.max_road_wheel_angle,
            0.2,
            1.0,
            "rad",
        )?;
        c.range("steering.ackermann", s.ackermann, 0.0, 1.0, "-")?;
        Ok(())
    }

    /// Front share of the static weight, `lr / wheelbase`.
    pub fn front_weight_fraction(&self) -> f64 {
        self.lr / self.wheelbase
    }

    /// Moves the CoG so that the front axle carries `fraction` of the weight (sets `lf`, `lr`).
    pub fn set_front_weight_fraction(&mut self, fraction: f64) {
        self.lr = self.wheelbase * fraction;
        self.lf = self.wheelbase - self.lr;
    }

    /// Sprung mass: total minus the four unsprung corners \[kg\].
    pub fn sprung_mass(&self) -> f64 {
        self.mass - 2.0 * (self.front.unsprung_mass + self.rear.unsprung_mass)
    }

    /// Static tire loads FL, FR, RL, RR on level ground \[N\]: `m g lr / (2 l)` front and
    /// `m g lf / (2 l)` rear.
    pub fn static_wheel_loads(&self) -> [f64; 4] {
        let f = self.mass * self.g * self.lr / (2.0 * self.wheelbase);
        let r = self.mass * self.g * self.lf / (2.0 * self.wheelbase);
        [f, f, r, r]
    }

    /// Static loaded tire radius of the front axle, `radius - Fz_static / k_z` \[m\].
    pub fn r_stat_front(&self) -> f64 {
        self.tire.radius - self.static_wheel_loads()[0] / self.tire.vertical_stiffness
    }

    /// Static loaded tire radius of the rear axle \[m\].
    pub fn r_stat_rear(&self) -> f64 {
        self.tire.radius - self.static_wheel_loads()[2] / self.tire.vertical_stiffness
    }

    /// A copy with the mass multiplied by `mass_factor` (the three inertias with it, as for a
    /// uniformly heavier car) and the CoG raised by `h_cog_raise` metres. For robustness
    /// studies: e.g. `scaled_load(1.2, 0.05)` for +20 % mass and a 5 cm higher CoG.
    pub fn scaled_load(&self, mass_factor: f64, h_cog_raise: f64) -> Self {
        let mut p = self.clone();
        let unsprung = self.mass - self.sprung_mass();
        // The extra mass is payload on the sprung body.
        p.mass = self.mass * mass_factor;
        let sprung_factor = (p.mass - unsprung) / (self.mass - unsprung);
        p.inertia_roll *= sprung_factor;
        p.inertia_pitch *= sprung_factor;
        p.inertia_yaw *= mass_factor;
        p.h_cog += h_cog_raise;
        p
    }
}

struct Checker<'a> {
    origin: &'a str,
}

impl Checker<'_> {
    fn invalid(&self, key: &str, value: f64, unit: &str, expected: &str) -> VehicleError {
        VehicleError::Invalid {
            origin: self.origin.to_owned(),
            key: key.to_owned(),
            value,
            unit: unit.to_owned(),
            expected: expected.to_owned(),
        }
    }

    fn range(
        &self,
        key: &str,
        value: f64,
        lo: f64,
        hi: f64,
        unit: &str,
    ) -> Result<(), VehicleError> {
        if value.is_finite() && value >= lo && value <= hi {
            Ok(())
        } else {
            Err(self.invalid(
                key,
                value,
                unit,
                &format!("expected a number from {lo:.4} to {hi:.4} {unit}"),
            ))
        }
    }
}

// ---- The file layout (serde) --------------------------------------------------------------

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileParams {
    name: String,
    g: f64,
    body: FileBody,
    dimensions: FileDimensions,
    front: AxleParams,
    rear: AxleParams,
    tire: FileTire,
    engine: FileEngine,
    driveline: FileDriveline,
    brakes: BrakeParams,
    aero: AeroParams,
    steering: SteeringParams,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileBody {
    mass: f64,
    front_weight_fraction: f64,
    h_cog: f64,
    roll_inertia: f64,
    pitch_inertia: f64,
    yaw_inertia: f64,
    pitch_centre_height: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileDimensions {
    wheelbase: f64,
    track_front: f64,
    track_rear: f64,
    width: f64,
    length: f64,
    front_overhang: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileTire {
    radius: f64,
    vertical_stiffness: f64,
    vertical_damping: f64,
    relaxation_long: f64,
    relaxation_lat: f64,
    low_speed_damping_long: f64,
    low_speed_damping_lat: f64,
    rolling_resistance: f64,
    rolling_resistance_v2: f64,
    pacejka: FilePacejka,
    #[serde(default)]
    rolling_radius: Option<FileRollingRadius>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileRollingRadius {
    b: f64,
    d: f64,
    f: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FilePacejka {
    lateral_c: f64,
    a: [f64; 8],
    longitudinal_c: f64,
    b: [f64; 8],
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileEngine {
    idle_rpm: f64,
    max_rpm: f64,
    inertia: f64,
    drag_torque: f64,
    drag_torque_per_krpm: f64,
    full_load: Vec<[f64; 2]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileDriveline {
    gears: Vec<f64>,
    final_drive: f64,
    efficiency: f64,
    clutch_capacity: f64,
}

impl FileParams {
    fn into_params(self) -> VehicleParams {
        let l = self.dimensions.wheelbase;
        let lr = l * self.body.front_weight_fraction;
        let t = self.tire;
        VehicleParams {
            name: self.name,
            g: self.g,
            mass: self.body.mass,
            lf: l - lr,
            lr,
            wheelbase: l,
            h_cog: self.body.h_cog,
            track_front: self.dimensions.track_front,
            track_rear: self.dimensions.track_rear,
            width: self.dimensions.width,
            length: self.dimensions.length,
            front_overhang: self.dimensions.front_overhang,
            inertia_roll: self.body.roll_inertia,
            inertia_pitch: self.body.pitch_inertia,
            inertia_yaw: self.body.yaw_inertia,
            pitch_centre_height: self.body.pitch_centre_height,
            front: self.front,
            rear: self.rear,
            tire: TireParams {
                radius: t.radius,
                vertical_stiffness: t.vertical_stiffness,
                vertical_damping: t.vertical_damping,
                relaxation_long: t.relaxation_long,
                relaxation_lat: t.relaxation_lat,
                low_speed_damping_long: t.low_speed_damping_long,
                low_speed_damping_lat: t.low_speed_damping_lat,
                rolling_resistance: t.rolling_resistance,
                rolling_resistance_v2: t.rolling_resistance_v2,
                pacejka: Pacejka87 {
                    cy: t.pacejka.lateral_c,
                    a: t.pacejka.a,
                    cx: t.pacejka.longitudinal_c,
                    b: t.pacejka.b,
                },
                rolling_radius: t
                    .rolling_radius
                    .as_ref()
                    .map_or(RollingRadius::TYPICAL, |r| RollingRadius {
                        b: r.b,
                        d: r.d,
                        f: r.f,
                    }),
            },
            engine: EngineParams {
                idle_speed: self.engine.idle_rpm * RPM,
                max_speed: self.engine.max_rpm * RPM,
                inertia: self.engine.inertia,
                full_load: self
                    .engine
                    .full_load
                    .iter()
                    .map(|p| (p[0] * RPM, p[1]))
                    .collect(),
                drag_torque: self.engine.drag_torque,
                drag_torque_slope: self.engine.drag_torque_per_krpm / (1000.0 * RPM),
            },
            driveline: DrivelineParams {
                gears: self.driveline.gears,
                final_drive: self.driveline.final_drive,
                efficiency: self.driveline.efficiency,
                clutch_capacity: self.driveline.clutch_capacity,
            },
            brakes: self.brakes,
            aero: self.aero,
            steering: self.steering,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rolling_radius_is_free_at_no_load_falls_with_deflection_and_is_stiff_near_nominal() {
        let rr = RollingRadius::TYPICAL;
        let (r0, d0) = (0.305, 0.017);
        assert_eq!(rr.radius(r0, 0.0, d0), r0);
        assert_eq!(
            rr.radius(r0, -0.01, d0),
            r0,
            "a tire in the air rolls on r0"
        );
        let mut last = r0;
        for k in 1..=60 {
            let r = rr.radius(r0, k as f64 * 0.001, d0);
            assert!(r < last, "monotone at {k} mm");
            last = r;
        }
        // The slope at the nominal deflection is f + d b / (1 + b^2), far below the loaded
        // radius's 1 and the geometric rule's 1/3.
        let h = 1e-6;
        let slope = (rr.radius(r0, d0 - h, d0) - rr.radius(r0, d0 + h, d0)) / (2.0 * h);
        let expected = rr.f + rr.d * rr.b / (1.0 + rr.b * rr.b);
        assert!((slope - expected).abs() < 1e-6, "{slope} vs {expected}");
        assert!(slope > 0.05 && slope < 0.15, "{slope}");
    }

    #[test]
    fn built_in_file_loads_and_has_the_published_data() {
        let p = VehicleParams::e30_325i();
        assert_eq!(p.wheelbase, 2.570);
        assert_eq!(
            (p.track_front, p.track_rear, p.width),
            (1.407, 1.415, 1.645)
        );
        assert_eq!(p.driveline.gears, vec![3.83, 2.20, 1.40, 1.00, 0.81]);
        assert_eq!(p.driveline.final_drive, 3.73);
        assert!((p.lf + p.lr - p.wheelbase).abs() < 1e-12);
        // 195/65 R14: free radius 0.305 m, loaded 0.28-0.30 m.
        assert!((p.tire.radius - 0.305).abs() < 0.002);
        assert!(
            (0.28..0.30).contains(&p.r_stat_front()) && (0.28..0.30).contains(&p.r_stat_rear())
        );
        let sum: f64 = p.static_wheel_loads().iter().sum();
        assert!((sum - p.mass * p.g).abs() < 1e-9);
    }

    #[test]
    fn invalid_values_name_the_key_and_the_range() {
        let bad = E30_325I_TOML.replace("spring_rate = 25000.0", "spring_rate = -25000.0");
        assert_ne!(bad, E30_325I_TOML, "the test edits the front spring");
        let e = VehicleParams::from_toml_str(&bad, "x.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("front.spring_rate") && e.contains("-25000") && e.contains("expected"),
            "{e}"
        );
        let mut p = VehicleParams::e30_325i();
        p.mass = f64::NAN;
        assert!(p.validate().unwrap_err().to_string().contains("body.mass"));
        let mut p = VehicleParams::e30_325i();
        p.lf += 0.1;
        assert!(p.validate().unwrap_err().to_string().contains("wheelbase"));
        let mut p = VehicleParams::e30_325i();
        p.driveline.gears = vec![3.0, 3.5];
        assert!(p.validate().unwrap_err().to_string().contains("decrease"));
    }

    #[test]
    fn toml_errors_carry_line_and_column() {
        let bad = E30_325I_TOML.replacen("[aero]", "[aero]\nbogus_key = 1.0", 1);
        match VehicleParams::from_toml_str(&bad, "f.toml").unwrap_err() {
            VehicleError::File(crate::toml_file::TomlFileError::Toml {
                line,
                column,
                message,
                ..
            }) => {
                assert!(line > 1 && column >= 1, "{line}:{column}");
                assert!(message.contains("bogus_key"), "{message}");
            }
            other => panic!("unexpected {other}"),
        }
        let e = VehicleParams::from_toml_str("name = 3", "g.toml").unwrap_err();
        assert!(
            matches!(
                e,
                VehicleError::File(crate::toml_file::TomlFileError::Toml { line: 1, .. })
            ),
            "{e}"
        );
    }

    #[test]
    fn scaled_load_scales_mass_inertia_and_cog() {
        let p = VehicleParams::e30_325i();
        let q = p.scaled_load(1.2, 0.05);
        assert!((q.mass / p.mass - 1.2).abs() < 1e-12);
        assert!((q.h_cog - p.h_cog - 0.05).abs() < 1e-12);
        assert!(q.inertia_roll > p.inertia_roll * 1.2 && q.inertia_yaw > p.inertia_yaw * 1.19);
        q.validate().unwrap();
        let mut r = p.clone();
        r.set_front_weight_fraction(0.5);
        assert!((r.lf - r.lr).abs() < 1e-12);
        r.validate().unwrap();
    }
}
