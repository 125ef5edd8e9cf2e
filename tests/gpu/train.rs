//! BFGS training on GPU gradients against training on the f64 CPU engine's gradients:
//! the same networks, data and starting points, the same trainer (src/optim).
#![cfg(feature = "gpu")]

use crate::common;

use std::sync::Arc;
use vestim::engine::cpu::CpuEngine;
use vestim::engine::GpuEngine;
use vestim::engine::{GradientEngine, Samples};
use vestim::nn::{init, Layout};
use vestim::optim::{train, TrainJob, TrainResult, TrainSettings};
use vestim::rng::Rng;

/// The peers' benchmark problem: x uniform in [-1, 1]^2, y = sin(2 x0) cos(x1) + 0.3 x0 x1.
fn problem(n: usize, seed: u64) -> Samples {
    let mut rng = Rng::seed_from_u64(seed);
    let x: Vec<f64> = (0..2 * n).map(|_| rng.uniform(-1.0, 1.0)).collect();
    let y = x.chunks(2).map(crate::common::problem::target).collect();
    Samples::new(2, x, y).unwrap()
}

fn run(engine: &mut dyn GradientEngine, samples: &Samples, hidden: &[usize]) -> Vec<TrainResult> {
    let id = engine.add_samples(samples).unwrap();
    let jobs = hidden
        .iter()
        .enumerate()
        .map(|(k, &h)| {
            let layout = Layout::new(2, h).unwrap();
            let params = init::nguyen_widrow(&layout, &mut Rng::seed_from_u64(100 + k as u64));
            TrainJob {
                layout,
                params,
                train: id,
                validation: None,
            }
        })
        .collect();
    let settings = TrainSettings::default().with_epochs(EPOCHS);
    train(engine, jobs, &settings, &mut |_| {}).unwrap()
}

const EPOCHS: usize = 150;

/// Stated tolerance: after 150 BFGS epochs from the same start, the GPU-trained network's loss
/// is within 10 % of the CPU-trained one's (either way; measured on lavapipe: 0.3 %), and both
/// have reduced the initial loss at least 100-fold. BFGS paths on f32 and f64 gradients part
/// slowly (the gradients differ at about 1e-7 relative), so bit agreement is not expected, but
/// the same loss is.
const FACTOR: f64 = 1.1;

#[test]
fn bfgs_on_gpu_gradients_reaches_the_cpu_engines_final_loss() {
    let Some(ctx) = common::gpu_or_skip("bfgs_on_gpu_gradients_reaches_the_cpu_engines_final_loss")
    else {
        return;
    };
    let mut gpu = GpuEngine::new(Arc::new(ctx)).unwrap();
    let mut cpu = CpuEngine::new();
    let samples = problem(2000, 7);
    let hidden = [3, 8, 19];
    let on_gpu = run(&mut gpu, &samples, &hidden);
    let on_cpu = run(&mut cpu, &samples, &hidden);
    for ((h, g), c) in hidden.iter().zip(&on_gpu).zip(&on_cpu) {
        let (lg, lc) = (g.loss_at_best(), c.loss_at_best());
        eprintln!(
            "H = {h}: final loss GPU {lg:.4e} ({} epochs, {:?}), CPU {lc:.4e} ({} epochs, {:?}), \
             initial {:.3e}",
            g.epochs, g.stop, c.epochs, c.stop, c.loss[0]
        );
        // Same start: the initial losses agree to f32 accuracy.
        assert!((g.loss[0] - c.loss[0]).abs() < 1e-5 * c.loss[0]);
        assert!(lg < c.loss[0] / 100.0 && lc < c.loss[0] / 100.0);
        assert!(
            lg <= FACTOR * lc && lc <= FACTOR * lg,
            "H = {h}: GPU {lg:e} vs CPU {lc:e}"
        );
    }
}
