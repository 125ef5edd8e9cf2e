//! The peers' target function and a small problem of vestim's own for the integration tests
//! (and the target of `benches/gpu_engine.rs`'s `wide` case): `n` samples with `x` uniform in
//! `[-1, 1]^I` from vestim's generator and `y = sin(2 x0) cos(x1) + 0.3 x0 x1 (+ 0.2 x2^2 when
//! I = 3)`, trained on raw values (no normalisation; `x` already spans `[-1, 1]`). The benches
//! that compare with the peers load the peers' exact data and starts instead
//! (`benches/common/peers_problem.rs`).
#![allow(dead_code)]

use vestim::engine::Samples;
use vestim::nn::{init, Layout};
use vestim::rng::Rng;

/// The target function.
pub fn target(x: &[f64]) -> f64 {
    let mut y = (2.0 * x[0]).sin() * x[1].cos() + 0.3 * x[0] * x[1];
    if x.len() >= 3 {
        y += 0.2 * x[2] * x[2];
    }
    y
}

/// `n` samples of `inputs` (2 or 3) inputs drawn from `seed`.
pub fn samples(inputs: usize, n: usize, seed: u64) -> Samples {
    let mut rng = Rng::seed_from_u64(seed);
    let x: Vec<f64> = (0..inputs * n).map(|_| rng.uniform(-1.0, 1.0)).collect();
    let y = x.chunks(inputs).map(target).collect();
    Samples::new(inputs, x, y).expect("finite samples")
}

/// Nguyen-Widrow starting point of network `layout` for run `seed` (stream = hidden size, so
/// every network of a scan starts differently and reproducibly).
pub fn start(layout: &Layout, seed: u64) -> Vec<f64> {
    init::nguyen_widrow(layout, &mut Rng::for_stream(seed, layout.hidden as u64))
}
