//! Diagnosis speed: one log through the residuals (yaw-rate network included), the CUSUMs and
//! the isolation, on one thread.
//!
//! `cargo bench --no-default-features --bench diagnose`. The real-time factor is the log's
//! duration over the time per iteration; it is also printed once. The yaw-rate network is
//! trained briefly here (its size, 37 hidden units and 3 restarts as an ensemble, is what
//! counts, not its accuracy).

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use std::time::Instant;
use vestim::data::dataset::LabelledLog;
use vestim::diagnose::calibrate;
use vestim::diagnose::residual::{Signals, SENSOR_NOISE};
use vestim::diagnose::{Fault, FaultKind, ResidualSet, Sensor};
use vestim::engine::cpu::CpuEngine;
use vestim::estimators::spec::{catalogue, CatalogueConfig};
use vestim::estimators::train::{train_estimators, TrainConfig};
use vestim::experiments::diagnosis::calibrate_builtin;
use vestim::sim::{simulate, Manoeuvre};
use vestim::vehicle::VehicleParams;

fn bench(c: &mut Criterion) {
    let car = VehicleParams::e30_325i();
    let sim = |m: &str| simulate(&car, &Manoeuvre::builtin(m).unwrap(), &mut |_| {}).unwrap();
    let (sl, vp, dlc) = (
        sim("slalom"),
        sim("velocity_profile"),
        sim("double_lane_change"),
    );
    let specs: Vec<_> = catalogue(&CatalogueConfig::default())
        .into_iter()
        .filter(|s| s.name == "yaw_rate")
        .collect();
    let cfg = TrainConfig {
        epochs: 50,
        restarts: 3,
        ..TrainConfig::new(1)
    };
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
    let model = train_estimators(&specs, &logs, &cfg, &mut CpuEngine::new(), &mut |_| {}).unwrap();
    let network = calibrate_builtin(ResidualSet::Network, Some(&model), 1).unwrap();
    let physics = calibrate_builtin(ResidualSet::Physics, None, 1).unwrap();
    let mut s = Signals::from_log(&dlc, "dlc").unwrap();
    s.add_noise(&SENSOR_NOISE, 1);
    s.apply(&[Fault {
        sensor: Sensor::YawRate,
        kind: FaultKind::Bias,
        onset: 5.0,
        duration: Some(5.0),
        size: Some(4f64.to_radians()),
        rate: 0.0,
        seed: 0,
    }]);
    let seconds = s.t[s.len() - 1] - s.t[0];
    let t0 = Instant::now();
    let n = 20;
    for _ in 0..n {
        black_box(calibrate::diagnose(&network, Some(&model), &s, 1.0).unwrap());
    }
    let per = t0.elapsed().as_secs_f64() / n as f64;
    eprintln!(
        "diagnose: {seconds:.1} s log in {:.3} ms = {:.0}x real time (network residuals, one thread)",
        per * 1e3,
        seconds / per
    );
    c.bench_function(
        "diagnose 23 s double lane change (network residuals)",
        |b| b.iter(|| calibrate::diagnose(&network, Some(&model), black_box(&s), 1.0).unwrap()),
    );
    c.bench_function(
        "diagnose 23 s double lane change (physics residuals)",
        |b| b.iter(|| calibrate::diagnose(&physics, None, black_box(&s), 1.0).unwrap()),
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
