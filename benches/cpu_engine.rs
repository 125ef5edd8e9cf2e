//! CPU engine benchmarks on the peers' exact problem (shared/peers/common.py: their data and
//! starting weights, loaded from `target/peers-problem/`, see `benches/common/peers_problem.rs`):
//! one loss-and-gradient evaluation (and a loss-only one) for the peers' three cases, and the
//! whole 60-network scan trained for 500 iterations.
//!
//! ```text
//! python3 scripts/peers_problem.py --peers ../shared/peers      # once: writes the problem
//! cargo bench --no-default-features --bench cpu_engine [-- gradient|scan]
//! ```
//!
//! Each case also prints its mean wall time, the process CPU time per run (Linux,
//! `/proc/self/stat`; on a shared machine wall time includes waiting for a core) and GFLOP/s by
//! `Layout::flops_per_sample_gradient` (the peers' count, `4IH + 9H + 5` plus `H` tanh); the
//! scan prints its final losses in the peers' units (`0.5 mean r^2`).

#[path = "common/peers_problem.rs"]
mod peers_problem;

use peers_problem::{peers_loss, PeersProblem, CASES, SAMPLES as N, SCAN_HIDDEN, SCAN_INPUTS};

use criterion::{criterion_group, criterion_main, Criterion};
use std::time::{Duration, Instant};
use vestim::engine::cpu::CpuEngine;
use vestim::engine::{GradientEngine, Request};
use vestim::nn::Layout;
use vestim::optim::train::{train, TrainJob, TrainSettings};

/// The peers' problem, or a clear stop naming the command that writes it.
fn peers() -> PeersProblem {
    PeersProblem::open().unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(2)
    })
}

/// User plus system CPU seconds of this process so far (0 where `/proc` is missing).
fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    // Fields after the parenthesised command name; utime and stime are the 12th and 13th.
    let rest = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11).and_then(|v| v.parse().ok()).unwrap_or(0.0)
        + f.get(12).and_then(|v| v.parse().ok()).unwrap_or(0.0);
    ticks / 100.0
}

/// Times `iters` runs of `run`, prints wall, CPU and GFLOP/s (`flops` per run) once per
/// criterion sample batch of at least `min_print` seconds, and returns the wall time.
fn timed(name: &str, iters: u64, flops: f64, mut run: impl FnMut()) -> Duration {
    let c0 = cpu_seconds();
    let t0 = Instant::now();
    for _ in 0..iters {
        run();
    }
    let wall = t0.elapsed();
    let cpu = cpu_seconds() - c0;
    let per = wall.as_secs_f64() / iters as f64;
    if wall.as_secs_f64() > 0.5 {
        println!(
            "{name}: {:.1} us wall per run, {:.1} us CPU per run, {:.1} GFLOP/s (peers' flop count)",
            per * 1e6,
            cpu / iters as f64 * 1e6,
            flops / per / 1e9
        );
    }
    wall
}

fn gradient(c: &mut Criterion) {
    let mut group = c.benchmark_group("gradient");
    group.measurement_time(Duration::from_secs(4));
    let peers = peers();
    for (ni, nh, n) in CASES {
        let mut engine = CpuEngine::new();
        let id = engine.add_samples(&peers.samples(ni, n).unwrap()).unwrap();
        let layout = Layout::new(ni, nh).unwrap();
        let p = peers.start(&layout).unwrap();
        peers.check_start(&mut engine, id, n, layout, &p).unwrap();
        let flops = (layout.flops_per_sample_gradient() * N) as f64;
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
            group.bench_function(&name, |b| {
                b.iter_custom(|iters| {
                    timed(&name, iters, flops, || {
                        std::hint::black_box(engine.evaluate(&req).unwrap());
                    })
                })
            });
        }
    }
    group.finish();
}

fn scan(c: &mut Criterion) {
    let settings = TrainSettings::default()
        .with_epochs(500)
        .with_min_grad(0.0)
        .unwrap();
    let peers = peers();
    let mut engine = CpuEngine::new();
    let id = engine
        .add_samples(&peers.samples(SCAN_INPUTS, N).unwrap())
        .unwrap();
    let jobs: Vec<TrainJob> = SCAN_HIDDEN
        .map(|h| {
            let layout = Layout::new(SCAN_INPUTS, h).unwrap();
            let params = peers.start(&layout).unwrap();
            peers
                .check_start(&mut engine, id, N, layout, &params)
                .unwrap();
            TrainJob {
                layout,
                params,
                train: id,
                validation: None,
            }
        })
        .collect();
    let mut group = c.benchmark_group("scan");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(30));
    group.bench_function("I2_H1-60_500_iterations", |b| {
        b.iter_custom(|iters| {
            let c0 = cpu_seconds();
            let t0 = Instant::now();
            let mut results = Vec::new();
            for _ in 0..iters {
                results = train(&mut engine, jobs.clone(), &settings, &mut |_| {}).unwrap();
            }
            let wall = t0.elapsed();
            let per = wall.as_secs_f64() / iters as f64;
            // The work of one scan: every network's evaluations times its flops.
            let flops: f64 = results
                .iter()
                .zip(&jobs)
                .map(|(r, j)| (r.evaluations * j.layout.flops_per_sample_gradient() * N) as f64)
                .sum();
            let evaluations: usize = results.iter().map(|r| r.evaluations).sum();
            let rounds = results.iter().map(|r| r.evaluations).max().unwrap_or(0);
            let mut losses: Vec<f64> = results
                .iter()
                .map(|r| peers_loss(r.loss[r.epochs]))
                .collect();
            let at = |h: usize| losses[h - 1];
            let (l1, l10, l30, l60) = (at(1), at(10), at(30), at(60));
            losses.sort_by(f64::total_cmp);
            println!(
                "scan: {per:.2} s wall, {:.2} s CPU per scan; {evaluations} network evaluations in {rounds} rounds, \
                 {:.1} GFLOP, {:.1} GFLOP/s (peers' flop count); final loss (0.5 mean r^2) H=1 {l1:.3e}, \
                 H=10 {l10:.3e}, H=30 {l30:.3e}, H=60 {l60:.3e}, median {:.3e}, best {:.3e}",
                (cpu_seconds() - c0) / iters as f64,
                flops / 1e9,
                flops / per / 1e9,
                losses[losses.len() / 2],
                losses[0]
            );
            wall
        })
    });
    group.finish();
}

criterion_group!(benches, gradient, scan);
criterion_main!(benches);
