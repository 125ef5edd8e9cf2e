//! Tire forces: the Magic Formula of Bakker, Nyborg and Pacejka (1987) with its load
//! sensitivity, combined slip by normalised slips, and the helpers for first-order relaxation.
//!
//! # Pure slip (Bakker, Nyborg, Pacejka 1987)
//! `F = D sin(C atan(B x - E (B x - atan(B x))))` with, for a vertical load `Fz` in kN,
//! - lateral (`x` = slip angle in degrees): `D = a1 Fz^2 + a2 Fz`,
//!   `BCD = a3 sin(a4 atan(a5 Fz))`, `E = a6 Fz^2 + a7 Fz + a8`;
//! - longitudinal (`x` = slip in percent): `D = b1 Fz^2 + b2 Fz`,
//!   `BCD = (b3 Fz^2 + b4 Fz) exp(-b5 Fz)`, `E = b6 Fz^2 + b7 Fz + b8`.
//!
//! The camber terms and the curve shifts are zero (the model has no camber). Because
//! `D` grows less than linearly with `Fz`, the friction coefficient falls as the load rises
//! (about 0.95 at 3 kN, 0.90 at 5 kN): that is the load sensitivity that makes lateral load
//! transfer cost grip. Internally the slips are SI (`kappa` as a fraction, `tan(alpha)` for
//! the slip angle as MF-Tyre does, Pacejka 2006 §4.3), so `B` is rescaled by 100 and 180/pi.
//! A road friction scale `mu` multiplies `D` and divides `B`: peak force scales with `mu`
//! while the slip stiffness `BCD` is unchanged (the MF `lambda_mu` scaling, Pacejka 2006 §4.3.2).
//!
//! # Combined slip
//! Normalised slips `kn = kappa / kappa_peak`, `an = tan(alpha) / tan(alpha_peak)` and
//! `rho = hypot(kn, an)`; `Fx = kn/rho * Fx0(rho kappa_peak)`, `Fy = an/rho * Fy0(rho alpha_peak)`
//! (the similarity method with normalised slips, Pacejka 2006 §4.3.2; Brach and Brach 2000).
//! It reproduces the pure-slip curves when the other slip is zero, and the combined force
//! never leaves the friction ellipse `(Fx/Dx)^2 + (Fy/Dy)^2 <= 1`.
//!
//! # Sign conventions (ISO 8855 / Pacejka 2006)
//! `kappa = (omega r_e - vx) / |vx|` is positive when driving (the paper's eq. 3 slip is
//! `s = -kappa`); `tan(alpha) = -vy / |vx|` so that a positive slip angle gives a positive
//! (leftward) lateral force.
//!
//! The load-dependent coefficients are tabulated once per tire over 0..20 kN at 50 N steps and
//! interpolated linearly (error below 0.1 N), so one force evaluation costs four `atan`, two
//! `sin` (the polynomial versions of [`super::fastmath`]) and a square root.

use super::fastmath;
use super::lanes::{Lanes, Scalar4};
use std::f64::consts::PI;
use std::ops::{Add, Mul, Sub};

/// Magic Formula coefficients of Bakker, Nyborg and Pacejka (1987), in their units
/// (Fz in kN, slip angle in degrees, longitudinal slip in percent, forces in N).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pacejka87 {
    /// Lateral shape factor C.
    pub cy: f64,
    /// Lateral a1..a8 (a1 [N/kN^2], a2 [N/kN], a3 [N/deg], a4 \[-\], a5 [1/kN], a6 [1/kN^2], a7 [1/kN], a8 \[-\]).
    pub a: [f64; 8],
    /// Longitudinal shape factor C.
    pub cx: f64,
    /// Longitudinal b1..b8 (b1 [N/kN^2], b2 [N/kN], b3 [N/%/kN^2], b4 [N/%/kN], b5 [1/kN], b6 [1/kN^2], b7 [1/kN], b8 \[-\]).
    pub b: [f64; 8],
}

impl Pacejka87 {
    /// The passenger-car tire published with the 1987 paper (reproduced in
    /// /work/shared/reference/vehicle-data.md).
    pub const BAKKER_1987: Pacejka87 = Pacejka87 {
        cy: 1.30,
        a: [-22.1, 1011.0, 1078.0, 1.82, 0.208, 0.000, -0.354, 0.707],
        cx: 1.65,
        b: [-21.3, 1144.0, 49.6, 226.0, 0.069, -0.006, 0.056, 0.486],
    };

    /// Load-dependent coefficients at `fz` newtons (in SI slip units, `mu` = 1).
    pub fn coefficients(&self, fz: f64) -> Coeffs {
        let z = (fz * 1e-3).max(1e-4); // kN; the limit Fz -> 0 is finite for B
        let a = &self.a;
        let b = &self.b;
        let dy = a[0] * z * z + a[1] * z;
        let ky = a[2] * (a[3] * (a[4] * z).atan()).sin() * (180.0 / PI); // N/rad
        let ey = (a[5] * z * z + a[6] * z + a[7]).min(0.99);
        let dx = b[0] * z * z + b[1] * z;
        let kx = (b[2] * z * z + b[3] * z) * (-b[4] * z).exp() * 100.0; // N per unit slip
        let ex = (b[5] * z * z + b[6] * z + b[7]).min(0.99);
        let xpx = peak_argument(self.cx, ex);
        let xpy = peak_argument(self.cy, ey);
        Coeffs {
            dx,
            kx,
            ex,
            xpx,
            inv_kpx: kx / (xpx * self.cx * dx),
            dy,
            ky,
            ey,
            xpy,
            inv_kpy: ky / (xpy * self.cy * dy),
        }
    }
}

/// The load-dependent Magic Formula coefficients (SI slip units) of one tire at one load
/// ([`Coeffs`], `T = f64`) or of four tires, one per lane ([`Coeffs4`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CoeffSet<T> {
    /// Longitudinal peak force D \[N\].
    pub dx: T,
    /// Longitudinal slip stiffness BCD \[N per unit slip\].
    pub kx: T,
    /// Longitudinal curvature factor E \[-\].
    pub ex: T,
    /// `B x` at the longitudinal force peak \[-\] (depends on E and C only).
    pub xpx: T,
    /// Inverse of the slip at the longitudinal force peak at `mu` = 1, `B / xpx` \[-\].
    pub inv_kpx: T,
    /// Lateral peak force D \[N\].
    pub dy: T,
    /// Cornering stiffness BCD \[N/rad\].
    pub ky: T,
    /// Lateral curvature factor E \[-\].
    pub ey: T,
    /// `B x` at the lateral force peak \[-\].
    pub xpy: T,
    /// Inverse of `tan(alpha)` at the lateral force peak at `mu` = 1 \[-\].
    pub inv_kpy: T,
}

/// The coefficients of one tire at one load.
pub type Coeffs = CoeffSet<f64>;

/// The coefficients of four tires, field by field in lanes.
pub type Coeffs4<L> = CoeffSet<L>;

impl<T: Copy> CoeffSet<T> {
    /// The fields in table order: dx, kx, ex, xpx, inv_kpx, dy, ky, ey, xpy, inv_kpy.
    #[inline(always)]
    pub fn fields(&self) -> [T; 10] {
        [
            self.dx,
            self.kx,
            self.ex,
            self.xpx,
            self.inv_kpx,
            self.dy,
            self.ky,
            self.ey,
            self.xpy,
            self.inv_kpy,
        ]
    }

    /// The inverse of [`CoeffSet::fields`].
    #[inline(always)]
    pub fn from_fields(a: [T; 10]) -> Self {
        let [dx, kx, ex, xpx, inv_kpx, dy, ky, ey, xpy, inv_kpy] = a;
        CoeffSet {
            dx,
            kx,
            ex,
            xpx,
            inv_kpx,
            dy,
            ky,
            ey,
            xpy,
            inv_kpy,
        }
    }
}

impl<T: Copy + Add<Output = T> + Sub<Output = T> + Mul<Output = T>> CoeffSet<T> {
    /// Field by field `b - a` (a table interval's increments).
    fn minus(b: &Self, a: &Self) -> Self {
        let (b, a) = (b.fields(), a.fields());
        Self::from_fields(std::array::from_fn(|j| b[j] - a[j]))
    }

    /// Linear interpolation `a + (b - a) w` from `a` and the stored increments `d = b - a`
    /// (the same value as computing `b - a` here).
    #[inline(always)]
    fn lerp(a: [T; 10], d: [T; 10], w: T) -> Self {
        Self::from_fields(std::array::from_fn(|j| a[j] + d[j] * w))
    }
}

impl<L: Lanes> Coeffs4<L> {
    /// Four tires' coefficients, one per lane.
    #[inline(always)]
    pub fn from_each(c: &[Coeffs; 4]) -> Self {
        let f = c.map(|c| c.fields());
        Self::from_fields(std::array::from_fn(|j| {
            L::new([f[0][j], f[1][j], f[2][j], f[3][j]])
        }))
    }
}

/// Solves `X - E (X - atan X) = tan(pi / (2C))` for `X = B x` at the peak of the Magic
/// Formula (Newton's method; the left side is increasing for `E < 1`).
fn peak_argument(c: f64, e: f64) -> f64 {
    let target = (PI / (2.0 * c)).tan();
    let mut x = target;
    for _ in 0..50 {
        let f = x - e * (x - x.atan()) - target;
        let df = 1.0 - e * (1.0 - 1.0 / (1.0 + x * x));
        let step = f / df;
        x -= step;
        if step.abs() < 1e-13 * x.abs().max(1.0) {
            break;
        }
    }
    x
}

/// The Magic Formula `D sin(C atan(B x - E (B x - atan(B x))))`.
#[inline]
pub fn magic_formula(b: f64, c: f64, d: f64, e: f64, x: f64) -> f64 {
    let bx = b * x;
    d * fastmath::sin(c * fastmath::atan(bx - e * (bx - fastmath::atan(bx))))
}

/// Forces of one tire: longitudinal and lateral, wheel frame \[N\].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TireForce {
    /// Longitudinal force \[N\].
    pub fx: f64,
    /// Lateral force \[N\].
    pub fy: f64,
}

/// A tire ready for fast evaluation: its coefficients tabulated against the load.
#[derive(Debug, Clone)]
pub struct TireModel {
    coeffs: Pacejka87,
    /// Per load interval: the coefficients at its start and their increments to its end, in
    /// the field order of [`CoeffSet::fields`] (one flat row, so that four rows can be
    /// transposed into lanes in blocks of four fields).
    table: Box<[[f64; 20]]>,
    /// The number of intervals, as a float (loads at or beyond it use the formulas).
    intervals: f64,
}

const TABLE_STEP: f64 = 50.0; // N
const TABLE_MAX: f64 = 20_000.0; // N

impl TireModel {
    /// Tabulates the coefficients of `coeffs` over 0..20 kN.
    pub fn new(coeffs: Pacejka87) -> Self {
        let n = (TABLE_MAX / TABLE_STEP) as usize + 1;
        let nodes: Vec<Coeffs> = (0..n)
            .map(|i| coeffs.coefficients(i as f64 * TABLE_STEP))
            .collect();
        let table: Box<[[f64; 20]]> = nodes
            .windows(2)
            .map(|w| {
                let (a, d) = (w[0].fields(), Coeffs::minus(&w[1], &w[0]).fields());
                std::array::from_fn(|j| if j < 10 { a[j] } else { d[j - 10] })
            })
            .collect();
        let intervals = table.len() as f64;
        TireModel {
            coeffs,
            table,
            intervals,
        }
    }

    /// The Magic Formula coefficients this model was built from.
    pub fn pacejka(&self) -> &Pacejka87 {
        &self.coeffs
    }

    /// Load-dependent coefficients at `fz` newtons (interpolated; exact formulas above 20 kN).
    #[inline(always)]
    pub fn coefficients(&self, fz: f64) -> Coeffs {
        let u = fz.max(0.0) * (1.0 / TABLE_STEP);
        if u >= self.intervals {
            return self.coeffs.coefficients(fz);
        }
        // SAFETY: 0 <= u < intervals = 400 (u is not NaN: `max` returns 0 for a NaN load), so
        // the truncation is defined and equals `u as u32` (a 32-bit conversion is one
        // instruction each way; the value is the same as with usize).
        let i: u32 = unsafe { u.to_int_unchecked() };
        let row = &self.table[i as usize];
        Coeffs::lerp(
            std::array::from_fn(|j| row[j]),
            std::array::from_fn(|j| row[10 + j]),
            u - i as f64,
        )
    }

    /// [`TireModel::coefficients`] of four loads, one per lane: the same values. The table
    /// rows are fetched one wheel at a time and interpolated in lanes.
    #[inline(always)]
    pub fn coefficients_lanes<L: Lanes>(&self, fz: L) -> Coeffs4<L> {
        let u = fz.max(L::splat(0.0)) * L::splat(1.0 / TABLE_STEP);
        let ua = u.to_array();
        if ua.iter().any(|&x| x >= self.intervals) {
            let f = fz.to_array();
            return Coeffs4::from_each(&std::array::from_fn(|i| self.coefficients(f[i])));
        }
        // SAFETY: as in `coefficients` (0 <= u < intervals, not NaN).
        let idx: [u32; 4] = ua.map(|x| unsafe { x.to_int_unchecked() });
        let w = u - L::new(idx.map(|i| i as f64));
        let rows: [&[f64; 20]; 4] = idx.map(|i| &self.table[i as usize]);
        // Five blocks of four fields; each block of the four rows transposed gives four
        // fields with one wheel per lane.
        let block =
            |b: usize| L::transpose(rows.map(|r| L::new(r[4 * b..4 * b + 4].try_into().unwrap())));
        let blocks = [block(0), block(1), block(2), block(3), block(4)];
        let field = |j: usize| blocks[j / 4][j % 4];
        Coeffs4::lerp(
            std::array::from_fn(field),
            std::array::from_fn(|j| field(10 + j)),
            w,
        )
    }

    /// Combined-slip forces at load `fz` \[N\], longitudinal slip `kappa` (positive driving),
    /// lateral slip `tan_alpha` (positive gives positive Fy) and road friction scale `mu`.
    /// Zero when `fz <= 0` (the lift-off guard).
    #[inline]
    pub fn force(&self, fz: f64, kappa: f64, tan_alpha: f64, mu: f64) -> TireForce {
        if fz <= 0.0 || mu <= 0.0 {
            return TireForce::default();
        }
        let c = self.coefficients(fz);
        self.force_with(&c, kappa, tan_alpha, mu)
    }

    /// [`TireModel::force`] with coefficients already looked up.
    ///
    /// With normalised slips `kn = kappa / kappa_peak` (and `an`), `rho = hypot(kn, an)`, the
    /// Magic Formula argument `B rho kappa_peak` is simply `xpx rho`, because
    /// `B kappa_peak = xpx`: one square root and two divisions per call. The formula is
    /// continuous at `rho -> 0` (it becomes `C_kappa kappa`, `C_alpha tan(alpha)`), so no
    /// special case is needed.
    #[inline]
    pub fn force_with(&self, c: &Coeffs, kappa: f64, tan_alpha: f64, mu: f64) -> TireForce {
        let f = self.forces4(&[*c; 4], &[kappa; 4], &[tan_alpha; 4], mu);
        f[0]
    }

    /// The forces of four tires at once (the eight Magic Formula evaluations run side by
    /// side, without data-dependent branches; see [`TireModel::forces_lanes`]).
    #[inline(always)]
    pub fn forces4(
        &self,
        c: &[Coeffs; 4],
        kappa: &[f64; 4],
        tan_alpha: &[f64; 4],
        mu: f64,
    ) -> [TireForce; 4] {
        let (fx, fy) = self.forces_lanes(
            &Coeffs4::<Scalar4>::from_each(c),
            Scalar4(*kappa),
            Scalar4(*tan_alpha),
            mu,
            1.0 / mu,
        );
        std::array::from_fn(|i| TireForce {
            fx: fx.0[i],
            fy: fy.0[i],
        })
    }

    /// The longitudinal and lateral forces of four tires, one per lane, with coefficients
    /// `c`, slips `kappa` and `tan_alpha`, friction `mu` and `inv_mu = 1 / mu`: the eight
    /// Magic Formula evaluations in two sets of lanes, without data-dependent branches.
    #[inline(always)]
    pub fn forces_lanes<L: Lanes>(
        &self,
        c: &Coeffs4<L>,
        kappa: L,
        tan_alpha: L,
        mu: f64,
        inv_mu: f64,
    ) -> (L, L) {
        let inv_mu = L::splat(inv_mu);
        let kn = kappa * c.inv_kpx * inv_mu;
        let an = tan_alpha * c.inv_kpy * inv_mu;
        let rho = (kn * kn + an * an).sqrt().max(L::splat(1e-150));
        let inv_rho = L::splat(1.0) / rho;
        let (cx, cy) = (self.coeffs.cx, self.coeffs.cy);
        let (shx, shy) = if cx <= 2.0 && cy <= 2.0 {
            // |C atan(.)| <= C pi/2 <= pi: the sine needs no range reduction.
            (
                shape_lanes(L::splat(cx), c.ex, c.xpx * rho),
                shape_lanes(L::splat(cy), c.ey, c.xpy * rho),
            )
        } else {
            let (ex, xx) = (c.ex.to_array(), (c.xpx * rho).to_array());
            let (ey, xy) = (c.ey.to_array(), (c.xpy * rho).to_array());
            (
                L::new(std::array::from_fn(|i| shape(cx, ex[i], xx[i]))),
                L::new(std::array::from_fn(|i| shape(cy, ey[i], xy[i]))),
            )
        };
        let mu = L::splat(mu);
        (
            kn * inv_rho * mu * c.dx * shx,
            an * inv_rho * mu * c.dy * shy,
        )
    }

    /// Slip at the longitudinal force peak, `kappa_peak` \[-\], at load `fz` and friction `mu`.
    pub fn peak_slip(&self, fz: f64, mu: f64) -> f64 {
        mu / self.coefficients(fz).inv_kpx
    }

    /// `tan(alpha)` at the lateral force peak at load `fz` and friction `mu`.
    pub fn peak_slip_angle(&self, fz: f64, mu: f64) -> f64 {
        mu / self.coefficients(fz).inv_kpy
    }
}

/// The normalised Magic Formula `sin(C atan(X - E (X - atan X)))` at `X = B x`.
#[inline(always)]
fn shape(c: f64, e: f64, bx: f64) -> f64 {
    fastmath::sin(c * fastmath::atan(bx - e * (bx - fastmath::atan(bx))))
}

/// [`shape`] of four lanes for `|C| <= 2` (validated tire data has `1 <= C <= 2`): the same
/// values, without the sine's range check.
#[inline(always)]
fn shape_lanes<L: Lanes>(c: L, e: L, bx: L) -> L {
    fastmath::sin_reduced(c * fastmath::atan(bx - e * (bx - fastmath::atan(bx))))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tire() -> TireModel {
        TireModel::new(Pacejka87::BAKKER_1987)
    }

    #[test]
    fn reference_values_at_3_kn() {
        let c = Pacejka87::BAKKER_1987.coefficients(3000.0);
        // Friction coefficient near 0.95 at 3 kN, cornering stiffness near 52 kN/rad.
        assert!(
            (c.dy / 3000.0 - 0.945).abs() < 0.005,
            "mu_y {}",
            c.dy / 3000.0
        );
        assert!((c.ky - 52_500.0).abs() < 1000.0, "C_alpha {}", c.ky);
        // ... and the friction coefficient falls with load (load sensitivity).
        let c5 = Pacejka87::BAKKER_1987.coefficients(5000.0);
        assert!(c5.dy / 5000.0 < c.dy / 3000.0 - 0.03);
        assert!((c5.dy / 5000.0 - 0.90).abs() < 0.02);
    }

    #[test]
    fn peak_argument_is_the_maximum() {
        for &(c, e) in &[(1.3, -0.35), (1.65, 0.6), (1.65, -2.0), (1.3, 0.9)] {
            let xp = peak_argument(c, e);
            let f = |x: f64| magic_formula(1.0, c, 1.0, e, x);
            assert!((f(xp) - 1.0).abs() < 1e-12, "peak value {}", f(xp));
            assert!(f(xp * 0.99) < f(xp) && f(xp * 1.01) < f(xp));
        }
    }

    #[test]
    fn table_matches_the_formulas() {
        let t = tire();
        for fz in [10.0, 777.0, 3123.4, 6400.0, 11_111.0, 19_990.0, 25_000.0] {
            let a = t.coefficients(fz);
            let b = Pacejka87::BAKKER_1987.coefficients(fz);
            assert!(
                (a.dy - b.dy).abs() < 0.1 && (a.dx - b.dx).abs() < 0.1,
                "fz {fz}"
            );
            assert!(
                (a.ky - b.ky).abs() < 0.05 * 180.0 / PI && (a.kx - b.kx).abs() < 5.0,
                "fz {fz}"
            );
        }
    }

    #[test]
    fn slopes_at_zero_slip_equal_the_stiffnesses() {
        let t = tire();
        let fz = 3500.0;
        let c = t.coefficients(fz);
        let h = 1e-6;
        let dfx = (t.force(fz, h, 0.0, 1.0).fx - t.force(fz, -h, 0.0, 1.0).fx) / (2.0 * h);
        let dfy = (t.force(fz, 0.0, h, 1.0).fy - t.force(fz, 0.0, -h, 1.0).fy) / (2.0 * h);
        assert!((dfx / c.kx - 1.0).abs() < 1e-6, "{dfx} vs {}", c.kx);
        assert!((dfy / c.ky - 1.0).abs() < 1e-6, "{dfy} vs {}", c.ky);
        // The friction scale keeps the slip stiffness.
        let dfy_low = (t.force(fz, 0.0, h, 0.5).fy - t.force(fz, 0.0, -h, 0.5).fy) / (2.0 * h);
        assert!((dfy_low / c.ky - 1.0).abs() < 1e-6);
    }

    #[test]
    fn pure_slip_is_recovered_and_forces_are_odd() {
        let t = tire();
        let fz = 4000.0;
        let c = t.coefficients(fz);
        let bx = c.kx / (1.65 * c.dx);
        for k in [-0.5, -0.1, -0.02, 0.03, 0.15, 1.0] {
            let f = t.force(fz, k, 0.0, 1.0);
            assert!((f.fx - magic_formula(bx, 1.65, c.dx, c.ex, k)).abs() < 1e-9);
            assert_eq!(f.fy, 0.0);
            assert!((t.force(fz, -k, 0.0, 1.0).fx + f.fx).abs() < 1e-9);
        }
        let f = t.force(fz, 0.0, 0.05, 1.0);
        assert!(f.fx == 0.0 && f.fy > 0.0);
    }

    #[test]
    fn combined_force_stays_in_the_friction_ellipse_and_trades_off() {
        let t = tire();
        let fz = 4200.0;
        let c = t.coefficients(fz);
        let mut worst: f64 = 0.0;
        for i in -20..=20 {
            for j in -20..=20 {
                let k = i as f64 * 0.05;
                let a = j as f64 * 0.05;
                let f = t.force(fz, k, a, 0.8);
                let r = (f.fx / (0.8 * c.dx)).powi(2) + (f.fy / (0.8 * c.dy)).powi(2);
                worst = worst.max(r);
                assert!(f.fx.is_finite() && f.fy.is_finite());
            }
        }
        assert!(worst <= 1.0 + 1e-12, "ellipse exceeded: {worst}");
        // Adding braking slip reduces the lateral force at a fixed slip angle.
        let pure = t.force(fz, 0.0, 0.06, 1.0).fy;
        let comb = t.force(fz, -0.08, 0.06, 1.0).fy;
        assert!(comb < 0.8 * pure, "{comb} vs {pure}");
    }

    #[test]
    fn lift_off_gives_no_force() {
        let t = tire();
        assert_eq!(t.force(0.0, 0.1, 0.1, 1.0), TireForce::default());
        assert_eq!(t.force(-50.0, 0.1, 0.1, 1.0), TireForce::default());
        let tiny = t.force(1e-3, 0.1, 0.1, 1.0);
        assert!(tiny.fx.is_finite() && tiny.fy.is_finite() && tiny.fx.abs() < 1.0);
    }

    #[test]
    fn peak_slips_are_plausible() {
        let t = tire();
        let kp = t.peak_slip(3500.0, 1.0);
        let ap = t.peak_slip_angle(3500.0, 1.0).atan().to_degrees();
        assert!((0.05..0.25).contains(&kp), "kappa_peak {kp}");
        assert!((3.0..12.0).contains(&ap), "alpha_peak {ap} deg");
        // Lower friction: the peak comes earlier.
        assert!(t.peak_slip(3500.0, 0.5) < kp);
    }
}
