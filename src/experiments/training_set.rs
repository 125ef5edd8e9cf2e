//! Training sets: which manoeuvres, under which conditions (road friction, speed, load), the
//! estimators learn from.
//!
//! A training set is a TOML file of runs, each a manoeuvre with its conditions
//! (`assets/training_sets/*.toml` are built in):
//!
//! ```toml
//! name = "mine"
//! description = "one line for reports"
//!
//! [[run]]
//! name = "bends_95-wet"        # the log's name (logs/NAME.csv), unique in the set
//! manoeuvre = "bends_95"       # a built-in manoeuvre, or a .toml path relative to this file
//! purpose = "what the run is for"
//! friction = 0.7               # multiplies the manoeuvre's road friction (default 1)
//! speed_scale = 1.0            # multiplies every target speed (default 1)
//! mass_scale = 1.1             # multiplies the car's mass and inertias (default 1)
//! cog_raise = 0.025            # raises the centre of gravity [m] (default 0)
//! ```
//!
//! Two are built in: [`PAPER`] (the paper's slalom and velocity profile, the default
//! everywhere) and [`EXTENDED`] (the paper's runs plus braking and accelerating in bends at
//! 45, 95 and 120 km/h, friction 0.6-1.0, mass x0.8-x1.15).
//!
//! **What stays held out.** Every set is checked against the report's tests when it is loaded
//! ([`held_out_conflicts`]), and a set that would train on one of them is refused with
//! [`TrainingSetError::HeldOut`]:
//! - no run is a test manoeuvre (the double lane change, the cease manoeuvre), by name, by
//!   content (a renamed copy) or, for the double lane change, by course (an ISO 3888-1 path);
//! - no run's road is as slippery as the wet test's or more ([`MAX_HELD_OUT_FRICTION`]);
//! - no run's car is as heavy as the loaded test's or heavier ([`MIN_HELD_OUT_MASS_SCALE`]);
//! - no run holds a speed the tests hold ([`HELD_OUT_SPEEDS_KMH`], within
//!   [`HELD_OUT_SPEED_MARGIN_KMH`]): 60 km/h (the slow, loaded and wet tests) and 72 km/h (the
//!   cease manoeuvre). A run may pass through them while braking or accelerating.
//!
//! Validation data come from the training side only: [`crate::data::dataset::build`] splits
//! each run's log into training and validation blocks; the tests are never passed to it.

use crate::experiments::robustness::{
    CONDITION_SPEED_SCALE, LOADED_COG_RAISE, LOADED_MASS_FACTOR, WET_FRICTION_SCALE,
};
use crate::experiments::study::{Run, StudyLogError, CEASE, DLC};
use crate::sim::{self, Longitudinal, Manoeuvre, ManoeuvreError, PathSpec, SimOptions};
use crate::toml_file;
use crate::vehicle::VehicleParams;
use serde::Deserialize;
use std::path::Path;

/// The paper's training set (TOML).
pub const PAPER_TOML: &str = include_str!("../../assets/training_sets/paper.toml");
/// The extended training set (TOML).
pub const EXTENDED_TOML: &str = include_str!("../../assets/training_sets/extended.toml");
/// The name of the paper's set.
pub const PAPER: &str = "paper";
/// The name of the extended set.
pub const EXTENDED: &str = "extended";
/// The built-in sets: (name, TOML text).
pub const BUILTIN: [(&str, &str); 2] = [(PAPER, PAPER_TOML), (EXTENDED, EXTENDED_TOML)];

/// A run's road friction (the manoeuvre's times the run's scale) at or below this is refused:
/// the wet test's road (x[`WET_FRICTION_SCALE`] of the dry one) plus 0.05.
pub const MAX_HELD_OUT_FRICTION: f64 = WET_FRICTION_SCALE + 0.05;
/// A run's mass scale at or above this is refused: the loaded test's x[`LOADED_MASS_FACTOR`]
/// less 0.025.
pub const MIN_HELD_OUT_MASS_SCALE: f64 = LOADED_MASS_FACTOR - 0.025;
/// The speeds the tests hold \[km/h\]: the double lane change of the condition tests (80 km/h
/// x [`CONDITION_SPEED_SCALE`]) and the cease manoeuvre's 72 km/h.
pub const HELD_OUT_SPEEDS_KMH: [f64; 2] = [80.0 * CONDITION_SPEED_SCALE, 72.0];
/// How close to a held-out speed a run may not hold its speed \[km/h\].
pub const HELD_OUT_SPEED_MARGIN_KMH: f64 = 3.0;

/// A training set that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum TrainingSetError {
    /// The file cannot be read, or its TOML is malformed.
    #[error(transparent)]
    File(#[from] crate::toml_file::TomlFileError),
    /// A value out of range, a duplicate name, no runs.
    #[error("{origin}: {location}: {message}")]
    Invalid {
        /// The file.
        origin: String,
        /// Where, e.g. `run 3 (bends_95-wet), friction`.
        location: String,
        /// What is wrong and how to fix it.
        message: String,
    },
    /// A run's manoeuvre cannot be had.
    #[error("{origin}: {location}: {source}")]
    Manoeuvre {
        /// The file.
        origin: String,
        /// The run.
        location: String,
        /// Why.
        #[source]
        source: ManoeuvreError,
    },
    /// A run trains on what a test holds out.
    #[error("{origin}: {location}: {message}; the report's tests must stay unseen (see vestim::experiments::training_set)")]
    HeldOut {
        /// The file.
        origin: String,
        /// The run.
        location: String,
        /// Which test, and why.
        message: String,
    },
    /// Neither a built-in set nor a readable file.
    #[error("training set `{name}` is neither a built-in set (paper, extended) nor an existing .toml file")]
    Unknown {
        /// What was asked for.
        name: String,
    },
}

/// One run of a training set: a manoeuvre under conditions.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingRun {
    /// The log's name, unique in the set.
    pub name: String,
    /// The manoeuvre as written in the set (a built-in name or a path).
    pub manoeuvre_ref: String,
    /// What the run is for.
    pub purpose: String,
    /// The manoeuvre.
    pub manoeuvre: Manoeuvre,
    /// Multiplies the manoeuvre's road friction.
    pub friction: f64,
    /// Multiplies every target speed.
    pub speed_scale: f64,
    /// Multiplies the car's mass and inertias.
    pub mass_scale: f64,
    /// Raises the centre of gravity \[m\].
    pub cog_raise: f64,
}

impl TrainingRun {
    /// Whether `other` simulates the same log: the same manoeuvre under the same conditions
    /// (names and purposes aside).
    pub fn same_simulation(&self, other: &TrainingRun) -> bool {
        self.manoeuvre == other.manoeuvre
            && self.friction == other.friction
            && self.speed_scale == other.speed_scale
            && self.mass_scale == other.mass_scale
            && self.cog_raise == other.cog_raise
    }

    /// The road friction the car drives on (the manoeuvre's times the run's scale).
    pub fn road_friction(&self) -> f64 {
        self.manoeuvre.friction * self.friction
    }

    /// The speeds the run holds \[km/h\]: its initial speed and every cruise speed and ramp
    /// target, times the speed scale, without duplicates, in order.
    pub fn held_speeds_kmh(&self) -> Vec<f64> {
        let mut v = vec![self.manoeuvre.initial_speed];
        for s in &self.manoeuvre.segments {
            match s.longitudinal {
                Longitudinal::Cruise { speed } => v.push(speed),
                Longitudinal::Ramp { to, .. } => v.push(to),
                _ => {}
            }
        }
        let mut out: Vec<f64> = Vec::new();
        for s in v {
            let kmh = s * self.speed_scale * 3.6;
            if !out.iter().any(|o| (o - kmh).abs() < 1e-9) {
                out.push(kmh);
            }
        }
        out
    }

    /// The conditions in words: `friction 0.7, mass x1.1, centre of gravity +2.5 cm`, or
    /// `dry, nominal car`.
    pub fn conditions_text(&self) -> String {
        let mut parts = Vec::new();
        if self.road_friction() != 1.0 {
            parts.push(format!("friction {}", trim_num(self.road_friction())));
        }
        if self.speed_scale != 1.0 {
            parts.push(format!("speeds x{}", trim_num(self.speed_scale)));
        }
        if self.mass_scale != 1.0 {
            parts.push(format!("mass x{}", trim_num(self.mass_scale)));
        }
        if self.cog_raise != 0.0 {
            parts.push(format!(
                "centre of gravity {:+} cm",
                trim_num(self.cog_raise * 100.0)
            ));
        }
        if parts.is_empty() {
            "dry road, nominal car".into()
        } else {
            parts.join(", ")
        }
    }

    /// The car of this run: `base` with the run's load.
    pub fn vehicle(&self, base: &VehicleParams) -> VehicleParams {
        if self.mass_scale == 1.0 && self.cog_raise == 0.0 {
            base.clone()
        } else {
            base.scaled_load(self.mass_scale, self.cog_raise)
        }
    }

    /// The simulation options of this run.
    pub fn options(&self) -> SimOptions {
        SimOptions {
            friction_scale: self.friction,
            speed_scale: self.speed_scale,
            ..SimOptions::default()
        }
    }
}

fn trim_num(v: f64) -> String {
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

/// A training set: its runs, in order.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingSet {
    /// Short name (`paper`, `extended`, or the file's).
    pub name: String,
    /// One line for reports.
    pub description: String,
    /// The runs.
    pub runs: Vec<TrainingRun>,
}

impl TrainingSet {
    /// The paper's set.
    pub fn paper() -> Self {
        Self::builtin(PAPER).expect("the built-in paper set is valid")
    }

    /// The extended set.
    pub fn extended() -> Self {
        Self::builtin(EXTENDED).expect("the built-in extended set is valid")
    }

    /// The held-in runs of a model trained on `self`: the extended set's runs that `self` does
    /// not simulate (same manoeuvre, car and conditions), named `held-in`. They are neither
    /// trained on nor tests (the extended set is checked to hold no test manoeuvre or
    /// condition), so choices made beside training are judged on them: which candidate
    /// estimator is kept ([`crate::estimators::train`]) and the detector's tuning
    /// ([`crate::diagnose::tune`]). Empty for a set that has every extended run.
    pub fn held_in(&self) -> Self {
        let extended = Self::extended();
        Self {
            name: "held-in".into(),
            description: format!("the extended set's runs that {} does not have", self.name),
            runs: extended
                .runs
                .into_iter()
                .filter(|r| !self.runs.iter().any(|t| t.same_simulation(r)))
                .collect(),
        }
    }

    /// A built-in set by name.
    pub fn builtin(name: &str) -> Result<Self, TrainingSetError> {
        match BUILTIN.iter().find(|b| b.0 == name) {
            Some((n, text)) => Self::from_toml_str(text, &format!("built-in {n}.toml"), None),
            None => Err(TrainingSetError::Unknown { name: name.into() }),
        }
    }

    /// A built-in name, or else a TOML file path.
    pub fn resolve(name_or_path: &str) -> Result<Self, TrainingSetError> {
        if BUILTIN.iter().any(|b| b.0 == name_or_path) {
            return Self::builtin(name_or_path);
        }
        let p = Path::new(name_or_path);
        if p.is_file() {
            return Self::load(p);
        }
        Err(TrainingSetError::Unknown {
            name: name_or_path.into(),
        })
    }

    /// Loads and checks a set file; its manoeuvre paths are relative to its folder.
    pub fn load(path: &Path) -> Result<Self, TrainingSetError> {
        let text = toml_file::read("training-set", path)?;
        Self::from_toml_str(&text, &path.display().to_string(), path.parent())
    }

    /// Parses and checks TOML text (`origin` names it in errors; manoeuvre paths are relative
    /// to `dir`, or to the working directory): ranges, unique names, the manoeuvres, and that
    /// no run trains on what a test holds out ([`held_out_conflicts`]).
    pub fn from_toml_str(
        text: &str,
        origin: &str,
        dir: Option<&Path>,
    ) -> Result<Self, TrainingSetError> {
        let raw: RawSet = toml_file::parse(text, origin)?;
        let invalid = |location: String, message: String| TrainingSetError::Invalid {
            origin: origin.to_owned(),
            location,
            message,
        };
        if raw.run.is_empty() {
            return Err(invalid(
                "run".into(),
                "the set has no [[run]]; give at least one".into(),
            ));
        }
        let mut runs: Vec<TrainingRun> = Vec::with_capacity(raw.run.len());
        for (i, r) in raw.run.into_iter().enumerate() {
            let at = |what: &str| format!("run {} ({}), {what}", i + 1, r.name);
            if r.name.is_empty()
                || !r
                    .name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
            {
                return Err(invalid(
                    format!("run {}, name", i + 1),
                    format!(
                        "{:?}: use letters, digits, `_`, `-` and `.` only (it names the log file)",
                        r.name
                    ),
                ));
            }
            if let Some(j) = runs.iter().position(|o| o.name == r.name) {
                return Err(invalid(
                    at("name"),
                    format!("run {} has the same name; give each run its own", j + 1),
                ));
            }
            let ranges: [(&str, f64, f64, f64, &str); 4] = [
                ("friction", r.friction, 0.05, 1.5, ""),
                ("speed_scale", r.speed_scale, 0.1, 2.0, ""),
                ("mass_scale", r.mass_scale, 0.5, 2.0, ""),
                ("cog_raise", r.cog_raise, -0.2, 0.3, " m"),
            ];
            for (key, v, lo, hi, unit) in ranges {
                if !(v.is_finite() && (lo..=hi).contains(&v)) {
                    return Err(invalid(
                        at(key),
                        format!("{v}{unit}; give {lo} to {hi}{unit}"),
                    ));
                }
            }
            let manoeuvre = resolve_manoeuvre(&r.manoeuvre, dir).map_err(|source| {
                TrainingSetError::Manoeuvre {
                    origin: origin.to_owned(),
                    location: at("manoeuvre"),
                    source,
                }
            })?;
            runs.push(TrainingRun {
                name: r.name,
                manoeuvre_ref: r.manoeuvre,
                purpose: r.purpose,
                manoeuvre,
                friction: r.friction,
                speed_scale: r.speed_scale,
                mass_scale: r.mass_scale,
                cog_raise: r.cog_raise,
            });
        }
        let set = TrainingSet {
            name: raw.name,
            description: raw.description,
            runs,
        };
        if let Some(c) = held_out_conflicts(&set).into_iter().next() {
            return Err(TrainingSetError::HeldOut {
                origin: origin.to_owned(),
                location: c.location,
                message: c.message,
            });
        }
        Ok(set)
    }

    /// Simulates every run with `car` (loaded as the run says), labelled by the run's name;
    /// `progress` gets the name and the fraction done.
    pub fn simulate(
        &self,
        car: &VehicleParams,
        progress: &mut dyn FnMut(&str, f64),
    ) -> Result<Vec<Run>, StudyLogError> {
        self.runs
            .iter()
            .map(|r| {
                let log =
                    sim::simulate_with(&r.vehicle(car), &r.manoeuvre, &r.options(), &mut |p| {
                        progress(&r.name, p.fraction())
                    })
                    .map_err(|source| StudyLogError::Simulate {
                        name: r.name.clone(),
                        source: Box::new(source),
                    })?;
                Ok(Run {
                    label: r.name.clone(),
                    log,
                })
            })
            .collect()
    }

    /// The runs' names, in order.
    pub fn names(&self) -> Vec<&str> {
        self.runs.iter().map(|r| r.name.as_str()).collect()
    }
}

/// A built-in manoeuvre name, or a TOML path (relative to `dir` when given and relative).
fn resolve_manoeuvre(name: &str, dir: Option<&Path>) -> Result<Manoeuvre, ManoeuvreError> {
    if Manoeuvre::builtin_names().contains(&name) {
        return Manoeuvre::builtin(name);
    }
    let p = Path::new(name);
    match dir {
        Some(d) if p.is_relative() && d.join(p).exists() => Manoeuvre::load(&d.join(p)),
        _ => Manoeuvre::resolve(name),
    }
}

/// A run that trains on what a test holds out.
#[derive(Debug, Clone, PartialEq)]
pub struct Conflict {
    /// The run, e.g. `run 3 (dlc-copy)`.
    pub location: String,
    /// Which test and why.
    pub message: String,
}

/// Every way in which a run of `set` trains on what one of the report's tests holds out (see
/// the module documentation); empty for a set that keeps every test unseen.
pub fn held_out_conflicts(set: &TrainingSet) -> Vec<Conflict> {
    let tests: Vec<(&str, Manoeuvre)> = [DLC, CEASE]
        .iter()
        .map(|n| {
            (
                *n,
                Manoeuvre::builtin(n).expect("the test manoeuvres are built in"),
            )
        })
        .collect();
    let mut out = Vec::new();
    for (i, r) in set.runs.iter().enumerate() {
        let location = format!("run {} ({})", i + 1, r.name);
        let mut push = |message: String| {
            out.push(Conflict {
                location: location.clone(),
                message,
            })
        };
        for (name, m) in &tests {
            let mut copy = r.manoeuvre.clone();
            copy.name = m.name.clone();
            copy.description = m.description.clone();
            if r.manoeuvre.name == *name || copy == *m {
                push(format!(
                    "`{}` is the test manoeuvre {name}",
                    r.manoeuvre_ref
                ));
            }
        }
        if matches!(r.manoeuvre.path, Some(PathSpec::Iso3888 { .. })) {
            push(format!(
                "`{}` drives an ISO 3888-1 course, the {DLC} test's",
                r.manoeuvre_ref
            ));
        }
        if r.road_friction() <= MAX_HELD_OUT_FRICTION + 1e-12 {
            push(format!(
                "friction {} is the wet test's road (x{WET_FRICTION_SCALE}) or more slippery; keep it above {MAX_HELD_OUT_FRICTION}",
                trim_num(r.road_friction())
            ));
        }
        if r.mass_scale >= MIN_HELD_OUT_MASS_SCALE - 1e-12 {
            push(format!(
                "mass x{} is the loaded test's car (x{LOADED_MASS_FACTOR}, centre of gravity +{} cm) or heavier; keep it below x{MIN_HELD_OUT_MASS_SCALE}",
                trim_num(r.mass_scale),
                trim_num(LOADED_COG_RAISE * 100.0)
            ));
        }
        for kmh in r.held_speeds_kmh() {
            if let Some(t) = HELD_OUT_SPEEDS_KMH
                .iter()
                .find(|t| (kmh - **t).abs() < HELD_OUT_SPEED_MARGIN_KMH)
            {
                push(format!(
                    "it holds {} km/h, within {HELD_OUT_SPEED_MARGIN_KMH} km/h of a speed a test holds ({} km/h)",
                    trim_num(kmh),
                    trim_num(*t)
                ));
            }
        }
    }
    out
}

// ---- TOML layout --------------------------------------------------------------------------

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSet {
    name: String,
    description: String,
    #[serde(default)]
    run: Vec<RawRun>,
}

fn one() -> f64 {
    1.0
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRun {
    name: String,
    manoeuvre: String,
    #[serde(default)]
    purpose: String,
    #[serde(default = "one")]
    friction: f64,
    #[serde(default = "one")]
    speed_scale: f64,
    #[serde(default = "one")]
    mass_scale: f64,
    #[serde(default)]
    cog_raise: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_built_in_sets_load_and_the_paper_set_is_the_papers() {
        let p = TrainingSet::paper();
        assert_eq!(p.names(), crate::experiments::study::TRAINING);
        let e = TrainingSet::extended();
        assert!(e.runs.len() > p.runs.len());
        assert!(held_out_conflicts(&e).is_empty());
    }
}
