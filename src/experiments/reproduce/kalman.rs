//! The report's "network vs formula vs Kalman filter" section: the single-track Kalman filters
//! ([`crate::experiments::kalman`]) tuned on the training logs and judged on every test
//! condition, beside the networks and the formulas; `kalman.csv` and `kalman.json`.

use super::stages::{Logs, Robustness, Tests};
use super::ReproduceError;
use crate::data::dataset::LabelledLog;
use crate::estimators::evaluate::EvalTable;
use crate::estimators::spec::EstimatorSpec;
use crate::experiments::evaluation::num;
use crate::experiments::kalman::{self, KalmanFilters};
use crate::experiments::report::Document;
use crate::experiments::study::{self, Run, DLC};
use crate::fsio;
use crate::vehicle::VehicleParams;
use std::path::{Path, PathBuf};

/// Tunes the filters on the training logs, judges them on the double lane change, the cease
/// manoeuvre and every condition, writes `kalman.csv` and `kalman.json` into `out` and adds the
/// section to `doc`. Estimators not in `specs` are left out.
pub(super) fn section(
    doc: &mut Document,
    car: &VehicleParams,
    specs: &[EstimatorSpec],
    (logs, tests, robust): (&Logs, &Tests, &Robustness),
    out: &Path,
    files: &mut Vec<PathBuf>,
) -> Result<(), ReproduceError> {
    let train = study::labelled(&logs.train);
    let mut named: Vec<(String, &Run, &EvalTable)> = vec![
        ("double lane change".into(), &logs.dlc, &tests.dlc.table),
        ("cease".into(), &logs.cease, &tests.cease.table),
    ];
    for ((c, run), (_, eval)) in logs.conditions.iter().zip(&robust.conditions) {
        named.push((format!("{DLC} ({})", c.name), run, &eval.table));
    }
    let tested: Vec<(&str, LabelledLog<'_>, &EvalTable)> = named
        .iter()
        .map(|(n, r, t)| (n.as_str(), r.labelled(), *t))
        .collect();
    let (filters, rows) = kalman::kalman_comparison(&train, car, specs, &tested)
        .map_err(|e| ReproduceError::Kalman(e.to_string()))?;
    if rows.is_empty() {
        return Ok(());
    }
    let csv = out.join("kalman.csv");
    fsio::atomic_write_bytes(&csv, kalman::comparison_csv(&rows).to_csv().as_bytes())?;
    files.push(csv);
    let json = out.join("kalman.json");
    let text = serde_json::to_string_pretty(&serde_json::json!({
        "filters": &filters,
        "rows": &rows,
    }))
    .expect("the rows serialise");
    fsio::atomic_write_bytes(&json, text.as_bytes())?;
    files.push(json);

    doc.section("Second baseline: a Kalman filter on the single-track model");
    doc.paragraph(describe(&filters));
    doc.table(
        "Table 6: network against formula and Kalman filter, total error ||e - y|| / ||y|| in % on each test condition (the estimator's own samples, as in Table 5). Formulas and filter keep the nominal car's parameters on every condition; `lowest` names the smallest of the three.",
        kalman::comparison_table(&rows, num),
    );
    Ok(())
}

/// What was fitted, in words.
fn describe(f: &KalmanFilters) -> String {
    let w = &f.wheel_speeds;
    let p = &w.params;
    let n = |v: f64| num(v);
    let smallest = f
        .gyro
        .report
        .grid
        .iter()
        .map(|p| p.noise.r_yaw)
        .fold(f64::INFINITY, f64::min);
    let edge = if f.gyro.params.noise.r_yaw == smallest {
        "; r_yaw is the grid's smallest: on the training logs the gyro is best trusted fully"
    } else {
        ""
    };
    format!(
        "The vehicle-dynamics engineer's standard estimator of sideslip and lateral forces: an extended Kalman filter on the single-track model (state: lateral velocity and yaw rate; cubic axle tires; measurements: the lateral accelerometer and a yaw rate), run causally sample by sample (src/estimators/kalman.rs). The car's documented data are known (mass {} kg, yaw inertia {} kg m^2, axle distances, steering ratio {}); everything else is fitted on the training manoeuvres only, never on a test: by least squares the axle tires (front C = {} N/rad, E = {} N/rad^3, residual {} %; rear C = {} N/rad, E = {} N/rad^3, residual {} %, on {} samples), the accelerometer's gain over the road-plane acceleration ({}), the wheel-speed yaw rate (r cos(delta) = {} (omega_FR - omega_FL) + ({}) v_x a_y) and how each axle's force divides between its wheels (the share of the load transfer, front {} and rear {}, and the toe force, front {} N and rear {} N); and the noise levels by a grid of {} points scored on the training logs. Two filters read the sensors the networks read: one the front wheel speeds for its yaw rate (no gyro; judged on the yaw rate and the lateral forces), chosen q_vy = {}, q_r = {}, r_yaw = {} (training score {} %); one the gyro (judged on the sideslip, as the sideslip network reads the gyro), chosen q_vy = {}, q_r = {}, r_yaw = {} (training score {} %{}). kalman.csv has every metric of Table 6, kalman.json the fitted parameters, the scored grid and the rows.",
        n(p.car.mass),
        n(p.car.yaw_inertia),
        n(p.car.steering_ratio),
        n(p.front.stiffness),
        n(p.front.cubic),
        n(w.report.front_residual_pct),
        n(p.rear.stiffness),
        n(p.rear.cubic),
        n(w.report.rear_residual_pct),
        w.report.tire_samples,
        n(p.ay_gain),
        n(w.wheel_yaw.a_diff),
        n(w.wheel_yaw.a_load),
        n(w.splits[0].load_share),
        n(w.splits[1].load_share),
        n(w.splits[0].toe_force),
        n(w.splits[1].toe_force),
        w.report.grid.len(),
        n(p.noise.q_vy),
        n(p.noise.q_r),
        n(p.noise.r_yaw),
        n(w.report.score),
        n(f.gyro.params.noise.q_vy),
        n(f.gyro.params.noise.q_r),
        n(f.gyro.params.noise.r_yaw),
        n(f.gyro.report.score),
        edge,
    )
}
