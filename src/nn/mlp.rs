//! The network itself: a one-hidden-layer perceptron with tansig hidden units and a purelin
//! output.
//!
//! `tansig(n) = 2 / (1 + exp(-2n)) - 1` is mathematically `tanh(n)` (MATLAB's documentation of
//! `tansig`, after Vogl et al. 1988). Two evaluations exist:
//! - [`forward`] and [`loss_and_gradient`]: sample by sample with `std`'s `tanh`, the slow and
//!   simple reference the engines are tested against;
//! - [`Mlp::output`] and [`Mlp::outputs`], the inference path: eight samples at a time with the
//!   branch-free [`crate::nn::activation::tanh`] (a few 1e-16 from `std`'s), in loops the
//!   compiler vectorises; on x86-64 with AVX2 and FMA a copy compiled for them runs (detected
//!   at run time). Both copies do the same IEEE operations in the same order (`mul_add` is
//!   one fused operation in both), so they agree bit for bit, and `output(x)` equals the
//!   matching element of `outputs`.

use super::activation::tanh;
use super::layout::{Layout, LayoutError};

/// A network that cannot be built from the given parts.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MlpError {
    /// The shape itself is impossible.
    #[error(transparent)]
    Layout(#[from] LayoutError),
    /// The parameter vector does not fit the shape.
    #[error("a network with {inputs} inputs and {hidden} hidden units has {expected} parameters, got {got}")]
    ParamLength {
        /// Inputs of the shape.
        inputs: usize,
        /// Hidden units of the shape.
        hidden: usize,
        /// Parameters the shape has.
        expected: usize,
        /// Parameters given.
        got: usize,
    },
    /// A parameter is NaN or infinite.
    #[error("parameter {index} of the network is {value}; every weight must be finite")]
    NonFinite {
        /// Position in [`Layout`] order.
        index: usize,
        /// The value.
        value: f64,
    },
    /// An input row of the wrong width.
    #[error("the network takes {expected} inputs per sample, got {got}")]
    InputWidth {
        /// Inputs of the network.
        expected: usize,
        /// Values given (or left over).
        got: usize,
    },
}

/// A one-hidden-layer perceptron: shape plus parameters in [`Layout`] order.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    layout: Layout,
    params: Vec<f64>,
}

impl Mlp {
    /// A network from its shape and `layout.len()` finite parameters.
    pub fn new(layout: Layout, params: Vec<f64>) -> Result<Self, MlpError> {
        let layout = Layout::with_arch(layout.inputs, layout.hidden, layout.arch)?;
        if params.len() != layout.len() {
            return Err(MlpError::ParamLength {
                inputs: layout.inputs,
                hidden: layout.hidden,
                expected: layout.len(),
                got: params.len(),
            });
        }
        if let Some((index, &value)) = params.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(MlpError::NonFinite { index, value });
        }
        Ok(Self { layout, params })
    }

    /// The shape.
    pub fn layout(&self) -> Layout {
        self.layout
    }

    /// The parameters in [`Layout`] order.
    pub fn params(&self) -> &[f64] {
        &self.params
    }

    /// Gives the parameters back.
    pub fn into_params(self) -> Vec<f64> {
        self.params
    }

    /// The output for one input vector (`x.len()` must equal the number of inputs).
    pub fn output(&self, x: &[f64]) -> Result<f64, MlpError> {
        if x.len() != self.layout.inputs {
            return Err(MlpError::InputWidth {
                expected: self.layout.inputs,
                got: x.len(),
            });
        }
        let mut out = [0.0];
        infer(&self.layout, &self.params, x, &mut out);
        Ok(out[0])
    }

    /// Outputs for sample-major inputs (`x.len()` a multiple of the number of inputs).
    pub fn outputs(&self, x: &[f64]) -> Result<Vec<f64>, MlpError> {
        let ni = self.layout.inputs;
        if !x.len().is_multiple_of(ni) {
            return Err(MlpError::InputWidth {
                expected: ni,
                got: x.len() % ni,
            });
        }
        let mut out = vec![0.0; x.len() / ni];
        infer(&self.layout, &self.params, x, &mut out);
        Ok(out)
    }
}

/// Samples per lane vector of the inference loops.
const LANES: usize = 8;

/// Inference for sample-major `x` into `out` (one value per sample): the AVX2+FMA copy of
/// [`infer_lanes`] when the processor has both, else the portable one.
fn infer(layout: &Layout, params: &[f64], x: &[f64], out: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if let Some(t) = crate::simd::Avx2Fma::detect() {
        infer_avx2(t, layout, params, x, out);
        return;
    }
    infer_lanes(layout, params, x, out);
}

/// [`infer_lanes`] compiled for AVX2 and FMA, reached with the token that proves them.
#[cfg(target_arch = "x86_64")]
fn infer_avx2(
    _t: crate::simd::Avx2Fma,
    layout: &Layout,
    params: &[f64],
    x: &[f64],
    out: &mut [f64],
) {
    #[target_feature(enable = "avx2,fma")]
    unsafe fn run(layout: &Layout, params: &[f64], x: &[f64], out: &mut [f64]) {
        infer_lanes(layout, params, x, out);
    }
    // SAFETY: the token proves AVX2 and FMA.
    unsafe { run(layout, params, x, out) }
}

/// `out[n] = b2 [+ sum_i wl[i] x[n, i]] + sum_h w2[h] tanh(b1[h] + sum_i W1[h, i] x[n, i])`
/// (the direct terms for a cascade, added first), [`LANES`] samples at a
/// time: the inputs of a group are transposed into lane vectors (a short last group is padded
/// with zeros and its padding dropped), then each hidden unit's pre-activation, `tanh` and
/// contribution are computed lane by lane. The caller guarantees `params.len() ==
/// layout.len()` and `x.len() == out.len() * layout.inputs`.
#[inline(always)]
fn infer_lanes(layout: &Layout, params: &[f64], x: &[f64], out: &mut [f64]) {
    let ni = layout.inputs;
    let w1 = &params[layout.w1_at(0, 0)..layout.w1_at(0, 0) + layout.hidden * ni];
    let b1 = &params[layout.b1()..layout.b1() + layout.hidden];
    let w2 = &params[layout.w2()..layout.w2() + layout.hidden];
    let b2 = params[layout.b2()];
    let wl = &params[layout.skip()..layout.skip() + layout.skips()];
    let mut xs = vec![[0.0; LANES]; ni];
    for (rows, outs) in x.chunks(ni * LANES).zip(out.chunks_mut(LANES)) {
        for (l, row) in rows.chunks_exact(ni).enumerate() {
            for (i, &v) in row.iter().enumerate() {
                xs[i][l] = v;
            }
        }
        for xi in &mut xs {
            xi[outs.len()..].fill(0.0);
        }
        let mut acc = [b2; LANES];
        for (&w, xi) in wl.iter().zip(&xs) {
            for l in 0..LANES {
                acc[l] = w.mul_add(xi[l], acc[l]);
            }
        }
        for h in 0..layout.hidden {
            let mut a = [b1[h]; LANES];
            for (i, xi) in xs.iter().enumerate() {
                let w = w1[h * ni + i];
                for l in 0..LANES {
                    a[l] = w.mul_add(xi[l], a[l]);
                }
            }
            for l in 0..LANES {
                acc[l] = w2[h].mul_add(tanh(a[l]), acc[l]);
            }
        }
        outs.copy_from_slice(&acc[..outs.len()]);
    }
}

/// `b2 [+ sum_i wl[i] x[i]] + sum_h w2[h] tanh(b1[h] + sum_i W1[h, i] x[i])` for one sample
/// (the direct terms for a cascade); the caller guarantees `params.len() == layout.len()` and
/// `x.len() == layout.inputs`.
pub fn forward(layout: &Layout, params: &[f64], x: &[f64]) -> f64 {
    let ni = layout.inputs;
    let mut out = params[layout.b2()] + direct(layout, params, x);
    for h in 0..layout.hidden {
        let row = &params[layout.w1_at(h, 0)..layout.w1_at(h, 0) + ni];
        let a = row
            .iter()
            .zip(x)
            .fold(params[layout.b1() + h], |a, (w, v)| a + w * v);
        out += params[layout.w2() + h] * a.tanh();
    }
    out
}

/// Mean squared error and its gradient, sample by sample with `std` `tanh`: a slow, simple
/// reference for tests of the engines (`x` sample-major).
pub fn loss_and_gradient(layout: &Layout, params: &[f64], x: &[f64], y: &[f64]) -> (f64, Vec<f64>) {
    let ni = layout.inputs;
    let nh = layout.hidden;
    let scale = 2.0 / y.len() as f64;
    let mut loss = 0.0;
    let mut g = vec![0.0; layout.len()];
    let mut t = vec![0.0; nh];
    for (row, &target) in x.chunks_exact(ni).zip(y) {
        let mut out = params[layout.b2()] + direct(layout, params, row);
        for (h, th) in t.iter_mut().enumerate() {
            let a = (0..ni).fold(params[layout.b1() + h], |a, i| {
                a + params[layout.w1_at(h, i)] * row[i]
            });
            *th = a.tanh();
            out += params[layout.w2() + h] * *th;
        }
        let r = out - target;
        loss += r * r;
        let e = scale * r;
        g[layout.b2()] += e;
        for i in 0..layout.skips() {
            g[layout.skip() + i] += e * row[i];
        }
        for (h, &th) in t.iter().enumerate() {
            g[layout.w2() + h] += e * th;
            let d = e * params[layout.w2() + h] * (1.0 - th * th);
            g[layout.b1() + h] += d;
            for i in 0..ni {
                g[layout.w1_at(h, i)] += d * row[i];
            }
        }
    }
    (loss / y.len() as f64, g)
}

/// `sum_i wl[i] x[i]`, a cascade's direct terms (0 for the plain network).
fn direct(layout: &Layout, params: &[f64], x: &[f64]) -> f64 {
    params[layout.skip()..layout.skip() + layout.skips()]
        .iter()
        .zip(x)
        .map(|(w, v)| w * v)
        .sum()
}

/// Mean squared error alone (see [`loss_and_gradient`]).
pub fn loss(layout: &Layout, params: &[f64], x: &[f64], y: &[f64]) -> f64 {
    let sum: f64 = x
        .chunks_exact(layout.inputs)
        .zip(y)
        .map(|(row, &target)| (forward(layout, params, row) - target).powi(2))
        .sum();
    sum / y.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn output_is_the_formula_written_out() {
        let l = Layout::new(2, 2).unwrap();
        // W1 = [[1, 2], [3, 4]], b1 = [0.1, 0.2], w2 = [0.5, -1], b2 = 0.25
        let p = vec![1.0, 2.0, 3.0, 4.0, 0.1, 0.2, 0.5, -1.0, 0.25];
        let net = Mlp::new(l, p).unwrap();
        let x = [0.3, -0.2];
        let expected = 0.25 + 0.5 * (0.1 + 0.3 - 0.4f64).tanh() - (0.2 + 0.9 - 0.8f64).tanh();
        assert!((net.output(&x).unwrap() - expected).abs() < 1e-15);
        assert_eq!(
            net.outputs(&[0.3, -0.2, 0.3, -0.2]).unwrap(),
            vec![net.output(&x).unwrap(); 2]
        );
    }

    /// A seeded random network of the given shape and `n` random samples in `[-2, 2]^I`.
    fn random_case(inputs: usize, hidden: usize, n: usize, seed: u64) -> (Mlp, Vec<f64>) {
        random_arch_case(inputs, hidden, n, seed, crate::nn::Arch::Mlp)
    }

    fn random_arch_case(
        inputs: usize,
        hidden: usize,
        n: usize,
        seed: u64,
        arch: crate::nn::Arch,
    ) -> (Mlp, Vec<f64>) {
        let mut rng = crate::rng::Rng::seed_from_u64(seed);
        let l = Layout::with_arch(inputs, hidden, arch).unwrap();
        let p = (0..l.len()).map(|_| 3.0 * rng.next_f64() - 1.5).collect();
        let x = (0..n * inputs)
            .map(|_| 4.0 * rng.next_f64() - 2.0)
            .collect();
        (Mlp::new(l, p).unwrap(), x)
    }

    #[test]
    fn inference_agrees_with_the_std_reference_for_every_shape_and_length() {
        let shapes = [(1, 1), (2, 19), (3, 53), (8, 7), (2, 60)];
        for (k, &(inputs, hidden)) in shapes.iter().enumerate() {
            // Lengths below, at and across the lane width, so a short last group is covered.
            for (n, arch) in [1, 7, 8, 9, 31]
                .into_iter()
                .flat_map(|n| crate::nn::Arch::ALL.map(|a| (n, a)))
            {
                let (net, x) = random_arch_case(inputs, hidden, n, 10 * k as u64 + n as u64, arch);
                let out = net.outputs(&x).unwrap();
                assert_eq!(out.len(), n);
                let w2 = net.layout().w2();
                let scale: f64 = net.params()[w2..].iter().map(|w| 2.0 * w.abs()).sum();
                for (row, &o) in x.chunks_exact(inputs).zip(&out) {
                    let reference = forward(&net.layout(), net.params(), row);
                    assert!(
                        (o - reference).abs() <= 1e-14 * scale,
                        "{inputs}-{hidden}-1, {n} samples: {o} vs {reference}"
                    );
                    // One sample alone gives bit for bit what it gets inside a batch.
                    assert_eq!(net.output(row).unwrap().to_bits(), o.to_bits());
                }
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_copy_of_the_inference_is_bit_identical_to_the_portable_one() {
        let Some(t) = crate::simd::Avx2Fma::detect() else {
            eprintln!("skipped: this CPU has no AVX2 and FMA");
            return;
        };
        let (net, x) = random_case(3, 37, 101, 5);
        let mut portable = vec![0.0; 101];
        let mut avx2 = vec![0.0; 101];
        infer_lanes(&net.layout(), net.params(), &x, &mut portable);
        infer_avx2(t, &net.layout(), net.params(), &x, &mut avx2);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&portable), bits(&avx2));
    }

    #[test]
    fn bad_parts_are_refused() {
        let l = Layout::new(2, 3).unwrap();
        assert!(matches!(
            Mlp::new(l, vec![0.0; 5]),
            Err(MlpError::ParamLength { .. })
        ));
        let mut p = vec![0.0; l.len()];
        p[4] = f64::NAN;
        assert!(matches!(
            Mlp::new(l, p),
            Err(MlpError::NonFinite { index: 4, .. })
        ));
        let net = Mlp::new(l, vec![0.0; l.len()]).unwrap();
        assert!(matches!(
            net.output(&[1.0]),
            Err(MlpError::InputWidth {
                expected: 2,
                got: 1
            })
        ));
        assert!(net.outputs(&[1.0, 2.0, 3.0]).is_err());
    }

    #[test]
    fn reference_gradient_matches_central_differences() {
        for arch in crate::nn::Arch::ALL {
            central_differences(Layout::with_arch(3, 4, arch).unwrap());
        }
    }

    #[test]
    fn cascade_is_the_plain_network_plus_a_plane() {
        let (net, x) = random_arch_case(3, 5, 40, 9, crate::nn::Arch::Cascade);
        let l = net.layout();
        let plain = Mlp::new(
            Layout::new(3, 5).unwrap(),
            net.params()[..l.skip()].to_vec(),
        )
        .unwrap();
        let wl = &net.params()[l.skip()..];
        for row in x.chunks_exact(3) {
            let plane: f64 = wl.iter().zip(row).map(|(w, v)| w * v).sum();
            let d = net.output(row).unwrap() - plain.output(row).unwrap() - plane;
            assert!(d.abs() < 1e-13, "{d}");
        }
        // Far outside the data the hidden units saturate: the output grows like the plane.
        let far = |t: f64| net.output(&[t * wl[0], t * wl[1], t * wl[2]]).unwrap();
        let slope = (far(2e3) - far(1e3)) / 1e3;
        let expected: f64 = wl.iter().map(|w| w * w).sum();
        assert!(
            (slope - expected).abs() < 1e-9 * expected,
            "{slope} vs {expected}"
        );
    }

    fn central_differences(l: Layout) {
        let p: Vec<f64> = (0..l.len())
            .map(|k| ((k * 37 % 11) as f64 - 5.0) * 0.13)
            .collect();
        let x: Vec<f64> = (0..30)
            .map(|k| ((k * 17 % 13) as f64 - 6.0) / 6.0)
            .collect();
        let y: Vec<f64> = (0..10).map(|k| (k as f64 * 0.7).sin()).collect();
        let (f, g) = loss_and_gradient(&l, &p, &x, &y);
        assert!((f - loss(&l, &p, &x, &y)).abs() <= 1e-14 * f);
        for k in 0..l.len() {
            let h = 1e-5;
            let mut pp = p.clone();
            pp[k] += h;
            let fp = loss(&l, &pp, &x, &y);
            pp[k] -= 2.0 * h;
            let fm = loss(&l, &pp, &x, &y);
            let fd = (fp - fm) / (2.0 * h);
            assert!(
                (fd - g[k]).abs() <= 1e-7 * (1.0 + g[k].abs()),
                "param {k}: fd {fd} vs {}",
                g[k]
            );
        }
    }
}
