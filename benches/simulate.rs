//! Simulator speed: 60 s of driving at the 1 ms step, with and without the driver and the
//! 100 Hz logging, and the time to generate the paper's four manoeuvres.
//!
//! `cargo bench --no-default-features --bench simulate`. The real-time factor is simulated
//! time over wall time (60 s / the reported time per iteration); it is also printed once.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use std::time::{Duration, Instant};
use vestim::sim::{simulate, Manoeuvre};
use vestim::vehicle::{Inputs, Vehicle, VehicleParams};

/// 60 s on the 100 m circle with the speed rising: path follower, speed controller, gear
/// changes, logging every 10th step.
fn sixty_seconds() -> Manoeuvre {
    let mut m = Manoeuvre::builtin("steady_circle").unwrap();
    m.duration = Some(60.0);
    m
}

fn bench(c: &mut Criterion) {
    let car = VehicleParams::e30_325i();
    let circle = sixty_seconds();
    let four: Vec<Manoeuvre> = ["slalom", "velocity_profile", "double_lane_change", "cease"]
        .iter()
        .map(|n| Manoeuvre::builtin(n).unwrap())
        .collect();

    // One direct measurement for the log: real-time factors.
    let t0 = Instant::now();
    let log = simulate(&car, &circle, &mut |_| {}).unwrap();
    let closed = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let mut v = Vehicle::new(&car, 1.0).unwrap();
    v.set_rolling(20.0, 4);
    let inputs = Inputs {
        steering_wheel: 0.5,
        throttle: 0.3,
        gear: 4,
        clutch: 1.0,
        brake: 0.0,
    };
    for _ in 0..60_000 {
        v.step(&inputs, None);
    }
    let open = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let samples: usize = four
        .iter()
        .map(|m| simulate(&car, m, &mut |_| {}).unwrap().len())
        .sum();
    let all = t0.elapsed().as_secs_f64();
    eprintln!(
        "simulate: 60 s closed loop + logging {:.1} ms ({:.0}x real time, {} samples); vehicle model alone {:.1} ms ({:.0}x); four paper manoeuvres ({} samples, 150 s) {:.1} ms",
        closed * 1e3,
        60.0 / closed,
        log.len(),
        open * 1e3,
        60.0 / open,
        samples,
        all * 1e3
    );

    let mut g = c.benchmark_group("simulate");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(5))
        .warm_up_time(Duration::from_secs(1));
    g.bench_function("closed_loop_60s", |b| {
        b.iter(|| simulate(&car, black_box(&circle), &mut |_| {}).unwrap())
    });
    g.bench_function("vehicle_model_60s", |b| {
        b.iter(|| {
            let mut v = Vehicle::new(&car, 1.0).unwrap();
            v.set_rolling(20.0, 4);
            for _ in 0..60_000 {
                v.step(black_box(&inputs), None);
            }
            v.state().x
        })
    });
    g.bench_function("four_paper_manoeuvres", |b| {
        b.iter(|| {
            four.iter()
                .map(|m| simulate(&car, m, &mut |_| {}).unwrap().len())
                .sum::<usize>()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
