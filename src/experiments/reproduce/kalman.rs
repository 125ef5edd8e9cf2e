//! The report's "network vs formula vs Kalman filter" section: the single-track Kalman filters
//! ([`crate::experiments::kalman`]) tuned on the training logs and judged on every test
//! condition, beside the networks and the formulas; `kalman.csv` and `kalman.json`.

use super::stages::{Logs, Robustness, Tests};
use super::ReproduceError;
use crate::estimators::spec::{CatalogueConfig, EstimatorSpec};
use crate::experiments::evaluation::num;
use crate::experiments::kalman::{self, ComparisonRow, KalmanFilters};
use crate::experiments::report::Document;
use crate::experiments::study::{self, DLC};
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
    let err = |e: kalman::KalmanStudyError| ReproduceError::Kalman(e.to_string());
    let train = study::labelled(&logs.train);
    let filters = kalman::fit_filters(&train, car, &CatalogueConfig::default()).map_err(err)?;
    let mut tests_named = vec![
        ("double lane change".to_string(), &logs.dlc, &tests.dlc),
        ("cease".to_string(), &logs.cease, &tests.cease),
    ];
    for ((c, run), (_, eval)) in logs.conditions.iter().zip(&robust.conditions) {
        tests_named.push((format!("{DLC} ({})", c.name), run, eval));
    }
    let mut rows: Vec<ComparisonRow> = Vec::new();
    for (name, run, eval) in &tests_named {
        let k = kalman::evaluate_kalman(&filters, specs, run.labelled()).map_err(err)?;
        rows.extend(kalman::compare(name, &eval.table, &k));
    }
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
    format!(
        "The vehicle-dynamics engineer's standard estimator of sideslip and lateral forces: an extended Kalman filter on the single-track model (state: lateral velocity and yaw rate; cubic axle tires; measurements: the lateral accelerometer and a yaw rate), run causally sample by sample (src/estimators/kalman.rs). The car's documented data are known (mass {} kg, yaw inertia {} kg m^2, axle distances, steering ratio {}); everything else is fitted on the training manoeuvres only, never on a test: by least squares the axle tires (front C = {} N/rad, E = {} N/rad^3, residual {} %; rear C = {} N/rad, E = {} N/rad^3, residual {} %, on {} samples), the accelerometer's gain over the road-plane acceleration ({}), the wheel-speed yaw rate (r cos(delta) = {} (omega_FR - omega_FL) + {} v_x a_y) and how each axle's force divides between its wheels (the share of the load transfer, front {} and rear {}, and the toe force, front {} N and rear {} N); and the noise levels by a grid of {} points scored on the training logs. Two filters read the sensors the networks read: one the front wheel speeds for its yaw rate (no gyro; judged on the yaw rate and the lateral forces), chosen q_vy = {}, q_r = {}, r_yaw = {} (training score {} %); one the gyro (judged on the sideslip, as the sideslip network reads the gyro), chosen q_vy = {}, q_r = {}, r_yaw = {} (training score {} %).",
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
    )
}
