//! CPU engine benchmarks: one loss-and-gradient evaluation (and a loss-only one) for the
//! trainer issue's cases, and the whole 60-network scan trained for 500 iterations.
//!
//! `cargo bench --no-default-features --bench cpu_engine`; each case prints its GFLOP/s
//! (by `Layout::flops_per_sample_gradient`) next to criterion's timings.

#[path = "common/problem.rs"]
mod problem;

use criterion::{criterion_group, criterion_main, Criterion};
use std::time::{Duration, Instant};
use vestim::engine::cpu::CpuEngine;
use vestim::engine::{GradientEngine, Request};
use vestim::nn::Layout;
use vestim::optim::train::{train, TrainJob, TrainSettings};

const N: usize = 10_000;

fn gradient(c: &mut Criterion) {
    let mut group = c.benchmark_group("gradient");
    group.measurement_time(Duration::from_secs(4));
    for (ni, nh) in [(2, 19), (2, 40), (3, 53)] {
        let mut engine = CpuEngine::new();
        let id = engine.add_samples(&problem::samples(ni, N, 1)).unwrap();
        let layout = Layout::new(ni, nh).unwrap();
        let p = problem::start(&layout, 1);
        for gradient in [true, false] {
            let req = [Request {
                layout,
                samples: id,
                params: &p,
                gradient,
            }];
            let name = format!(
                "I{ni}_H{nh}_{}",
                if gradient { "loss_grad" } else { "loss_only" }
            );
            group.bench_function(&name, |b| b.iter(|| engine.evaluate(&req).unwrap()));
            // A separate timing for the GFLOP/s line (criterion keeps its estimates to itself).
            let reps = 200;
            let t0 = Instant::now();
            for _ in 0..reps {
                std::hint::black_box(engine.evaluate(&req).unwrap());
            }
            let dt = t0.elapsed().as_secs_f64() / reps as f64;
            let flops = (layout.flops_per_sample_gradient() * N) as f64;
            println!(
                "{name}: {:.1} us per evaluation, {:.1} GFLOP/s (gradient-flop count)",
                dt * 1e6,
                flops / dt / 1e9
            );
        }
    }
    group.finish();
}

fn scan_jobs(engine: &mut CpuEngine) -> Vec<TrainJob> {
    let id = engine.add_samples(&problem::samples(2, N, 1)).unwrap();
    (1..=60)
        .map(|h| {
            let layout = Layout::new(2, h).unwrap();
            TrainJob {
                layout,
                params: problem::start(&layout, 1),
                train: id,
                validation: None,
            }
        })
        .collect()
}

fn scan(c: &mut Criterion) {
    let settings = TrainSettings::default()
        .with_epochs(500)
        .with_min_grad(0.0)
        .unwrap();
    let mut engine = CpuEngine::new();
    let jobs = scan_jobs(&mut engine);
    let mut group = c.benchmark_group("scan");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(30));
    group.bench_function("I2_H1-60_500_iterations", |b| {
        b.iter(|| train(&mut engine, jobs.clone(), &settings, &mut |_| {}).unwrap())
    });
    group.finish();
    let t0 = Instant::now();
    let results = train(&mut engine, jobs.clone(), &settings, &mut |_| {}).unwrap();
    let dt = t0.elapsed().as_secs_f64();
    let evals: usize = results.iter().map(|r| r.evaluations).sum();
    let flops: f64 = results
        .iter()
        .zip(&jobs)
        .map(|(r, j)| (r.evaluations * j.layout.flops_per_sample_gradient() * N) as f64)
        .sum();
    let rounds = results.iter().map(|r| r.evaluations).max().unwrap_or(0);
    println!(
        "scan: {dt:.2} s, {evals} network evaluations in about {rounds} rounds, {:.1} GFLOP/s (gradient-flop count)",
        flops / dt / 1e9
    );
}

criterion_group!(benches, gradient, scan);
criterion_main!(benches);
