//! The full campaign with one candidate of the held-in tuning forced (a window of `yaw_mean`
//! in samples and an operating tolerance in m/s^2), for both residual sets: what the tests
//! would say at a choice the tuning's rule did not make.
//!
//! ```text
//! cargo run --release --example diagnose_grid -- estimators.json 25 1.0
//! ```
//!
//! Prints the false alarms (count, hours, per hour), the 2 deg/s gyro biases found within 1 s
//! and isolated to the gyro, the wheel dropouts within 0.2 s on the right wheel, the smallest
//! gyro bias detected in 95 % of runs (deg/s) and the network set's yaw, ay and yaw_mean
//! thresholds.

use vestim::diagnose::calibrate::CalibrationConfig;
use vestim::diagnose::campaign::{self, CampaignConfig};
use vestim::diagnose::residual::Geometry;
use vestim::diagnose::tune::{calibrate_tuned, TuningGrid};
use vestim::diagnose::{FaultKind, ResidualSet, Sensor};
use vestim::estimators::integrated::IntegratedModel;
use vestim::experiments::diagnosis::{calibration_logs, held_in_logs, test_logs};
use vestim::vehicle::VehicleParams;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    assert!(
        a.len() == 4,
        "usage: diagnose_grid estimators.json WINDOW TOLERANCE"
    );
    let model = IntegratedModel::from_json(&std::fs::read_to_string(&a[1]).unwrap(), "m").unwrap();
    let w: usize = a[2].parse().unwrap();
    let tol: f64 = a[3].parse().unwrap();
    let car = VehicleParams::e30_325i();
    let (fit, held, tests) = (
        calibration_logs(&car).unwrap(),
        held_in_logs(&car).unwrap(),
        test_logs(&car).unwrap(),
    );
    let grid = TuningGrid {
        windows: vec![w],
        tolerances: vec![tol],
        envelopes: vec![3.0],
        ..TuningGrid::default()
    };
    let cfg = CalibrationConfig {
        seed: 1,
        ..CalibrationConfig::default()
    };
    let g = Geometry::from(&car);
    let n = calibrate_tuned(
        ResidualSet::Network,
        Some(&model),
        g,
        &fit,
        &held,
        &cfg,
        &grid,
    )
    .unwrap();
    let p = calibrate_tuned(ResidualSet::Physics, None, g, &fit, &held, &cfg, &grid).unwrap();
    let cc = CampaignConfig::full(1);
    let c = campaign::run(&cc, Some(&model), &[&n, &p], &tests, &mut |_, _| {}).unwrap();
    let (ok, gyro) = c.gyro_bias_within_1s(ResidualSet::Network);
    let (dok, drop) = c.wheel_dropout_within_0_2s(ResidualSet::Network);
    let sd = |s| {
        c.smallest_detectable(s, Sensor::YawRate, FaultKind::Bias, 0.95, None)
            .map(|v| v.to_degrees())
    };
    println!("W={w} tol={tol}: FA net {:?} phys {:?}; gyro2 {ok}/{gyro}; dropout {dok}/{drop}; smallest net {:?} phys {:?}; thr net yaw {:.0} ay {:.0} yaw_mean {:.0}",
        c.false_alarms_per_hour(ResidualSet::Network), c.false_alarms_per_hour(ResidualSet::Physics), sd(ResidualSet::Network), sd(ResidualSet::Physics), n.thresholds[0], n.thresholds[1], n.thresholds[8]);
}
