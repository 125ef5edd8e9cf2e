//! One gradient round of the GPU engine on the peers' benchmark problem, next to the CPU
//! engine in the same run.
//!
//! Problem: the peers' exact data and starting weights (shared/peers/common.py, loaded from
//! `target/peers-problem/` or `$VESTIM_PEERS_PROBLEM`, written by `scripts/peers_problem.py`;
//! see `benches/common/peers_problem.rs`): N = 10000 samples, x uniform in [-1, 1]^I,
//! y = sin(2 x0) cos(x1) + 0.3 x0 x1. Cases:
//! * `scan60`: the hidden-size scan, I = 2, H = 1..60, N = 10000 (60 networks per round), each
//!   from the peers' start;
//! * `scan300`: the same 60 networks five times (300 per round; the peers define one start per
//!   hidden size, so the five copies start alike);
//! * `wide`: large networks, I = 8, H = 256, N = 10000 (256 networks on a hardware GPU, 16 on
//!   a software adapter), for the fraction of peak. The peers define nothing this wide: its
//!   data are x uniform in [-1, 1]^8 with the same target (of x0, x1) from vestim's generator,
//!   and its starts U(-1, 1) (output weights U(-1, 1) / sqrt(H)).
//!
//! Flops are the peers' count (`Layout::flops_per_sample_gradient`, `4IH + 9H + 5` plus `H`
//! tanh). Two modes:
//! * `cargo bench --bench gpu_engine` runs criterion on `scan60` and `scan300` (GPU and CPU);
//!   throughput is reported in flops, so criterion's "Gelem/s" reads as GFLOP/s.
//! * `cargo bench --bench gpu_engine -- --table` (what `scripts/gpu_bench.sh` runs) checks the
//!   GPU against the CPU engine on every case, times a few rounds of each and prints a table.

#[path = "../tests/common/problem.rs"]
mod problem;

#[path = "common/peers_problem.rs"]
mod peers_problem;

use peers_problem::PeersProblem;
use std::sync::Arc;
use std::time::Instant;

use criterion::{BenchmarkId, Criterion, Throughput};
use vestim::engine::cpu::CpuEngine;
use vestim::engine::GpuEngine;
use vestim::engine::{Evaluation, GradientEngine, Request, Samples, SamplesId};
use vestim::gpu::{AdapterClass, GpuInstance, Want};
use vestim::nn::Layout;
use vestim::rng::Rng;

/// One benchmark case: a batch of networks on one sample set.
struct Case {
    name: &'static str,
    inputs: usize,
    n: usize,
    layouts: Vec<Layout>,
}

impl Case {
    fn scan(restarts: usize) -> Self {
        Self {
            name: if restarts == 1 { "scan60" } else { "scan300" },
            inputs: 2,
            n: 10_000,
            layouts: (0..restarts)
                .flat_map(|_| (1..=60).map(|h| Layout::new(2, h).unwrap()))
                .collect(),
        }
    }

    fn wide(networks: usize) -> Self {
        Self {
            name: "wide",
            inputs: 8,
            n: 10_000,
            layouts: vec![Layout::new(8, 256).unwrap(); networks],
        }
    }

    /// Whether the peers define this case's data and starts (I = 2 and hidden sizes of the scan).
    fn is_peers(&self) -> bool {
        self.name.starts_with("scan")
    }

    /// The benchmark problem's samples: the peers' for the scans, vestim's generator (`seed`)
    /// for `wide`.
    fn samples(&self, peers: &PeersProblem, seed: u64) -> Samples {
        if self.is_peers() {
            return peers
                .samples(self.inputs, self.n)
                .unwrap_or_else(|e| fail(e));
        }
        let mut rng = Rng::seed_from_u64(seed);
        let x: Vec<f64> = (0..self.n * self.inputs)
            .map(|_| rng.uniform(-1.0, 1.0))
            .collect();
        let y = x.chunks(self.inputs).map(problem::target).collect();
        Samples::new(self.inputs, x, y).unwrap()
    }

    /// A starting point per network: the peers' for the scans; for `wide` first layer
    /// U(-1, 1) (inputs are in [-1, 1]), output weights U(-1, 1) / sqrt(H).
    fn params(&self, peers: &PeersProblem, seed: u64) -> Vec<Vec<f64>> {
        if self.is_peers() {
            return self
                .layouts
                .iter()
                .map(|l| peers.start(l).unwrap_or_else(|e| fail(e)))
                .collect();
        }
        let mut rng = Rng::seed_from_u64(seed);
        self.layouts
            .iter()
            .map(|l| {
                let s2 = 1.0 / (l.hidden as f64).sqrt();
                (0..l.len())
                    .map(|k| {
                        let s = if k >= l.w2() && k < l.b2() { s2 } else { 1.0 };
                        rng.uniform(-s, s)
                    })
                    .collect()
            })
            .collect()
    }

    /// Flops of one gradient round.
    fn flops(&self) -> f64 {
        self.layouts
            .iter()
            .map(|l| (l.flops_per_sample_gradient() * self.n) as f64)
            .sum()
    }
}

/// Stops the bench with the loader's message (it names the command that writes the problem).
fn fail(e: peers_problem::ProblemError) -> ! {
    eprintln!("error: {e}");
    std::process::exit(2)
}

fn requests<'a>(case: &Case, id: SamplesId, params: &'a [Vec<f64>]) -> Vec<Request<'a>> {
    case.layouts
        .iter()
        .zip(params)
        .map(|(&layout, p)| Request {
            layout,
            samples: id,
            params: p,
            gradient: true,
        })
        .collect()
}

fn gpu_engine() -> Option<GpuEngine> {
    match GpuInstance::new().open(Want::PreferHardware) {
        Ok(ctx) => Some(GpuEngine::new(Arc::new(ctx)).expect("GPU engine")),
        Err(e) => {
            eprintln!("no GPU adapter, GPU cases skipped: {e}");
            None
        }
    }
}

fn criterion_benches(c: &mut Criterion) {
    let mut gpu = gpu_engine();
    let mut cpu = CpuEngine::new();
    let peers = PeersProblem::open().unwrap_or_else(|e| fail(e));
    let mut group = c.benchmark_group("gradient_round");
    group.sample_size(10);
    for case in [Case::scan(1), Case::scan(5)] {
        let samples = case.samples(&peers, 1);
        let params = case.params(&peers, 2);
        group.throughput(Throughput::Elements(case.flops() as u64));
        if let Some(gpu) = gpu.as_mut() {
            let id = gpu.add_samples(&samples).unwrap();
            let reqs = requests(&case, id, &params);
            group.bench_function(BenchmarkId::new("gpu", case.name), |b| {
                b.iter(|| gpu.evaluate(&reqs).unwrap())
            });
        }
        let id = cpu.add_samples(&samples).unwrap();
        let reqs = requests(&case, id, &params);
        group.bench_function(BenchmarkId::new("cpu", case.name), |b| {
            b.iter(|| cpu.evaluate(&reqs).unwrap())
        });
    }
    group.finish();
}

/// Largest relative error of `got` against `want` over the batch: per network
/// |g - g_cpu|_inf / |g_cpu|_inf, and |L - L_cpu| / L_cpu.
fn max_relative_error(got: &[Evaluation], want: &[Evaluation]) -> (f64, f64) {
    let mut worst = (0.0f64, 0.0f64);
    for (g, w) in got.iter().zip(want) {
        let loss = (g.loss - w.loss).abs() / w.loss.abs().max(1e-300);
        let num = g
            .gradient
            .iter()
            .zip(&w.gradient)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let den = w.gradient.iter().map(|v| v.abs()).fold(0.0, f64::max);
        worst = (worst.0.max(loss), worst.1.max(num / den.max(1e-300)));
    }
    worst
}

/// Median and fastest wall time of `rounds` calls, after one warm-up call, in seconds (the
/// fastest is the better figure on a shared machine).
fn round_times(rounds: usize, mut f: impl FnMut()) -> (f64, f64) {
    f();
    let mut t: Vec<f64> = (0..rounds)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    (t[t.len() / 2], t[0])
}

/// FP32 peak of well-known GPUs, GFLOP/s (vendor data sheets, boost clock), by adapter name;
/// `VESTIM_PEAK_GFLOPS` overrides it.
fn fp32_peak(name: &str) -> Option<f64> {
    if let Some(v) = std::env::var("VESTIM_PEAK_GFLOPS")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        return Some(v);
    }
    let n = name.to_ascii_uppercase();
    if n.contains("H100") && n.contains("PCIE") {
        Some(51_200.0)
    } else if n.contains("H100") || n.contains("H200") {
        Some(66_900.0)
    } else {
        None
    }
}

fn table() {
    let Some(mut gpu) = gpu_engine() else {
        std::process::exit(1);
    };
    let hardware = gpu.context().summary().class == AdapterClass::Hardware;
    let peak = fp32_peak(&gpu.context().summary().name);
    let mut cpu = CpuEngine::new();
    let peers = PeersProblem::open().unwrap_or_else(|e| fail(e));
    println!("GPU engine: {}", gpu.name());
    println!("CPU engine: {}", cpu.name());
    let cases = [
        Case::scan(1),
        Case::scan(5),
        Case::wide(if hardware { 256 } else { 16 }),
    ];
    let mut rows = Vec::new();
    let mut worst_error: f64 = 0.0;
    for case in &cases {
        let samples = case.samples(&peers, 1);
        let params = case.params(&peers, 2);
        let gid = gpu.add_samples(&samples).unwrap();
        let cid = cpu.add_samples(&samples).unwrap();
        let greqs = requests(case, gid, &params);
        let creqs = requests(case, cid, &params);
        if case.is_peers() {
            peers
                .check_start(&mut cpu, cid, case.n, case.layouts[0], &params[0])
                .unwrap_or_else(|e| fail(e));
        }
        let g = gpu.evaluate(&greqs).unwrap();
        let c = cpu.evaluate(&creqs).unwrap();
        let (el, eg) = max_relative_error(&g, &c);
        worst_error = worst_error.max(el.max(eg));
        let gpu_rounds = if hardware { 50 } else { 5 };
        let (tg, tg_best) = round_times(gpu_rounds, || {
            gpu.evaluate(&greqs).unwrap();
        });
        let (tc, tc_best) = round_times(3, || {
            cpu.evaluate(&creqs).unwrap();
        });
        let flops = case.flops();
        println!(
            "{}: {} networks, max relative error loss {el:.1e}, gradient {eg:.1e}",
            case.name,
            case.layouts.len()
        );
        rows.push((case, flops, (tg, tg_best), (tc, tc_best), el.max(eg)));
    }
    println!();
    println!(
        "Times are the median (and the fastest) of the timed rounds; GFLOP/s from the median."
    );
    println!(
        "| case | networks | N | GFLOP/round | GPU ms | GPU GFLOP/s | {}CPU ms | CPU GFLOP/s | GPU/CPU speed | max rel err |",
        if peak.is_some() { "% FP32 peak | " } else { "" }
    );
    println!(
        "|---|---|---|---|---|---|{}---|---|---|---|",
        if peak.is_some() { "---|" } else { "" }
    );
    for (case, flops, (tg, tg_best), (tc, tc_best), err) in rows {
        let peak_col = peak
            .map(|p| format!("{:.1} % | ", flops / tg / 1e9 / p * 100.0))
            .unwrap_or_default();
        println!(
            "| {} | {} | {} | {:.3} | {:.3} ({:.3}) | {:.1} | {peak_col}{:.1} ({:.1}) | {:.1} | {:.2}x | {:.1e} |",
            case.name,
            case.layouts.len(),
            case.n,
            flops / 1e9,
            tg * 1e3,
            tg_best * 1e3,
            flops / tg / 1e9,
            tc * 1e3,
            tc_best * 1e3,
            flops / tc / 1e9,
            tc / tg,
            err
        );
    }
    if let Some(p) = peak {
        println!("(FP32 peak assumed {p:.0} GFLOP/s from the adapter name; VESTIM_PEAK_GFLOPS overrides)");
    }
    if worst_error >= 1e-4 {
        eprintln!("FAIL: the GPU differs from the CPU engine by {worst_error:.1e} (limit 1e-4)");
        std::process::exit(2);
    }
}

fn main() {
    if std::env::args().any(|a| a == "--table") {
        table();
        return;
    }
    let mut c = Criterion::default().configure_from_args();
    criterion_benches(&mut c);
    c.final_summary();
}
