//! How close the CPU engine's kernels run to the FMA ports' limit, on this core.
//!
//! ```text
//! cargo run --release --no-default-features --example kernel_roofline [-- --json FILE]
//! ```
//!
//! 1. Measures this core's fused multiply-add throughput with ten independent chains of 256-bit
//!    FMAs (enough to cover the latency of two FMA pipes), as FMA instructions per second.
//! 2. Times one loss-and-gradient (and one loss-only) evaluation of the peers' three shapes
//!    (N = 10000) on one thread, f64 and f32, on the widest path this CPU has.
//! 3. Divides each time by the time the FMA pipes alone would need for the kernel's
//!    FMA-class instructions (the counts in `vestim::engine::cpu::kernel`'s docs, per lane
//!    vector of (sample, hidden unit) pairs): a ratio of 1 would be the limit.
//!
//! Only the AVX2 path is modelled (256-bit registers); on another path it says so and stops.

use std::time::Instant;
use vestim::engine::cpu::{CpuEngine, Isa, Precision};
use vestim::engine::{GradientEngine, Request, Samples};
use vestim::nn::Layout;

const N: usize = 10_000;

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn fma_chains(iters: u64) -> f64 {
    use std::arch::x86_64::*;
    let a = _mm256_set1_pd(0.999_999_9);
    let b = _mm256_set1_pd(1e-9);
    let mut acc = [_mm256_set1_pd(1.0); 10];
    for _ in 0..iters {
        for v in acc.iter_mut() {
            *v = _mm256_fmadd_pd(*v, a, b);
        }
    }
    let mut out = [0.0; 4];
    let mut s = _mm256_setzero_pd();
    for v in acc {
        s = _mm256_add_pd(s, v);
    }
    _mm256_storeu_pd(out.as_mut_ptr(), s);
    out.iter().sum()
}

/// FMA instructions per second on one core (best of 7).
#[cfg(target_arch = "x86_64")]
fn fma_peak() -> f64 {
    let iters = 20_000_000u64;
    let mut best = f64::MAX;
    for _ in 0..7 {
        let t0 = Instant::now();
        // SAFETY: main checks AVX2 and FMA first.
        std::hint::black_box(unsafe { fma_chains(iters) });
        best = best.min(t0.elapsed().as_secs_f64());
    }
    (iters * 10) as f64 / best
}

/// FMA-class (FMA, multiply) vector instructions per 256-bit lane vector of pairs, as counted
/// in `engine::cpu::kernel`'s docs: f64 (4 pairs) `2 I + 14` with the gradient, `I + 12`
/// without; f32 (8 pairs) `2 I + 10` and `I + 8`.
fn fma_per_vector(precision: Precision, inputs: usize, gradient: bool) -> usize {
    match (precision, gradient) {
        (Precision::F64, true) => 2 * inputs + 14,
        (Precision::F64, false) => inputs + 12,
        (Precision::F32, true) => 2 * inputs + 10,
        (Precision::F32, false) => inputs + 8,
    }
}

fn main() {
    let json = std::env::args().skip_while(|a| a != "--json").nth(1);
    if Isa::detect() != Isa::Avx2 {
        eprintln!(
            "this CPU's widest path is {}; the model here is for AVX2 (256-bit)",
            Isa::detect().name()
        );
        std::process::exit(2);
    }
    #[cfg(target_arch = "x86_64")]
    let peak = fma_peak();
    #[cfg(not(target_arch = "x86_64"))]
    let peak = f64::NAN;
    println!("one core: {:.2e} 256-bit FMA instructions per second", peak);
    println!("| case | precision | kind | us per call (1 thread) | FMA-class instr. per pair | FMA-limit us | ratio to limit |");
    println!("|---|---|---|---|---|---|---|");
    let mut rows = Vec::new();
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut r = move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    for (ni, nh) in [(2usize, 19usize), (3, 53), (2, 40)] {
        let x: Vec<f64> = (0..ni * N).map(|_| r()).collect();
        let y: Vec<f64> = x
            .chunks(ni)
            .map(|v| (2.0 * v[0]).sin() * v[1].cos())
            .collect();
        let samples = Samples::new(ni, x, y).unwrap();
        let layout = Layout::new(ni, nh).unwrap();
        let p: Vec<f64> = (0..layout.len()).map(|_| 0.8 * r()).collect();
        for precision in [Precision::F64, Precision::F32] {
            let mut e = CpuEngine::with_threads(1)
                .unwrap()
                .with_precision(precision)
                .unwrap();
            let id = e.add_samples(&samples).unwrap();
            for gradient in [true, false] {
                let req = [Request {
                    layout,
                    samples: id,
                    params: &p,
                    gradient,
                }];
                for _ in 0..20 {
                    std::hint::black_box(e.evaluate(&req).unwrap());
                }
                let mut best = f64::MAX;
                for _ in 0..15 {
                    let t0 = Instant::now();
                    for _ in 0..20 {
                        std::hint::black_box(e.evaluate(&req).unwrap());
                    }
                    best = best.min(t0.elapsed().as_secs_f64() / 20.0);
                }
                let lanes = if precision == Precision::F64 {
                    4.0
                } else {
                    8.0
                };
                let per_pair = fma_per_vector(precision, ni, gradient) as f64 / lanes;
                let pairs = (N * nh) as f64;
                let limit = pairs * per_pair / peak;
                let kind = if gradient { "loss+grad" } else { "loss" };
                println!(
                    "| I={ni},H={nh},N={N} | {} | {kind} | {:.1} | {per_pair:.2} | {:.1} | {:.2} |",
                    precision.name(),
                    best * 1e6,
                    limit * 1e6,
                    best / limit
                );
                rows.push(format!(
                    "{{\"case\":\"I={ni},H={nh},N={N}\",\"precision\":\"{}\",\"kind\":\"{kind}\",\"seconds\":{best:e},\"fma_per_pair\":{per_pair},\"limit_seconds\":{limit:e}}}",
                    precision.name()
                ));
            }
        }
    }
    if let Some(path) = json {
        let body = format!(
            "{{\"fma_per_second\":{peak:e},\"rows\":[{}]}}\n",
            rows.join(",")
        );
        std::fs::write(&path, body).expect("write the JSON file");
    }
}
