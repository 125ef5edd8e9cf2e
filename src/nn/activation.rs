//! Activation functions as pure maths: a `tanh` without branches, division or table look-ups
//! whose lane-by-lane loops the compiler vectorises. The f64 CPU engine's portable kernel and
//! the networks' inference ([`crate::nn::Mlp::outputs`]) share it; `std`'s `tanh` (a libm call
//! per value) stays in the slow reference [`crate::nn::mlp::forward`].

/// `|x|` above which `tanh(x)` rounds to `+-1` in f64 (`tanh(19.1) = 1 - 5e-17`).
pub const TANH_CLAMP: f64 = 19.1;
/// `1.5 * 2^52`: adding it rounds a small f64 to an integer held in the low mantissa bits.
pub const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;
/// `log2(e)`, the factor of the reduction to a power of two.
pub const LOG2E: f64 = std::f64::consts::LOG2_E;

/// `2^u` on `|u| <= 1/2`, constant term first: a degree-11 Chebyshev fit (mpmath `chebyfit`),
/// absolute error 3.2e-18, below f64 rounding.
pub const EXP2_POLY: [f64; 12] = [
    1.0,
    std::f64::consts::LN_2,
    0.240_226_506_959_101_58,
    0.055_504_108_664_821_625,
    0.009_618_129_107_587_256,
    0.001_333_355_814_640_647,
    0.000_154_035_304_637_243_53,
    1.525_273_384_155_677_3e-5,
    1.321_543_253_591_237_5e-6,
    1.017_805_708_773_394_1e-7,
    7.074_194_297_288_521e-9,
    4.455_817_908_336_064_5e-10,
];

/// Cubic Chebyshev fit of `1/d` on `d` in `[1, 2]` (relative error 1.7e-3), refined by three
/// Newton steps to well below f64 rounding: `(1.7e-3)^8 = 8e-23`, so the last step rounds
/// correctly and `tanh(0) = 0`, `tanh(40) = 1` exactly.
const RECIP_POLY: [f64; 4] = [
    2.828_422_876_949_74,
    -2.939_341_421_143_847_5,
    1.331_022_530_329_289_4,
    -0.221_837_088_388_214_9,
];

/// `tanh(x)` without branches, division or table look-ups, vectorisable lane by lane.
///
/// `tanh|x| = 2 / (1 + e) - 1` with `e = exp(-2|x|) = 2^v`, `v = -2 log2(e) |x|`. `2^v` uses
/// the reduction `v = n + u`, `n` the nearest integer, `|u| <= 1/2` (Muller, "Elementary
/// Functions", 3rd ed. 2016, ch. 11), a degree-11 polynomial for `2^u` and an exponent shift for
/// `2^n`. `u` is computed as `fma(|x|, -2 log2 e, -n)` without a Cody-Waite split: the error
/// of the rounded `v` grows with `|x|`, but the sensitivity of `tanh` to a relative error in
/// `e` is `1 / (2 cosh^2 x)`, which decays much faster. The reciprocal of `1 + e` in `[1, 2]`
/// is a quadratic guess refined by three Newton steps `q <- q + q (1 - d q)`. The result has an
/// absolute error of a few 1e-16 (tested against `f64::tanh`), is exactly odd, and NaN
/// propagates.
#[inline(always)]
pub fn tanh(x: f64) -> f64 {
    let ax = x.abs();
    // NaN fails the comparison and goes on as NaN.
    let ax = if ax > TANH_CLAMP { TANH_CLAMP } else { ax };
    let k = ax.mul_add(-2.0 * LOG2E, ROUND_MAGIC);
    let n = k - ROUND_MAGIC;
    let u = ax.mul_add(-2.0 * LOG2E, -n);
    let mut p = EXP2_POLY[11];
    for c in EXP2_POLY[..11].iter().rev() {
        p = p.mul_add(u, *c);
    }
    // 2^n: add n to the exponent field. The low bits of k hold n in two's complement.
    let e = f64::from_bits(p.to_bits().wrapping_add(k.to_bits() << 52));
    let d = 1.0 + e;
    let mut q = d
        .mul_add(RECIP_POLY[3], RECIP_POLY[2])
        .mul_add(d, RECIP_POLY[1])
        .mul_add(d, RECIP_POLY[0]);
    for _ in 0..3 {
        let r = (-d).mul_add(q, 1.0);
        q = q.mul_add(r, q);
    }
    2.0f64.mul_add(q, -1.0).copysign(x)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    #[test]
    fn tanh_matches_std_to_a_few_ulp_everywhere() {
        let (worst, at) = worst_tanh_error(tanh);
        assert!(
            worst < 4.5e-16,
            "worst absolute error {worst:e} at x = {at}"
        );
    }

    #[test]
    fn tanh_is_odd_bounded_and_propagates_nan() {
        for k in 0..2000 {
            let x = (k as f64 - 1000.0) * 0.0137;
            assert_eq!(tanh(-x).to_bits(), (-tanh(x)).to_bits());
            assert!(tanh(x).abs() <= 1.0);
        }
        assert_eq!(tanh(f64::INFINITY), 1.0);
        assert_eq!(tanh(f64::NEG_INFINITY), -1.0);
        assert!(tanh(f64::NAN).is_nan());
        assert_eq!(tanh(0.0), 0.0);
    }

    /// Worst absolute error of `f` against `f64::tanh` on a dense grid of `[-25, 25]` (about
    /// 1/4096 apart, offset so the points are not dyadic), a finer grid of `[-1/2, 1/2]`
    /// (where the error peaks), both sides of the clamp, and tiny and huge magnitudes.
    pub(crate) fn worst_tanh_error(f: impl Fn(f64) -> f64) -> (f64, f64) {
        let mut worst = (0.0f64, 0.0f64);
        let mut check = |x: f64| {
            let err = (f(x) - x.tanh()).abs();
            if err > worst.0 {
                worst = (err, x);
            }
        };
        let mut x = -25.0;
        while x <= 25.0 {
            check(x);
            x += 1.0 / 4096.0 + 1e-8;
        }
        let mut x = -0.5;
        while x <= 0.5 {
            check(x);
            x += 1.0 / 262_144.0 + 1e-11;
        }
        for &x in &[
            0.0,
            5e-324,
            2.2e-308,
            1e-300,
            1e-20,
            1e-8,
            0.3466,
            0.5493,
            1.0,
            18.0,
            TANH_CLAMP.next_down(),
            19.1,
            TANH_CLAMP.next_up(),
            40.0,
            710.0,
            1e300,
            f64::MAX,
        ] {
            check(x);
            check(-x);
        }
        worst
    }
}
