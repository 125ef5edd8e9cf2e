//! Fast `atan` and `sin` for the tire hot path, accurate to about 1e-12 (`atan` to 2e-15).
//!
//! The Magic Formula needs two `atan` and one `sin` per force component, 24 calls per
//! simulation step; the C library's versions cost 30-40 ns each on the development machine,
//! more than the rest of the step. These are polynomial approximations fitted (least squares
//! on Chebyshev nodes, coefficients from a 40-digit reference) after the usual range
//! reductions (Muller 2016, "Elementary Functions: Algorithms and Implementation", ch. 11):
//! - `atan`: reduced to `|z| <= tan(pi/8)` with one division (Moshier 1989), then
//!   `z + z^3 P(z^2)` (degree 8 in z^2); written without data-dependent branches (selects
//!   only) so that the eight Magic Formula evaluations of a step can run side by side;
//! - `sin` on `[-pi, pi]`: `x P(x^2)` (degree 8 in x^2).
//!
//! The unit tests bound the error against the standard library over the whole range.

#[cfg(test)]
use super::lanes::Scalar4;
use super::lanes::{Lanes, Real};
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI, TAU};

/// `atan(z) = z + z^3 P(z^2)` on `|z| <= tan(pi/8)`: near-minimax coefficients (Chebyshev
/// fit on `[0, tan(pi/8)^2]`, 40-digit reference), degree 8 in `z^2`.
const ATAN_P: [f64; 9] = [
    -0.3333333333333093,
    0.19999999997724888,
    -0.14285713930378566,
    0.11111089649211055,
    -0.09090255952690657,
    0.07681045202742948,
    -0.0655090730756309,
    0.05168834935919362,
    -0.02723288406057488,
];

/// `tan(3 pi / 8) = 1 + sqrt(2)`.
const TAN_3PI_8: f64 = 2.414213562373095;
/// `tan(pi / 8) = sqrt(2) - 1`.
const TAN_PI_8: f64 = 0.41421356237309503;

const SIN_P: [f64; 9] = [
    0.9999999999999504,
    -0.16666666666584895,
    0.008333333331118785,
    -0.00019841269610347567,
    2.7557307153129663e-06,
    -2.505175352043578e-08,
    1.605290270531706e-10,
    -7.584964387899058e-13,
    2.46817645309439e-15,
];

/// Degree-8 polynomial in `t` by Estrin's scheme (Knuth, TAOCP vol. 2, §4.6.4): the same
/// value as Horner's rule, but a dependency chain of four multiply-adds instead of eight,
/// which matters because the tire evaluates 24 of these per step.
#[inline(always)]
fn poly8<T: Real>(c: &[f64; 9], t: T) -> T {
    let k = |i: usize| T::splat(c[i]);
    let t2 = t * t;
    let t4 = t2 * t2;
    let p01 = k(0) + k(1) * t;
    let p23 = k(2) + k(3) * t;
    let p45 = k(4) + k(5) * t;
    let p67 = k(6) + k(7) * t;
    let p0123 = p01 + p23 * t2;
    let p4567 = p45 + p67 * t2;
    p0123 + (p4567 + k(8) * t4) * t4
}

/// Arc tangent, absolute error below 2e-15 for every finite `x` (about 7 units in the last
/// place near `pi/2`; NaN propagates, `atan(+-inf) = +-pi/2`).
///
/// Cephes' three-interval reduction (Moshier 1989, "Methods and Programs for Mathematical
/// Functions", `atan.c`): `|x| > tan(3pi/8)` uses `pi/2 + atan(-1/|x|)`, `|x| > tan(pi/8)`
/// uses `pi/4 + atan((|x| - 1) / (|x| + 1))`, so the reduced argument `z` lies in
/// `|z| <= tan(pi/8)` and a degree-8 polynomial in `z^2` suffices. The interval only selects
/// the numerator, denominator and offset (no branches), then one division and one
/// polynomial follow, so that several evaluations side by side share vector registers.
///
/// Generic over [`Real`]: one value, or four lanes side by side (the same values lane by lane).
#[inline(always)]
pub fn atan<T: Real>(x: T) -> T {
    let a = x.abs();
    let big = a.gt(T::splat(TAN_3PI_8));
    let mid = a.gt(T::splat(TAN_PI_8));
    let one = T::splat(1.0);
    let num = T::select(big, T::splat(-1.0), T::select(mid, a - one, a));
    let den = T::select(big, a, T::select(mid, a + one, one));
    let off = T::select(
        big,
        T::splat(FRAC_PI_2),
        T::select(mid, T::splat(FRAC_PI_4), T::splat(0.0)),
    );
    let z = num / den;
    let t = z * z;
    let r = off + (z + z * t * poly8(&ATAN_P, t));
    r.copysign(x)
}

/// Sine for `|x| <= pi`, absolute error below 1e-12; outside that range it falls back to the
/// standard library.
#[inline(always)]
pub fn sin(x: f64) -> f64 {
    if x.abs() <= PI {
        sin_reduced(x)
    } else {
        x.sin()
    }
}

/// [`sin`] without the range check, for arguments known to lie in `[-pi, pi]` (the caller
/// guarantees it; outside that range the polynomial is wrong). Branch-free, so that several
/// evaluations side by side vectorise; the same value as [`sin`] on its range. Generic over
/// [`Real`] like [`atan`].
#[inline(always)]
pub fn sin_reduced<T: Real>(x: T) -> T {
    x * poly8(&SIN_P, x * x)
}

/// `(sin x, cos x)` for any finite `x`, absolute error below 1e-12: the argument is reduced
/// to `[-pi, pi]` and `cos x = sin(pi/2 - |x|)`; below 0.1 rad a short Taylor series.
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if x.abs() < 0.1 {
        return sin_cos_small(x);
    }
    let r = if x.abs() <= PI { x } else { reduce(x) };
    (sin(r), sin(FRAC_PI_2 - r.abs()))
}

/// `x` less the nearest multiple of `2 pi`, in `[-pi, pi]` up to rounding, for `|x| < 2^50`
/// (beyond that, `x` itself). The multiple is rounded with the `1.5 * 2^52` trick (adding and
/// subtracting it leaves the nearest integer, ties to even): two additions, where
/// [`f64::round`] is a call into the C library on x86-64 processors without SSE4.1.
#[inline(always)]
pub fn reduce(x: f64) -> f64 {
    const ROUNDER: f64 = 6755399441055744.0; // 1.5 * 2^52
    let q = x * (1.0 / TAU);
    if q.abs() < (1u64 << 50) as f64 {
        x - TAU * ((q + ROUNDER) - ROUNDER)
    } else {
        x
    }
}

/// Small angles (toe, roll, pitch): Taylor series, next terms below 3e-15 for `|x| < 0.1`,
/// in nested form with the reciprocal factorial ratios as constants (multiplications, not
/// divisions: a division has three times the latency and this is on the step's critical path).
#[inline(always)]
fn sin_cos_small<T: Real>(x: T) -> (T, T) {
    let k = T::splat;
    let (s3, s5, s7) = (k(1.0 / 6.0), k(1.0 / 20.0), k(1.0 / 42.0));
    let (c2, c4, c6, c8) = (k(0.5), k(1.0 / 12.0), k(1.0 / 30.0), k(1.0 / 56.0));
    let one = k(1.0);
    let t = x * x;
    let s = x * (one - t * s3 * (one - t * s5 * (one - t * s7)));
    let c = one - t * c2 * (one - t * c4 * (one - t * c6 * (one - t * c8)));
    (s, c)
}

/// [`sin_cos`] of four angles at once (the road-wheel angles; roll, pitch and heading): the
/// same values lane by lane. When all four are below 0.1 rad the series is evaluated for all
/// four lanes; when they lie in `[-pi, pi]` both formulas of [`sin_cos`] are evaluated for
/// every lane and the right one is selected, without branches, so the four lanes share vector
/// registers. Otherwise one at a time.
#[inline(always)]
pub fn sin_cos_lanes<L: Lanes>(x: L) -> (L, L) {
    let [a, b, c, d] = x.abs().to_array();
    let largest = a.max(b).max(c).max(d);
    if largest < 0.1 {
        // All small (driving straight or gently curved): the series alone.
        sin_cos_small(x)
    } else if largest <= PI {
        let (ts, tc) = sin_cos_small(x);
        let ps = sin_reduced(x);
        let pc = sin_reduced(L::splat(FRAC_PI_2) - x.abs());
        let small = x.abs().lt(L::splat(0.1));
        (L::select(small, ts, ps), L::select(small, tc, pc))
    } else {
        let mut s = [0.0; 4];
        let mut c = [0.0; 4];
        for (i, v) in x.to_array().into_iter().enumerate() {
            (s[i], c[i]) = sin_cos(v);
        }
        (L::new(s), L::new(c))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atan_matches_std_everywhere() {
        let mut worst: f64 = 0.0;
        let mut x = 1e-12;
        while x < 1e12 {
            for s in [x, -x, x * 1.37, x * 2.414, x * 0.4142] {
                worst = worst.max((atan(s) - s.atan()).abs());
            }
            x *= 1.01;
        }
        for i in 0..=200_000 {
            let s = -10.0 + i as f64 * 1e-4;
            worst = worst.max((atan(s) - s.atan()).abs());
        }
        // Both sides of the two reduction thresholds.
        for edge in [TAN_PI_8, TAN_3PI_8] {
            for i in -20_000..=20_000 {
                let s = edge * (1.0 + i as f64 * 1e-7);
                worst = worst.max((atan(s) - s.atan()).abs());
                worst = worst.max((atan(-s) + s.atan()).abs());
            }
        }
        assert!(worst < 2e-15, "worst atan error {worst:e}");
        assert_eq!(atan(0.0).to_bits(), 0.0f64.to_bits());
        assert_eq!(atan(-0.0).to_bits(), (-0.0f64).to_bits());
        assert!((atan(f64::NEG_INFINITY) + FRAC_PI_2).abs() < 1e-15);
        assert!((atan(f64::INFINITY) - FRAC_PI_2).abs() < 1e-15);
        assert!(atan(f64::NAN).is_nan());
    }

    #[test]
    fn sin_matches_std_on_its_range() {
        let mut worst: f64 = 0.0;
        for i in 0..=400_000 {
            let s = -PI + i as f64 * (2.0 * PI / 400_000.0);
            worst = worst.max((sin(s) - s.sin()).abs());
        }
        assert!(worst < 1e-12, "worst sin error {worst:e}");
        assert_eq!(sin(10.0), 10.0f64.sin());
    }

    #[test]
    fn sin_cos_matches_std_for_any_angle() {
        let mut worst: f64 = 0.0;
        for i in 0..=200_000 {
            let x = if i % 2 == 0 {
                -40.0 + i as f64 * 4e-4
            } else {
                -0.2 + i as f64 * 2e-6
            };
            let (s, c) = sin_cos(x);
            worst = worst.max((s - x.sin()).abs()).max((c - x.cos()).abs());
        }
        assert!(worst < 1e-11, "worst sin_cos error {worst:e}");
    }

    #[test]
    fn atan_and_sin_of_lanes_equal_the_scalar_functions_lane_by_lane() {
        let xs = [
            0.0,
            -0.0,
            1e-9,
            0.3,
            -0.41421356237309503,
            0.4142135623730951,
            1.0,
            -2.0,
            2.414213562373095,
            2.4142135623730954,
            -30.0,
            1e300,
            f64::INFINITY,
            -3.0,
            3.1,
            -1.2,
        ];
        for w in xs.windows(4) {
            let x = [w[0], w[1], w[2], w[3]];
            let a = atan(Scalar4(x)).0;
            let s = sin_reduced(Scalar4(x.map(|v| v.clamp(-PI, PI)))).0;
            for i in 0..4 {
                assert_eq!(a[i].to_bits(), atan(x[i]).to_bits(), "atan {}", x[i]);
                let r = x[i].clamp(-PI, PI);
                assert_eq!(s[i].to_bits(), sin_reduced(r).to_bits(), "sin {r}");
            }
        }
    }

    #[test]
    fn reduce_lands_in_minus_pi_to_pi() {
        for i in -200_000..=200_000 {
            let x = i as f64 * 1.37e-3 + if i % 3 == 0 { 1e-9 } else { 0.0 };
            let r = reduce(x);
            assert!(r.abs() <= PI + 1e-12, "{x} -> {r}");
            // The same angle: sin and cos agree with the standard library's of x.
            assert!((r.sin() - x.sin()).abs() < 1e-12 && (r.cos() - x.cos()).abs() < 1e-12);
        }
        assert_eq!(reduce(3.0), 3.0);
        assert_eq!(reduce(1e300), 1e300);
    }

    #[test]
    fn sin_cos_of_lanes_equals_sin_cos_lane_by_lane() {
        let angles = [
            0.0, -0.0, 0.0999, 0.01, -0.02, 0.05, 0.1, -0.1, 0.35, -1.2, 3.0, PI, -PI, 3.2, -7.5,
            40.0, 1e-9,
        ];
        for w in angles.windows(4) {
            let x = [w[0], w[1], w[2], w[3]];
            let (Scalar4(s), Scalar4(c)) = sin_cos_lanes(Scalar4(x));
            for i in 0..4 {
                let (s1, c1) = sin_cos(x[i]);
                assert_eq!(
                    (s[i].to_bits(), c[i].to_bits()),
                    (s1.to_bits(), c1.to_bits()),
                    "{}",
                    x[i]
                );
            }
        }
        let (Scalar4(s), Scalar4(c)) = sin_cos_lanes(Scalar4([f64::NAN, 0.2, 0.0, 0.0]));
        assert!(s[0].is_nan() && c[0].is_nan() && s[1] == sin_cos(0.2).0 && c[1] == sin_cos(0.2).1);
    }
}
