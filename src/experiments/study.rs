//! What the experiments run on: the paper's manoeuvres by role, their logs (simulated from the
//! built-in manoeuvres, read from CSV files, or read from a folder of an earlier run), and the
//! catalogue's estimators chosen by name or family. `vestim reproduce`, `vestim evaluate`,
//! `vestim train-estimators` and `vestim scan` all take their logs and estimators from here.

use crate::data::dataset::LabelledLog;
use crate::estimators::spec::{self, CatalogueConfig, EstimatorSpec, Variable};
use crate::log::{Log, LogError};
use crate::sim::{self, Manoeuvre, ManoeuvreError, SimError, SimOptions};
use crate::vehicle::{VehicleError, VehicleParams};
use std::path::Path;

/// The training manoeuvres (the paper's §3.1).
pub const TRAINING: [&str; 2] = ["slalom", "velocity_profile"];
/// The double lane change (§3.2.1), the test manoeuvre.
pub const DLC: &str = "double_lane_change";
/// The cease manoeuvre (§3.2.2), the changed-driver test.
pub const CEASE: &str = "cease";
/// The test manoeuvres: the double lane change and the cease manoeuvre.
pub const TEST: [&str; 2] = [DLC, CEASE];

/// Why a log could not be had.
#[derive(Debug, thiserror::Error)]
pub enum StudyLogError {
    /// A built-in manoeuvre is missing.
    #[error("built-in manoeuvre {name}: {source}")]
    Manoeuvre {
        /// The manoeuvre.
        name: String,
        /// Why.
        #[source]
        source: ManoeuvreError,
    },
    /// A simulation failed.
    #[error("simulating {name}: {source}")]
    Simulate {
        /// The run.
        name: String,
        /// Why (boxed: a simulation error is large).
        #[source]
        source: Box<SimError>,
    },
    /// A log file could not be read.
    #[error("reading the {name} log: {source}")]
    Read {
        /// The log's name.
        name: String,
        /// Why.
        #[source]
        source: LogError,
    },
}

/// A log with the label it is reported under.
#[derive(Debug, Clone)]
pub struct Run {
    /// The label (manoeuvre name, condition or file name).
    pub label: String,
    /// The log.
    pub log: Log,
}

impl Run {
    /// The run as the dataset and evaluation functions take it.
    pub fn labelled(&self) -> LabelledLog<'_> {
        LabelledLog {
            log: &self.log,
            label: &self.label,
        }
    }
}

/// The runs as the dataset and evaluation functions take them.
pub fn labelled(runs: &[Run]) -> Vec<LabelledLog<'_>> {
    runs.iter().map(Run::labelled).collect()
}

/// Simulates the built-in manoeuvre `manoeuvre` with `car` under `options`, reported as
/// `label`; `progress` gets the fraction done.
pub fn simulate_builtin(
    car: &VehicleParams,
    manoeuvre: &str,
    options: &SimOptions,
    label: &str,
    progress: &mut dyn FnMut(f64),
) -> Result<Run, StudyLogError> {
    let m = Manoeuvre::builtin(manoeuvre).map_err(|source| StudyLogError::Manoeuvre {
        name: manoeuvre.into(),
        source,
    })?;
    let log = sim::simulate_with(car, &m, options, &mut |p| progress(p.fraction())).map_err(
        |source| StudyLogError::Simulate {
            name: label.into(),
            source: Box::new(source),
        },
    )?;
    Ok(Run {
        label: label.into(),
        log,
    })
}

/// Simulates each built-in manoeuvre of `names` on a road of friction scale `friction`,
/// labelled by its name; `progress` gets the name and the fraction done.
pub fn simulate_all(
    car: &VehicleParams,
    names: &[&str],
    friction: f64,
    progress: &mut dyn FnMut(&str, f64),
) -> Result<Vec<Run>, StudyLogError> {
    let options = SimOptions {
        friction_scale: friction,
        ..SimOptions::default()
    };
    names
        .iter()
        .map(|name| simulate_builtin(car, name, &options, name, &mut |f| progress(name, f)))
        .collect()
}

/// The logs of the manoeuvres `names`, labelled by name: `DIR/NAME.csv` from `dir` (for
/// example `vestim reproduce`'s OUT/logs, read through the channel map `map` if one is given),
/// else simulated with the built-in car.
pub fn builtin_or_saved(
    names: &[&str],
    dir: Option<&Path>,
    map: Option<&Path>,
    progress: &mut dyn FnMut(&str, f64),
) -> Result<Vec<Run>, StudyLogError> {
    let Some(dir) = dir else {
        return simulate_all(&VehicleParams::e30_325i(), names, 1.0, progress);
    };
    names
        .iter()
        .map(|name| {
            let log =
                crate::log::read_any(&dir.join(format!("{name}.csv")), map).map_err(|source| {
                    StudyLogError::Read {
                        name: name.to_string(),
                        source,
                    }
                })?;
            Ok(Run {
                label: name.to_string(),
                log,
            })
        })
        .collect()
}

/// The car of a parameter file (TOML), or the built-in E30 325i, with a label for reports.
pub fn vehicle_or_builtin(path: Option<&Path>) -> Result<(VehicleParams, String), VehicleError> {
    match path {
        Some(p) => Ok((VehicleParams::load(p)?, p.display().to_string())),
        None => {
            let v = VehicleParams::e30_325i();
            let name = v.name.clone();
            Ok((v, name))
        }
    }
}

/// A name that is neither an estimator of the catalogue nor a family of them.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "estimator {name:?} is not in the catalogue; use one of {known} or a family (fz, fy, slip)"
)]
pub struct UnknownEstimator {
    /// The name asked for.
    pub name: String,
    /// The catalogue's names, comma-separated.
    pub known: String,
}

/// The catalogue's estimators named in `names`, in catalogue order: estimator names (`fz_rl`,
/// `yaw_rate`) or per-wheel families (`fz`, `fy`, `slip`: all four wheels); every estimator
/// when `names` is empty.
pub fn select_estimators(names: &[String]) -> Result<Vec<EstimatorSpec>, UnknownEstimator> {
    let all = spec::catalogue(&CatalogueConfig::default());
    let family = |name: &str| {
        Variable::ALL
            .iter()
            .find(|v| v.per_wheel() && v.name() == name)
            .copied()
    };
    for name in names {
        if family(name).is_none() && spec::find(&all, name).is_none() {
            let known: Vec<&str> = all.iter().map(|s| s.name.as_str()).collect();
            return Err(UnknownEstimator {
                name: name.clone(),
                known: known.join(", "),
            });
        }
    }
    if names.is_empty() {
        return Ok(all);
    }
    Ok(all
        .into_iter()
        .filter(|s| {
            names
                .iter()
                .any(|n| *n == s.name || family(n) == Some(s.variable))
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn estimators_are_chosen_by_name_or_family_in_catalogue_order() {
        let pick = |v: &[&str]| -> Vec<String> {
            select_estimators(&names(v))
                .unwrap()
                .into_iter()
                .map(|s| s.name)
                .collect()
        };
        assert_eq!(pick(&[]).len(), 14);
        assert_eq!(pick(&["yaw_rate", "fz_rl"]), ["fz_rl", "yaw_rate"]);
        assert_eq!(pick(&["fy"]), ["fy_fl", "fy_fr", "fy_rl", "fy_rr"]);
        assert_eq!(pick(&["fy", "fy_fl"]).len(), 4);
        let err = select_estimators(&names(&["fz_xx"])).unwrap_err();
        assert_eq!(err.name, "fz_xx");
        assert!(err.to_string().contains("fz_rl, fz_rr"), "{err}");
    }
}
