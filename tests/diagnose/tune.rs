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
    let cfg = CalibrationConfig {
        seed: 3,
        ..CalibrationConfig::default()
    };
    let grid = TuningGrid {
        windows: vec![10, 50],
        tolerances: vec![0.5, 2.0],
        bias_sizes: vec![0.71f64.to_radians()],
        onsets: 2,
        ..TuningGrid::default()
    };
    let g = Geometry::from(&car);
    for (set, model) in [
        (ResidualSet::Network, Some(&s.model)),
        (ResidualSet::Physics, None),
    ] {
        let cal = calibrate_tuned(set, model, g, &s.logs, &held, &cfg, &grid).unwrap();
        let t = cal.tuning.as_ref().expect("a tuning record");
        assert_eq!(t.rows.len(), 4);
        let c = t.chosen();
        assert_eq!(cal.coefficients.mean_window, c.window);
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
