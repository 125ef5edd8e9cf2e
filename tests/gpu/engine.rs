//! The GPU engine (src/gpu/engine.rs) against the f64 CPU engine (src/engine/cpu.rs) and a plain
//! f64 reference: a direct loop over samples written from the definitions in src/engine/mod.rs
//! and src/nn/layout.rs.
//!
//! Runs on whatever adapter there is (lavapipe in CI); without one every test is skipped,
//! unless `VESTIM_REQUIRE_ADAPTER=1`. Kept small: lavapipe on two cores is slow and compiles
//! each pipeline in seconds.
#![cfg(feature = "gpu")]

use crate::common;

use std::sync::Arc;
use vestim::engine::cpu::CpuEngine;
use vestim::engine::GpuEngine;
use vestim::engine::{
    EngineError, Evaluation, FallbackEngine, GradientEngine, Request, Samples, SamplesId,
};
use vestim::gpu::GpuContext;
use vestim::nn::{Arch, Layout};
use vestim::rng::Rng;

/// The error bound of the GPU engine: |g - g_f64|_inf / |g_f64|_inf per network, and likewise for
/// the loss.
const TOLERANCE: f64 = 1e-4;

/// A uniform index below `n`.
fn below(rng: &mut Rng, n: usize) -> usize {
    (rng.next_u64() % n as u64) as usize
}

/// Outputs of the network for every sample, in f64.
fn forward(layout: Layout, p: &[f64], x: &[f64]) -> Vec<f64> {
    x.chunks(layout.inputs)
        .map(|xr| {
            let mut out = p[layout.b2()] + direct(layout, p, xr);
            for h in 0..layout.hidden {
                let mut a = p[layout.b1() + h];
                for (i, xi) in xr.iter().enumerate() {
                    a += p[layout.w1_at(h, i)] * xi;
                }
                out += p[layout.w2() + h] * a.tanh();
            }
            out
        })
        .collect()
}

/// A cascade's direct terms sum_i wl[i] x_i (0 for a plain network).
fn direct(layout: Layout, p: &[f64], x: &[f64]) -> f64 {
    (0..layout.skips())
        .map(|i| p[layout.skip() + i] * x[i])
        .sum()
}

/// Loss and gradient in f64: L = mean (net(x) - y)^2 and dL/dp by the chain rule.
fn reference(layout: Layout, p: &[f64], s: &Samples) -> (f64, Vec<f64>) {
    let n = s.len() as f64;
    let mut loss = 0.0;
    let mut g = vec![0.0; layout.len()];
    let mut t = vec![0.0; layout.hidden];
    for k in 0..s.len() {
        let x = s.x_row(k);
        let mut out = p[layout.b2()] + direct(layout, p, x);
        for h in 0..layout.hidden {
            let mut a = p[layout.b1() + h];
            for (i, xi) in x.iter().enumerate() {
                a += p[layout.w1_at(h, i)] * xi;
            }
            t[h] = a.tanh();
            out += p[layout.w2() + h] * t[h];
        }
        let e = out - s.y()[k];
        loss += e * e / n;
        let c = 2.0 * e / n;
        g[layout.b2()] += c;
        for i in 0..layout.skips() {
            g[layout.skip() + i] += c * x[i];
        }
        for h in 0..layout.hidden {
            g[layout.w2() + h] += c * t[h];
            let d = c * p[layout.w2() + h] * (1.0 - t[h] * t[h]);
            g[layout.b1() + h] += d;
            for (i, xi) in x.iter().enumerate() {
                g[layout.w1_at(h, i)] += d * xi;
            }
        }
    }
    (loss, g)
}

/// x uniform in [-1, 1]^I, y = sin(2 x0) cos(x1) + 0.3 x0 x1 (the peers' benchmark problem)
/// plus a little noise.
fn samples(rng: &mut Rng, inputs: usize, n: usize) -> Samples {
    let x: Vec<f64> = (0..n * inputs).map(|_| rng.uniform(-1.0, 1.0)).collect();
    let y = x
        .chunks(inputs)
        .map(|r| {
            let x1 = r.get(1).copied().unwrap_or(0.5);
            common::problem::target(&[r[0], x1]) + 0.05 * rng.uniform(-1.0, 1.0)
        })
        .collect();
    Samples::new(inputs, x, y).unwrap()
}

/// Random parameters of a plausible scale: first layer U(-2, 2) / sqrt(I), w2 U(-2, 2) / sqrt(H).
fn params(rng: &mut Rng, layout: Layout) -> Vec<f64> {
    let mut p = vec![0.0; layout.len()];
    let s1 = 2.0 / (layout.inputs as f64).sqrt();
    let s2 = 2.0 / (layout.hidden as f64).sqrt();
    for (k, v) in p.iter_mut().enumerate() {
        let s = if k < layout.w2() || k >= layout.b2() {
            s1
        } else {
            s2
        };
        *v = rng.uniform(-s, s);
    }
    p
}

fn rel_inf(got: &[f64], want: &[f64]) -> f64 {
    assert_eq!(got.len(), want.len());
    let num = got
        .iter()
        .zip(want)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let den = want.iter().map(|v| v.abs()).fold(0.0, f64::max);
    num / den.max(1e-300)
}

fn engine(test: &str) -> Option<GpuEngine> {
    let ctx = common::gpu_or_skip(test)?;
    Some(GpuEngine::new(Arc::new(ctx)).expect("GPU engine"))
}

fn bits(evals: &[Evaluation]) -> Vec<Vec<u64>> {
    evals
        .iter()
        .map(|e| {
            std::iter::once(e.loss.to_bits())
                .chain(e.gradient.iter().map(|g| g.to_bits()))
                .collect()
        })
        .collect()
}

/// Sample sets of every awkward size: 1 sample, just below and above a chunk, several chunks
/// that are not a power of two (the pairwise cascade), for I = 1, 2, 3 and 8.
fn sample_sets(rng: &mut Rng, gpu: &GpuEngine) -> Vec<Samples> {
    let chunk = |inputs| gpu.chunk(inputs);
    vec![
        samples(rng, 1, 1),
        samples(rng, 2, chunk(2) - 1),
        samples(rng, 2, 4 * chunk(2) + 3),
        samples(rng, 3, chunk(3) + 1),
        samples(rng, 8, chunk(8) + 7),
        samples(rng, 5, 2 * chunk(5) - 3),
        samples(rng, 2, 1),
    ]
}

/// A random batch: hidden sizes from 1 to 256 (including 1, 4k +- 1 and 256) on random sample
/// sets, every other one a cascade.
fn batch(rng: &mut Rng, sets: &[Samples]) -> Vec<(Layout, usize, Vec<f64>)> {
    [1, 2, 3, 4, 5, 7, 9, 16, 19, 33, 60, 61, 100, 129, 200, 256]
        .into_iter()
        .enumerate()
        .map(|(k, h)| {
            let s = below(rng, sets.len());
            let arch = Arch::ALL[k % 2];
            let layout = Layout::with_arch(sets[s].inputs(), h, arch).unwrap();
            let p = params(rng, layout);
            (layout, s, p)
        })
        .collect()
}

#[test]
fn random_batches_agree_with_f64_within_1e_4() {
    let Some(mut gpu) = engine("random_batches_agree_with_f64_within_1e_4") else {
        return;
    };
    let mut rng = Rng::seed_from_u64(5);
    let sets = sample_sets(&mut rng, &gpu);
    let ids: Vec<SamplesId> = sets.iter().map(|s| gpu.add_samples(s).unwrap()).collect();
    let mut cpu = CpuEngine::new();
    let cpu_ids: Vec<SamplesId> = sets.iter().map(|s| cpu.add_samples(s).unwrap()).collect();
    for round in 0..2 {
        let nets = batch(&mut rng, &sets);
        let requests: Vec<Request> = nets
            .iter()
            .map(|(layout, s, p)| Request {
                layout: *layout,
                samples: ids[*s],
                params: p,
                gradient: true,
            })
            .collect();
        let got = gpu.evaluate(&requests).unwrap();
        assert_eq!(got.len(), nets.len());
        let on_cpu: Vec<Request> = requests
            .iter()
            .zip(&nets)
            .map(|(r, (_, s, _))| Request {
                samples: cpu_ids[*s],
                ..*r
            })
            .collect();
        let want = cpu.evaluate(&on_cpu).unwrap();
        let mut worst = (0.0f64, 0.0f64);
        for (((layout, s, p), ev), c) in nets.iter().zip(&got).zip(&want) {
            // The f64 CPU engine (src/engine/cpu.rs) ...
            let el = (ev.loss - c.loss).abs() / c.loss;
            let eg = rel_inf(&ev.gradient, &c.gradient);
            assert!(
                el < TOLERANCE && eg < TOLERANCE,
                "round {round}, {layout:?}: against the CPU engine loss rel {el:e}, \
                 gradient rel {eg:e}"
            );
            // ... and the plain loop written here from the definitions.
            let (loss, g) = reference(*layout, p, &sets[*s]);
            let el = (ev.loss - loss).abs() / loss.max(1e-300);
            let eg = rel_inf(&ev.gradient, &g);
            assert!(
                el < TOLERANCE && eg < TOLERANCE,
                "round {round}, {layout:?} on {} samples: loss {} vs {loss} (rel {el:e}), \
                 gradient rel {eg:e}",
                sets[*s].len(),
                ev.loss
            );
            worst = (worst.0.max(el), worst.1.max(eg));
        }
        eprintln!(
            "round {round}: worst relative error: loss {:.1e}, gradient {:.1e}",
            worst.0, worst.1
        );
    }
}

#[test]
fn results_are_bit_identical_run_to_run_and_alone_or_batched() {
    let Some(mut gpu) = engine("results_are_bit_identical") else {
        return;
    };
    let mut rng = Rng::seed_from_u64(11);
    let sets = [samples(&mut rng, 2, 3001), samples(&mut rng, 2, 17)];
    let ids: Vec<SamplesId> = sets.iter().map(|s| gpu.add_samples(s).unwrap()).collect();
    let nets: Vec<(Layout, usize, Vec<f64>)> = [1, 8, 19, 60, 130]
        .into_iter()
        .map(|h| {
            let l = Layout::new(2, h).unwrap();
            (l, h % 2, params(&mut rng, l))
        })
        .collect();
    let requests: Vec<Request> = nets
        .iter()
        .map(|(l, s, p)| Request {
            layout: *l,
            samples: ids[*s],
            params: p,
            gradient: true,
        })
        .collect();
    let first = bits(&gpu.evaluate(&requests).unwrap());
    assert_eq!(bits(&gpu.evaluate(&requests).unwrap()), first);
    // Reversed order, and one network at a time: each network's bits do not depend on its
    // neighbours in the batch.
    let reversed: Vec<Request> = requests.iter().rev().copied().collect();
    let mut back = bits(&gpu.evaluate(&reversed).unwrap());
    back.reverse();
    assert_eq!(back, first);
    for (k, r) in requests.iter().enumerate() {
        assert_eq!(
            bits(&gpu.evaluate(&[*r]).unwrap())[0],
            first[k],
            "request {k}"
        );
    }
    // A fresh engine on a fresh device gives the same bits.
    let Some(mut again) = engine("results_are_bit_identical (second engine)") else {
        return;
    };
    for s in &sets {
        again.add_samples(s).unwrap();
    }
    assert_eq!(bits(&again.evaluate(&requests).unwrap()), first);
}

#[test]
fn the_loss_only_kernel_gives_the_gradient_kernels_loss_bit_for_bit() {
    let Some(mut gpu) = engine("the_loss_only_kernel_gives_the_gradient_kernels_loss") else {
        return;
    };
    let mut rng = Rng::seed_from_u64(23);
    let sets = [
        samples(&mut rng, 3, 2 * gpu.chunk(3) + 5),
        samples(&mut rng, 3, 1),
    ];
    let ids: Vec<SamplesId> = sets.iter().map(|s| gpu.add_samples(s).unwrap()).collect();
    let nets: Vec<(Layout, usize, Vec<f64>)> = [1, 5, 33, 256]
        .into_iter()
        .enumerate()
        .map(|(k, h)| {
            let l = Layout::new(3, h).unwrap();
            (l, k % 2, params(&mut rng, l))
        })
        .collect();
    fn request<'a>(
        (l, s, p): &'a (Layout, usize, Vec<f64>),
        ids: &[SamplesId],
        gradient: bool,
    ) -> Request<'a> {
        Request {
            layout: *l,
            samples: ids[*s],
            params: p,
            gradient,
        }
    }
    // Mixed in one round: gradient and loss-only requests of the same networks.
    let mut mixed: Vec<Request> = nets.iter().map(|n| request(n, &ids, true)).collect();
    mixed.extend(nets.iter().map(|n| request(n, &ids, false)));
    let got = gpu.evaluate(&mixed).unwrap();
    let m = nets.len();
    for k in 0..m {
        assert_eq!(got[k].gradient.len(), nets[k].0.len());
        assert!(got[m + k].gradient.is_empty());
        assert_eq!(got[m + k].loss.to_bits(), got[k].loss.to_bits(), "net {k}");
    }
    // A loss-only round on its own.
    let alone: Vec<Request> = nets.iter().map(|n| request(n, &ids, false)).collect();
    for (k, ev) in gpu.evaluate(&alone).unwrap().iter().enumerate() {
        assert_eq!(ev.loss.to_bits(), got[k].loss.to_bits(), "net {k}");
        let (loss, _) = reference(nets[k].0, &nets[k].2, &sets[nets[k].1]);
        assert!((ev.loss - loss).abs() < TOLERANCE * loss);
    }
}

#[test]
fn predict_agrees_with_the_f64_forward_pass() {
    let Some(mut gpu) = engine("predict_agrees_with_the_f64_forward_pass") else {
        return;
    };
    let mut rng = Rng::seed_from_u64(31);
    for ((inputs, hidden, n), arch) in [(1, 1, 1), (3, 37, 2 * gpu.chunk(3) + 1), (8, 256, 300)]
        .into_iter()
        .flat_map(|c| Arch::ALL.map(|a| (c, a)))
    {
        let layout = Layout::with_arch(inputs, hidden, arch).unwrap();
        let p = params(&mut rng, layout);
        let x: Vec<f64> = (0..n * inputs).map(|_| rng.uniform(-1.5, 1.5)).collect();
        let got = gpu.predict(layout, &p, &x).unwrap();
        let want = forward(layout, &p, &x);
        assert_eq!(got.len(), n);
        let err = rel_inf(&got, &want);
        assert!(
            err < 1e-5,
            "{layout:?}, {n} samples: relative error {err:e}"
        );
    }
    // The outputs are the ones the loss is computed from: their mean squared error is the loss.
    let s = samples(&mut rng, 2, 999);
    let id = gpu.add_samples(&s).unwrap();
    let layout = Layout::new(2, 12).unwrap();
    let p = params(&mut rng, layout);
    let out = gpu.predict(layout, &p, s.x()).unwrap();
    let mse = out
        .iter()
        .zip(s.y())
        .map(|(o, y)| (o - y) * (o - y))
        .sum::<f64>()
        / s.len() as f64;
    let loss = gpu
        .evaluate(&[Request {
            layout,
            samples: id,
            params: &p,
            gradient: false,
        }])
        .unwrap()[0]
        .loss;
    assert!((mse - loss).abs() < 1e-5 * loss, "{mse} vs {loss}");
}

#[test]
fn sample_sets_added_later_keep_the_earlier_ones_and_passes_split_large_rounds() {
    let Some(gpu) = engine("sample_sets_added_later_keep_the_earlier_ones") else {
        return;
    };
    // Room for the partial sums of only a few networks: the round runs in several passes.
    let mut gpu = gpu.with_partial_sums_limit(4 * 150);
    let mut rng = Rng::seed_from_u64(41);
    let mut sets = Vec::new();
    let mut ids = Vec::new();
    // Each set is larger than the one before: the resident buffer grows (and copies) often.
    for k in 0..5 {
        let s = samples(&mut rng, 2, 50 + 700 * k);
        ids.push(gpu.add_samples(&s).unwrap());
        sets.push(s);
    }
    let layout = Layout::new(2, 9).unwrap(); // 37 parameters, 38 partial sums per chunk
    let ps: Vec<Vec<f64>> = (0..5).map(|_| params(&mut rng, layout)).collect();
    let requests: Vec<Request> = (0..5)
        .map(|k| Request {
            layout,
            samples: ids[k],
            params: &ps[k],
            gradient: true,
        })
        .collect();
    let got = gpu.evaluate(&requests).unwrap();
    for k in 0..5 {
        let (loss, g) = reference(layout, &ps[k], &sets[k]);
        assert!((got[k].loss - loss).abs() < TOLERANCE * loss, "set {k}");
        assert!(rel_inf(&got[k].gradient, &g) < TOLERANCE, "set {k}");
    }
    // A network whose own partial sums exceed the cap is refused as a device limit.
    let big = Layout::new(2, 60).unwrap();
    let p = params(&mut rng, big);
    let e = gpu
        .evaluate(&[Request {
            layout: big,
            samples: ids[4],
            params: &p,
            gradient: true,
        }])
        .unwrap_err();
    assert!(
        matches!(&e, EngineError::Device(m) if m.contains("partial sums")),
        "{e}"
    );
}

#[test]
fn bad_requests_are_refused_like_every_engine_refuses_them() {
    let Some(mut gpu) = engine("bad_requests_are_refused") else {
        return;
    };
    let mut rng = Rng::seed_from_u64(43);
    let id = gpu.add_samples(&samples(&mut rng, 2, 10)).unwrap();
    let l = Layout::new(2, 3).unwrap();
    let p = params(&mut rng, l);
    let ok = Request {
        layout: l,
        samples: id,
        params: &p,
        gradient: true,
    };
    assert!(gpu.evaluate(&[]).unwrap().is_empty());
    let unknown = Request {
        samples: SamplesId(9),
        ..ok
    };
    assert!(matches!(
        gpu.evaluate(&[ok, unknown]),
        Err(EngineError::UnknownSamples { request: 1, .. })
    ));
    let l3 = Layout::new(3, 3).unwrap();
    let p3 = vec![0.0; l3.len()];
    let mismatch = Request {
        layout: l3,
        params: &p3,
        ..ok
    };
    assert!(matches!(
        gpu.evaluate(&[mismatch]),
        Err(EngineError::InputMismatch { request: 0, .. })
    ));
    let short = Request {
        params: &p[1..],
        ..ok
    };
    assert!(matches!(
        gpu.evaluate(&[short]),
        Err(EngineError::ParamLength { request: 0, .. })
    ));
    let mut nan = p.clone();
    nan[4] = f64::NAN;
    let e = gpu
        .evaluate(&[ok, Request { params: &nan, ..ok }])
        .unwrap_err()
        .to_string();
    assert!(e.contains("request 1") && e.contains("parameter 4"), "{e}");
    let e = gpu.predict(l, &p, &[0.5; 5]).unwrap_err().to_string();
    assert!(e.contains("5 values"), "{e}");
    let huge = Samples::new(2, vec![1e300, 0.0], vec![0.0]).unwrap();
    let e = gpu.add_samples(&huge).unwrap_err().to_string();
    assert!(e.contains("sample 0") && e.contains("input 0"), "{e}");
    // None of that broke the engine.
    assert_eq!(gpu.evaluate(&[ok]).unwrap().len(), 1);
}

/// Destroys the device under a working engine: the next call reports a device error (no panic,
/// no hang), and the fallback wrapper (as `engine::open_engine` builds it for `auto`)
/// continues on the CPU engine with the same sample sets.
#[test]
fn a_lost_device_is_an_error_and_the_fallback_continues_the_run() {
    let Some(ctx) = common::gpu_or_skip("a_lost_device_is_an_error") else {
        return;
    };
    let ctx: Arc<GpuContext> = Arc::new(ctx);
    let gpu = GpuEngine::new(Arc::clone(&ctx)).unwrap();
    let mut engine = FallbackEngine::new(Box::new(gpu), || {
        Ok(Box::new(CpuEngine::new()) as Box<dyn GradientEngine>)
    });
    let mut rng = Rng::seed_from_u64(47);
    let s = samples(&mut rng, 2, 500);
    let id = engine.add_samples(&s).unwrap();
    let l = Layout::new(2, 7).unwrap();
    let p = params(&mut rng, l);
    let round = [Request {
        layout: l,
        samples: id,
        params: &p,
        gradient: true,
    }];
    let on_gpu = engine.evaluate(&round).unwrap();
    assert!(engine.switched().is_none(), "{}", engine.name());
    ctx.device().destroy();
    let after = engine.evaluate(&round).unwrap();
    let why = engine.switched().expect("switched to the fallback");
    assert!(why.contains(&CpuEngine::new().name()), "{why}");
    // The failed round came back from the CPU engine: exactly its result.
    let mut cpu = CpuEngine::new();
    let cid = cpu.add_samples(&s).unwrap();
    let want = cpu
        .evaluate(&[Request {
            samples: cid,
            ..round[0]
        }])
        .unwrap();
    assert_eq!(after, want);
    assert!((on_gpu[0].loss - want[0].loss).abs() < TOLERANCE * want[0].loss);

    // The bare engine on a lost device: a clear error, every time.
    let Some(ctx) = common::gpu_or_skip("a_lost_device_is_an_error (bare)") else {
        return;
    };
    let ctx = Arc::new(ctx);
    let mut gpu = GpuEngine::new(Arc::clone(&ctx)).unwrap();
    let id = gpu.add_samples(&s).unwrap();
    ctx.device().destroy();
    for _ in 0..2 {
        let e = gpu.evaluate(&[Request {
            samples: id,
            ..round[0]
        }]);
        assert!(matches!(&e, Err(EngineError::Device(_))), "{e:?}");
    }
    assert!(matches!(gpu.add_samples(&s), Err(EngineError::Device(_))));
}
