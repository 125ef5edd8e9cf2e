//! Calibration, detection and isolation end to end on short simulated logs, with a cheaply
//! trained yaw-rate network (the only network the residuals read).

use std::sync::OnceLock;
use vestim::data::dataset::LabelledLog;
use vestim::diagnose::calibrate::{self, Calibration, CalibrationConfig};
use vestim::diagnose::campaign::{self, CampaignConfig};
use vestim::diagnose::residual::{Geometry, Signals, SENSOR_NOISE};
use vestim::diagnose::{Fault, FaultKind, ResidualSet, Sensor};
use vestim::engine::cpu::CpuEngine;
use vestim::estimators::integrated::IntegratedModel;
use vestim::estimators::spec::{catalogue, CatalogueConfig};
use vestim::estimators::train::{train_estimators, TrainConfig};
use vestim::experiments::diagnosis::calibration_logs;
use vestim::log::channels::Wheel;
use vestim::sim::{simulate, Manoeuvre};
use vestim::vehicle::VehicleParams;

pub(crate) struct Setup {
    pub(crate) model: IntegratedModel,
    pub(crate) logs: Vec<(String, Signals)>,
    pub(crate) network: Calibration,
    physics: Calibration,
}

/// The yaw-rate estimator alone, trained as `cfg` says on the built-in car's slalom and
/// velocity profile.
pub(super) fn yaw_model(cfg: TrainConfig) -> IntegratedModel {
    let car = VehicleParams::e30_325i();
    let sim = |m: &str| simulate(&car, &Manoeuvre::builtin(m).unwrap(), &mut |_| {}).unwrap();
    let (sl, vp) = (sim("slalom"), sim("velocity_profile"));
    let specs: Vec<_> = catalogue(&CatalogueConfig::default())
        .into_iter()
        .filter(|s| s.name == "yaw_rate")
        .collect();
    let logs = [
        LabelledLog {
            label: "slalom",
            log: &sl,
        },
        LabelledLog {
            label: "velocity_profile",
            log: &vp,
        },
    ];
    train_estimators(&specs, &logs, &cfg, &mut CpuEngine::new(), &mut |_| {}).unwrap()
}

pub(crate) fn setup() -> &'static Setup {
    static S: OnceLock<Setup> = OnceLock::new();
    S.get_or_init(|| {
        let car = VehicleParams::e30_325i();
        let model = yaw_model(TrainConfig {
            epochs: 150,
            restarts: 2,
            ..TrainConfig::new(5)
        });
        let cal_logs = calibration_logs(&car).unwrap();
        let cc = CalibrationConfig {
            seed: 3,
            ..CalibrationConfig::default()
        };
        let g = Geometry::from(&car);
        let network =
            calibrate::calibrate(ResidualSet::Network, Some(&model), g, &cal_logs, &cc).unwrap();
        let physics = calibrate::calibrate(ResidualSet::Physics, None, g, &cal_logs, &cc).unwrap();
        Setup {
            model,
            logs: cal_logs,
            network,
            physics,
        }
    })
}

/// A fresh noise draw (not one of the calibration's) of calibration log `i`.
fn noisy(i: usize, seed: u64) -> Signals {
    let mut s = setup().logs[i].1.clone();
    s.add_noise(&SENSOR_NOISE, seed);
    s
}

fn fault(sensor: Sensor, kind: FaultKind, size: Option<f64>, onset: f64) -> Fault {
    Fault {
        sensor,
        kind,
        onset,
        duration: Some(3.0),
        size,
        rate: 2.0,
        seed: 1,
    }
}

#[test]
fn a_fault_free_log_raises_no_alarm_at_the_calibrated_threshold() {
    let s = setup();
    for (cal, model) in [(&s.network, Some(&s.model)), (&s.physics, None)] {
        for i in 0..2 {
            let d = calibrate::diagnose(cal, model, &noisy(i, 1234 + i as u64), 1.0).unwrap();
            assert!(
                d.alarms.is_empty(),
                "{} set, {}: {:?}",
                cal.set.name(),
                s.logs[i].0,
                d.alarms
            );
            // The threshold is not loose beyond use: at 0.02 of it (a sample 1.2 envelopes out
            // alarms) the same log alarms.
            let d = calibrate::diagnose(cal, model, &noisy(i, 1234 + i as u64), 0.02).unwrap();
            assert!(
                !d.alarms.is_empty(),
                "{} set: no alarm even at 0.02 x the threshold",
                cal.set.name()
            );
        }
    }
}

#[test]
fn a_large_gyro_bias_is_detected_and_isolated_to_the_gyro() {
    let s = setup();
    let mut sig = noisy(1, 77);
    let f = fault(
        Sensor::YawRate,
        FaultKind::Bias,
        Some(8f64.to_radians()),
        20.0,
    );
    sig.apply(&[f]);
    let d = calibrate::diagnose(&s.network, Some(&s.model), &sig, 1.0).unwrap();
    let a = d
        .alarms
        .iter()
        .find(|a| a.time >= 20.0)
        .expect("an alarm after the onset");
    assert!(
        d.alarms.iter().all(|a| a.time >= 20.0),
        "alarm before the onset: {:?}",
        d.alarms
    );
    assert!(a.time - 20.0 <= 1.0, "detected after {} s", a.time - 20.0);
    assert_eq!(a.sensor, Sensor::YawRate, "{a:?}");
    assert_eq!(a.kind, FaultKind::Bias, "{a:?}");
}

#[test]
fn a_wheel_speed_dropout_is_detected_and_isolated_to_its_wheel() {
    let s = setup();
    for (w, onset) in [(Wheel::RR, 8.0), (Wheel::FL, 12.0)] {
        let mut sig = noisy(0, 99);
        sig.apply(&[fault(Sensor::Wheel(w), FaultKind::Dropout, None, onset)]);
        for (cal, model) in [(&s.network, Some(&s.model)), (&s.physics, None)] {
            let d = calibrate::diagnose(cal, model, &sig, 1.0).unwrap();
            let a = &d.alarms[0];
            assert!(
                a.time >= onset && a.time - onset <= 0.2,
                "{w:?} {}: {a:?}",
                cal.set.name()
            );
            assert_eq!(a.sensor, Sensor::Wheel(w), "{}: {a:?}", cal.set.name());
            assert_eq!(a.kind, FaultKind::Dropout);
        }
    }
}

#[test]
fn the_campaign_is_deterministic_per_seed() {
    let s = setup();
    // A short test log: the first 12 s of the double lane change.
    let car = VehicleParams::e30_325i();
    let log = simulate(
        &car,
        &Manoeuvre::builtin("double_lane_change").unwrap(),
        &mut |_| {},
    )
    .unwrap();
    let log = log.slice(0..1200);
    let logs = vec![(
        "dlc 12 s".to_string(),
        Signals::from_log(&log, "dlc").unwrap(),
    )];
    let cfg = |seed| CampaignConfig {
        sensors: vec![Sensor::YawRate, Sensor::Wheel(Wheel::RL)],
        kinds: vec![FaultKind::Bias, FaultKind::Noise, FaultKind::Dropout],
        fault_free_draws: 2,
        threshold_scales: vec![0.5, 1.0, 2.0],
        ..CampaignConfig::quick(seed)
    };
    let run = |seed| {
        campaign::run(
            &cfg(seed),
            Some(&s.model),
            &[&s.network, &s.physics],
            &logs,
            &mut |_, _| {},
        )
        .unwrap()
    };
    let (a, b, c) = (run(4), run(4), run(5));
    assert_eq!(a, b);
    assert_ne!(a, c, "another seed draws other noise and onsets");
    assert_eq!(a.summary(), b.summary());
    // 2 sets x (gyro: bias 6 sizes + noise 3 + dropout 1; wheel: 3 + 3 + 1).
    assert_eq!(a.cases.len(), 2 * (10 + 7));
    // The dropout is found in every run, at once, on its wheel.
    for c in a
        .cases
        .iter()
        .filter(|c| c.fault.kind == FaultKind::Dropout && c.fault.sensor != Sensor::YawRate)
    {
        assert!(
            c.delay.is_some_and(|d| d <= 0.2) && c.isolated == Some(c.fault.sensor),
            "{c:?}"
        );
    }
    // Per threshold scale: at the calibrated one (1) the smallest detectable sizes and the
    // false alarms are the campaign's own.
    for set in [ResidualSet::Network, ResidualSet::Physics] {
        for (sensor, kind) in [
            (Sensor::YawRate, FaultKind::Bias),
            (Sensor::YawRate, FaultKind::Noise),
            (Sensor::Wheel(Wheel::RL), FaultKind::Bias),
        ] {
            let by = a.smallest_detectable_by_scale(set, sensor, kind, 0.95);
            let scales: Vec<f64> = by.iter().map(|b| b.0).collect();
            assert_eq!(scales, [0.5, 1.0, 2.0]);
            assert_eq!(
                by[1].2,
                a.smallest_detectable(set, sensor, kind, 0.95, None)
            );
            assert_eq!(by[1].1, a.false_alarms_per_hour(set).2);
        }
    }
}

#[test]
fn a_two_deg_per_s_gyro_bias_is_detected_within_1_s_and_isolated_to_the_gyro() {
    // The target size, on a fresh noise draw of the velocity profile's calm driving:
    // below the raw yaw residual's envelope, found by yaw_mean (the moving-window mean).
    let s = setup();
    for (cal, model) in [(&s.network, Some(&s.model)), (&s.physics, None)] {
        let mut sig = noisy(1, 4242);
        let onset = 20.0;
        sig.apply(&[fault(
            Sensor::YawRate,
            FaultKind::Bias,
            Some(2f64.to_radians()),
            onset,
        )]);
        let d = calibrate::diagnose(cal, model, &sig, 1.0).unwrap();
        assert!(
            d.alarms.iter().all(|a| a.time >= onset),
            "{}: alarm before the onset: {:?}",
            cal.set.name(),
            d.alarms
        );
        let a = d
            .alarms
            .iter()
            .find(|a| a.time >= onset)
            .unwrap_or_else(|| panic!("{}: no alarm", cal.set.name()));
        assert!(a.time - onset <= 1.0, "{}: {a:?}", cal.set.name());
        assert_eq!(a.sensor, Sensor::YawRate, "{}: {a:?}", cal.set.name());
        // Without yaw_mean's own test (its threshold out of reach) the raw residuals miss it
        // within the second: the moving mean is what finds it.
        let mut blind = cal.clone();
        blind.thresholds[vestim::diagnose::residual::YAW_MEAN] = f64::INFINITY;
        let d = calibrate::diagnose(&blind, model, &sig, 1.0).unwrap();
        assert!(
            d.alarms
                .iter()
                .all(|a| a.time < onset || a.time - onset > 1.0 || a.residual != "yaw"),
            "{}: the raw yaw residual alone found it: {:?}",
            cal.set.name(),
            d.alarms
        );
    }
}

#[test]
fn braking_in_a_curve_lies_outside_the_calibrations_operating_envelope() {
    // The cease manoeuvre brakes at about 4 m/s^2 in a 4 m/s^2 curve from 26 s on; the
    // training logs brake only straight and corner only at constant speed.
    let s = setup();
    let car = VehicleParams::e30_325i();
    let log = simulate(&car, &Manoeuvre::builtin("cease").unwrap(), &mut |_| {}).unwrap();
    let mut sig = Signals::from_log(&log, "cease").unwrap();
    sig.add_noise(&SENSOR_NOISE, 5);
    // Samples not tested for another reason: below the speed at which nothing is tested, and
    // the hold after it (the start from rest, the stop).
    let slow = |sig: &Signals| {
        let mut left = 0usize;
        sig.vx
            .iter()
            .map(|v| {
                if v.abs() < vestim::diagnose::residual::MIN_TEST_SPEED {
                    left = 51;
                }
                let s = left > 0;
                left = left.saturating_sub(1);
                s
            })
            .collect::<Vec<bool>>()
    };
    let slow_cease = slow(&sig);
    for (cal, model) in [(&s.network, Some(&s.model)), (&s.physics, None)] {
        let r = cal.residuals(model, &sig).unwrap();
        let unseen_at = |a: f64, b: f64| {
            sig.t
                .iter()
                .zip(&r.unseen)
                .zip(&slow_cease)
                .filter(|((t, u), slow)| **t >= a && **t < b && **u && !**slow)
                .count()
        };
        assert!(unseen_at(26.2, 27.0) > 70, "{}", cal.set.name());
        assert_eq!(unseen_at(0.0, 25.9), 0, "{}", cal.set.name());
        // Every calibration log (a fresh noise draw) lies inside, where it is not slow.
        for i in 0..2 {
            let sig = noisy(i, 31 + i as u64);
            let r = cal.residuals(model, &sig).unwrap();
            let slow = slow(&sig);
            assert!(
                r.unseen.iter().zip(&slow).all(|(u, s)| !u || *s),
                "{} {}",
                cal.set.name(),
                i
            );
        }
    }
}

#[test]
fn parking_at_full_lock_is_not_tested_and_raises_no_alarm() {
    // The built-in full-lock manoeuvre: the wheel turned to its stop at a standstill, then
    // driven at walking pace (at most 3 m/s). The wheel-speed relations do not hold with the
    // front wheels at 30 degrees and more, and no calibration log drives there: below
    // MIN_TEST_SPEED nothing is tested (it raised a steering fault at 0.69 s, then a gyro gain).
    let s = setup();
    let car = VehicleParams::e30_325i();
    let log = simulate(&car, &Manoeuvre::builtin("full_lock").unwrap(), &mut |_| {}).unwrap();
    let mut sig = Signals::from_log(&log, "full_lock").unwrap();
    assert!(sig
        .vx
        .iter()
        .all(|v| v.abs() < vestim::diagnose::residual::MIN_TEST_SPEED));
    sig.add_noise(&SENSOR_NOISE, 5);
    for (cal, model) in [(&s.network, Some(&s.model)), (&s.physics, None)] {
        let d = calibrate::diagnose(cal, model, &sig, 1.0).unwrap();
        assert!(d.alarms.is_empty(), "{}: {:?}", cal.set.name(), d.alarms);
        assert!(d.z.iter().all(|z| z.iter().all(|v| *v == 0.0)));
    }
}
