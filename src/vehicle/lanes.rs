//! Four `f64` lanes, one per wheel, for the simulation step.
//!
//! The step does most of its arithmetic wheel by wheel: four suspensions, four tires, four
//! wheel speeds. Written as loops over `[f64; 4]`, the compiler vectorises some of it and not
//! the rest, and the mix costs shuffles and stack spills. [`Lanes`] states the vector form
//! outright; the step is generic over it and is compiled twice:
//! - [`Scalar4`], plain arrays, which runs on any processor;
//! - `Avx4`, one 256-bit AVX register (x86-64 only), used by the step's AVX2 copy after the
//!   processor has been checked.
//!
//! [`Real`] holds the operations that a single `f64` shares with the lanes, so that the
//! polynomial `atan` and `sin` of [`super::fastmath`] and the rolling radius are written once
//! for one value and for four.
//!
//! Every operation is one IEEE 754 operation per lane (add, subtract, multiply, divide,
//! square root are correctly rounded either way; `max`, `min`, `abs`, `copysign`,
//! comparisons and selects move bits), and [`Scalar4`] defines `max` and `min` exactly as
//! the AVX instructions do, so both types give bit-identical results.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// A real number, or four of them in lanes: the operations that the polynomial functions of
/// [`super::fastmath`] and the step's per-wheel arithmetic need. Implemented by `f64` itself,
/// so that one generic definition serves a single value and four lanes.
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// The result of a comparison (lane-wise for lanes).
    type Mask: Copy;
    /// `x` (in every lane).
    fn splat(x: f64) -> Self;
    /// `if self > o { self } else { o }` (so `o` when `self` is NaN: with a constant `o`
    /// this is [`f64::max`]).
    fn max(self, o: Self) -> Self;
    /// `if self < o { self } else { o }` (so `o` when `self` is NaN).
    fn min(self, o: Self) -> Self;
    /// Absolute value (clears the sign bit).
    fn abs(self) -> Self;
    /// Square root.
    fn sqrt(self) -> Self;
    /// The magnitude of `self` with the sign bit of `sign`.
    fn copysign(self, sign: Self) -> Self;
    /// `self > o` (false where either is NaN).
    fn gt(self, o: Self) -> Self::Mask;
    /// `self < o` (false where either is NaN).
    fn lt(self, o: Self) -> Self::Mask;
    /// `if m { a } else { b }`.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
}

impl Real for f64 {
    type Mask = bool;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        if self > o {
            self
        } else {
            o
        }
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        if self < o {
            self
        } else {
            o
        }
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        f64::copysign(self, sign)
    }
    #[inline(always)]
    fn gt(self, o: Self) -> bool {
        self > o
    }
    #[inline(always)]
    fn lt(self, o: Self) -> bool {
        self < o
    }
    #[inline(always)]
    fn select(m: bool, a: Self, b: Self) -> Self {
        if m {
            a
        } else {
            b
        }
    }
}

/// Four `f64` lanes, one per wheel, with the operations of [`Real`] lane by lane.
pub trait Lanes: Real {
    /// The lanes `a[0] .. a[3]`.
    fn new(a: [f64; 4]) -> Self;
    /// The lanes as an array.
    fn to_array(self) -> [f64; 4];
    /// True when the comparison held in any lane.
    fn any(m: Self::Mask) -> bool;
    /// The lanes `[1, 0, 3, 2]`: each wheel's partner on the same axle.
    fn swap_pairs(self) -> Self;
    /// The 4x4 transpose: lane `j` of result `i` is lane `i` of `rows[j]`.
    fn transpose(rows: [Self; 4]) -> [Self; 4];
}

/// The portable lanes: four `f64` in an array.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scalar4(pub [f64; 4]);

macro_rules! scalar_binary {
    ($trait:ident, $method:ident, $op:tt) => {
        impl $trait for Scalar4 {
            type Output = Scalar4;
            #[inline(always)]
            fn $method(self, o: Scalar4) -> Scalar4 {
                let (a, b) = (self.0, o.0);
                Scalar4([a[0] $op b[0], a[1] $op b[1], a[2] $op b[2], a[3] $op b[3]])
            }
        }
    };
}
scalar_binary!(Add, add, +);
scalar_binary!(Sub, sub, -);
scalar_binary!(Mul, mul, *);
scalar_binary!(Div, div, /);

impl Neg for Scalar4 {
    type Output = Scalar4;
    #[inline(always)]
    fn neg(self) -> Scalar4 {
        Scalar4(self.0.map(|x| -x))
    }
}

impl Real for Scalar4 {
    type Mask = [bool; 4];
    #[inline(always)]
    fn splat(x: f64) -> Self {
        Scalar4([x; 4])
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        Scalar4(std::array::from_fn(|i| Real::max(self.0[i], o.0[i])))
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        Scalar4(std::array::from_fn(|i| Real::min(self.0[i], o.0[i])))
    }
    #[inline(always)]
    fn abs(self) -> Self {
        Scalar4(self.0.map(f64::abs))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Scalar4(self.0.map(f64::sqrt))
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        Scalar4(std::array::from_fn(|i| self.0[i].copysign(sign.0[i])))
    }
    #[inline(always)]
    fn gt(self, o: Self) -> [bool; 4] {
        std::array::from_fn(|i| self.0[i] > o.0[i])
    }
    #[inline(always)]
    fn lt(self, o: Self) -> [bool; 4] {
        std::array::from_fn(|i| self.0[i] < o.0[i])
    }
    #[inline(always)]
    fn select(m: [bool; 4], a: Self, b: Self) -> Self {
        Scalar4(std::array::from_fn(|i| if m[i] { a.0[i] } else { b.0[i] }))
    }
}

impl Lanes for Scalar4 {
    #[inline(always)]
    fn new(a: [f64; 4]) -> Self {
        Scalar4(a)
    }
    #[inline(always)]
    fn to_array(self) -> [f64; 4] {
        self.0
    }
    #[inline(always)]
    fn any(m: [bool; 4]) -> bool {
        m[0] | m[1] | m[2] | m[3]
    }
    #[inline(always)]
    fn swap_pairs(self) -> Self {
        let a = self.0;
        Scalar4([a[1], a[0], a[3], a[2]])
    }
    #[inline(always)]
    fn transpose(rows: [Self; 4]) -> [Self; 4] {
        std::array::from_fn(|i| Scalar4(std::array::from_fn(|j| rows[j].0[i])))
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) use avx::Avx4;

#[cfg(target_arch = "x86_64")]
mod avx {
    use super::{Lanes, Real};
    use std::arch::x86_64::*;
    use std::ops::{Add, Div, Mul, Neg, Sub};

    /// Four lanes in one AVX register.
    ///
    /// # Safety (an invariant of this crate, not checked per call)
    /// Every method executes AVX instructions, so a value of this type may only be created
    /// and used on a processor with AVX2 (the step's AVX2 copy, entered after
    /// [`crate::simd::Avx2Fma::detect`]). The methods are `#[inline(always)]`, so once they
    /// are inlined into that copy the intrinsics inline too and no call remains.
    #[derive(Debug, Clone, Copy)]
    pub(crate) struct Avx4(__m256d);

    macro_rules! avx_binary {
        ($trait:ident, $method:ident, $intrinsic:ident) => {
            impl $trait for Avx4 {
                type Output = Avx4;
                #[inline(always)]
                fn $method(self, o: Avx4) -> Avx4 {
                    // SAFETY: see the type's invariant.
                    Avx4(unsafe { $intrinsic(self.0, o.0) })
                }
            }
        };
    }
    avx_binary!(Add, add, _mm256_add_pd);
    avx_binary!(Sub, sub, _mm256_sub_pd);
    avx_binary!(Mul, mul, _mm256_mul_pd);
    avx_binary!(Div, div, _mm256_div_pd);

    impl Neg for Avx4 {
        type Output = Avx4;
        #[inline(always)]
        fn neg(self) -> Avx4 {
            // SAFETY: see the type's invariant. Flipping the sign bit is IEEE negation.
            Avx4(unsafe { _mm256_xor_pd(self.0, _mm256_set1_pd(-0.0)) })
        }
    }

    impl Real for Avx4 {
        type Mask = Avx4;
        #[inline(always)]
        fn splat(x: f64) -> Self {
            // SAFETY: see the type's invariant.
            Avx4(unsafe { _mm256_set1_pd(x) })
        }
        #[inline(always)]
        fn max(self, o: Self) -> Self {
            // SAFETY: see the type's invariant. `maxpd` returns its second operand unless
            // the first is greater: Scalar4's definition.
            Avx4(unsafe { _mm256_max_pd(self.0, o.0) })
        }
        #[inline(always)]
        fn min(self, o: Self) -> Self {
            // SAFETY: as for `max`.
            Avx4(unsafe { _mm256_min_pd(self.0, o.0) })
        }
        #[inline(always)]
        fn abs(self) -> Self {
            // SAFETY: see the type's invariant.
            Avx4(unsafe { _mm256_andnot_pd(_mm256_set1_pd(-0.0), self.0) })
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            // SAFETY: see the type's invariant.
            Avx4(unsafe { _mm256_sqrt_pd(self.0) })
        }
        #[inline(always)]
        fn copysign(self, sign: Self) -> Self {
            // SAFETY: see the type's invariant.
            Avx4(unsafe {
                let m = _mm256_set1_pd(-0.0);
                _mm256_or_pd(_mm256_andnot_pd(m, self.0), _mm256_and_pd(m, sign.0))
            })
        }
        #[inline(always)]
        fn gt(self, o: Self) -> Avx4 {
            // SAFETY: see the type's invariant. Ordered, quiet: false on NaN.
            Avx4(unsafe { _mm256_cmp_pd::<_CMP_GT_OQ>(self.0, o.0) })
        }
        #[inline(always)]
        fn lt(self, o: Self) -> Avx4 {
            // SAFETY: as for `gt`.
            Avx4(unsafe { _mm256_cmp_pd::<_CMP_LT_OQ>(self.0, o.0) })
        }
        #[inline(always)]
        fn select(m: Avx4, a: Self, b: Self) -> Self {
            // SAFETY: see the type's invariant. A comparison's lanes are all ones or all
            // zeros, so the sign bit that `blendv` reads is the comparison's result.
            Avx4(unsafe { _mm256_blendv_pd(b.0, a.0, m.0) })
        }
    }

    impl Lanes for Avx4 {
        #[inline(always)]
        fn new(a: [f64; 4]) -> Self {
            // SAFETY: see the type's invariant; `a` is four readable f64.
            Avx4(unsafe { _mm256_loadu_pd(a.as_ptr()) })
        }
        #[inline(always)]
        fn to_array(self) -> [f64; 4] {
            let mut a = [0.0; 4];
            // SAFETY: see the type's invariant; `a` is four writable f64.
            unsafe { _mm256_storeu_pd(a.as_mut_ptr(), self.0) };
            a
        }
        #[inline(always)]
        fn any(m: Avx4) -> bool {
            // SAFETY: see the type's invariant.
            unsafe { _mm256_movemask_pd(m.0) != 0 }
        }
        #[inline(always)]
        fn swap_pairs(self) -> Self {
            // SAFETY: see the type's invariant. Swaps within each 128-bit half.
            Avx4(unsafe { _mm256_permute_pd::<0b0101>(self.0) })
        }
        #[inline(always)]
        fn transpose(rows: [Self; 4]) -> [Self; 4] {
            let [r0, r1, r2, r3] = rows.map(|r| r.0);
            // SAFETY: see the type's invariant. Interleave pairs within each 128-bit half,
            // then exchange halves.
            unsafe {
                let t0 = _mm256_unpacklo_pd(r0, r1); // r0[0] r1[0] r0[2] r1[2]
                let t1 = _mm256_unpackhi_pd(r0, r1); // r0[1] r1[1] r0[3] r1[3]
                let t2 = _mm256_unpacklo_pd(r2, r3); // r2[0] r3[0] r2[2] r3[2]
                let t3 = _mm256_unpackhi_pd(r2, r3); // r2[1] r3[1] r2[3] r3[3]
                [
                    Avx4(_mm256_permute2f128_pd::<0x20>(t0, t2)),
                    Avx4(_mm256_permute2f128_pd::<0x20>(t1, t3)),
                    Avx4(_mm256_permute2f128_pd::<0x31>(t0, t2)),
                    Avx4(_mm256_permute2f128_pd::<0x31>(t1, t3)),
                ]
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Values that exercise signs, zeros, NaN and infinities.
    const SPECIAL: [f64; 12] = [
        0.0,
        -0.0,
        1.5,
        -2.25,
        1e-300,
        -7e200,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        3.0,
        3.0,
        -1e-12,
    ];

    fn quads() -> impl Iterator<Item = [f64; 4]> {
        SPECIAL
            .windows(4)
            .map(|w| [w[0], w[1], w[2], w[3]])
            .chain(SPECIAL.windows(4).rev().map(|w| [w[3], w[1], w[0], w[2]]))
    }

    #[test]
    fn scalar_max_and_min_follow_f64_when_the_second_operand_is_a_number() {
        for a in quads() {
            let x = Scalar4(a);
            let m = x.max(Scalar4::splat(0.5)).0;
            let n = x.min(Scalar4::splat(0.5)).0;
            for i in 0..4 {
                // f64::max may pick either zero for (-0, +0); compare as numbers.
                assert_eq!(m[i], a[i].max(0.5), "max({})", a[i]);
                assert_eq!(n[i], a[i].min(0.5), "min({})", a[i]);
            }
        }
    }

    #[test]
    fn swap_pairs_exchanges_the_wheels_of_each_axle() {
        assert_eq!(
            Scalar4([1.0, 2.0, 3.0, 4.0]).swap_pairs().0,
            [2.0, 1.0, 4.0, 3.0]
        );
    }

    #[test]
    fn transpose_twice_is_the_identity_and_moves_lane_i_of_row_j_to_lane_j_of_row_i() {
        let rows: [Scalar4; 4] =
            std::array::from_fn(|j| Scalar4(std::array::from_fn(|i| (10 * j + i) as f64)));
        let t = Scalar4::transpose(rows);
        for (i, ti) in t.iter().enumerate() {
            for (j, row) in rows.iter().enumerate() {
                assert_eq!(ti.0[j], row.0[i]);
            }
        }
        assert_eq!(Scalar4::transpose(t), rows);
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx_lanes_give_the_same_bits_as_scalar_lanes() {
        if crate::simd::Avx2Fma::detect().is_none() {
            eprintln!("no AVX2 on this processor: nothing to compare");
            return;
        }
        fn bits(a: [f64; 4]) -> [u64; 4] {
            a.map(f64::to_bits)
        }
        fn check<L: Lanes>(a: [f64; 4], b: [f64; 4]) -> Vec<[u64; 4]> {
            let (x, y) = (L::new(a), L::new(b));
            vec![
                bits((x + y).to_array()),
                bits((x - y).to_array()),
                bits((x * y).to_array()),
                bits((x / y).to_array()),
                bits((-x).to_array()),
                bits(Real::max(x, y).to_array()),
                bits(Real::min(x, y).to_array()),
                bits(x.abs().to_array()),
                bits(x.sqrt().to_array()),
                bits(x.copysign(y).to_array()),
                bits(L::select(x.gt(y), x, y).to_array()),
                bits(L::select(x.lt(y), x, y).to_array()),
                [L::any(x.gt(y)) as u64, L::any(x.lt(y)) as u64, 0, 0],
                bits(x.swap_pairs().to_array()),
            ]
            .into_iter()
            .chain(L::transpose([x, y, x * y, x - y]).map(|t| bits(t.to_array())))
            .collect()
        }
        // SAFETY: AVX2 was detected above.
        #[target_feature(enable = "avx2")]
        fn check_avx(a: [f64; 4], b: [f64; 4]) -> Vec<[u64; 4]> {
            check::<Avx4>(a, b)
        }
        for a in quads() {
            for b in quads() {
                // NaN payloads may differ between the two; compare NaN as NaN.
                let canon = |v: Vec<[u64; 4]>| -> Vec<[u64; 4]> {
                    v.into_iter()
                        .map(|q| q.map(|u| if f64::from_bits(u).is_nan() { 1 } else { u }))
                        .collect()
                };
                // SAFETY: AVX2 was detected above.
                let avx = unsafe { check_avx(a, b) };
                assert_eq!(canon(avx), canon(check::<Scalar4>(a, b)), "{a:?} {b:?}");
            }
        }
    }
}
