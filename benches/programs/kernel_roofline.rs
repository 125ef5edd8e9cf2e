//! How close the CPU engine's kernels run to the FMA ports' limit, on this core.
//!
//! ```text
//! cargo run --release --no-default-features --example kernel_roofline [-- --json FILE]
//! ```
//!
//! 1. Measures this core's fused multiply-add throughput with ten independent chains of FMAs
//!    (enough to cover the latency of two FMA pipes), as FMA instructions per second: 256-bit
//!    and, where the CPU has AVX-512, 512-bit.
//! 2. Times one loss-and-gradient (and one loss-only) evaluation of the peers' three shapes
//!    (N = 10000) on one thread, f64 and f32, on every instruction-set path this CPU runs
//!    (AVX2, and AVX-512 where it has it).
//! 3. Divides each time by the time the FMA pipes alone would need for the kernel's
//!    FMA-class instructions (the counts in `vestim::engine::cpu::kernel`'s docs, per lane
//!    vector of (sample, hidden unit) pairs), each width at its own measured rate: a ratio of
//!    1 would be the limit.
//!
//! On a CPU without AVX2 and FMA it says so and stops.

use std::time::Instant;
use vestim::engine::cpu::{CpuEngine, Isa, Precision};
use vestim::engine::{GradientEngine, Request, Samples};
use vestim::nn::Layout;

const N: usize = 10_000;

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn fma_chains_256(iters: u64) -> f64 {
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

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn fma_chains_512(iters: u64) -> f64 {
    use std::arch::x86_64::*;
    let a = _mm512_set1_pd(0.999_999_9);
    let b = _mm512_set1_pd(1e-9);
    let mut acc = [_mm512_set1_pd(1.0); 10];
    for _ in 0..iters {
        for v in acc.iter_mut() {
            *v = _mm512_fmadd_pd(*v, a, b);
        }
    }
    let mut s = _mm512_setzero_pd();
    for v in acc {
        s = _mm512_add_pd(s, v);
    }
    _mm512_reduce_add_pd(s)
}

/// FMA instructions per second on one core (best of 7), of 512-bit width when `wide` (the CPU
/// must have AVX-512F), else 256-bit (it must have AVX2 and FMA).
#[cfg(target_arch = "x86_64")]
fn fma_peak(wide: bool) -> f64 {
    let iters = 20_000_000u64;
    let mut best = f64::MAX;
    for _ in 0..7 {
        let t0 = Instant::now();
        // SAFETY: main checks the features of the width it asks for.
        std::hint::black_box(unsafe {
            if wide {
                fma_chains_512(iters)
            } else {
                fma_chains_256(iters)
            }
        });
        best = best.min(t0.elapsed().as_secs_f64());
    }
    (iters * 10) as f64 / best
}

/// FMA-class (FMA, multiply) vector instructions per lane vector of pairs (64 bytes: 8 f64
/// pairs, 16 f32 pairs), as counted in `engine::cpu::kernel`'s docs, as (512-bit, 256-bit)
/// instructions:
/// - AVX2: two 256-bit registers per lane vector; f64 `2 I + 14` per register with the
///   gradient, `I + 12` without; f32 `2 I + 10` and `I + 8`.
/// - AVX-512 f64: one register; the forward sums `I + 1`, the activation 13 (the range
///   reduction's two multiply-adds, five for the polynomial, `vscalefpd`, `1 + 2^y`, two
///   Newton steps of two each; `vrcp14pd` and the table permute are not FMA-class), the
///   backward sums `I + 2`: `2 I + 16` and `I + 14`.
/// - AVX-512 f32: the sums in one 512-bit register (`2 I + 3` and `I + 1`), the activation the
///   AVX2 one on two 256-bit halves (7 each).
fn fma_per_vector(isa: Isa, precision: Precision, inputs: usize, gradient: bool) -> (usize, usize) {
    let i = inputs;
    match (isa, precision, gradient) {
        (Isa::Avx512, Precision::F64, true) => (2 * i + 16, 0),
        (Isa::Avx512, Precision::F64, false) => (i + 14, 0),
        (Isa::Avx512, Precision::F32, true) => (2 * i + 3, 14),
        (Isa::Avx512, Precision::F32, false) => (i + 1, 14),
        (_, Precision::F64, true) => (0, 2 * (2 * i + 14)),
        (_, Precision::F64, false) => (0, 2 * (i + 12)),
        (_, Precision::F32, true) => (0, 2 * (2 * i + 10)),
        (_, Precision::F32, false) => (0, 2 * (i + 8)),
    }
}

fn main() {
    let json = std::env::args().skip_while(|a| a != "--json").nth(1);
    let paths: Vec<Isa> = [Isa::Avx2, Isa::Avx512]
        .into_iter()
        .filter(|i| i.is_supported())
        .collect();
    if !paths.contains(&Isa::Avx2) {
        eprintln!(
            "this CPU's widest path is {}; the model here is for AVX2 and AVX-512",
            Isa::detect().name()
        );
        std::process::exit(2);
    }
    #[cfg(target_arch = "x86_64")]
    let peak = (
        fma_peak(false),
        paths.contains(&Isa::Avx512).then(|| fma_peak(true)),
    );
    #[cfg(not(target_arch = "x86_64"))]
    let peak = (f64::NAN, None::<f64>);
    println!(
        "one core: {:.2e} 256-bit FMA instructions per second",
        peak.0
    );
    if let Some(wide) = peak.1 {
        println!("one core: {wide:.2e} 512-bit FMA instructions per second");
    }
    println!("| case | path | precision | kind | us per call (1 thread) | FMA-class instr. per pair (512 + 256-bit) | FMA-limit us | ratio to limit |");
    println!("|---|---|---|---|---|---|---|---|");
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
        for &isa in &paths {
            for precision in [Precision::F64, Precision::F32] {
                let mut e = CpuEngine::with_threads(1)
                    .unwrap()
                    .with_precision(precision)
                    .unwrap();
                e.set_isa(isa).unwrap();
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
                    let pairs_per_vector = if precision == Precision::F64 {
                        8.0
                    } else {
                        16.0
                    };
                    let (wide, narrow) = fma_per_vector(isa, precision, ni, gradient);
                    let per_pair = (wide + narrow) as f64 / pairs_per_vector;
                    // Each width at its own rate (an AVX-512 path has the 512-bit rate).
                    let wide_seconds = match peak.1 {
                        Some(rate) if wide > 0 => wide as f64 / rate,
                        _ => 0.0,
                    };
                    let seconds_per_vector = wide_seconds + narrow as f64 / peak.0;
                    let pairs = (N * nh) as f64;
                    let limit = pairs / pairs_per_vector * seconds_per_vector;
                    let kind = if gradient { "loss+grad" } else { "loss" };
                    println!(
                        "| I={ni},H={nh},N={N} | {} | {} | {kind} | {:.1} | {per_pair:.2} | {:.1} | {:.2} |",
                        isa.name(),
                        precision.name(),
                        best * 1e6,
                        limit * 1e6,
                        best / limit
                    );
                    rows.push(format!(
                        "{{\"case\":\"I={ni},H={nh},N={N}\",\"path\":\"{}\",\"precision\":\"{}\",\"kind\":\"{kind}\",\"seconds\":{best:e},\"fma_per_pair\":{per_pair},\"limit_seconds\":{limit:e}}}",
                        isa.name(),
                        precision.name()
                    ));
                }
            }
        }
    }
    if let Some(path) = json {
        let wide = peak.1.map_or("null".to_string(), |w| format!("{w:e}"));
        let body = format!(
            "{{\"fma_per_second\":{:e},\"fma512_per_second\":{wide},\"rows\":[{}]}}\n",
            peak.0,
            rows.join(",")
        );
        std::fs::write(&path, body).expect("write the JSON file");
    }
}
