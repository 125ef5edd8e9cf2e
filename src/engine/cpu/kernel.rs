//! The CPU engine's inner loops: loss and gradient of one network on one chunk of samples.
//!
//! One source serves both precisions ([`Real`]): f64 samples are processed eight at a time
//! ("lanes", one AVX-512 register, two AVX2 registers), f32 samples sixteen at a time (the same
//! 64 bytes), in blocks of [`BLOCK`] lane vectors. For each block the forward pass walks the
//! hidden units, evaluating the activation on whole lane vectors with a branch-free polynomial,
//! and keeps the activations of the block in a small scratch buffer; the backward pass walks
//! the hidden units again and accumulates per-lane partial sums, which are added in f64 in a
//! fixed order at the end of the chunk (`lane_sum`). Every arithmetic step is a plain IEEE
//! operation or a fused multiply-add, applied lane by lane in a fixed order. Each instruction
//! set has its own f64 activation ([`avx2`], [`avx512`], the portable [`tanh`]), so the f64
//! paths agree to a few 1e-15; the f32 activation is one function
//! ([`half_one_minus_tanh_f32`], [`avx2::half_one_minus_tanh_block_f32`]), so the f32 paths agree bit
//! for bit.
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
//! and, for a cascade's direct weights (`out = ... + sum_i wl[i] x_i`), `dL/dwl[i] = (2/N)
//! sum_n r_n x_ni`: `I` multiply-adds per sample in each pass, not per (sample, unit) pair;
//! so the per-sample work of the backward pass is four multiply-adds and adds per hidden unit
//! plus one per input, and the factors `w2[h]`, `4` and `2/N` are applied once per network
//! ([`crate::engine::cpu`]'s `finish_gradient`).
//!
//! **Instruction counts** per lane vector of (sample, hidden unit) pairs with `I` inputs:
//!
//! | path | pairs per register | forward sums | activation | backward sums | gradient | loss only | of which FMA-class (gradient / loss) |
//! |---|---|---|---|---|---|---|---|
//! | AVX-512 f64 | 8 | `I + 1` | 18 | `4 + I` | `2 I + 23` | `I + 19` | `2 I + 16` / `I + 14` |
//! | AVX2 f64 | 4 | `I + 1` | 18 + `vdivpd` | `4 + I` | `2 I + 24` | `I + 20` | `2 I + 14` / `I + 12` |
//! | AVX2 f32 | 8 | `I + 1` | 14 + `vdivps` | `4 + I` | `2 I + 20` | `I + 16` | `2 I + 10` / `I + 8` |
//!
//! (plus, per hidden unit and block of eight registers, `I + 1` scalar multiplies that fold the
//! activation's scale into the unit's weights: see [`Activation::SCALE`]). The FMA-class
//! instructions (fused multiply-adds and multiplies: the forward sums, the polynomial and `1 +
//! 2^y` of the activation, and `e s`, `e s (1 - s)` and the input terms of the backward pass)
//! can only issue on the two FMA pipes of an AMD Zen or Intel core; the clamps, the range
//! reduction's add and subtractions, the integer exponent steps and plain adds go to the other
//! pipes and the division to the divider. Two FMA-class instructions per cycle is therefore the
//! kernels' limit on AVX2: 2.25 cycles per pair for f64 with `I = 2`, 0.88 cycles for f32.
//! On AVX-512 (f64: the activation's 13 FMA-class steps are the reduction's two, the
//! polynomial's five, `vscalefpd`, `1 + 2^y` and two Newton steps of two; `vrcp14pd` and the
//! table's permute not counted) a Zen 5 core issues 512-bit FMAs as fast as 256-bit ones (7.0e9
//! per second on one core of the 2026-12-25 host), so the limit per pair halves. The AVX-512
//! f32 path has the sums in 512-bit registers (`2 I + 3` / `I + 1` FMA-class per 16 pairs) and
//! the AVX2 f32 activation on each 256-bit half (14 FMA-class).
//!
//! How the AVX2 activations got there (each step measured with
//! `benches/programs/kernel_roofline.rs`, BENCHMARKS.md): a polynomial in Horner's scheme
//! applied to one register at a time ran at 2.7-3.3 times the limit of its day (the chains of
//! the four lane vectors of a block did not overlap enough); Estrin's scheme (three more
//! multiplies for f64, two for f32, half the chain) brought that to 1.9-2.1 times. Now the
//! activation takes a whole block (eight registers) and runs Horner's scheme on all eight in
//! lock step: eight independent chains of multiply-adds cover the multiply-add's latency on
//! both pipes, with Horner's fewer instructions, and the scale `2 log2(e)` folded into the
//! hidden weights removes the range reduction's two multiplies: 16-25 % less time for the f64
//! loss and gradient, 23-26 % less for f32 (one thread, the peers' three shapes, quiet host).
//! The loss-only kernel skips the backward sums: `I + 4` fewer instructions per vector.

// Lanes and blocks are indexed explicitly: the fixed-size loops are what the vectoriser maps
// onto registers.
#![allow(clippy::needless_range_loop)]

/// Lane vectors per block (the forward pass keeps `BLOCK` independent `tanh` chains in flight).
pub const BLOCK: usize = 4;
/// f64 samples per lane vector (one AVX-512 register, two AVX2 registers).
pub const LANES: usize = 8;
/// f32 samples per lane vector: the same 64 bytes as [`LANES`] f64.
pub const LANES_F32: usize = 16;
/// The most samples per block of either precision; sample sets are padded to a multiple of this.
pub const BLOCK_SAMPLES: usize = LANES_F32 * BLOCK;

/// One f64 lane vector.
pub type V = [f64; LANES];
/// One f32 lane vector.
pub type V32 = [f32; LANES_F32];

/// The arithmetic the kernels need of their element type: f64 (the reference engine) and f32
/// (twice the lanes per register). The kernels are one source for both.
pub trait Real:
    Copy
    + PartialEq
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Neg<Output = Self>
    + std::ops::AddAssign
    + Send
    + Sync
    + 'static
{
    /// 0.
    const ZERO: Self;
    /// `self * a + b` with one rounding.
    fn mul_add(self, a: Self, b: Self) -> Self;
    /// The nearest value of this type.
    fn from_f64(x: f64) -> Self;
    /// Exactly.
    fn to_f64(self) -> f64;
}

impl Real for f64 {
    const ZERO: Self = 0.0;
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        f64::mul_add(self, a, b)
    }
    #[inline(always)]
    fn from_f64(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
}

impl Real for f32 {
    const ZERO: Self = 0.0;
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        f32::mul_add(self, a, b)
    }
    #[inline(always)]
    fn from_f64(x: f64) -> Self {
        x as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
}

use crate::nn::activation::{tanh, LOG2E, TANH_CLAMP};

/// `2 log2(e)`: the AVX2 activations and the f32 activation take `y = 2 log2(e) a`, so that
/// `(1 - tanh a) / 2 = 1 / (1 + 2^y)` needs no multiply before its range reduction.
pub const Y_SCALE: f64 = 2.0 * LOG2E;

/// The activation `s = (1 - tanh a) / 2` of a block of [`BLOCK`] lane vectors of `L` values of
/// type `T` (see the module docs), the one instruction-set-specific step of the kernels. The
/// kernels are generic over it: [`Portable`] evaluates a portable function lane by lane; the
/// tokens [`crate::simd::Avx2Fma`] and [`crate::simd::Avx512`] run [`avx2`] and [`avx512`]. A
/// wide activation needs a token, and only feature detection makes tokens, so safe code cannot
/// run wide instructions on a processor without them.
///
/// An activation takes its argument scaled by [`Activation::SCALE`]: the kernels fold the
/// factor into each hidden unit's weights and bias (`(c w) . x + c b`), so the forward sums
/// deliver `y = c a` at no extra cost per sample.
pub trait Activation<T: Real, const L: usize>: Copy {
    /// The factor `c` of the argument: `half_one_minus_tanh` receives `y = c a`.
    const SCALE: f64;
    /// `s = (1 - tanh(y / SCALE)) / 2` of every lane of the block `y`, written to `s`.
    fn half_one_minus_tanh(self, y: &[[T; L]; BLOCK], s: &mut [[T; L]; BLOCK]);

    /// `out = v s + out` (one fused multiply-add) on every lane of the block: a hidden unit's
    /// term of the output. The default is the loop over the lanes; the wide paths override it
    /// with multiply-adds of their width, the same results: LLVM had vectorised that loop in
    /// 128-bit pieces with shuffles and stack spills there (`perf annotate` of
    /// `kernel_roofline`; the AVX-512 f64 loss took longer than its loss and gradient).
    #[inline(always)]
    fn mul_add_block(self, v: T, s: &[[T; L]; BLOCK], out: &mut [[T; L]; BLOCK]) {
        for k in 0..BLOCK {
            for l in 0..L {
                out[k][l] = v.mul_add(s[k][l], out[k][l]);
            }
        }
    }
}

/// The portable activation, for any processor: [`tanh`] lane by lane in f64,
/// [`half_one_minus_tanh_f32`] in f32.
#[derive(Debug, Clone, Copy, Default)]
pub struct Portable;

impl Activation<f64, LANES> for Portable {
    const SCALE: f64 = 1.0;
    #[inline(always)]
    fn half_one_minus_tanh(self, a: &[V; BLOCK], s: &mut [V; BLOCK]) {
        for k in 0..BLOCK {
            for l in 0..LANES {
                s[k][l] = (-0.5f64).mul_add(tanh(a[k][l]), 0.5);
            }
        }
    }
}

impl Activation<f32, LANES_F32> for Portable {
    const SCALE: f64 = Y_SCALE;
    #[inline(always)]
    fn half_one_minus_tanh(self, y: &[V32; BLOCK], s: &mut [V32; BLOCK]) {
        for k in 0..BLOCK {
            for l in 0..LANES_F32 {
                s[k][l] = half_one_minus_tanh_f32(y[k][l]);
            }
        }
    }
}

/// `|y|` above which `1 / (1 + 2^y)` is `0` or `1` to f32's precision: `y = 2 log2(e) 9.1`
/// (`tanh(9.1) = 1 - 2.5e-8`).
pub const Y_CLAMP_F32: f32 = (Y_SCALE * 9.1) as f32;

/// `|x|` above which `tanh(x)` rounds to `+-1` in f32, the clamp [`Y_CLAMP_F32`] in `x`.
pub const TANH_CLAMP_F32: f32 = 9.1;

/// `2^u` on `|u| <= 1/2` in f32, constant term first: a degree-6 minimax fit of the relative
/// error (as [`avx2`]'s f64 polynomial, coefficients rounded to f32), relative error 1.6e-8.
pub const EXP2_POLY_F32: [f32; 7] = [
    1.0,
    std::f32::consts::LN_2,
    0.240_226_48,
    0.055_503_324,
    0.009_618_438,
    0.001_339_887_6,
    0.000_153_533_58,
];

/// `1.5 * 2^23`: adding it rounds a small f32 to an integer held in the low mantissa bits.
pub const ROUND_MAGIC_F32: f32 = 12_582_912.0;

/// `(1 - tanh a) / 2 = 1 / (1 + 2^y)` of `y = 2 log2(e) a` ([`Y_SCALE`]) in f32, without
/// branches: `y` clamped to `|y| <= 26.3` ([`Y_CLAMP_F32`]), `y = n + u` with `n` the nearest
/// integer (by the rounding constant) and `u = y - n` exactly, [`EXP2_POLY_F32`] for `2^u` by
/// Horner's scheme, the exponent bits `(n + 127) << 23` for `2^n`, one division. The same
/// steps as the AVX2 f32 activation ([`avx2::half_one_minus_tanh_block_f32`]), so the two
/// agree bit for bit; absolute error of the derived `tanh` below 2.5e-7 (tested against
/// `f64::tanh`, with the argument's own rounding `y = fl(c a)` included).
#[inline(always)]
pub fn half_one_minus_tanh_f32(y: f32) -> f32 {
    // NaN fails both comparisons and goes on as NaN.
    let y = if y > Y_CLAMP_F32 { Y_CLAMP_F32 } else { y };
    let y = if y < -Y_CLAMP_F32 { -Y_CLAMP_F32 } else { y };
    let kb = y + ROUND_MAGIC_F32;
    // n exactly, and u = y - n exactly (|u| <= 1/2 and y within a factor 2 of n, or n = 0).
    let u = y - (kb - ROUND_MAGIC_F32);
    let c = &EXP2_POLY_F32;
    let mut p = c[6];
    for k in (0..6).rev() {
        p = p.mul_add(u, c[k]);
    }
    let scale = f32::from_bits(kb.to_bits().wrapping_add(127) << 23);
    1.0 / p.mul_add(scale, 1.0)
}

/// The wide activations, one impl per (token, element type): the token's `SCALE`, the
/// function of [`avx2`] or [`avx512`] it runs on a block, and the block multiply-add of its
/// width ([`Activation::mul_add_block`]).
#[cfg(target_arch = "x86_64")]
macro_rules! wide_activation {
    ($token:ty, $t:ty, $l:expr, $scale:expr, $run:expr, $mul_add:expr $(,)?) => {
        impl Activation<$t, $l> for $token {
            const SCALE: f64 = $scale;
            #[inline(always)]
            fn half_one_minus_tanh(self, y: &[[$t; $l]; BLOCK], s: &mut [[$t; $l]; BLOCK]) {
                // SAFETY: a token exists only where the features of the function it runs were
                // detected (an AVX-512 token also proves AVX2 and FMA).
                unsafe { $run(y, s) }
            }
            #[inline(always)]
            fn mul_add_block(self, v: $t, s: &[[$t; $l]; BLOCK], out: &mut [[$t; $l]; BLOCK]) {
                // SAFETY: as above.
                unsafe { $mul_add(v, s, out) }
            }
        }
    };
}

#[cfg(target_arch = "x86_64")]
wide_activation!(
    crate::simd::Avx512,
    f64,
    LANES,
    1.0,
    avx512::half_one_minus_tanh_block,
    avx512::mul_add_block,
);
#[cfg(target_arch = "x86_64")]
wide_activation!(
    crate::simd::Avx512,
    f32,
    LANES_F32,
    Y_SCALE,
    avx2::half_one_minus_tanh_block_f32,
    avx512::mul_add_block_f32,
);
#[cfg(target_arch = "x86_64")]
wide_activation!(
    crate::simd::Avx2Fma,
    f64,
    LANES,
    Y_SCALE,
    avx2::half_one_minus_tanh_block,
    avx2::mul_add_block,
);
#[cfg(target_arch = "x86_64")]
wide_activation!(
    crate::simd::Avx2Fma,
    f32,
    LANES_F32,
    Y_SCALE,
    avx2::half_one_minus_tanh_block_f32,
    avx2::mul_add_block_f32,
);

#[cfg(target_arch = "x86_64")]
pub mod avx2 {
    //! `tanh` for AVX2 and FMA, designed for what those instructions offer: no 16-entry
    //! permute (so no table), no `vscalefpd` (so `2^n` by integer adds and shifts into the
    //! exponent field) and no f64 reciprocal estimate (so one `vdivpd`, which runs on the
    //! divider beside the FMA pipes). 19 instructions per four values, 11 of them on the FMA
    //! pipes.
    use super::{BLOCK, LANES, TANH_CLAMP, V, V32};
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

    /// `|y|` above which `1 / (1 + 2^y)` is `0` or `1` in f64: `2 log2(e) 19.1` (`|y| <=
    /// 55.2`, so every `2^n` below is a normal number).
    const Y_CLAMP: f64 = super::Y_SCALE * TANH_CLAMP;

    /// Lane vectors of a block, in 256-bit registers.
    const R: usize = 2 * BLOCK;

    /// `q = (1 - tanh a) / 2 = 1 / (1 + 2^y)` of every lane of a block of `y = 2 log2(e) a`
    /// ([`super::Y_SCALE`]): `y` clamped to `Y_CLAMP`; `y = n + u` with `n` the nearest
    /// integer (added to and subtracted from the rounding constant) and `u = y - n` exactly
    /// (`|u| <= 1/2`; Muller, "Elementary Functions", 3rd ed. 2016, ch. 11); `2^u` by the
    /// degree-10 polynomial in Horner's scheme; `2^n` built as the bits `(n + 1023) << 52` from
    /// the rounding constant's low mantissa bits; `1 + 2^n p(u)` as one fused multiply-add; the
    /// reciprocal by one correctly rounded division.
    ///
    /// The block's eight registers go through each step together: Horner's chain of ten
    /// dependent multiply-adds (four cycles each) has eight independent chains beside it, which
    /// is what keeps both FMA pipes busy (two per cycle), with Horner's ten multiply-adds
    /// instead of Estrin's thirteen instructions and without Estrin's powers of `u` in
    /// registers. (Pinning the lock step with an empty `asm!` barrier after each step, against
    /// the compiler's reordering, measured no faster.)
    ///
    /// Instructions per four values: clamp 2, reduction 3 (an add and two subtractions: with
    /// the scale folded into the weights no multiply is left), polynomial 10, `2^n` 2 (integer
    /// add and shift), `1 + 2^y` 1, division 1: 19, of which 11 on the FMA pipes. Since
    /// `|dq/q| <= |de/e| / 4` for `e = 2^y`, the result's absolute error stays near one
    /// rounding of `q` (measured against `f64::tanh` for the derived `tanh`: see
    /// `tests::avx2_tanh_matches_std`). `y = 0` gives exactly `1/2`, `+-inf` and huge values
    /// give exactly `0` and `1`, NaN propagates (`vminpd`/`vmaxpd` return the NaN operand
    /// placed second, and NaN stays NaN through the polynomial and the multiply-add whatever
    /// the exponent bits are).
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn half_one_minus_tanh_block(y: &[V; BLOCK], q: &mut [V; BLOCK]) {
        let src = y.as_ptr() as *const f64;
        let dst = q.as_mut_ptr() as *mut f64;
        let one = _mm256_set1_pd(1.0);
        let magic = _mm256_set1_pd(ROUND_MAGIC);
        let (hi, lo) = (_mm256_set1_pd(Y_CLAMP), _mm256_set1_pd(-Y_CLAMP));
        let mut kb = [_mm256_setzero_pd(); R];
        let mut u = [_mm256_setzero_pd(); R];
        for r in 0..R {
            let v = _mm256_max_pd(lo, _mm256_min_pd(hi, _mm256_loadu_pd(src.add(4 * r))));
            kb[r] = _mm256_add_pd(v, magic);
            u[r] = _mm256_sub_pd(v, _mm256_sub_pd(kb[r], magic));
        }
        let mut p = [_mm256_set1_pd(EXP2_POLY[10]); R];
        for c in EXP2_POLY[..10].iter().rev() {
            let c = _mm256_set1_pd(*c);
            for r in 0..R {
                p[r] = _mm256_fmadd_pd(p[r], u[r], c);
            }
        }
        let bias = _mm256_set1_epi64x(1023);
        for r in 0..R {
            // kb's mantissa is 2^51 + n; shifting left by 52 keeps the low 12 bits of n + 1023,
            // which lie in [968, 1079]: the biased exponent of 2^n, with a zero sign bit.
            let e = _mm256_add_epi64(_mm256_castpd_si256(kb[r]), bias);
            let scale = _mm256_castsi256_pd(_mm256_slli_epi64::<52>(e));
            let d = _mm256_fmadd_pd(p[r], scale, one);
            _mm256_storeu_pd(dst.add(4 * r), _mm256_div_pd(one, d));
        }
    }

    /// The f32 activation [`super::half_one_minus_tanh_f32`] on a block (eight registers of
    /// eight lanes), step for step (so bit for bit), the registers going through each step
    /// together as in [`half_one_minus_tanh_block`]: clamp 2, reduction 3, polynomial 6
    /// (Horner), `2^n` 2, `1 + 2^y` 1, division 1: 15 instructions per eight values, 7 of them
    /// on the FMA pipes.
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn half_one_minus_tanh_block_f32(y: &[V32; BLOCK], q: &mut [V32; BLOCK]) {
        use super::{EXP2_POLY_F32, ROUND_MAGIC_F32, Y_CLAMP_F32};
        let src = y.as_ptr() as *const f32;
        let dst = q.as_mut_ptr() as *mut f32;
        let one = _mm256_set1_ps(1.0);
        let magic = _mm256_set1_ps(ROUND_MAGIC_F32);
        let (hi, lo) = (_mm256_set1_ps(Y_CLAMP_F32), _mm256_set1_ps(-Y_CLAMP_F32));
        let mut kb = [_mm256_setzero_ps(); R];
        let mut u = [_mm256_setzero_ps(); R];
        for r in 0..R {
            // vminps/vmaxps return the second operand when one is NaN: NaN goes on as NaN.
            let v = _mm256_max_ps(lo, _mm256_min_ps(hi, _mm256_loadu_ps(src.add(8 * r))));
            kb[r] = _mm256_add_ps(v, magic);
            u[r] = _mm256_sub_ps(v, _mm256_sub_ps(kb[r], magic));
        }
        let mut p = [_mm256_set1_ps(EXP2_POLY_F32[6]); R];
        for c in EXP2_POLY_F32[..6].iter().rev() {
            let c = _mm256_set1_ps(*c);
            for r in 0..R {
                p[r] = _mm256_fmadd_ps(p[r], u[r], c);
            }
        }
        let bias = _mm256_set1_epi32(127);
        for r in 0..R {
            let e = _mm256_add_epi32(_mm256_castps_si256(kb[r]), bias);
            let scale = _mm256_castsi256_ps(_mm256_slli_epi32::<23>(e));
            let d = _mm256_fmadd_ps(p[r], scale, one);
            _mm256_storeu_ps(dst.add(8 * r), _mm256_div_ps(one, d));
        }
    }

    /// `out = v s + out` on every lane of a block ([`super::Activation::mul_add_block`]): two
    /// 256-bit fused multiply-adds per lane vector of eight.
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn mul_add_block(v: f64, s: &[V; BLOCK], out: &mut [V; BLOCK]) {
        let v = _mm256_set1_pd(v);
        for (s, o) in s.iter().zip(out.iter_mut()) {
            for h in 0..2 {
                let r = _mm256_fmadd_pd(
                    v,
                    _mm256_loadu_pd(s.as_ptr().add(4 * h)),
                    _mm256_loadu_pd(o.as_ptr().add(4 * h)),
                );
                _mm256_storeu_pd(o.as_mut_ptr().add(4 * h), r);
            }
        }
    }

    /// [`mul_add_block`] in f32: two 256-bit fused multiply-adds per lane vector of 16.
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn mul_add_block_f32(v: f32, s: &[V32; BLOCK], out: &mut [V32; BLOCK]) {
        let v = _mm256_set1_ps(v);
        for (s, o) in s.iter().zip(out.iter_mut()) {
            for h in 0..2 {
                let r = _mm256_fmadd_ps(
                    v,
                    _mm256_loadu_ps(s.as_ptr().add(8 * h)),
                    _mm256_loadu_ps(o.as_ptr().add(8 * h)),
                );
                _mm256_storeu_ps(o.as_mut_ptr().add(8 * h), r);
            }
        }
    }

    /// `tanh x = 1 - 2 q` of one value with [`half_one_minus_tanh_block`] (for tests), the
    /// argument scaled as the kernels scale it (`y = fl(2 log2(e) x)`).
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn tanh1(x: f64) -> f64 {
        let mut q = [[0.0; LANES]; BLOCK];
        half_one_minus_tanh_block(&[[super::Y_SCALE * x; LANES]; BLOCK], &mut q);
        (-2.0f64).mul_add(q[0][0], 1.0)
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
    /// `q` is in `[0, 1]`; its absolute error is half that of [`tanh8`]. One register through
    /// [`half_one_minus_tanh_block`] (for tests: the kernels run whole blocks).
    ///
    /// # Safety
    /// The CPU must support AVX-512F and AVX-512DQ.
    #[inline]
    #[target_feature(enable = "avx512f,avx512dq")]
    pub unsafe fn half_one_minus_tanh8(a: &V) -> V {
        let mut q = [[0.0; LANES]; super::BLOCK];
        half_one_minus_tanh_block(&[*a; super::BLOCK], &mut q);
        q[0]
    }

    /// The steps of [`tanh8`] without `1 - 2 q` on each lane vector of a block: the activation
    /// of the AVX-512 kernels, which take the argument unscaled (`SCALE = 1`). The block's four
    /// registers go through each step together, as in
    /// [`super::avx2::half_one_minus_tanh_block`]: the thirteen dependent steps of one register
    /// (reduction, Horner's five multiply-adds, the scaled multiply-add, two Newton steps of two)
    /// have three independent chains beside them. Against one register at a time it gained
    /// 0-11 % (`kernel_roofline`, AMD EPYC Zen 5); why the loss-only kernel was slower than the
    /// loss and gradient kernel was another thing ([`super::Activation::mul_add_block`]).
    ///
    /// # Safety
    /// The CPU must support AVX-512F and AVX-512DQ.
    #[inline]
    #[target_feature(enable = "avx512f,avx512dq")]
    pub unsafe fn half_one_minus_tanh_block(a: &[V; super::BLOCK], q: &mut [V; super::BLOCK]) {
        const R: usize = super::BLOCK;
        let src = a.as_ptr() as *const f64;
        let dst = q.as_mut_ptr() as *mut f64;
        let one = _mm512_set1_pd(1.0);
        let c = _mm512_set1_pd(2.0 * LOG2E);
        let magic = _mm512_set1_pd(ROUND_MAGIC_16);
        let (hi, lo) = (_mm512_set1_pd(TANH_CLAMP), _mm512_set1_pd(-TANH_CLAMP));
        let mut kb = [_mm512_setzero_pd(); R];
        let mut k = [_mm512_setzero_pd(); R];
        let mut u = [_mm512_setzero_pd(); R];
        for r in 0..R {
            // Clamp to [-19.1, 19.1]; (v)minpd and (v)maxpd return their second operand when
            // one is NaN, so NaN goes on as NaN. (`vrangepd` would clamp in one instruction,
            // but it returns the number when one operand is a NaN.)
            let x = _mm512_max_pd(lo, _mm512_min_pd(hi, _mm512_loadu_pd(src.add(LANES * r))));
            kb[r] = _mm512_fmadd_pd(x, c, magic);
            // k = K / 16 exactly; u = y - k in [-1/32, 1/32] with one rounding.
            k[r] = _mm512_sub_pd(kb[r], magic);
            u[r] = _mm512_fmsub_pd(x, c, k[r]);
        }
        let mut p = [_mm512_set1_pd(EXP2_32_POLY[5]); R];
        for coef in EXP2_32_POLY[..5].iter().rev() {
            let coef = _mm512_set1_pd(*coef);
            for r in 0..R {
                p[r] = _mm512_fmadd_pd(p[r], u[r], coef);
            }
        }
        let tlo = _mm512_loadu_pd(EXP2_TABLE.as_ptr());
        let thi = _mm512_loadu_pd(EXP2_TABLE.as_ptr().add(8));
        let mut d = [_mm512_setzero_pd(); R];
        let mut s = [_mm512_setzero_pd(); R];
        for r in 0..R {
            // The low four bits of kb's mantissa are j = K mod 16; vpermt2pd reads just those.
            let t = _mm512_permutex2var_pd(tlo, _mm512_castpd_si512(kb[r]), thi);
            // vscalefpd multiplies by 2^floor(k) = 2^n (exactly, as 2^n 2^(j/16) stays normal).
            d[r] = _mm512_fmadd_pd(_mm512_scalef_pd(t, k[r]), p[r], one);
            s[r] = _mm512_rcp14_pd(d[r]);
        }
        for _ in 0..2 {
            for r in 0..R {
                let e = _mm512_fnmadd_pd(d[r], s[r], one);
                s[r] = _mm512_fmadd_pd(s[r], e, s[r]);
            }
        }
        for (r, s) in s.iter().enumerate() {
            _mm512_storeu_pd(dst.add(LANES * r), *s);
        }
    }

    /// `out = v s + out` on every lane of a block, one 512-bit fused multiply-add per lane
    /// vector ([`super::Activation::mul_add_block`]).
    ///
    /// # Safety
    /// The CPU must support AVX-512F.
    #[inline]
    #[target_feature(enable = "avx512f")]
    pub unsafe fn mul_add_block(v: f64, s: &[V; super::BLOCK], out: &mut [V; super::BLOCK]) {
        let v = _mm512_set1_pd(v);
        for (s, o) in s.iter().zip(out.iter_mut()) {
            let r = _mm512_fmadd_pd(v, _mm512_loadu_pd(s.as_ptr()), _mm512_loadu_pd(o.as_ptr()));
            _mm512_storeu_pd(o.as_mut_ptr(), r);
        }
    }

    /// [`mul_add_block`] in f32: one 512-bit fused multiply-add per lane vector of 16.
    ///
    /// # Safety
    /// The CPU must support AVX-512F.
    #[inline]
    #[target_feature(enable = "avx512f")]
    pub unsafe fn mul_add_block_f32(
        v: f32,
        s: &[super::V32; super::BLOCK],
        out: &mut [super::V32; super::BLOCK],
    ) {
        let v = _mm512_set1_ps(v);
        for (s, o) in s.iter().zip(out.iter_mut()) {
            let r = _mm512_fmadd_ps(v, _mm512_loadu_ps(s.as_ptr()), _mm512_loadu_ps(o.as_ptr()));
            _mm512_storeu_ps(o.as_mut_ptr(), r);
        }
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
pub struct Chunk<'a, T, const I: usize> {
    /// Inputs, one slice per input.
    pub x: [&'a [T]; I],
    /// Targets.
    pub y: &'a [T],
    /// Sample weights (1 or 0).
    pub w: &'a [T],
}

/// A value on a cache line of its own (64-byte aligned): the kernels' lane vectors, so that no
/// 256-bit load or store of them straddles two lines (an allocator's 16-byte alignment put every
/// other one across a line).
#[derive(Debug, Clone, Copy)]
#[repr(C, align(64))]
pub struct Aligned<A>(pub A);

/// The kernels' working memory: a block's activations per hidden unit and the per-lane partial
/// sums, one aligned lane vector each (see [`gradient_chunk`]).
pub type Scratch<T, const L: usize> = Vec<Aligned<[T; L]>>;

impl<A> std::ops::Deref for Aligned<A> {
    type Target = A;
    #[inline(always)]
    fn deref(&self) -> &A {
        &self.0
    }
}

impl<A> std::ops::DerefMut for Aligned<A> {
    #[inline(always)]
    fn deref_mut(&mut self) -> &mut A {
        &mut self.0
    }
}

/// Copies lane vector `k` of the block starting at `base` out of `v`.
#[inline(always)]
fn lanes<T: Real, const L: usize>(v: &[T], base: usize, k: usize) -> [T; L] {
    let mut out = [T::ZERO; L];
    out.copy_from_slice(&v[base + k * L..base + (k + 1) * L]);
    out
}

/// Raw sums of one chunk, in the network's parameter layout (see the module docs): on return
/// `grad[w1(h,i)] = sum r s (1-s) x_i`, `grad[b1(h)] = sum r s (1-s)`, `grad[w2(h)] = sum r s`,
/// `grad[b2] = sum r` and, for a cascade (`params` one direct weight per input longer),
/// `grad[wl(i)] = sum r x_i`; the return value is `sum r^2`. Each sum is accumulated per lane in `T`
/// and the lanes are added in f64 in a fixed order (`lane_sum`). `params` are the network's
/// parameters in `T`; `scratch` is resized as needed.
#[inline(always)]
pub fn gradient_chunk<T: Real, const L: usize, const I: usize, A: Activation<T, L>>(
    act: A,
    hidden: usize,
    params: &[T],
    chunk: &Chunk<'_, T, I>,
    scratch: &mut Scratch<T, L>,
    grad: &mut [f64],
) -> f64 {
    let zero = [T::ZERO; L];
    let h_n = hidden;
    let (w1, rest) = params.split_at(h_n * I);
    let (b1, rest) = rest.split_at(h_n);
    let (w2, rest) = rest.split_at(h_n);
    let b2 = output_offset(rest[0], w2);
    let skip = direct_weights::<T, I>(rest);
    let minus_two = T::from_f64(-2.0);
    let scale = T::from_f64(A::SCALE);
    let stride = I + 2;
    let need = h_n * BLOCK + h_n * stride;
    if scratch.len() < need {
        scratch.resize(need, Aligned(zero));
    }
    let (tbuf, acc) = scratch.split_at_mut(h_n * BLOCK);
    let acc = &mut acc[..h_n * stride];
    acc.fill(Aligned(zero));
    let mut loss = zero;
    let mut rsum = zero;
    let mut gl = [zero; I];
    let n = chunk.y.len();
    debug_assert_eq!(n % (L * BLOCK), 0);
    for base in (0..n).step_by(L * BLOCK) {
        let mut xv = Aligned([[zero; BLOCK]; I]);
        for i in 0..I {
            for k in 0..BLOCK {
                xv[i][k] = lanes(chunk.x[i], base, k);
            }
        }
        let mut out = Aligned([[b2; L]; BLOCK]);
        if let Some(wl) = &skip {
            add_direct(wl, &xv, &mut out);
        }
        for ((row, tb), (&bh, &vh)) in w1
            .chunks_exact(I)
            .zip(tbuf.chunks_exact_mut(BLOCK))
            .zip(b1.iter().zip(w2))
        {
            let a = Aligned(pre_activation(scale, row, bh, &xv));
            let mut t = Aligned([zero; BLOCK]);
            act.half_one_minus_tanh(&a, &mut t);
            for k in 0..BLOCK {
                tb[k].0 = t[k];
            }
            act.mul_add_block(minus_two * vh, &t, &mut out);
        }
        let mut e = Aligned([zero; BLOCK]);
        for k in 0..BLOCK {
            let y: [T; L] = lanes(chunk.y, base, k);
            let w: [T; L] = lanes(chunk.w, base, k);
            for l in 0..L {
                let r = out[k][l] - y[l];
                let er = r * w[l];
                e[k][l] = er;
                loss[l] = er.mul_add(r, loss[l]);
                rsum[l] += er;
            }
            if skip.is_some() {
                for i in 0..I {
                    for l in 0..L {
                        gl[i][l] = e[k][l].mul_add(xv[i][k][l], gl[i][l]);
                    }
                }
            }
        }
        for (a, tb) in acc.chunks_exact_mut(stride).zip(tbuf.chunks_exact(BLOCK)) {
            let mut gw2 = a[0].0;
            let mut gb1 = a[1].0;
            let mut gw1: [[T; L]; I] = std::array::from_fn(|i| a[2 + i].0);
            for k in 0..BLOCK {
                for l in 0..L {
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
            a[0].0 = gw2;
            a[1].0 = gb1;
            for i in 0..I {
                a[2 + i].0 = gw1[i];
            }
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
    if skip.is_some() {
        for i in 0..I {
            grad[h_n * I + 2 * h_n + 1 + i] = lane_sum(&gl[i]);
        }
    }
    lane_sum(&loss)
}

/// `sum r^2` of one chunk (forward pass only), accumulated as in [`gradient_chunk`].
#[inline(always)]
pub fn loss_chunk<T: Real, const L: usize, const I: usize, A: Activation<T, L>>(
    act: A,
    hidden: usize,
    params: &[T],
    chunk: &Chunk<'_, T, I>,
) -> f64 {
    let zero = [T::ZERO; L];
    let h_n = hidden;
    let (w1, rest) = params.split_at(h_n * I);
    let (b1, rest) = rest.split_at(h_n);
    let (w2, rest) = rest.split_at(h_n);
    let b2 = output_offset(rest[0], w2);
    let skip = direct_weights::<T, I>(rest);
    let minus_two = T::from_f64(-2.0);
    let scale = T::from_f64(A::SCALE);
    let mut loss = zero;
    let n = chunk.y.len();
    for base in (0..n).step_by(L * BLOCK) {
        let mut xv = Aligned([[zero; BLOCK]; I]);
        for i in 0..I {
            for k in 0..BLOCK {
                xv[i][k] = lanes(chunk.x[i], base, k);
            }
        }
        let mut out = Aligned([[b2; L]; BLOCK]);
        if let Some(wl) = &skip {
            add_direct(wl, &xv, &mut out);
        }
        for (row, (&bh, &vh)) in w1.chunks_exact(I).zip(b1.iter().zip(w2)) {
            let a = Aligned(pre_activation(scale, row, bh, &xv));
            let mut t = Aligned([zero; BLOCK]);
            act.half_one_minus_tanh(&a, &mut t);
            act.mul_add_block(minus_two * vh, &t, &mut out);
        }
        for k in 0..BLOCK {
            let y: [T; L] = lanes(chunk.y, base, k);
            let w: [T; L] = lanes(chunk.w, base, k);
            for l in 0..L {
                let r = out[k][l] - y[l];
                loss[l] = (r * w[l]).mul_add(r, loss[l]);
            }
        }
    }
    lane_sum(&loss)
}

/// The activation's argument for one hidden unit over a block, `y = (c w) . x + c b` with the
/// activation's scale `c` ([`Activation::SCALE`]) folded into the unit's weights and bias: `I`
/// multiply-adds per lane vector (`I + 1` scalar multiplies per unit and block, none when `c =
/// 1`).
#[inline(always)]
fn pre_activation<T: Real, const L: usize, const I: usize>(
    scale: T,
    row: &[T],
    bias: T,
    xv: &[[[T; L]; BLOCK]; I],
) -> [[T; L]; BLOCK] {
    let w: [T; I] = std::array::from_fn(|i| row[i] * scale);
    let mut a = [[bias * scale; L]; BLOCK];
    for k in 0..BLOCK {
        for i in 0..I {
            for l in 0..L {
                a[k][l] = w[i].mul_add(xv[i][k][l], a[k][l]);
            }
        }
    }
    a
}

/// A cascade's direct input-to-output weights from what follows `w2` in the parameters:
/// `[b2]` for the plain network (`None`), `[b2, wl[0], .., wl[I-1]]` for a cascade.
#[inline(always)]
fn direct_weights<T: Real, const I: usize>(after_w2: &[T]) -> Option<[T; I]> {
    debug_assert!(after_w2.len() == 1 || after_w2.len() == 1 + I);
    (after_w2.len() == 1 + I).then(|| std::array::from_fn(|i| after_w2[1 + i]))
}

/// Adds a cascade's direct terms `sum_i wl[i] x_i` to the outputs of a block, input by input.
#[inline(always)]
fn add_direct<T: Real, const L: usize, const I: usize>(
    wl: &[T; I],
    xv: &[[[T; L]; BLOCK]; I],
    out: &mut [[T; L]; BLOCK],
) {
    for k in 0..BLOCK {
        for i in 0..I {
            for l in 0..L {
                out[k][l] = wl[i].mul_add(xv[i][k][l], out[k][l]);
            }
        }
    }
}

/// `b2 + sum_h w2[h]`, summed in `h` order: the output with every `s_h = 0` (see the module
/// docs).
#[inline(always)]
fn output_offset<T: Real>(b2: T, w2: &[T]) -> T {
    w2.iter().fold(b2, |acc, &v| acc + v)
}

/// Sum of the lanes in f64, in a fixed pairwise order (neighbours first:
/// `((v0 + v1) + (v2 + v3)) + ...`). `L` is a power of two.
#[inline(always)]
fn lane_sum<T: Real, const L: usize>(v: &[T; L]) -> f64 {
    let mut w = [0.0f64; L];
    for l in 0..L {
        w[l] = v[l].to_f64();
    }
    let mut len = L;
    while len > 1 {
        len /= 2;
        for l in 0..len {
            w[l] = w[2 * l] + w[2 * l + 1];
        }
    }
    w[0]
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

    /// The wide block multiply-adds against the lane loop, bit for bit, in f64 and f32.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn wide_mul_add_blocks_are_the_lane_loop() {
        fn check<T: Real, const L: usize, A: Activation<T, L>>(act: A, name: &str)
        where
            Portable: Activation<T, L>,
        {
            let val =
                |k: usize, l: usize, c: f64| T::from_f64(((k * L + l) as f64 * c).sin() * 3.0);
            let s: [[T; L]; BLOCK] =
                std::array::from_fn(|k| std::array::from_fn(|l| val(k, l, 0.37)));
            let start: [[T; L]; BLOCK] =
                std::array::from_fn(|k| std::array::from_fn(|l| val(k, l, 1.91)));
            for v in [-2.0, -0.3, 0.0, 1.7] {
                let v = T::from_f64(v);
                let (mut wide, mut lanes) = (start, start);
                act.mul_add_block(v, &s, &mut wide);
                // The trait's default, the lane loop.
                Portable.mul_add_block(v, &s, &mut lanes);
                for k in 0..BLOCK {
                    for l in 0..L {
                        assert_eq!(
                            wide[k][l].to_f64().to_bits(),
                            lanes[k][l].to_f64().to_bits(),
                            "{name}"
                        );
                    }
                }
            }
        }
        if let Some(t) = crate::simd::Avx2Fma::detect() {
            check::<f64, LANES, _>(t, "avx2 f64");
            check::<f32, LANES_F32, _>(t, "avx2 f32");
        }
        if let Some(t) = crate::simd::Avx512::detect() {
            check::<f64, LANES, _>(t, "avx512 f64");
            check::<f32, LANES_F32, _>(t, "avx512 f32");
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx512_block_is_tanh8_lane_for_lane() {
        if crate::simd::Avx512::detect().is_none() {
            eprintln!("skipped: this CPU has no AVX-512");
            return;
        }
        // Every lane of a mixed block has the bits its value gets alone, broadcast through the
        // block (half_one_minus_tanh8): the registers of the lock-step block do not interact.
        let values: Vec<f64> = (0..4000)
            .map(|k| (k as f64 - 2000.0) * 0.011_3)
            .chain([
                0.0,
                -0.0,
                1e-300,
                19.1,
                -19.1,
                25.0,
                -1e300,
                f64::INFINITY,
                f64::NAN,
            ])
            .collect();
        for chunk in values.chunks(LANES * BLOCK) {
            let block: [V; BLOCK] = std::array::from_fn(|k| {
                std::array::from_fn(|l| chunk.get(k * LANES + l).copied().unwrap_or(0.5))
            });
            let mut q = [[0.0; LANES]; BLOCK];
            // SAFETY: the features were detected above.
            unsafe { avx512::half_one_minus_tanh_block(&block, &mut q) };
            for k in 0..BLOCK {
                // SAFETY: as above.
                let one = unsafe { avx512::half_one_minus_tanh8(&block[k]) };
                for l in 0..LANES {
                    assert_eq!(q[k][l].to_bits(), one[l].to_bits(), "x = {}", block[k][l]);
                }
            }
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
        // Each lane of each lane vector of a block is computed on its own.
        let a: V = [-30.0, -1.0, -0.25, 0.0, 1e-9, 0.5, 3.0, f64::NAN];
        let block: [V; BLOCK] =
            std::array::from_fn(|k| std::array::from_fn(|l| a[(l + 3 * k) % LANES]));
        let y = block.map(|v| v.map(|x| Y_SCALE * x));
        let mut s = [[0.0; LANES]; BLOCK];
        // SAFETY: as above.
        unsafe { avx2::half_one_minus_tanh_block(&y, &mut s) };
        for k in 0..BLOCK {
            for l in 0..LANES {
                let x = block[k][l];
                if x.is_nan() {
                    assert!(s[k][l].is_nan());
                } else {
                    assert!((s[k][l] - 0.5 * (1.0 - x.tanh())).abs() < 1e-15, "x = {x}");
                }
            }
        }
    }

    /// Worst absolute error of the f32 `tanh` derived from `s` (`1 - 2 s`, in f64) against
    /// `f64::tanh` at every f32 on a grid of `[-12, 12]` and near 0.
    fn worst_f32_error(s: impl Fn(f32) -> f32) -> (f64, f32) {
        let mut worst = (0.0f64, 0.0f32);
        let mut check = |x: f32| {
            let t = 1.0 - 2.0 * f64::from(s(x));
            let err = (t - f64::from(x).tanh()).abs();
            if err > worst.0 {
                worst = (err, x);
            }
        };
        for k in 0..=240_000 {
            check(-12.0 + k as f32 * 1e-4);
        }
        for k in 0..=100_000 {
            check((k as f32 - 50_000.0) * 1e-6);
        }
        for x in [0.0, 1e-30, 1e-8, 9.0, 9.1, 9.2, 50.0, 1e30, f32::MAX] {
            check(x);
            check(-x);
        }
        worst
    }

    #[test]
    fn f32_activation_is_accurate_and_exact_where_it_must_be() {
        // The argument rounded as the kernels round it: y = fl(c x).
        let s_of_x = |x: f32| half_one_minus_tanh_f32(Y_SCALE as f32 * x);
        let (worst, at) = worst_f32_error(s_of_x);
        eprintln!("f32 tanh: worst absolute error {worst:e} at x = {at}");
        assert!(worst < 2.5e-7, "worst absolute error {worst:e} at x = {at}");
        assert_eq!(half_one_minus_tanh_f32(0.0), 0.5);
        assert_eq!(
            half_one_minus_tanh_f32(f32::INFINITY),
            half_one_minus_tanh_f32(Y_CLAMP_F32)
        );
        assert_eq!(half_one_minus_tanh_f32(f32::NEG_INFINITY), 1.0);
        assert!(half_one_minus_tanh_f32(f32::NAN).is_nan());
        // The clamp in y is the clamp in x of the f32 tanh (and of the exported C's).
        assert!((Y_CLAMP_F32 / Y_SCALE as f32 - TANH_CLAMP_F32).abs() < 1e-5);
        for k in 0..20_000 {
            let s = s_of_x((k as f32 - 10_000.0) * 0.002);
            assert!((0.0..=1.0).contains(&s));
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_f32_activation_is_the_portable_one_bit_for_bit() {
        let Some(t) = crate::simd::Avx2Fma::detect() else {
            eprintln!("skipped: this CPU has no AVX2 and FMA");
            return;
        };
        let run = |y: &[V32; BLOCK]| {
            let (mut wide, mut port) = ([[0.0; LANES_F32]; BLOCK], [[0.0; LANES_F32]; BLOCK]);
            Activation::<f32, LANES_F32>::half_one_minus_tanh(t, y, &mut wide);
            Activation::<f32, LANES_F32>::half_one_minus_tanh(Portable, y, &mut port);
            (wide, port)
        };
        let mut j = 0u32;
        while j < 1_200_000 {
            let y: [V32; BLOCK] = std::array::from_fn(|k| {
                std::array::from_fn(|l| {
                    ((j + (k * LANES_F32 + l) as u32) as f32 - 600_000.0) * 5.0e-5
                })
            });
            let (wide, port) = run(&y);
            for k in 0..BLOCK {
                for l in 0..LANES_F32 {
                    assert_eq!(
                        wide[k][l].to_bits(),
                        port[k][l].to_bits(),
                        "y = {}",
                        y[k][l]
                    );
                }
            }
            j += (BLOCK * LANES_F32) as u32;
        }
        let y: [V32; BLOCK] = std::array::from_fn(|k| {
            std::array::from_fn(|l| if l == 3 + k { f32::NAN } else { l as f32 })
        });
        let (wide, _) = run(&y);
        for k in 0..BLOCK {
            assert!(wide[k][3 + k].is_nan());
        }
    }

    #[test]
    fn lane_sum_adds_every_lane() {
        let v = [1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0];
        assert_eq!(lane_sum(&v), 255.0);
        let v32: V32 = std::array::from_fn(|l| (1u32 << l) as f32);
        assert_eq!(lane_sum(&v32), 65535.0);
        // The fixed order: neighbours first.
        let v = [1e16, 1.0, -1e16, 1.0, 0.0, 0.0, 0.0, 0.0];
        assert_eq!(lane_sum(&v), ((1e16 + 1.0) + (-1e16 + 1.0)));
    }
}
