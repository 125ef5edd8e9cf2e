//! Manoeuvres: a road, a reference path, driver settings and a list of segments, each with a
//! longitudinal and a lateral driver instruction and an end condition. Loaded from TOML
//! (`assets/manoeuvres/*.toml` and `assets/manoeuvres/extended/*.toml` are built in) or built in
//! code.
//!
//! The instructions are the primitives of the paper's simulator (veDyna): longitudinal
//! CRUISE (hold or ramp a speed), ACCPEDAL (pedals as functions of time or distance) and
//! lateral STRAIGHT, LINTABLE (steering-wheel angle from a table of time or distance, linear
//! interpolation), FIXED (constant steering-wheel angle), plus the "advanced driver": a
//! speed-profile controller (`profile`) and a preview path follower (`path`).
//!
//! ```toml
//! name = "example"
//! description = "one line shown by `vestim manoeuvres`"
//! duration = 20.0        # s, optional: the run stops here (the last segment holds)
//! initial_speed = 0.0    # m/s
//! friction = 1.0         # road friction scale, 1 = dry asphalt
//!
//! [path]                 # only needed by `lateral = { kind = "path" }`
//! kind = "sine"          # straight | sine | iso3888_1 | circle | offsets
//! start = 20.0
//! length = 400.0
//! wavelength = 36.0
//! amplitude = 1.0        # m, or a table [[x - start, A], ...]
//!
//! [[segment]]
//! until = { time = 10.0 }                       # time, distance, speed_above, speed_below (any)
//! longitudinal = { kind = "cruise", speed = 20.0 }
//! lateral = { kind = "path" }
//! ```

use super::path::{Iso3888, OffsetReading, Path};
use super::table::Table;
use crate::toml_file;
use serde::Deserialize;
use std::path::Path as FsPath;

/// The built-in manoeuvre files: (name, TOML text).
pub const BUILTIN: [(&str, &str); 9] = [
    (
        "slalom",
        include_str!("../../assets/manoeuvres/slalom.toml"),
    ),
    (
        "velocity_profile",
        include_str!("../../assets/manoeuvres/velocity_profile.toml"),
    ),
    (
        "double_lane_change",
        include_str!("../../assets/manoeuvres/double_lane_change.toml"),
    ),
    ("cease", include_str!("../../assets/manoeuvres/cease.toml")),
    (
        "steady_circle",
        include_str!("../../assets/manoeuvres/steady_circle.toml"),
    ),
    (
        "full_lock",
        include_str!("../../assets/manoeuvres/full_lock.toml"),
    ),
    // The extended training set's (assets/training_sets/extended.toml): braking and
    // accelerating while turning.
    (
        "bends_45",
        include_str!("../../assets/manoeuvres/extended/bends_45.toml"),
    ),
    (
        "bends_95",
        include_str!("../../assets/manoeuvres/extended/bends_95.toml"),
    ),
    (
        "bends_120",
        include_str!("../../assets/manoeuvres/extended/bends_120.toml"),
    ),
];

/// A manoeuvre that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ManoeuvreError {
    /// The file cannot be read, or its TOML is malformed.
    #[error(transparent)]
    File(#[from] crate::toml_file::TomlFileError),
    /// A value that makes no sense (negative time, missing path, bad table).
    #[error("{origin}: {location}: {message}")]
    Invalid {
        /// The file or `built-in` or `in code`.
        origin: String,
        /// Where, e.g. `segment 3 (brake), longitudinal.ramp_time`.
        location: String,
        /// What is wrong and how to fix it.
        message: String,
    },
    /// Neither a built-in name nor a readable file.
    #[error("`{name}` is neither a built-in manoeuvre ({}) nor an existing .toml file", available.join(", "))]
    Unknown {
        /// What was asked for.
        name: String,
        /// The built-in names.
        available: Vec<String>,
    },
}

/// Whether a table's x axis is time or distance since the segment started.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Axis {
    /// Seconds since the segment started.
    #[default]
    Time,
    /// Metres travelled since the segment started.
    Distance,
}

/// Longitudinal instruction.
#[derive(Debug, Clone, PartialEq)]
pub enum Longitudinal {
    /// CRUISE: hold `speed` \[m/s\].
    Cruise {
        /// Target speed \[m/s\].
        speed: f64,
    },
    /// CRUISE with a linear ramp from the speed at the segment start to `to` \[m/s\] over
    /// `time` \[s\], then hold.
    Ramp {
        /// Final speed \[m/s\].
        to: f64,
        /// Ramp duration \[s\].
        time: f64,
    },
    /// Advanced driver: follow a speed profile (table of speed \[m/s\] against time or
    /// distance), with the profile's slope as feed-forward acceleration.
    Profile {
        /// Table axis.
        by: Axis,
        /// Speed \[m/s\] against the axis.
        table: Table,
    },
    /// ACCPEDAL: pedals as functions of time or distance (0..1 each).
    AccPedal {
        /// Table axis.
        by: Axis,
        /// Accelerator pedal 0..1.
        throttle: Table,
        /// Brake pedal 0..1.
        brake: Table,
    },
}

/// Lateral instruction.
#[derive(Debug, Clone, PartialEq)]
pub enum Lateral {
    /// STRAIGHT: steering wheel at zero.
    Straight,
    /// FIXED: constant steering-wheel angle \[rad\], positive left.
    Fixed {
        /// Steering-wheel angle \[rad\].
        angle: f64,
    },
    /// LINTABLE: steering-wheel angle \[rad\] against time or distance, linear interpolation.
    LinTable {
        /// Table axis.
        by: Axis,
        /// Steering-wheel angle \[rad\] against the axis.
        table: Table,
    },
    /// Advanced driver: keep the CoG on the manoeuvre's path (preview controller).
    Path,
}

/// When a segment ends: the first condition met (times and distances since the segment
/// started).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EndCondition {
    /// Segment duration \[s\].
    pub time: Option<f64>,
    /// Distance travelled in the segment \[m\].
    pub distance: Option<f64>,
    /// Speed reached from below \[m/s\].
    pub speed_above: Option<f64>,
    /// Speed reached from above \[m/s\].
    pub speed_below: Option<f64>,
    /// A segment that ends on speed or distance only fails after this long \[s\].
    pub timeout: f64,
}

/// One segment of a manoeuvre.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// Optional label used in messages.
    pub name: Option<String>,
    /// End condition.
    pub until: EndCondition,
    /// Longitudinal instruction.
    pub longitudinal: Longitudinal,
    /// Lateral instruction.
    pub lateral: Lateral,
}

/// A reference path (see [`Path`]).
#[derive(Debug, Clone, PartialEq)]
pub enum PathSpec {
    /// Straight along +x.
    Straight {
        /// Length \[m\].
        length: f64,
    },
    /// Sinusoidal slalom course.
    Sine {
        /// x where the sine starts \[m\].
        start: f64,
        /// Length of the sinusoidal part \[m\].
        length: f64,
        /// Wavelength \[m\] (twice the cone pitch).
        wavelength: f64,
        /// Amplitude \[m\] against `x - start`.
        amplitude: Table,
    },
    /// ISO 3888-1 double lane change (lane widths from the vehicle width).
    Iso3888 {
        /// x where section 1 begins \[m\].
        start: f64,
        /// Lateral offset \[m\] (3.5).
        offset: f64,
        /// How the offset is measured.
        reading: OffsetReading,
        /// Length of each centre-line transition \[m\].
        transition: f64,
    },
    /// Circle from the origin heading +x.
    Circle {
        /// Radius \[m\].
        radius: f64,
        /// Turning left (true) or right.
        left: bool,
        /// Number of laps.
        turns: f64,
    },
    /// Smooth path through lateral offsets `[[x, y], ...]`.
    Offsets {
        /// Offsets \[m\] against x \[m\].
        points: Table,
    },
}

impl PathSpec {
    /// Samples the path; `vehicle_width` sizes the ISO 3888-1 lanes.
    pub fn build(&self, vehicle_width: f64) -> Path {
        match self {
            PathSpec::Straight { length } => Path::straight(*length),
            PathSpec::Sine {
                start,
                length,
                wavelength,
                amplitude,
            } => Path::sine(*start, *length, *wavelength, amplitude),
            PathSpec::Iso3888 { .. } => {
                Path::iso3888_1(&self.iso3888(vehicle_width).expect("is ISO"))
            }
            PathSpec::Circle {
                radius,
                left,
                turns,
            } => Path::circle(*radius, *left, *turns),
            PathSpec::Offsets { points } => Path::offsets(points),
        }
    }

    /// The lane geometry when this is an ISO 3888-1 course.
    pub fn iso3888(&self, vehicle_width: f64) -> Option<Iso3888> {
        match *self {
            PathSpec::Iso3888 {
                start,
                offset,
                reading,
                transition,
            } => Some(Iso3888 {
                start,
                vehicle_width,
                offset,
                reading,
                transition,
            }),
            _ => None,
        }
    }
}

/// Settings of the driver model (all have defaults).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DriverSettings {
    /// Path follower: the path curvature is previewed this far ahead (times the speed) as
    /// steering feed-forward, compensating the car's yaw lag \[s\].
    pub preview_time: f64,
    /// Path follower: natural frequency of the closed-loop lateral-offset response \[rad/s\].
    pub path_bandwidth: f64,
    /// Path follower: damping ratio of the lateral-offset response \[-\].
    pub path_damping: f64,
    /// Largest steering-wheel rate \[rad/s\].
    pub steer_rate: f64,
    /// Speed controller: acceleration per m/s of speed error \[1/s\].
    pub speed_gain: f64,
    /// Speed controller: integral gain \[1/s^2\].
    pub speed_integral: f64,
    /// Largest deceleration the speed controller asks for \[m/s^2\].
    pub max_decel: f64,
    /// Lift the throttle when a driven wheel spins (a skilled driver's traction control).
    pub traction_control: bool,
    /// Ease the brake when a wheel starts to lock (threshold braking).
    pub threshold_braking: bool,
    /// Wheel slip the two limiters allow before acting \[-\].
    pub slip_limit: f64,
    /// Engine speed held while the clutch slips at full throttle when starting off \[rpm\].
    pub launch_rpm: f64,
    /// Upshift engine speed at full throttle \[rpm\] (lower at part throttle).
    pub upshift_rpm: f64,
}

impl Default for DriverSettings {
    fn default() -> Self {
        DriverSettings {
            preview_time: 0.16,
            path_bandwidth: 3.0,
            path_damping: 1.3,
            steer_rate: 20.0,
            speed_gain: 1.5,
            speed_integral: 0.3,
            max_decel: 9.0,
            traction_control: true,
            threshold_braking: true,
            slip_limit: 0.10,
            launch_rpm: 3000.0,
            upshift_rpm: 6200.0,
        }
    }
}

/// A complete manoeuvre.
#[derive(Debug, Clone, PartialEq)]
pub struct Manoeuvre {
    /// Short name (the built-in key).
    pub name: String,
    /// One-line description.
    pub description: String,
    /// Run length \[s\]; `None` runs until the last segment ends.
    pub duration: Option<f64>,
    /// Speed at the start \[m/s\] (straight-line rolling, automatic gear).
    pub initial_speed: f64,
    /// Road friction scale (1 = the dry road of the tire data).
    pub friction: f64,
    /// Driver settings.
    pub driver: DriverSettings,
    /// Reference path for `lateral = path` segments.
    pub path: Option<PathSpec>,
    /// The segments, run in order.
    pub segments: Vec<Segment>,
}

impl Manoeuvre {
    /// The names of the built-in manoeuvres.
    pub fn builtin_names() -> Vec<&'static str> {
        BUILTIN.iter().map(|b| b.0).collect()
    }

    /// A built-in manoeuvre by name.
    pub fn builtin(name: &str) -> Result<Manoeuvre, ManoeuvreError> {
        match BUILTIN.iter().find(|b| b.0 == name) {
            Some((n, text)) => Manoeuvre::from_toml_str(text, &format!("built-in {n}.toml")),
            None => Err(ManoeuvreError::Unknown {
                name: name.to_owned(),
                available: BUILTIN.iter().map(|b| b.0.to_owned()).collect(),
            }),
        }
    }

    /// A built-in name, or else a TOML file path.
    pub fn resolve(name_or_path: &str) -> Result<Manoeuvre, ManoeuvreError> {
        if BUILTIN.iter().any(|b| b.0 == name_or_path) {
            return Manoeuvre::builtin(name_or_path);
        }
        let p = FsPath::new(name_or_path);
        if p.exists() {
            return Manoeuvre::load(p);
        }
        Err(ManoeuvreError::Unknown {
            name: name_or_path.to_owned(),
            available: BUILTIN.iter().map(|b| b.0.to_owned()).collect(),
        })
    }

    /// Loads and validates a manoeuvre file.
    pub fn load(path: &FsPath) -> Result<Manoeuvre, ManoeuvreError> {
        let text = toml_file::read("manoeuvre", path)?;
        Manoeuvre::from_toml_str(&text, &path.display().to_string())
    }

    /// Parses and validates TOML text; `origin` names it in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Manoeuvre, ManoeuvreError> {
        let raw: RawManoeuvre = toml_file::parse(text, origin)?;
        let m = raw.convert(origin)?;
        m.validate_as(origin)?;
        Ok(m)
    }

    /// Checks durations, speeds, tables and that `path` segments have a path.
    pub fn validate(&self) -> Result<(), ManoeuvreError> {
        self.validate_as("manoeuvre")
    }

    fn validate_as(&self, origin: &str) -> Result<(), ManoeuvreError> {
        let bad = |location: String, message: String| ManoeuvreError::Invalid {
            origin: origin.to_owned(),
            location,
            message,
        };
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if let Some(d) = self.duration {
            if !(pos(d) && d <= 3600.0) {
                return Err(bad(
                    "duration".into(),
                    format!("{d} s; give 0 < duration <= 3600 s"),
                ));
            }
        }
        if !(self.initial_speed.is_finite() && (0.0..=80.0).contains(&self.initial_speed)) {
            return Err(bad(
                "initial_speed".into(),
                format!("{} m/s; give 0 to 80 m/s", self.initial_speed),
            ));
        }
        if !(self.friction.is_finite() && (0.05..=1.5).contains(&self.friction)) {
            return Err(bad(
                "friction".into(),
                format!(
                    "{}; give a road friction scale from 0.05 to 1.5",
                    self.friction
                ),
            ));
        }
        let d = &self.driver;
        for (k, v, lo, hi) in [
            ("driver.preview_time", d.preview_time, 0.0, 3.0),
            ("driver.path_bandwidth", d.path_bandwidth, 0.1, 20.0),
            ("driver.path_damping", d.path_damping, 0.1, 5.0),
            ("driver.steer_rate", d.steer_rate, 0.1, 100.0),
            ("driver.speed_gain", d.speed_gain, 0.0, 20.0),
            ("driver.speed_integral", d.speed_integral, 0.0, 20.0),
            ("driver.max_decel", d.max_decel, 0.5, 15.0),
            ("driver.slip_limit", d.slip_limit, 0.01, 1.0),
            ("driver.launch_rpm", d.launch_rpm, 800.0, 8000.0),
            ("driver.upshift_rpm", d.upshift_rpm, 2000.0, 9000.0),
        ] {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(bad(k.into(), format!("{v}; give {lo} to {hi}")));
            }
        }
        if self.segments.is_empty() {
            return Err(bad(
                "segment".into(),
                "no segments; add at least one [[segment]]".into(),
            ));
        }
        if let Some(p) = &self.path {
            let ok = match p {
                PathSpec::Straight { length } => pos(*length),
                PathSpec::Sine {
                    start,
                    length,
                    wavelength,
                    ..
                } => start.is_finite() && pos(*length) && pos(*wavelength),
                PathSpec::Iso3888 {
                    start,
                    offset,
                    transition,
                    ..
                } => start.is_finite() && pos(*offset) && (25.0..=60.0).contains(transition),
                PathSpec::Circle { radius, turns, .. } => {
                    pos(*radius) && pos(*turns) && *turns <= 100.0
                }
                PathSpec::Offsets { .. } => true,
            };
            if !ok {
                return Err(bad(
                    "path".into(),
                    "lengths, wavelength, radius and offset must be positive; an iso3888_1 transition is 25 to 60 m".into(),
                ));
            }
        }
        for (i, s) in self.segments.iter().enumerate() {
            let at = |what: &str| match &s.name {
                Some(n) => format!("segment {} ({n}), {what}", i + 1),
                None => format!("segment {}, {what}", i + 1),
            };
            let u = &s.until;
            if u.time.is_none()
                && u.distance.is_none()
                && u.speed_above.is_none()
                && u.speed_below.is_none()
            {
                return Err(bad(
                    at("until"),
                    "give at least one of time, distance, speed_above, speed_below".into(),
                ));
            }
            for (k, v) in [("until.time", u.time), ("until.distance", u.distance)] {
                if let Some(v) = v {
                    if !pos(v) {
                        return Err(bad(at(k), format!("{v}; must be positive")));
                    }
                }
            }
            for (k, v) in [
                ("until.speed_above", u.speed_above),
                ("until.speed_below", u.speed_below),
            ] {
                if let Some(v) = v {
                    if !(v.is_finite() && v >= 0.0) {
                        return Err(bad(at(k), format!("{v} m/s; must be zero or positive")));
                    }
                }
            }
            if !pos(u.timeout) {
                return Err(bad(
                    at("until.timeout"),
                    format!("{}; must be positive", u.timeout),
                ));
            }
            match &s.longitudinal {
                Longitudinal::Cruise { speed }
                    if !(speed.is_finite() && (0.0..=80.0).contains(speed)) =>
                {
                    return Err(bad(
                        at("longitudinal.speed"),
                        format!("{speed} m/s; give 0 to 80 m/s"),
                    ));
                }
                Longitudinal::Ramp { to, time }
                    if !(to.is_finite() && (0.0..=80.0).contains(to) && pos(*time)) =>
                {
                    return Err(bad(
                        at("longitudinal"),
                        "ramp_to must be 0 to 80 m/s and ramp_time positive".into(),
                    ));
                }
                Longitudinal::Profile { table, .. }
                    if table.points().iter().any(|p| !(0.0..=80.0).contains(&p.1)) =>
                {
                    return Err(bad(
                        at("longitudinal.table"),
                        "speeds must be 0 to 80 m/s".into(),
                    ));
                }
                Longitudinal::AccPedal {
                    throttle, brake, ..
                } => {
                    for (k, t) in [("throttle", throttle), ("brake", brake)] {
                        if t.points().iter().any(|p| !(0.0..=1.0).contains(&p.1)) {
                            return Err(bad(
                                at(&format!("longitudinal.{k}")),
                                "pedal positions must be 0 to 1".into(),
                            ));
                        }
                    }
                }
                _ => {}
            }
            match &s.lateral {
                Lateral::Fixed { angle } if !(angle.is_finite() && angle.abs() <= 25.0) => {
                    return Err(bad(
                        at("lateral.angle"),
                        format!("{angle} rad; give |angle| <= 25 rad"),
                    ));
                }
                Lateral::LinTable { table, .. }
                    if table.points().iter().any(|p| p.1.abs() > 25.0) =>
                {
                    return Err(bad(
                        at("lateral.table"),
                        "steering-wheel angles must be within +-25 rad".into(),
                    ));
                }
                Lateral::Path if self.path.is_none() => {
                    return Err(bad(
                        at("lateral"),
                        "`path` needs a [path] section in the manoeuvre".into(),
                    ));
                }
                _ => {}
            }
        }
        Ok(())
    }

    /// The same manoeuvre with every target speed (initial speed, cruise and ramp speeds,
    /// speed profiles, speed end conditions) multiplied by `factor`: for robustness runs at a
    /// different speed. Steering tables and pedal positions are unchanged.
    pub fn with_speed_scale(&self, factor: f64) -> Manoeuvre {
        let mut m = self.clone();
        m.initial_speed *= factor;
        for s in &mut m.segments {
            match &mut s.longitudinal {
                Longitudinal::Cruise { speed } => *speed *= factor,
                Longitudinal::Ramp { to, .. } => *to *= factor,
                Longitudinal::Profile { table, .. } => table.scale_y(factor),
                Longitudinal::AccPedal { .. } => {}
            }
            s.until.speed_above = s.until.speed_above.map(|v| v * factor);
            s.until.speed_below = s.until.speed_below.map(|v| v * factor);
        }
        m
    }
}

// ---- TOML layout --------------------------------------------------------------------------

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawManoeuvre {
    name: String,
    description: String,
    duration: Option<f64>,
    #[serde(default)]
    initial_speed: f64,
    #[serde(default = "one")]
    friction: f64,
    #[serde(default)]
    driver: DriverSettings,
    path: Option<RawPath>,
    segment: Vec<RawSegment>,
}

fn one() -> f64 {
    1.0
}

fn default_timeout() -> f64 {
    120.0
}

#[derive(Deserialize)]
#[serde(untagged)]
enum RawSignal {
    Constant(f64),
    Table(Vec<[f64; 2]>),
}

impl RawSignal {
    fn table(self) -> Result<Table, String> {
        match self {
            RawSignal::Constant(v) => {
                if v.is_finite() {
                    Ok(Table::constant(v))
                } else {
                    Err(format!("{v} is not finite"))
                }
            }
            RawSignal::Table(pts) => Table::new(pts.into_iter().map(|p| (p[0], p[1])).collect()),
        }
    }
}

#[derive(Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
enum RawPath {
    Straight {
        length: f64,
    },
    Sine {
        start: f64,
        length: f64,
        wavelength: f64,
        amplitude: RawSignal,
    },
    #[serde(rename = "iso3888_1")]
    Iso3888 {
        start: f64,
        #[serde(default = "iso_offset")]
        offset: f64,
        #[serde(default = "iso_reading")]
        offset_reading: OffsetReading,
        #[serde(default = "iso_transition")]
        transition: f64,
    },
    Circle {
        radius: f64,
        #[serde(default = "left")]
        direction: Direction,
        #[serde(default = "one")]
        turns: f64,
    },
    Offsets {
        points: Vec<[f64; 2]>,
    },
}

fn iso_offset() -> f64 {
    3.5
}
fn iso_reading() -> OffsetReading {
    OffsetReading::Edges
}
fn iso_transition() -> f64 {
    41.0
}
fn left() -> Direction {
    Direction::Left
}

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "snake_case")]
enum Direction {
    Left,
    Right,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSegment {
    name: Option<String>,
    until: RawUntil,
    longitudinal: RawLong,
    lateral: RawLat,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawUntil {
    time: Option<f64>,
    distance: Option<f64>,
    speed_above: Option<f64>,
    speed_below: Option<f64>,
    #[serde(default = "default_timeout")]
    timeout: f64,
}

#[derive(Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
enum RawLong {
    Cruise {
        speed: Option<f64>,
        ramp_to: Option<f64>,
        ramp_time: Option<f64>,
    },
    Profile {
        #[serde(default)]
        by: Axis,
        table: Vec<[f64; 2]>,
    },
    Accpedal {
        #[serde(default)]
        by: Axis,
        throttle: Option<RawSignal>,
        brake: Option<RawSignal>,
    },
}

#[derive(Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
enum RawLat {
    Straight,
    Fixed {
        angle: f64,
    },
    Lintable {
        #[serde(default)]
        by: Axis,
        table: Vec<[f64; 2]>,
    },
    Path,
}

impl RawManoeuvre {
    fn convert(self, origin: &str) -> Result<Manoeuvre, ManoeuvreError> {
        let bad = |location: String, message: String| ManoeuvreError::Invalid {
            origin: origin.to_owned(),
            location,
            message,
        };
        let table =
            |pts: Vec<[f64; 2]>| Table::new(pts.into_iter().map(|p| (p[0], p[1])).collect());
        let path = match self.path {
            None => None,
            Some(p) => Some(match p {
                RawPath::Straight { length } => PathSpec::Straight { length },
                RawPath::Sine {
                    start,
                    length,
                    wavelength,
                    amplitude,
                } => PathSpec::Sine {
                    start,
                    length,
                    wavelength,
                    amplitude: amplitude
                        .table()
                        .map_err(|m| bad("path.amplitude".into(), m))?,
                },
                RawPath::Iso3888 {
                    start,
                    offset,
                    offset_reading,
                    transition,
                } => PathSpec::Iso3888 {
                    start,
                    offset,
                    reading: offset_reading,
                    transition,
                },
                RawPath::Circle {
                    radius,
                    direction,
                    turns,
                } => PathSpec::Circle {
                    radius,
                    left: matches!(direction, Direction::Left),
                    turns,
                },
                RawPath::Offsets { points } => PathSpec::Offsets {
                    points: table(points).map_err(|m| bad("path.points".into(), m))?,
                },
            }),
        };
        let mut segments = Vec::with_capacity(self.segment.len());
        for (i, s) in self.segment.into_iter().enumerate() {
            let at = |what: &str| match &s.name {
                Some(n) => format!("segment {} ({n}), {what}", i + 1),
                None => format!("segment {}, {what}", i + 1),
            };
            let longitudinal = match s.longitudinal {
                RawLong::Cruise {
                    speed: Some(speed),
                    ramp_to: None,
                    ramp_time: None,
                } => Longitudinal::Cruise { speed },
                RawLong::Cruise {
                    speed: None,
                    ramp_to: Some(to),
                    ramp_time: Some(time),
                } => Longitudinal::Ramp { to, time },
                RawLong::Cruise { .. } => {
                    return Err(bad(
                        at("longitudinal"),
                        "cruise takes either `speed` or both `ramp_to` and `ramp_time`".into(),
                    ))
                }
                RawLong::Profile { by, table: t } => Longitudinal::Profile {
                    by,
                    table: table(t).map_err(|m| bad(at("longitudinal.table"), m))?,
                },
                RawLong::Accpedal {
                    by,
                    throttle,
                    brake,
                } => Longitudinal::AccPedal {
                    by,
                    throttle: throttle
                        .map_or(Ok(Table::constant(0.0)), RawSignal::table)
                        .map_err(|m| bad(at("longitudinal.throttle"), m))?,
                    brake: brake
                        .map_or(Ok(Table::constant(0.0)), RawSignal::table)
                        .map_err(|m| bad(at("longitudinal.brake"), m))?,
                },
            };
            let lateral = match s.lateral {
                RawLat::Straight => Lateral::Straight,
                RawLat::Fixed { angle } => Lateral::Fixed { angle },
                RawLat::Lintable { by, table: t } => Lateral::LinTable {
                    by,
                    table: table(t).map_err(|m| bad(at("lateral.table"), m))?,
                },
                RawLat::Path => Lateral::Path,
            };
            let u = s.until;
            segments.push(Segment {
                name: s.name.clone(),
                until: EndCondition {
                    time: u.time,
                    distance: u.distance,
                    speed_above: u.speed_above,
                    speed_below: u.speed_below,
                    timeout: u.timeout,
                },
                longitudinal,
                lateral,
            });
        }
        Ok(Manoeuvre {
            name: self.name,
            description: self.description,
            duration: self.duration,
            initial_speed: self.initial_speed,
            friction: self.friction,
            driver: self.driver,
            path,
            segments,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_built_ins_parse_and_validate() {
        for name in Manoeuvre::builtin_names() {
            let m = Manoeuvre::builtin(name).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(m.name, name);
            assert!(!m.description.is_empty() && !m.description.contains('\n'));
        }
        assert!(matches!(
            Manoeuvre::builtin("nope"),
            Err(ManoeuvreError::Unknown { .. })
        ));
    }

    const MINIMAL: &str = r#"
name = "t"
description = "test"
[[segment]]
until = { time = 1.0 }
longitudinal = { kind = "cruise", speed = 10.0 }
lateral = { kind = "straight" }
"#;

    #[test]
    fn errors_name_the_place() {
        let m = Manoeuvre::from_toml_str(MINIMAL, "m.toml").unwrap();
        assert_eq!(m.friction, 1.0);
        let bad = MINIMAL.replace("speed = 10.0", "speed = 10.0, bogus = 1");
        let e = Manoeuvre::from_toml_str(&bad, "m.toml").unwrap_err();
        assert!(
            matches!(
                e,
                ManoeuvreError::File(toml_file::TomlFileError::Toml { line: 6, .. })
            ),
            "{e}"
        );
        let bad = MINIMAL.replace("{ kind = \"straight\" }", "{ kind = \"path\" }");
        let e = Manoeuvre::from_toml_str(&bad, "m.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("segment 1") && e.contains("[path]"), "{e}");
        let bad = MINIMAL.replace("until = { time = 1.0 }", "until = { time = -1.0 }");
        assert!(Manoeuvre::from_toml_str(&bad, "m.toml")
            .unwrap_err()
            .to_string()
            .contains("until.time"));
        let bad = MINIMAL.replace(
            "kind = \"cruise\", speed = 10.0",
            "kind = \"cruise\", ramp_to = 1.0",
        );
        assert!(Manoeuvre::from_toml_str(&bad, "m.toml")
            .unwrap_err()
            .to_string()
            .contains("ramp_time"));
        let bad = MINIMAL.replace(
            "kind = \"straight\"",
            "kind = \"lintable\", table = [[0.0, 0.0], [0.0, 1.0]]",
        );
        assert!(Manoeuvre::from_toml_str(&bad, "m.toml")
            .unwrap_err()
            .to_string()
            .contains("must increase"));
    }

    #[test]
    fn speed_scale_touches_speeds_only() {
        let m = Manoeuvre::builtin("cease").unwrap();
        let f = m.with_speed_scale(1.2);
        assert_eq!(f.segments.len(), m.segments.len());
        for (a, b) in m.segments.iter().zip(&f.segments) {
            assert_eq!(a.lateral, b.lateral);
            if let (Longitudinal::Cruise { speed: x }, Longitudinal::Cruise { speed: y }) =
                (&a.longitudinal, &b.longitudinal)
            {
                assert!((y / x - 1.2).abs() < 1e-12);
            }
        }
    }
}
