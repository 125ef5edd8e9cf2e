//! The CPU reference engine against the plain per-sample formulas and against itself.

use vestim::engine::cpu::{CpuEngine, Isa, Precision, CHUNK_SAMPLES};
use vestim::engine::{EngineError, Evaluation, GradientEngine, Request, Samples, SamplesId};
use vestim::nn::{mlp, Arch, Layout};
use vestim::rng::Rng;

fn random_samples(rng: &mut Rng, inputs: usize, n: usize) -> Samples {
    let x: Vec<f64> = (0..inputs * n).map(|_| rng.uniform(-1.0, 1.0)).collect();
    let y: Vec<f64> = (0..n)
        .map(|k| (2.0 * x[k * inputs]).sin() + 0.3 * rng.normal())
        .collect();
    Samples::new(inputs, x, y).unwrap()
}

fn random_params(rng: &mut Rng, layout: &Layout) -> Vec<f64> {
    (0..layout.len()).map(|_| rng.uniform(-1.5, 1.5)).collect()
}

fn eval(
    engine: &mut CpuEngine,
    layout: Layout,
    id: SamplesId,
    p: &[f64],
    gradient: bool,
) -> Evaluation {
    engine
        .evaluate(&[Request {
            layout,
            samples: id,
            params: p,
            gradient,
        }])
        .unwrap()
        .remove(0)
}

/// Shapes that exercise every input count, single and many hidden units, and sample counts
/// below, at and across block and chunk boundaries.
const CASES: &[(usize, usize, usize)] = &[
    (1, 1, 1),
    (1, 3, 7),
    (2, 19, 100),
    (3, 5, 33),
    (4, 8, 64),
    (5, 2, 31),
    (6, 7, 1025),
    (7, 4, 65),
    (8, 11, 2 * CHUNK_SAMPLES + 3),
    (2, 60, 250),
];

#[test]
fn gradients_match_central_differences() {
    let mut rng = Rng::seed_from_u64(1);
    let mut engine = CpuEngine::new();
    for (&(ni, nh, n), arch) in CASES.iter().flat_map(|c| Arch::ALL.map(|a| (c, a))) {
        let layout = Layout::with_arch(ni, nh, arch).unwrap();
        let s = random_samples(&mut rng, ni, n);
        let id = engine.add_samples(&s).unwrap();
        let p = random_params(&mut rng, &layout);
        let g = eval(&mut engine, layout, id, &p, true).gradient;
        let gmax = g.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        for k in 0..layout.len() {
            let h = 1e-5 * (1.0 + p[k].abs());
            let mut q = p.clone();
            q[k] = p[k] + h;
            let fp = mlp::loss(&layout, &q, s.x(), s.y());
            q[k] = p[k] - h;
            let fm = mlp::loss(&layout, &q, s.x(), s.y());
            let fd = (fp - fm) / (2.0 * h);
            let scale = g[k].abs().max(1e-2 * gmax);
            assert!(
                (g[k] - fd).abs() <= 1e-6 * scale,
                "{arch} I={ni} H={nh} N={n} param {k}: engine {} vs central difference {fd}",
                g[k]
            );
        }
    }
}

#[test]
fn loss_and_gradient_agree_with_the_per_sample_reference() {
    let mut rng = Rng::seed_from_u64(2);
    let mut engine = CpuEngine::new();
    for (&(ni, nh, n), arch) in CASES.iter().flat_map(|c| Arch::ALL.map(|a| (c, a))) {
        let layout = Layout::with_arch(ni, nh, arch).unwrap();
        let s = random_samples(&mut rng, ni, n);
        let id = engine.add_samples(&s).unwrap();
        let p = random_params(&mut rng, &layout);
        let e = eval(&mut engine, layout, id, &p, true);
        let (f, g) = mlp::loss_and_gradient(&layout, &p, s.x(), s.y());
        assert!(
            (e.loss - f).abs() <= 1e-13 * f,
            "{arch} I={ni} H={nh} N={n}: loss {} vs {f}",
            e.loss
        );
        let gmax = g.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        for (k, (a, b)) in e.gradient.iter().zip(&g).enumerate() {
            assert!(
                (a - b).abs() <= 1e-12 * gmax,
                "{arch} I={ni} H={nh} N={n} param {k}: {a} vs {b}"
            );
        }
    }
}

#[test]
fn loss_only_requests_give_the_same_loss_bits_and_no_gradient() {
    let mut rng = Rng::seed_from_u64(3);
    let mut engine = CpuEngine::new();
    for (&(ni, nh, n), arch) in CASES.iter().flat_map(|c| Arch::ALL.map(|a| (c, a))) {
        let layout = Layout::with_arch(ni, nh, arch).unwrap();
        let id = engine
            .add_samples(&random_samples(&mut rng, ni, n))
            .unwrap();
        let p = random_params(&mut rng, &layout);
        let full = eval(&mut engine, layout, id, &p, true);
        let lone = eval(&mut engine, layout, id, &p, false);
        assert_eq!(full.loss.to_bits(), lone.loss.to_bits());
        assert!(lone.gradient.is_empty());
    }
}

/// A mixed batch: several sample sets, shapes and request kinds.
fn mixed_batch(rng: &mut Rng, engine: &mut CpuEngine) -> Vec<(Layout, SamplesId, Vec<f64>, bool)> {
    let mut sets = Vec::new();
    for &(ni, n) in &[(2usize, 1000usize), (3, 77), (2, 5)] {
        sets.push((ni, engine.add_samples(&random_samples(rng, ni, n)).unwrap()));
    }
    (0..24)
        .map(|k| {
            let (ni, id) = sets[k % sets.len()];
            let layout = Layout::new(ni, 1 + (k * 7) % 40).unwrap();
            (layout, id, random_params(rng, &layout), k % 3 != 0)
        })
        .collect()
}

fn requests(batch: &[(Layout, SamplesId, Vec<f64>, bool)]) -> Vec<Request<'_>> {
    batch
        .iter()
        .map(|(l, id, p, g)| Request {
            layout: *l,
            samples: *id,
            params: p,
            gradient: *g,
        })
        .collect()
}

fn bits(e: &[Evaluation]) -> Vec<(u64, Vec<u64>)> {
    e.iter()
        .map(|e| {
            (
                e.loss.to_bits(),
                e.gradient.iter().map(|v| v.to_bits()).collect(),
            )
        })
        .collect()
}

#[test]
fn a_batch_equals_its_requests_one_by_one() {
    let mut rng = Rng::seed_from_u64(4);
    let mut engine = CpuEngine::new();
    let batch = mixed_batch(&mut rng, &mut engine);
    let reqs = requests(&batch);
    let together = engine.evaluate(&reqs).unwrap();
    assert_eq!(together.len(), reqs.len());
    let alone: Vec<Evaluation> = reqs
        .iter()
        .map(|r| engine.evaluate(&[*r]).unwrap().remove(0))
        .collect();
    assert_eq!(bits(&together), bits(&alone));
}

#[test]
fn results_are_bit_identical_across_runs_and_thread_counts() {
    let mut reference = None;
    for threads in [1, 2, 3, 5] {
        let mut rng = Rng::seed_from_u64(5);
        let mut engine = CpuEngine::with_threads(threads).unwrap();
        let batch = mixed_batch(&mut rng, &mut engine);
        let reqs = requests(&batch);
        let a = bits(&engine.evaluate(&reqs).unwrap());
        let b = bits(&engine.evaluate(&reqs).unwrap());
        assert_eq!(a, b, "two runs on {threads} threads differ");
        match &reference {
            None => reference = Some(a),
            Some(r) => assert_eq!(r, &a, "{threads} threads differ from 1 thread"),
        }
    }
}

#[test]
fn instruction_set_paths_agree() {
    let mut rng = Rng::seed_from_u64(6);
    let mut engine = CpuEngine::new();
    let batch = mixed_batch(&mut rng, &mut engine);
    let reqs = requests(&batch);
    engine.set_isa(Isa::Portable).unwrap();
    let portable = engine.evaluate(&reqs).unwrap();
    for isa in [Isa::Avx2, Isa::Avx512] {
        if !isa.is_supported() {
            eprintln!("{} not supported here; skipped", isa.name());
            continue;
        }
        engine.set_isa(isa).unwrap();
        let other = engine.evaluate(&reqs).unwrap();
        // Each wide path has its own tanh (portable and AVX2 within 4.5e-16 of the true value,
        // AVX-512 within 3.5e-15; see engine::cpu::kernel); the rest of the lane arithmetic is
        // the same, so the results agree to rounding.
        for (a, b) in portable.iter().zip(&other) {
            assert!((a.loss - b.loss).abs() <= 1e-13 * a.loss, "{}", isa.name());
            let gmax = a.gradient.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for (x, y) in a.gradient.iter().zip(&b.gradient) {
                assert!((x - y).abs() <= 1e-12 * gmax, "{}", isa.name());
            }
        }
        // ... and they are not the portable path under another name.
        if isa == Isa::Avx2 {
            assert_ne!(
                bits(&portable),
                bits(&other),
                "the AVX2 path ran the portable tanh"
            );
        }
    }
}

#[test]
fn bad_requests_are_refused_with_their_index() {
    let mut rng = Rng::seed_from_u64(7);
    let mut engine = CpuEngine::new();
    let id = engine
        .add_samples(&random_samples(&mut rng, 2, 10))
        .unwrap();
    let l2 = Layout::new(2, 3).unwrap();
    let l3 = Layout::new(3, 3).unwrap();
    let p2 = vec![0.0; l2.len()];
    let p3 = vec![0.0; l3.len()];
    let ok = Request {
        layout: l2,
        samples: id,
        params: &p2,
        gradient: true,
    };
    let unknown = Request {
        samples: SamplesId(99),
        ..ok
    };
    assert!(matches!(
        engine.evaluate(&[ok, unknown]),
        Err(EngineError::UnknownSamples { request: 1, .. })
    ));
    let mismatch = Request {
        layout: l3,
        samples: id,
        params: &p3,
        gradient: true,
    };
    assert!(matches!(
        engine.evaluate(&[mismatch]),
        Err(EngineError::InputMismatch { request: 0, .. })
    ));
    let short = Request {
        params: &p2[1..],
        ..ok
    };
    let err = engine.evaluate(&[ok, ok, short]).unwrap_err();
    assert!(matches!(err, EngineError::ParamLength { request: 2, .. }));
    assert!(err.to_string().contains("request 2"), "{err}");
    assert!(CpuEngine::with_threads(0).is_err());
    assert!(engine.evaluate(&[]).unwrap().is_empty());
}

#[test]
fn a_perfect_network_has_zero_loss_and_gradient() {
    // Targets generated by the network itself.
    let mut rng = Rng::seed_from_u64(8);
    let layout = Layout::new(2, 4).unwrap();
    let p = random_params(&mut rng, &layout);
    let x: Vec<f64> = (0..2 * 300).map(|_| rng.uniform(-1.0, 1.0)).collect();
    let y: Vec<f64> = x.chunks(2).map(|r| mlp::forward(&layout, &p, r)).collect();
    let mut engine = CpuEngine::new();
    let id = engine.add_samples(&Samples::new(2, x, y).unwrap()).unwrap();
    let e = eval(&mut engine, layout, id, &p, true);
    assert!(e.loss < 1e-28, "loss {}", e.loss);
    assert!(e.gradient.iter().all(|g| g.abs() < 1e-13));
}

#[test]
fn inference_through_the_trait_is_the_models_own_forward_pass() {
    use vestim::nn::model::{Channel, Model};
    use vestim::nn::{Mlp, Normalization};
    let layout = Layout::new(2, 5).unwrap();
    let mut rng = Rng::seed_from_u64(4);
    let params: Vec<f64> = (0..layout.len()).map(|_| rng.uniform(-1.0, 1.0)).collect();
    let x: Vec<f64> = (0..200).map(|k| (k as f64 * 0.13).sin() * 7.0).collect();
    let y: Vec<f64> = (0..100).map(|k| k as f64).collect();
    let ch = |n: &str| Channel {
        name: n.into(),
        unit: String::new(),
    };
    let model = Model::new(
        vec![ch("a"), ch("b")],
        ch("y"),
        Some(Normalization::fit(2, &x, &y).unwrap()),
        Mlp::new(layout, params.clone()).unwrap(),
        None,
    )
    .unwrap();
    let mut engine = CpuEngine::new();
    let got = vestim::engine::predict_model(&mut engine, &model, &x).unwrap();
    assert_eq!(got, model.predict(&x).unwrap());
    let raw = engine.predict(layout, &params, &x).unwrap();
    assert_eq!(raw, Mlp::new(layout, params).unwrap().outputs(&x).unwrap());
    assert!(vestim::engine::predict_model(&mut engine, &model, &x[..3]).is_err());
}

fn f32_engine(threads: usize) -> CpuEngine {
    CpuEngine::with_threads(threads)
        .unwrap()
        .with_precision(Precision::F32)
        .unwrap()
}

#[test]
fn the_f32_engine_agrees_with_the_f64_engine() {
    // As the GPU engine is checked: the loss to a relative 1e-5 and every gradient component
    // to 1e-4 of the largest, on every shape (f32 has a relative precision of 6e-8; per-lane
    // sums of up to 64 terms in f32, then f64).
    let mut rng = Rng::seed_from_u64(8);
    let mut e64 = CpuEngine::new();
    let mut e32 = f32_engine(2);
    assert!(e32.name().contains("f32"), "{}", e32.name());
    for (&(ni, nh, n), arch) in CASES.iter().flat_map(|c| Arch::ALL.map(|a| (c, a))) {
        let layout = Layout::with_arch(ni, nh, arch).unwrap();
        let s = random_samples(&mut rng, ni, n);
        let (a, b) = (e64.add_samples(&s).unwrap(), e32.add_samples(&s).unwrap());
        let p = random_params(&mut rng, &layout);
        let x = eval(&mut e64, layout, a, &p, true);
        let y = eval(&mut e32, layout, b, &p, true);
        assert!(
            (x.loss - y.loss).abs() <= 1e-5 * x.loss,
            "{arch} I={ni} H={nh} N={n}: loss f64 {} f32 {}",
            x.loss,
            y.loss
        );
        let gmax = x.gradient.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (k, (u, v)) in x.gradient.iter().zip(&y.gradient).enumerate() {
            assert!(
                (u - v).abs() <= 1e-4 * gmax,
                "{arch} I={ni} H={nh} N={n} param {k}: f64 {u} f32 {v}"
            );
        }
        // The f32 engine really computes in f32: not the f64 result.
        assert_ne!(x.loss.to_bits(), y.loss.to_bits());
        let lone = eval(&mut e32, layout, b, &p, false);
        assert_eq!(lone.loss.to_bits(), y.loss.to_bits());
    }
}

#[test]
fn the_f32_engine_is_deterministic_across_threads_and_paths() {
    let mut reference = None;
    for threads in [1, 2, 3] {
        for isa in [Isa::Portable, Isa::Avx2, Isa::Avx512] {
            if !isa.is_supported() {
                continue;
            }
            let mut rng = Rng::seed_from_u64(9);
            let mut engine = f32_engine(threads);
            engine.set_isa(isa).unwrap();
            let batch = mixed_batch(&mut rng, &mut engine);
            let got = bits(&engine.evaluate(&requests(&batch)).unwrap());
            // One f32 activation on every path, the same lane arithmetic: the same bits.
            match &reference {
                None => reference = Some(got),
                Some(r) => assert_eq!(r, &got, "{threads} threads, {}", isa.name()),
            }
        }
    }
}

#[test]
fn the_precision_is_chosen_before_samples_are_added() {
    let mut rng = Rng::seed_from_u64(10);
    let mut engine = CpuEngine::new();
    engine
        .add_samples(&random_samples(&mut rng, 2, 10))
        .unwrap();
    let err = engine.with_precision(Precision::F32).unwrap_err();
    assert!(err.to_string().contains("before any sample set"), "{err}");
}

#[test]
fn training_in_f32_reaches_the_f64_final_loss() {
    use vestim::optim::train::{train, TrainJob, TrainSettings};
    let settings = TrainSettings::default()
        .with_epochs(300)
        .with_min_grad(0.0)
        .unwrap();
    let mut rng = Rng::seed_from_u64(11);
    let s = random_samples(&mut rng, 2, 3000);
    let mut finals = Vec::new();
    for precision in [Precision::F64, Precision::F32] {
        let mut engine = CpuEngine::new().with_precision(precision).unwrap();
        let id = engine.add_samples(&s).unwrap();
        let jobs: Vec<TrainJob> = [3usize, 10, 25]
            .iter()
            .map(|&h| {
                let layout = Layout::new(2, h).unwrap();
                let mut r = Rng::seed_from_u64(h as u64);
                TrainJob {
                    layout,
                    params: random_params(&mut r, &layout)
                        .iter()
                        .map(|v| v * 0.5)
                        .collect(),
                    train: id,
                    validation: None,
                }
            })
            .collect();
        let start = eval(&mut engine, jobs[0].layout, id, &jobs[0].params, false).loss;
        let out = train(&mut engine, jobs, &settings, &mut |_| {}).unwrap();
        let losses: Vec<f64> = out.iter().map(|r| r.loss_at_best()).collect();
        assert!(
            losses[0] < 0.5 * start,
            "{precision:?} did not learn: {losses:?}"
        );
        finals.push(losses);
    }
    // Within 2x network by network (the noise floor here is the targets' 0.3 N(0,1) noise:
    // both reach it).
    for (a, b) in finals[0].iter().zip(&finals[1]) {
        assert!(b / a < 2.0 && a / b < 2.0, "f64 {a} f32 {b}");
    }
}
