//! The tuning on held-in logs: the thresholds are what the held-in logs need for no false
//! alarm (times the margin), the window and the tolerance are the grid's best on the held-in
//! gyro biases, and no test manoeuvre or condition is read.

use super::pipeline::setup;
use vestim::diagnose::calibrate::{self, CalibrationConfig};
use vestim::diagnose::residual::{Geometry, SENSOR_NOISE};
use vestim::diagnose::tune::{calibrate_tuned, TuningGrid};
use vestim::diagnose::ResidualSet;
use vestim::experiments::diagnosis::held_in_logs;
use vestim::experiments::study::{TEST, TRAINING};
use vestim::rng::stream_seed;
use vestim::vehicle::VehicleParams;

/// Calibration seed 3 and a 2 x 2 x 2 grid (windows, tolerances, envelope factors) with one
/// small bias size and two onsets.
fn small_tuning() -> (CalibrationConfig, TuningGrid) {
    (
        CalibrationConfig {
            seed: 3,
            ..CalibrationConfig::default()
        },
        TuningGrid {
            windows: vec![10, 50],
            tolerances: vec![0.5, 2.0],
            envelopes: vec![3.0, 1.0],
            bias_sizes: vec![0.71f64.to_radians()],
            onsets: 2,
            ..TuningGrid::default()
        },
    )
}

#[test]
fn the_tuned_calibration_raises_no_alarm_on_its_held_in_logs_and_keeps_the_grids_best() {
    let s = setup();
    let car = VehicleParams::e30_325i();
    let held = held_in_logs(&car).unwrap();
    // Neither a fit log nor a test manoeuvre or condition.
    assert!(held.len() >= 4, "{}", held.len());
    for (label, _) in &held {
        for name in TEST.iter().chain(&TRAINING) {
            assert_ne!(label, name);
        }
        assert!(!label.contains("double_lane_change") && !label.contains("cease"));
    }
    let (cfg, grid) = small_tuning();
    let g = Geometry::from(&car);
    for (set, model) in [
        (ResidualSet::Network, Some(&s.model)),
        (ResidualSet::Physics, None),
    ] {
        let cal = calibrate_tuned(set, model, g, &s.logs, &held, &cfg, &grid).unwrap();
        let t = cal.tuning.as_ref().expect("a tuning record");
        // The envelope factor widens only a network's residuals: one factor for the physics set.
        let factors = if model.is_some() { 2 } else { 1 };
        assert_eq!(t.rows.len(), 4 * factors);
        let c = t.chosen();
        assert_eq!(cal.coefficients.mean_window, c.window);
        assert_eq!(cal.config.envelope, c.envelope);
        assert!(cal.models.iter().all(|m| m.envelope == c.envelope));
        assert_eq!(cal.operating.as_ref().unwrap().tolerance, c.tolerance);
        assert_eq!(cal.config.operating_tolerance, c.tolerance);
        // Each threshold: the fit logs' one, raised to 1.5 x the held-in logs' largest statistic.
        let plain = calibrate::calibrate(
            set,
            model,
            g,
            &s.logs,
            &CalibrationConfig {
                mean_window: c.window,
                envelope: c.envelope,
                ..cfg.clone()
            },
        )
        .unwrap();
        for i in 0..cal.thresholds.len() {
            let want = plain.thresholds[i].max(cfg.margin * c.held_in_max[i]);
            assert!((cal.thresholds[i] - want).abs() <= 1e-9 * want, "{i}");
        }
        // The held-in logs are harder than the fit logs: some threshold had to rise.
        assert!(
            (0..cal.thresholds.len()).any(|i| cal.thresholds[i] > plain.thresholds[i] * 1.01),
            "{}: no threshold raised",
            set.name()
        );
        // No alarm on the held-in draws the thresholds were set on.
        for (label, sig) in &held {
            let mut n = sig.clone();
            n.add_noise(
                &SENSOR_NOISE,
                stream_seed(cfg.seed, &format!("held-in {label} 0")),
            );
            let d = calibrate::diagnose(&cal, model, &n, 1.0).unwrap();
            assert!(
                d.alarms.is_empty(),
                "{} {label}: {:?}",
                set.name(),
                d.alarms
            );
        }
        // The chosen candidate is the grid's best: no other finds more 2 deg/s biases within
        // 1 s (up to 95 %), or as many and more small ones.
        let cap = |r: &vestim::diagnose::tune::TuningRow| {
            r.target_detected
                .min((0.95 * r.target_runs as f64).ceil() as usize)
        };
        for r in &t.rows {
            assert!(
                cap(r) < cap(c) || (cap(r) == cap(c) && r.detected <= c.detected),
                "{}: {r:?} beats {c:?}",
                set.name()
            );
        }
    }
}

#[test]
fn the_gyro_sensor_kept_is_the_one_whose_tuning_finds_most_gyro_biases_on_the_held_in_logs() {
    use vestim::estimators::spec::{ArchChoice, ArchPlan};
    use vestim::estimators::train::TrainConfig;
    use vestim::experiments::diagnosis::choose_gyro_sensor_on;
    let s = setup();
    let car = VehicleParams::e30_325i();
    let held = held_in_logs(&car).unwrap();
    let (cfg, grid) = small_tuning();
    let mlp = s
        .model
        .estimators()
        .iter()
        .find(|e| e.spec.name == "yaw_rate")
        .unwrap()
        .clone();
    // Eq. 4 with the loaded radius (ay*vx), fitted by least squares on the same training runs
    // as the model's yaw-rate network: it holds at the held-in runs' other speeds.
    let m = super::pipeline::yaw_model(TrainConfig {
        arch: ArchPlan::all(ArchChoice::PhysicsSpeed),
        ..TrainConfig::new(5)
    });
    let good = m.estimators()[0].clone();
    let bad = mlp;
    let g = Geometry::from(&car);
    let (m, cal, rows, kept) = choose_gyro_sensor_on(
        &s.model,
        &[bad.clone(), good.clone()],
        g,
        &s.logs,
        &held,
        &cfg,
        &grid,
    )
    .unwrap();
    assert_eq!(rows.len(), 2);
    // The rule: most 2 deg/s biases within 1 s, then most small ones, then most tested; the
    // first on a tie.
    let key = |r: &vestim::diagnose::tune::TuningRow| (r.target_detected, r.detected, r.tested);
    let want = if key(&rows[1].row) > key(&rows[0].row) {
        1
    } else {
        0
    };
    assert_eq!(kept, want, "{rows:?}");
    // The speed structure's residual needs far lower thresholds on the held-in runs (there
    // the network errs at speeds its training never drove) and finds more small biases.
    let ym = vestim::diagnose::residual::YAW_MEAN;
    assert!(
        rows[1].row.thresholds[ym] < 0.2 * rows[0].row.thresholds[ym],
        "{rows:?}"
    );
    assert!(rows[1].row.detected > rows[0].row.detected, "{rows:?}");
    assert_eq!(
        [rows[0].candidate.as_str(), rows[1].candidate.as_str()],
        ["mlp", "physics+vx"]
    );
    // The model diagnosed holds the kept estimator, and its calibration is that candidate's.
    let yaw = m
        .estimators()
        .iter()
        .find(|e| e.spec.name == "yaw_rate")
        .unwrap();
    assert_eq!(*yaw, [&bad, &good][kept].clone());
    // Compared at the first envelope factor and one noise draw per held-in log (each draw
    // injects `onsets` biases per log), the kept one then tuned over every factor and draw.
    assert!(grid.draws > 1);
    assert!(rows.iter().all(|c| c.row.envelope == grid.envelopes[0]));
    assert!(rows
        .iter()
        .all(|c| c.row.target_runs == grid.onsets * held.len()));
    let t = cal.tuning.as_ref().unwrap();
    assert_eq!(t.rows.len(), 8);
    assert!(t
        .rows
        .iter()
        .all(|r| r.target_runs == grid.onsets * held.len() * grid.draws));
    assert!(t.rows.iter().any(|r| (r.window, r.tolerance, r.envelope)
        == (
            rows[kept].row.window,
            rows[kept].row.tolerance,
            rows[kept].row.envelope
        )));
    // At one draw the kept candidate's comparison is one of the tuning's own rows.
    let one = TuningGrid {
        draws: 1,
        ..grid.clone()
    };
    let (_, cal1, rows1, kept1) = choose_gyro_sensor_on(
        &s.model,
        &[bad.clone(), good.clone()],
        g,
        &s.logs,
        &held,
        &cfg,
        &one,
    )
    .unwrap();
    assert_eq!((kept1, &rows1), (kept, &rows));
    assert!(
        cal1.tuning.unwrap().rows.contains(&rows[kept].row),
        "{rows:?}"
    );
    // Two equal candidates: the first.
    let (_, _, _, kept) = choose_gyro_sensor_on(
        &s.model,
        &[good.clone(), good.clone()],
        g,
        &s.logs,
        &held,
        &cfg,
        &grid,
    )
    .unwrap();
    assert_eq!(kept, 0);
    // Only yaw-rate estimators can stand in for the gyro.
    let mut other = good.clone();
    other.spec.name = "beta".into();
    let e = choose_gyro_sensor_on(&s.model, &[other], g, &s.logs, &held, &cfg, &grid)
        .err()
        .unwrap();
    assert!(
        e.to_string().contains("must be a yaw-rate estimator"),
        "{e}"
    );
}
