//! Robustness of the trained estimators: how far each one degrades when the data leave what it
//! was trained on (Khaled et al., §5, and the tests the paper leaves for future work).
//!
//! - **Changed driver** (the paper's §5.1, Fig. 9): networks trained on the advanced (PID)
//!   driver's manoeuvres judged on the cease manoeuvre, driven by the simulator's primitives.
//!   That is an evaluation on the `cease` log; [`degradation`] puts it beside the double lane
//!   change.
//! - **Input errors** (§5.2, Figs. 10-11): every measured input of every estimator is
//!   disturbed by a noise model ([`crate::data::noise`]): the paper's eq. 5 at 20 %, and a sweep
//!   of each noise model's level from 0 to 50 % ([`sweep`]). Only measured signals are
//!   disturbed ([`measured_channels`]); the targets stay clean, so the metrics measure the
//!   estimate's error and not the noise. The sample filters read the noisy signals too (Fy
//!   is judged while the *measured* steering angle says the car turns), as in a car. The integrated estimator runs as in a car: the slip
//!   networks read the vertical forces estimated from the noisy accelerations.
//! - **Conditions never trained on** ([`conditions`]): a loaded car (+20 % mass, centre of
//!   gravity 5 cm higher), a wet road (friction x0.5) and, as their control, the dry double
//!   lane change of the nominal car, all at 60 km/h (a speed the lateral training data never
//!   had; at 80 km/h the loaded car and the wet road spin). The physical baselines keep the nominal car's parameters, as a real
//!   implementation that does not know the load would.
//!
//! Pure: logs in, tables out; the simulation of the changed conditions is the caller's (see
//! [`super::reproduce`]).

use crate::data::dataset::LabelledLog;
use crate::data::noise::{self, NoiseKind, NoiseLogError, NoiseModel};
use crate::estimators::evaluate::{
    self, EvalOptions, EvalRow, EvalTable, EvaluateError, Evaluation, Method, Segment,
};
use crate::estimators::integrated::IntegratedModel;
use crate::estimators::reference::Reference;
use crate::log::Log;
use crate::sim::SimOptions;
use crate::vehicle::VehicleParams;
use serde::{Deserialize, Serialize};

/// The signals a production car with ESP measures and vestim's estimators or baselines read:
/// the accelerometers, the steering-wheel angle, the wheel-speed sensors, the yaw-rate gyro and
/// the longitudinal speed derived from the wheel speeds.
pub const SENSOR_CHANNELS: [&str; 9] = [
    "ax", "ay", "delta_sw", "vx", "omega_fl", "omega_fr", "omega_rl", "omega_rr", "yaw_rate",
];

/// A robustness test that cannot be run.
#[derive(Debug, thiserror::Error)]
pub enum RobustnessError {
    /// Noise could not be applied.
    #[error("adding noise to {label}: {source}")]
    Noise {
        /// The log.
        label: String,
        /// Why.
        #[source]
        source: NoiseLogError,
    },
    /// The evaluation failed.
    #[error(transparent)]
    Evaluate(#[from] EvaluateError),
}

/// The measured channels that `model` and the baselines read from `log`: the model's shared
/// inputs' channels and the [`SENSOR_CHANNELS`] the log has, in a fixed order. Targets that are
/// not sensors (forces, slips, sideslip) are never among them.
pub fn measured_channels(model: &IntegratedModel, log: &Log) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let mut add = |c: &str| {
        if log.column(c).is_ok() && !out.iter().any(|o| o == c) {
            out.push(c.to_string());
        }
    };
    for f in model.shared_inputs() {
        for c in f.channels() {
            add(c);
        }
    }
    for c in SENSOR_CHANNELS {
        add(c);
    }
    out
}

/// Evaluates `model` on `clean` with `noise` on its measured inputs (seeded by `seed`, one
/// stream per channel). A measured signal that is also an estimator's target (the yaw rate:
/// the sideslip network reads the gyro, the yaw-rate network estimates it) is judged against
/// its clean value: those estimators are evaluated in a second pass that leaves their target
/// channel clean, so no estimator is ever scored against a noisy target.
pub fn evaluate_noisy(
    model: &IntegratedModel,
    reference: &Reference,
    clean: LabelledLog<'_>,
    noise_model: &NoiseModel,
    seed: u64,
    opts: &EvalOptions,
) -> Result<Evaluation, RobustnessError> {
    let measured = measured_channels(model, clean.log);
    let targets: Vec<String> = model.specs().map(|s| s.target.clone()).collect();
    let run = |model: &IntegratedModel, skip: &[String]| -> Result<Evaluation, RobustnessError> {
        let chans: Vec<&str> = measured
            .iter()
            .filter(|c| !skip.contains(c))
            .map(String::as_str)
            .collect();
        let noisy = noisy_log(clean, &chans, noise_model, seed)?;
        let log = LabelledLog {
            log: &noisy,
            label: clean.label,
        };
        Ok(evaluate::evaluate(model, reference, log, opts)?)
    };
    let mut eval = run(model, &[])?;
    let clash: Vec<String> = measured
        .iter()
        .filter(|c| targets.contains(c))
        .cloned()
        .collect();
    if !clash.is_empty() {
        let judged_clean: Vec<String> = model
            .specs()
            .filter(|s| clash.contains(&s.target))
            .map(|s| s.name.clone())
            .collect();
        // The second pass needs only those estimators (and any whose output they read).
        let second = match sub_model(model, &judged_clean) {
            Some(m) => run(&m, &clash)?,
            None => run(model, &clash)?,
        };
        for row in eval.table.rows.iter_mut() {
            if judged_clean.contains(&row.estimator) {
                if let Some(r) = second.table.rows.iter().find(|r| same_slot(r, row)) {
                    *row = r.clone();
                }
            }
        }
        for s in eval.series.iter_mut() {
            if judged_clean.contains(&s.estimator) {
                if let Some(r) = second.series.iter().find(|r| r.estimator == s.estimator) {
                    *s = r.clone();
                }
            }
        }
    }
    Ok(eval)
}

/// The estimators `names` of `model`, with every estimator whose output they read, as a model
/// of their own (`None` when that fails, e.g. a model that would not validate).
fn sub_model(model: &IntegratedModel, names: &[String]) -> Option<IntegratedModel> {
    let mut keep: Vec<String> = names.to_vec();
    let mut k = 0;
    while k < keep.len() {
        let spec = model.specs().find(|s| s.name == keep[k])?;
        for f in &spec.inputs {
            if let Some(dep) = f.run_time_estimator() {
                if !keep.iter().any(|x| x == dep) {
                    keep.push(dep.to_string());
                }
            }
        }
        k += 1;
    }
    let estimators = model
        .estimators()
        .iter()
        .filter(|e| keep.contains(&e.spec.name))
        .cloned()
        .collect();
    IntegratedModel::new(estimators, model.metadata.clone()).ok()
}

/// `clean` with `noise_model` on `channels` (one seeded stream per channel, see
/// [`noise::apply_to_log`]).
pub fn noisy_log(
    clean: LabelledLog<'_>,
    channels: &[&str],
    noise_model: &NoiseModel,
    seed: u64,
) -> Result<Log, RobustnessError> {
    noise::apply_to_log(clean.log, channels, noise_model, seed).map_err(|source| {
        RobustnessError::Noise {
            label: clean.label.to_string(),
            source,
        }
    })
}

fn same_slot(a: &EvalRow, b: &EvalRow) -> bool {
    a.manoeuvre == b.manoeuvre
        && a.estimator == b.estimator
        && a.method == b.method
        && a.segment == b.segment
}

/// A condition the training never saw: a changed car and/or simulation options.
#[derive(Debug, Clone, PartialEq)]
pub struct Condition {
    /// Short name for tables and files (`slow`, `loaded`, `wet`).
    pub name: String,
    /// What changes, in words.
    pub description: String,
    /// The car.
    pub vehicle: VehicleParams,
    /// Road friction and speed scaling.
    pub options: SimOptions,
}

/// Mass factor of the loaded car (+20 %).
pub const LOADED_MASS_FACTOR: f64 = 1.2;
/// Centre-of-gravity raise of the loaded car \[m\]: luggage and passengers sit above the
/// empty car's centre of gravity.
pub const LOADED_COG_RAISE: f64 = 0.05;
/// Friction factor of the wet road (from about 1 on dry asphalt to 0.5).
pub const WET_FRICTION_SCALE: f64 = 0.5;
/// Speed factor of every condition: the double lane change at 60 instead of 80 km/h.
///
/// At 80 km/h the ISO 3888-1 course asks for 0.7 g, close to what the car can give on a dry
/// road: with 20 % more mass, on a road of half the grip or 10 % faster it spins (sideslip
/// beyond 1 rad), and a test of the estimators on a car leaving the road says nothing about
/// them. At 60 km/h (0.37 g) every condition is driven through the gates. The dry run at 60 km/h
/// (`slow`) is itself untrained ground (the slalom runs at 80 km/h, the velocity profile
/// straight) and is the control for the other two: `loaded` and `wet` differ from it in one
/// thing each.
pub const CONDITION_SPEED_SCALE: f64 = 0.75;

/// The three untrained conditions of the robustness tests (dry, loaded car, wet road), for
/// the car `base`, all at
/// [`CONDITION_SPEED_SCALE`].
pub fn conditions(base: &VehicleParams) -> Vec<Condition> {
    let at_speed = |friction_scale: f64| SimOptions {
        friction_scale,
        speed_scale: CONDITION_SPEED_SCALE,
        ..SimOptions::default()
    };
    let kmh = (80.0 * CONDITION_SPEED_SCALE).round();
    vec![
        Condition {
            name: "slow".into(),
            description: format!(
                "a speed range not trained on: every target speed x{CONDITION_SPEED_SCALE} ({kmh} km/h)"
            ),
            vehicle: base.clone(),
            options: at_speed(1.0),
        },
        Condition {
            name: "loaded".into(),
            description: format!(
                "loaded car: mass x{LOADED_MASS_FACTOR}, centre of gravity {:.0} cm higher, at {kmh} km/h",
                LOADED_COG_RAISE * 100.0
            ),
            vehicle: base.scaled_load(LOADED_MASS_FACTOR, LOADED_COG_RAISE),
            options: at_speed(1.0),
        },
        Condition {
            name: "wet".into(),
            description: format!("wet road: friction x{WET_FRICTION_SCALE}, at {kmh} km/h"),
            vehicle: base.clone(),
            options: at_speed(WET_FRICTION_SCALE),
        },
    ]
}

/// One point of a noise sweep: the median over seeds of one estimator's metric.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepPoint {
    /// The noise model's family.
    pub kind: NoiseKind,
    /// Its level (0.2 = 20 %).
    pub level: f64,
    /// The estimator.
    pub estimator: String,
    /// Network or baseline.
    pub method: Method,
    /// Median over seeds of the total error [%] (`None` when the segment had no sample).
    pub total_error_pct: Option<f64>,
    /// Median over seeds of the max error [%].
    pub max_error_pct: Option<f64>,
}

/// A sweep of noise levels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepSpec {
    /// The noise families.
    pub kinds: Vec<NoiseKind>,
    /// The levels, as fractions (0..0.5 in steps of 0.05 by default).
    pub levels: Vec<f64>,
    /// Noise draws per level (the median is reported).
    pub seeds: usize,
    /// Base seed of the draws.
    pub seed: u64,
}

impl SweepSpec {
    /// Every noise family at 0, 5, ..., 50 %, with `seeds` draws each.
    pub fn full(seeds: usize, seed: u64) -> Self {
        Self {
            kinds: NoiseKind::ALL.to_vec(),
            levels: (0..=10).map(|k| k as f64 * 0.05).collect(),
            seeds,
            seed,
        }
    }

    /// Evaluations the sweep needs.
    pub fn len(&self) -> usize {
        self.kinds.len() * self.levels.len() * self.seeds.max(1)
    }

    /// Whether it has nothing to do.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The seed of draw `k` of `kind` at level index `l`.
    pub fn draw_seed(&self, kind: NoiseKind, l: usize, k: usize) -> u64 {
        crate::experiments::scan::job_seed(self.seed, kind.name(), l, k)
    }
}

/// Runs the sweep on `clean` (the double lane change) for every model of `models` (the same
/// estimators trained with different seeds), `spec.seeds` noise draws each (every model its
/// own draws), calling `progress(done, total)` after each evaluation. Each point is the median
/// over the models and their draws. Points come in the order kind, level, estimator, method.
pub fn sweep(
    models: &[&IntegratedModel],
    reference: &Reference,
    clean: LabelledLog<'_>,
    spec: &SweepSpec,
    opts: &EvalOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Vec<SweepPoint>, RobustnessError> {
    let total = spec.len() * models.len();
    let mut done = 0;
    let mut out = Vec::new();
    for &kind in &spec.kinds {
        for (l, &level) in spec.levels.iter().enumerate() {
            let model_at = kind.at_level(level);
            let mut tables = Vec::new();
            for k in 0..spec.seeds.max(1) {
                for (j, model) in models.iter().enumerate() {
                    // Each model gets draws of its own (with one model, draw k as before).
                    let draw = spec.draw_seed(kind, l, j * spec.seeds.max(1) + k);
                    tables.push(
                        evaluate_noisy(model, reference, clean, &model_at, draw, opts)?.table,
                    );
                    done += 1;
                    progress(done, total);
                }
            }
            for row in tables[0]
                .rows
                .iter()
                .filter(|r| r.segment == Segment::All && r.method != Method::NetworkSimulatedFz)
            {
                let metric = |f: fn(&crate::metrics::Metrics) -> f64| {
                    let v: Vec<f64> = tables
                        .iter()
                        .filter_map(|t| t.rows.iter().find(|r| same_slot(r, row)))
                        .filter_map(|r| r.metrics.as_ref().map(f))
                        .collect();
                    crate::experiments::scan::Spread::of(&v).map(|s| s.median)
                };
                out.push(SweepPoint {
                    kind,
                    level,
                    estimator: row.estimator.clone(),
                    method: row.method,
                    total_error_pct: metric(|m| m.total_error_pct),
                    max_error_pct: metric(|m| m.max_error_pct),
                });
            }
        }
    }
    Ok(out)
}

/// One estimator's headline error under each test, beside its nominal value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DegradationRow {
    /// The estimator.
    pub estimator: String,
    /// Network or baseline.
    pub method: Method,
    /// Total error [%] on the nominal test manoeuvre.
    pub nominal: Option<f64>,
    /// Total error [%] under each test, in the order of the tests given to [`degradation`].
    pub tests: Vec<Option<f64>>,
    /// Over seeds: the smallest and largest per-seed total error on the nominal manoeuvre.
    pub nominal_range: Option<(f64, f64)>,
    /// Over seeds: the smallest and largest per-seed total error under each test.
    pub test_ranges: Vec<Option<(f64, f64)>>,
}

impl DegradationRow {
    /// How many times the nominal error each test's error is (`None` where either is missing
    /// or the nominal error is zero).
    pub fn factors(&self) -> Vec<Option<f64>> {
        self.tests
            .iter()
            .map(|t| match (self.nominal, *t) {
                (Some(n), Some(v)) if n > 0.0 => Some(v / n),
                _ => None,
            })
            .collect()
    }
}

/// The total error [%] of every estimator (network and baseline, all samples) under each test
/// beside its value on the nominal table. `nominal` and every test table hold one manoeuvre
/// each (their first row's); rows follow `nominal`'s order.
pub fn degradation(nominal: &EvalTable, tests: &[&EvalTable]) -> Vec<DegradationRow> {
    let find = |t: &'_ EvalTable, estimator: &str, method: Method| -> Option<EvalRow> {
        t.rows
            .iter()
            .find(|r| r.estimator == estimator && r.method == method && r.segment == Segment::All)
            .cloned()
    };
    let pick = |t: &EvalTable, estimator: &str, method: Method| {
        find(t, estimator, method)
            .and_then(|r| r.metrics)
            .map(|m| m.total_error_pct)
    };
    let range_of = |r: &EvalRow| match (&r.seeds, &r.metrics) {
        (Some(s), Some(_)) => Some((s.min.total_error_pct, s.max.total_error_pct)),
        (None, Some(m)) => Some((m.total_error_pct, m.total_error_pct)),
        _ => None,
    };
    nominal
        .rows
        .iter()
        .filter(|r| {
            r.segment == Segment::All && matches!(r.method, Method::Network | Method::Baseline)
        })
        .map(|r| DegradationRow {
            estimator: r.estimator.clone(),
            method: r.method,
            nominal: r.metrics.as_ref().map(|m| m.total_error_pct),
            tests: tests
                .iter()
                .map(|t| pick(t, &r.estimator, r.method))
                .collect(),
            nominal_range: range_of(r),
            test_ranges: tests
                .iter()
                .map(|t| find(t, &r.estimator, r.method).and_then(|x| range_of(&x)))
                .collect(),
        })
        .collect()
}
