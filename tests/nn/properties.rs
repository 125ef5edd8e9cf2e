//! Identities of the network and the engines over random shapes, parameters and samples.

use crate::common::strategies::{network, samples};
use proptest::prelude::*;
use vestim::engine::cpu::CpuEngine;
use vestim::engine::{GradientEngine, Request, Samples};
use vestim::nn::{mlp, Mlp};

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Batched inference is the per-sample output bit for bit, and the reference forward pass
    /// (with `std`'s `tanh`) to rounding.
    #[test]
    fn batched_inference_is_the_per_sample_forward_pass(
        (layout, p) in network(24),
        seed in 0u64..1000,
    ) {
        let n = 1 + (seed as usize % 37);
        let x: Vec<f64> = (0..n * layout.inputs)
            .map(|k| ((k as f64 + seed as f64) * 0.7).sin() * 3.0)
            .collect();
        let net = Mlp::new(layout, p.clone()).unwrap();
        let batch = net.outputs(&x).unwrap();
        let scale = 1.0 + p.iter().map(|v| v.abs()).sum::<f64>();
        for (row, o) in x.chunks_exact(layout.inputs).zip(&batch) {
            prop_assert_eq!(net.output(row).unwrap().to_bits(), o.to_bits());
            let reference = mlp::forward(&layout, &p, row);
            prop_assert!((o - reference).abs() <= 1e-13 * scale, "{} vs {}", o, reference);
        }
    }

    /// The CPU engine's loss and gradient are the per-sample reference's, and a loss-only
    /// request gives the same loss bits.
    #[test]
    fn the_cpu_engine_matches_the_reference_gradient(
        ((layout, p), (x, y)) in network(12).prop_flat_map(|(l, p)| {
            (Just((l, p)), samples(l.inputs, 80))
        }),
    ) {
        let mut engine = CpuEngine::new();
        let id = engine.add_samples(&Samples::new(layout.inputs, x.clone(), y.clone()).unwrap()).unwrap();
        let req = |gradient| Request { layout, samples: id, params: &p, gradient };
        let ev = engine.evaluate(&[req(true), req(false)]).unwrap();
        let (loss, grad) = mlp::loss_and_gradient(&layout, &p, &x, &y);
        let gscale = 1.0 + grad.iter().map(|v| v.abs()).fold(0.0, f64::max);
        prop_assert!((ev[0].loss - loss).abs() <= 1e-11 * (1.0 + loss), "{} vs {}", ev[0].loss, loss);
        for (a, b) in ev[0].gradient.iter().zip(&grad) {
            prop_assert!((a - b).abs() <= 1e-11 * gscale, "{} vs {}", a, b);
        }
        prop_assert_eq!(ev[0].loss.to_bits(), ev[1].loss.to_bits());
        prop_assert!(ev[1].gradient.is_empty());
    }
}
