//! The CPU engine's inner loops: loss and gradient of one network on one chunk of samples.
//!
//! Samples are processed eight at a time ("lanes", one AVX-512 register of f64, two AVX2
//! registers) in blocks of [`BLOCK`] lane vectors. For each block the forward pass walks the
//! hidden units, evaluating the activation on whole lane vectors with a branch-free polynomial
//! ([`tanh`]), and keeps the activations of the block in a small scratch buffer; the backward
//! pass walks the hidden units again and accumulates per-lane partial sums. Every arithmetic
//! step is a plain IEEE operation or a fused multiply-add (`f64::mul_add`), applied lane by lane
//! in a fixed order; each instruction set has its own activation ([`avx2`], [`avx512`], the
//! portable [`tanh`]), so the paths agree to a few 1e-15.
//!
//! The kernels work with `s = (1 - tanh a) / 2 = 1 / (1 + e^(2a))` instead of `t = tanh a`:
//! it is what the AVX-512 `tanh` computes before its last step `t = 1 - 2 s`, and that step
//! folds into the output weights, `b2 + sum_h w2[h] t_h = (b2 + sum_h w2[h]) + sum_h (-2 w2[h])
//! s_h`. With `1 - t^2 = 4 s (1 - s)` the gradient (for residual `r_n = net(x_n) - y_n`) is
//!
//! ```text
//! dL/dw2[h]    = (2/N) (sum_n r_n - 2 sum_n r_n s_hn)
//! dL/db1[h]    = (2/N) 4 w2[h] sum_n r_n s_hn (1 - s_hn)
//! dL/dW1[h, i] = (2/N) 4 w2[h] sum_n r_n s_hn (1 - s_hn) x_ni
//! dL/db2       = (2/N) sum_n r_n
//! ```
//!
//! so the per-sample work of the backward pass is four multiply-adds and adds per hidden unit
//! plus one per input, and the factors `w2[h]`, `4` and `2/N` are applied once per network
//! ([`crate::engine::cpu`]'s `finish_gradient`). Per eight (sample, hidden unit) pairs and `I`
//! inputs the AVX-512 gradient kernel issues `I + 1` (forward sums) `+ 18` (activation) `+ 4 +
//! I` (backward sums) vector instructions, `2 I + 23` (it was `2 I + 26` with the previous
//! `tanh` and the `1 - 2 s` step in the loop); the loss-only kernel `I + 19` (was `I + 22`).

// Lanes and blocks are indexed explicitly: the fixed-size loops are what the vectoriser maps
// onto registers.
#![allow(clippy::needless_range_loop)]

/// Samples per lane vector.
pub const LANES: usize = 8;
/// Lane vectors per block (the forward pass keeps `BLOCK` independent `tanh` chains in flight).
pub const BLOCK: usize = 4;
/// Samples per block; sample sets are padded to a multiple of this.
pub const BLOCK_SAMPLES: usize = LANES * BLOCK;

/// One lane vector.
pub type V = [f64; LANES];

const ZERO: V = [0.0; LANES];

use crate::nn::activation::{tanh, LOG2E, TANH_CLAMP};

/// The activation `s = (1 - tanh a) / 2` of a lane vector (see the module docs), the one
/// instruction-set-specific step of the kernels. The kernels are generic over it: [`Portable`]
/// evaluates the portable [`tanh`] lane by lane; the AVX-512 token [`crate::simd::Avx512`] runs
/// [`avx512::half_one_minus_tanh8`]. A wide activation needs a token, and only feature
/// detection makes tokens, so safe code cannot run AVX-512 instructions on a processor
/// without them.
pub trait Activation: Copy {
    /// `(1 - tanh a) / 2`, lane by lane.
    fn half_one_minus_tanh(self, a: &V) -> V;
}

/// The portable activation: [`tanh`] lane by lane, for any processor.
#[derive(Debug, Clone, Copy, Default)]
pub struct Portable;

impl Activation for Portable {
    #[inline(always)]
    fn half_one_minus_tanh(self, a: &V) -> V {
        let mut s = ZERO;
        for l in 0..LANES {
            s[l] = (-0.5f64).mul_add(tanh(a[l]), 0.5);
        }
        s
    }
}

#[cfg(target_arch = "x86_64")]
impl Activation for crate::simd::Avx512 {
    #[inline(always)]
    fn half_one_minus_tanh(self, a: &V) -> V {
        // SAFETY: a token exists only where AVX-512F and DQ were detected.
        unsafe { avx512::half_one_minus_tanh8(a) }
    }
}

#[cfg(target_arch = "x86_64")]
impl Activation for crate::simd::Avx2Fma {
    #[inline(always)]
    fn half_one_minus_tanh(self, a: &V) -> V {
        // SAFETY: a token exists only where AVX2 and FMA were detected.
        unsafe { avx2::half_one_minus_tanh8(a) }
    }
}

#[cfg(target_arch = "x86_64")]
pub mod avx2 {
    //! `tanh` for AVX2 and FMA, designed for what those instructions offer: no 16-entry
    //! permute (so no table), no `vscalefpd` (so `2^n` by integer adds and shifts into the
    //! exponent field) and no f64 reciprocal estimate (so one `vdivpd`, which runs on the
    //! divider beside the FMA pipes). 19 instructions per four values, 18 of them on the FMA
    //! and vector-integer pipes.
    use super::{LANES, LOG2E, TANH_CLAMP, V};
    use std::arch::x86_64::*;

    /// `2^u` on `|u| <= 1/2`, constant term first: `1 + c1 u + ... + c10 u^10`, the ten
    /// coefficients a minimax fit of the relative error (Lawson's iteratively reweighted least
    /// squares on 600 Chebyshev nodes, 40-digit mpmath), relative error 2.2e-16 with the
    /// coefficients rounded to f64. The constant term is exactly 1 so that `tanh(0) = 0`.
    const EXP2_POLY: [f64; 11] = [
        1.0,
        0.693_147_180_559_949_2,
        0.240_226_506_959_091,
        0.055_504_108_664_481_77,
        0.009_618_129_107_983_141,
        0.001_333_355_822_580_661_8,
        0.000_154_035_299_942_636_7,
        1.525_265_942_445_067_5e-5,
        1.321_565_357_905_002_6e-6,
        1.020_832_355_558_971_2e-7,
        7.038_183_077_769_051e-9,
    ];

    /// `1.5 * 2^52`: adding it rounds to an integer `n`, held in the low mantissa bits.
    const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;

    /// `q = (1 - tanh x) / 2 = 1 / (1 + 2^y)`, `y = 2 log2(e) x`, for four lanes: `x` clamped
    /// to `|x| <= 19.1` (so `|y| <= 55.2` and every `2^n` is a normal number); `y = n + u`
    /// with `n` the nearest integer and `|u| <= 1/2` (Muller, "Elementary Functions", 3rd ed.
    /// 2016, ch. 11); `2^u` by the degree-10 polynomial; `2^n` built as the bits `(n + 1023)
    /// << 52` from the rounding constant's low mantissa bits; `1 + 2^n p(u)` as one fused
    /// multiply-add; the reciprocal by one correctly rounded division.
    ///
    /// Instructions per four values: clamp 2, reduction 3, polynomial 10, `2^n` 2 (integer
    /// add and shift), `1 + 2^y` 1, division 1: 19. Since `|dq/q| <= |de/e| / 4` for `e =
    /// 2^y`, the result's absolute error stays near one rounding of `q` (measured against
    /// `f64::tanh` for the derived `tanh`: see `tests::avx2_tanh_matches_std`). `x = 0` gives
    /// exactly `1/2`, `+-inf` and huge values give exactly `0` and `1`, NaN propagates
    /// (`vminpd`/`vmaxpd` return the NaN operand placed second, and NaN stays NaN through the
    /// polynomial and the multiply-add whatever the exponent bits are).
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn half_one_minus_tanh4(x: __m256d) -> __m256d {
        let one = _mm256_set1_pd(1.0);
        let x = _mm256_min_pd(_mm256_set1_pd(TANH_CLAMP), x);
        let x = _mm256_max_pd(_mm256_set1_pd(-TANH_CLAMP), x);
        let c = _mm256_set1_pd(2.0 * LOG2E);
        let magic = _mm256_set1_pd(ROUND_MAGIC);
        let kb = _mm256_fmadd_pd(x, c, magic);
        // n exactly; u = y - n in [-1/2, 1/2] with one rounding.
        let n = _mm256_sub_pd(kb, magic);
        let u = _mm256_fmsub_pd(x, c, n);
        let mut p = _mm256_set1_pd(EXP2_POLY[10]);
        for c in EXP2_POLY[..10].iter().rev() {
            p = _mm256_fmadd_pd(p, u, _mm256_set1_pd(*c));
        }
        // kb's mantissa is 2^51 + n; shifting left by 52 keeps the low 12 bits of n + 1023,
        // which lie in [968, 1079]: the biased exponent of 2^n, with a zero sign bit.
        let e = _mm256_add_epi64(_mm256_castpd_si256(kb), _mm256_set1_epi64x(1023));
        let scale = _mm256_castsi256_pd(_mm256_slli_epi64::<52>(e));
        let d = _mm256_fmadd_pd(p, scale, one);
        _mm256_div_pd(one, d)
    }

    /// [`half_one_minus_tanh4`] on the two halves of a lane vector.
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn half_one_minus_tanh8(a: &V) -> V {
        let lo = half_one_minus_tanh4(_mm256_loadu_pd(a.as_ptr()));
        let hi = half_one_minus_tanh4(_mm256_loadu_pd(a.as_ptr().add(4)));
        let mut out = [0.0; LANES];
        _mm256_storeu_pd(out.as_mut_ptr(), lo);
        _mm256_storeu_pd(out.as_mut_ptr().add(4), hi);
        out
    }

    /// `tanh x = 1 - 2 q` of one value with [`half_one_minus_tanh8`] (for tests).
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn tanh1(x: f64) -> f64 {
        (-2.0f64).mul_add(half_one_minus_tanh8(&[x; LANES])[0], 1.0)
    }
}

#[cfg(target_arch = "x86_64")]
pub mod avx512 {
    //! `tanh` with AVX-512 instructions that have no portable equivalent: `vpermt2pd` looks up
    //! `2^(j/16)` in a 16-entry table held in two registers, `vscalefpd` multiplies by `2^n`,
    //! and `vrcp14pd` (relative error below 2^-14) seeds two Newton steps for the reciprocal:
    //! 19 instructions (21 micro-ops: `vrcp14pd` is three) per eight values.
    use super::{LANES, LOG2E, TANH_CLAMP, V};
    use std::arch::x86_64::*;

    /// `2^u` on `|u| <= 1/32`, constant term first: `1 + c1 u + ... + c5 u^5`, the five
    /// coefficients a minimax fit of the relative error (Lawson's iteratively reweighted least
    /// squares on 600 Chebyshev nodes, 40-digit mpmath), relative error 5.5e-15 with the
    /// coefficients rounded to f64. The constant term is exactly 1 so that `tanh(0) = 0`.
    const EXP2_32_POLY: [f64; 6] = [
        1.0,
        0.693_147_180_559_933_1,
        0.240_226_506_895_812_13,
        0.055_504_108_714_505_26,
        0.009_618_338_559_130_468,
        0.001_333_328_661_189_742,
    ];

    /// `1.5 * 2^48`: adding it rounds to a multiple of 1/16, leaving `16 v` in the low mantissa bits.
    const ROUND_MAGIC_16: f64 = 422_212_465_065_984.0;

    /// `2^(j/16)`, `j = 0..16`, correctly rounded.
    const EXP2_TABLE: [f64; 16] = [
        1.0,
        1.044_273_782_427_413_8,
        1.090_507_732_665_257_7,
        1.138_788_634_756_691_6,
        1.189_207_115_002_721,
        1.241_857_812_073_484,
        1.296_839_554_651_009_6,
        1.354_255_546_936_892_7,
        std::f64::consts::SQRT_2,
        1.476_826_145_939_499_3,
        1.542_210_825_407_940_7,
        1.610_490_331_949_254_3,
        1.681_792_830_507_429,
        1.756_252_160_373_299_5,
        1.834_008_086_409_342_4,
        1.915_206_561_397_147_4,
    ];

    /// `tanh(x) = 1 - 2 / (1 + 2^y)`, `y = 2 log2(e) x`, for eight lanes: `x` clamped to
    /// `|x| <= 19.1`; `y = K/16 + u` with `K` the nearest integer to `16 y`, `K = 16 n + j`,
    /// `2^y = 2^n 2^(j/16) 2^u` (Tang's table-driven method, ACM TOMS 15(2), 1989) with a
    /// degree-5 polynomial `p(u)`; `1 + 2^y` as one fused multiply-add `(2^n 2^(j/16)) p(u) +
    /// 1`; `1 / (1 + 2^y)` by `vrcp14pd` and two Newton steps (`2^-14 -> 2^-28 -> 2^-56`).
    ///
    /// Instructions per eight values: clamp 2, reduction 3, polynomial 5, table 1, `vscalefpd`
    /// 1, `1 + 2^y` 1, reciprocal 1 + 4, `1 - 2q` 1: 19 (the previous version, with a degree-6
    /// polynomial and a separate multiply and add, took 21 and had an error of 3.3e-16).
    /// Measured absolute error against `f64::tanh`: at most 3.0e-15, near `x = 0.026` (small
    /// `|x|`, where the polynomial's relative error enters `tanh` with weight 1/2;
    /// `tests::avx512_tanh_matches_std_to_3_5e_15` scans `[-25, 25]` about 1/4096 apart,
    /// `[-1/2, 1/2]` about 4e-6 apart, subnormals, both sides of the clamp and huge values).
    /// `tanh(0) = 0` and `tanh(+-inf) = tanh(+-1e300) = +-1` exactly, `|tanh| <= 1`, and NaN
    /// propagates.
    ///
    /// # Safety
    /// The CPU must support AVX-512F and AVX-512DQ.
    #[inline]
    #[target_feature(enable = "avx512f,avx512dq")]
    pub unsafe fn tanh8(a: &V) -> V {
        let q = _mm512_loadu_pd(half_one_minus_tanh8(a).as_ptr());
        let one = _mm512_set1_pd(1.0);
        let t = _mm512_fnmadd_pd(_mm512_set1_pd(2.0), q, one);
        let mut out = [0.0; LANES];
        _mm512_storeu_pd(out.as_mut_ptr(), t);
        out
    }

    /// `q = (1 - tanh x) / 2 = 1 / (1 + 2^y)` for eight lanes: [`tanh8`] without its last
    /// step `1 - 2 q` (18 instructions), which the kernels fold into the output weights.
    /// `q` is in `[0, 1]`; its absolute error is half that of [`tanh8`].
    ///
    /// # Safety
    /// The CPU must support AVX-512F and AVX-512DQ.
    #[inline]
    #[target_feature(enable = "avx512f,avx512dq")]
    pub unsafe fn half_one_minus_tanh8(a: &V) -> V {
        let x = _mm512_loadu_pd(a.as_ptr());
        let one = _mm512_set1_pd(1.0);
        // Clamp to [-19.1, 19.1]; (v)minpd and (v)maxpd return their second operand when one
        // is NaN, so NaN goes on as NaN. (`vrangepd` would clamp in one instruction, but it
        // returns the number when one operand is a NaN.)
        let x = _mm512_min_pd(_mm512_set1_pd(TANH_CLAMP), x);
        let x = _mm512_max_pd(_mm512_set1_pd(-TANH_CLAMP), x);
        let c = _mm512_set1_pd(2.0 * LOG2E);
        let kb = _mm512_fmadd_pd(x, c, _mm512_set1_pd(ROUND_MAGIC_16));
        // k = K / 16 exactly; u = y - k in [-1/32, 1/32] with one rounding.
        let k = _mm512_sub_pd(kb, _mm512_set1_pd(ROUND_MAGIC_16));
        let u = _mm512_fmsub_pd(x, c, k);
        let mut p = _mm512_set1_pd(EXP2_32_POLY[5]);
        for c in EXP2_32_POLY[..5].iter().rev() {
            p = _mm512_fmadd_pd(p, u, _mm512_set1_pd(*c));
        }
        // The low four bits of kb's mantissa are j = K mod 16; vpermt2pd reads just those.
        let lo = _mm512_loadu_pd(EXP2_TABLE.as_ptr());
        let hi = _mm512_loadu_pd(EXP2_TABLE.as_ptr().add(8));
        let t = _mm512_permutex2var_pd(lo, _mm512_castpd_si512(kb), hi);
        // vscalefpd multiplies by 2^floor(k) = 2^n (exactly, as 2^n 2^(j/16) stays normal).
        let d = _mm512_fmadd_pd(_mm512_scalef_pd(t, k), p, one);
        let mut q = _mm512_rcp14_pd(d);
        for _ in 0..2 {
            let r = _mm512_fnmadd_pd(d, q, one);
            q = _mm512_fmadd_pd(q, r, q);
        }
        let mut out = [0.0; LANES];
        _mm512_storeu_pd(out.as_mut_ptr(), q);
        out
    }

    /// [`tanh8`] of one value (for tests).
    ///
    /// # Safety
    /// The CPU must support AVX-512F and AVX-512DQ.
    #[target_feature(enable = "avx512f,avx512dq")]
    pub unsafe fn tanh1(x: f64) -> f64 {
        tanh8(&[x; LANES])[0]
    }
}

/// Views of one chunk of a packed sample set: input `i` of sample `s` is `x[i][s]`; `w[s]` is 1
/// for a real sample and 0 for padding. Lengths are equal and a multiple of [`BLOCK_SAMPLES`].
pub struct Chunk<'a, const I: usize> {
    /// Inputs, one slice per input.
    pub x: [&'a [f64]; I],
    /// Targets.
    pub y: &'a [f64],
    /// Sample weights (1 or 0).
    pub w: &'a [f64],
}

/// Raw sums of one chunk, in the network's parameter layout (see the module docs): on return
/// `grad[w1(h,i)] = sum r s (1-s) x_i`, `grad[b1(h)] = sum r s (1-s)`, `grad[w2(h)] = sum r s`,
/// `grad[b2] = sum r`; the return value is `sum r^2`. `scratch` is resized as needed.
#[inline(always)]
pub fn gradient_chunk<const I: usize, A: Activation>(
    act: A,
    hidden: usize,
    params: &[f64],
    chunk: &Chunk<'_, I>,
    scratch: &mut Vec<V>,
    grad: &mut [f64],
) -> f64 {
    let h_n = hidden;
    let (w1, rest) = params.split_at(h_n * I);
    let (b1, rest) = rest.split_at(h_n);
    let (w2, rest) = rest.split_at(h_n);
    let b2 = output_offset(rest[0], w2);
    let stride = I + 2;
    let need = h_n * BLOCK + h_n * stride;
    if scratch.len() < need {
        scratch.resize(need, ZERO);
    }
    let (tbuf, acc) = scratch.split_at_mut(h_n * BLOCK);
    let acc = &mut acc[..h_n * stride];
    acc.fill(ZERO);
    let mut loss = ZERO;
    let mut rsum = ZERO;
    let n = chunk.y.len();
    debug_assert_eq!(n % BLOCK_SAMPLES, 0);
    for base in (0..n).step_by(BLOCK_SAMPLES) {
        let mut xv = [[ZERO; BLOCK]; I];
        for i in 0..I {
            for k in 0..BLOCK {
                xv[i][k].copy_from_slice(&chunk.x[i][base + k * LANES..base + (k + 1) * LANES]);
            }
        }
        let mut out = [[b2; LANES]; BLOCK];
        for ((row, tb), (&bh, &vh)) in w1
            .chunks_exact(I)
            .zip(tbuf.chunks_exact_mut(BLOCK))
            .zip(b1.iter().zip(w2))
        {
            let vh = -2.0 * vh;
            for k in 0..BLOCK {
                let mut a = [bh; LANES];
                for i in 0..I {
                    for l in 0..LANES {
                        a[l] = row[i].mul_add(xv[i][k][l], a[l]);
                    }
                }
                let t = act.half_one_minus_tanh(&a);
                tb[k] = t;
                for l in 0..LANES {
                    out[k][l] = vh.mul_add(t[l], out[k][l]);
                }
            }
        }
        let mut e = [ZERO; BLOCK];
        for k in 0..BLOCK {
            let y = &chunk.y[base + k * LANES..base + (k + 1) * LANES];
            let w = &chunk.w[base + k * LANES..base + (k + 1) * LANES];
            for l in 0..LANES {
                let r = out[k][l] - y[l];
                let er = r * w[l];
                e[k][l] = er;
                loss[l] = er.mul_add(r, loss[l]);
                rsum[l] += er;
            }
        }
        for (a, tb) in acc.chunks_exact_mut(stride).zip(tbuf.chunks_exact(BLOCK)) {
            let mut gw2 = a[0];
            let mut gb1 = a[1];
            let mut gw1 = [ZERO; I];
            gw1.copy_from_slice(&a[2..]);
            for k in 0..BLOCK {
                for l in 0..LANES {
                    let s = tb[k][l];
                    let es = e[k][l] * s;
                    gw2[l] += es;
                    let q = (-es).mul_add(s, es);
                    gb1[l] += q;
                    for i in 0..I {
                        gw1[i][l] = q.mul_add(xv[i][k][l], gw1[i][l]);
                    }
                }
            }
            a[0] = gw2;
            a[1] = gb1;
            a[2..].copy_from_slice(&gw1);
        }
    }
    for (h, a) in acc.chunks_exact(stride).enumerate() {
        for i in 0..I {
            grad[h * I + i] = lane_sum(&a[2 + i]);
        }
        grad[h_n * I + h] = lane_sum(&a[1]);
        grad[h_n * I + h_n + h] = lane_sum(&a[0]);
    }
    grad[h_n * I + 2 * h_n] = lane_sum(&rsum);
    lane_sum(&loss)
}

/// `sum r^2` of one chunk (forward pass only).
#[inline(always)]
pub fn loss_chunk<const I: usize, A: Activation>(
    act: A,
    hidden: usize,
    params: &[f64],
    chunk: &Chunk<'_, I>,
) -> f64 {
    let h_n = hidden;
    let (w1, rest) = params.split_at(h_n * I);
    let (b1, rest) = rest.split_at(h_n);
    let (w2, rest) = rest.split_at(h_n);
    let b2 = output_offset(rest[0], w2);
    let mut loss = ZERO;
    let n = chunk.y.len();
    for base in (0..n).step_by(BLOCK_SAMPLES) {
        let mut xv = [[ZERO; BLOCK]; I];
        for i in 0..I {
            for k in 0..BLOCK {
                xv[i][k].copy_from_slice(&chunk.x[i][base + k * LANES..base + (k + 1) * LANES]);
            }
        }
        let mut out = [[b2; LANES]; BLOCK];
        for (row, (&bh, &vh)) in w1.chunks_exact(I).zip(b1.iter().zip(w2)) {
            let vh = -2.0 * vh;
            for k in 0..BLOCK {
                let mut a = [bh; LANES];
                for i in 0..I {
                    for l in 0..LANES {
                        a[l] = row[i].mul_add(xv[i][k][l], a[l]);
                    }
                }
                let t = act.half_one_minus_tanh(&a);
                for l in 0..LANES {
                    out[k][l] = vh.mul_add(t[l], out[k][l]);
                }
            }
        }
        for k in 0..BLOCK {
            let y = &chunk.y[base + k * LANES..base + (k + 1) * LANES];
            let w = &chunk.w[base + k * LANES..base + (k + 1) * LANES];
            for l in 0..LANES {
                let r = out[k][l] - y[l];
                loss[l] = (r * w[l]).mul_add(r, loss[l]);
            }
        }
    }
    lane_sum(&loss)
}

/// `b2 + sum_h w2[h]`, summed in `h` order: the output with every `s_h = 0` (see the module
/// docs).
#[inline(always)]
fn output_offset(b2: f64, w2: &[f64]) -> f64 {
    w2.iter().fold(b2, |acc, &v| acc + v)
}

/// Sum of the lanes in a fixed pairwise order.
#[inline(always)]
fn lane_sum(v: &V) -> f64 {
    ((v[0] + v[1]) + (v[2] + v[3])) + ((v[4] + v[5]) + (v[6] + v[7]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx512_tanh_matches_std_to_3_5e_15() {
        if crate::simd::Avx512::detect().is_none() {
            eprintln!("skipped: this CPU has no AVX-512");
            return;
        }
        // SAFETY: the features were detected above.
        let t = |x: f64| unsafe { avx512::tanh1(x) };
        let (worst, at) = crate::nn::activation::tests::worst_tanh_error(t);
        eprintln!("avx512 tanh: worst absolute error {worst:e} at x = {at}");
        assert!(
            worst < 3.5e-15,
            "worst absolute error {worst:e} at x = {at}"
        );
        assert_eq!(t(0.0), 0.0);
        assert_eq!(t(f64::INFINITY), 1.0);
        assert_eq!(t(f64::NEG_INFINITY), -1.0);
        assert_eq!(t(1e300), 1.0);
        assert_eq!(t(-1e300), -1.0);
        assert!(t(f64::NAN).is_nan());
        for k in 0..20_000 {
            let x = (k as f64 - 10_000.0) * 0.002_7;
            assert!(t(x).abs() <= 1.0, "|tanh({x})| > 1");
            assert!(t(x).is_finite());
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_tanh_matches_std() {
        if crate::simd::Avx2Fma::detect().is_none() {
            eprintln!("skipped: this CPU has no AVX2 and FMA");
            return;
        }
        // SAFETY: the features were detected above.
        let t = |x: f64| unsafe { avx2::tanh1(x) };
        let (worst, at) = crate::nn::activation::tests::worst_tanh_error(t);
        eprintln!("avx2 tanh: worst absolute error {worst:e} at x = {at}");
        assert!(worst < 1e-15, "worst absolute error {worst:e} at x = {at}");
        assert_eq!(t(0.0), 0.0);
        assert_eq!(t(f64::INFINITY), 1.0);
        assert_eq!(t(f64::NEG_INFINITY), -1.0);
        assert_eq!(t(1e300), 1.0);
        assert_eq!(t(-1e300), -1.0);
        assert!(t(f64::NAN).is_nan());
        assert!(t(-f64::NAN).is_nan());
        for k in 0..20_000 {
            let x = (k as f64 - 10_000.0) * 0.002_7;
            assert!(t(x).abs() <= 1.0, "|tanh({x})| > 1");
        }
        // Each lane is computed on its own.
        let a: V = [-30.0, -1.0, -0.25, 0.0, 1e-9, 0.5, 3.0, f64::NAN];
        // SAFETY: as above.
        let s = unsafe { avx2::half_one_minus_tanh8(&a) };
        for l in 0..7 {
            assert!((s[l] - 0.5 * (1.0 - a[l].tanh())).abs() < 1e-15, "lane {l}");
        }
        assert!(s[7].is_nan());
    }

    #[test]
    fn lane_sum_adds_every_lane() {
        let v = [1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0];
        assert_eq!(lane_sum(&v), 255.0);
    }
}
