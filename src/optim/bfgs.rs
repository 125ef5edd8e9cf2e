//! Dense BFGS on the inverse Hessian with a Moré-Thuente line search, as a reverse-
//! communication state machine: the optimiser never calls the function, it asks for `f` and
//! `grad f` at a point ([`Bfgs::point`]) and is told them ([`Bfgs::tell`]), so a driver can
//! evaluate many optimisers' requests in one batch.
//!
//! The method is Nocedal and Wright, "Numerical Optimization", 2nd ed. 2006, Algorithm 6.1:
//! direction `d = -H g`, a strong-Wolfe step `a` (c1 = 1e-4, c2 = 0.9 by default), and the
//! update (6.17) of the inverse Hessian approximation
//!
//! ```text
//! H+ = (I - rho s y') H (I - rho y s') + rho s s',   s = x+ - x, y = g+ - g, rho = 1 / y's.
//! ```
//!
//! Guards, each counted in [`BfgsStats`]:
//! - `H0 = I`, rescaled to `(y's / y'y) I` just before the first update (N&W eq. 6.20) unless
//!   [`BfgsSettings::with_initial_scaling`] turns that off (the trainer does; see
//!   [`crate::optim::train::TrainSettings`]).
//! - An update whose curvature is too small, `y's <= eps |s| |y|` (eps = 1e-8 by default), is
//!   skipped (N&W section 6.1 "skipping"), so `H` stays symmetric positive definite.
//! - A direction that is not clearly downhill, `g'd >= -eps |g| |d|`, resets `H` to the scaled
//!   identity `gamma I` with the last good `gamma = y's / y'y` (MATLAB's trainbfg resets to `I`).
//! - A line search that finds no lower value resets `H` and tries again from the same point;
//!   a second consecutive failure (or a failure with `H` just reset) ends the run with
//!   [`BfgsStop::LineSearch`]: no step can lower `f` at working precision, which is
//!   convergence. A search that ends with a warning but found a lower value accepts the best
//!   point it saw.
//! - There is no test on a small change of `f` alone.

use super::line_search::{LineSearchSettings, LineSearchStatus, MoreThuente, SettingError};
use nalgebra::{DMatrix, DVector};

/// Settings of [`Bfgs`], validated by their setters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BfgsSettings {
    gtol: f64,
    max_iterations: usize,
    curvature_eps: f64,
    descent_eps: f64,
    initial_scaling: bool,
    line_search: LineSearchSettings,
}

impl Default for BfgsSettings {
    /// Stop when `|g|_2 <= 1e-6` (trainbfg's `min_grad`) or after 1000 iterations (its
    /// `epochs`); skip updates with `y's <= 1e-8 |s||y|`; scale `H0` before the first update;
    /// the default line search.
    fn default() -> Self {
        Self {
            gtol: 1e-6,
            max_iterations: 1000,
            curvature_eps: 1e-8,
            descent_eps: 1e-12,
            initial_scaling: true,
            line_search: LineSearchSettings::default(),
        }
    }
}

impl BfgsSettings {
    /// Stop when the 2-norm of the gradient is at most `gtol` (`>= 0`).
    pub fn with_gtol(mut self, gtol: f64) -> Result<Self, SettingError> {
        if !(gtol >= 0.0 && gtol.is_finite()) {
            return Err(SettingError::new("gtol", gtol, "a finite value >= 0"));
        }
        self.gtol = gtol;
        Ok(self)
    }

    /// Stop after this many iterations (0: evaluate the start only).
    pub fn with_max_iterations(mut self, n: usize) -> Self {
        self.max_iterations = n;
        self
    }

    /// Skip updates with `y's <= eps |s| |y|` (`0 <= eps < 1`).
    pub fn with_curvature_eps(mut self, eps: f64) -> Result<Self, SettingError> {
        if !(0.0..1.0).contains(&eps) {
            return Err(SettingError::new("curvature_eps", eps, "0 <= eps < 1"));
        }
        self.curvature_eps = eps;
        Ok(self)
    }

    /// Whether to replace `H0 = I` by `(y's / y'y) I` before the first update (N&W eq. 6.20;
    /// Shanno and Phua 1978). It makes the run invariant to a scaling of `f`, but on problems
    /// whose Hessian spectrum is wide it shrinks `H0` along the many flat directions the first
    /// step barely sees, and BFGS then needs more iterations to grow them back.
    pub fn with_initial_scaling(mut self, on: bool) -> Self {
        self.initial_scaling = on;
        self
    }

    /// Line search settings.
    pub fn with_line_search(mut self, ls: LineSearchSettings) -> Self {
        self.line_search = ls;
        self
    }

    /// The gradient tolerance.
    pub fn gtol(&self) -> f64 {
        self.gtol
    }

    /// The iteration limit.
    pub fn max_iterations(&self) -> usize {
        self.max_iterations
    }

    /// Whether `H0` is scaled before the first update.
    pub fn initial_scaling(&self) -> bool {
        self.initial_scaling
    }

    /// The line search settings.
    pub fn line_search(&self) -> &LineSearchSettings {
        &self.line_search
    }
}

/// Why a run stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BfgsStop {
    /// `|g|_2 <= gtol`.
    Gradient,
    /// The iteration limit.
    MaxIterations,
    /// Repeated line-search failures: no lower value found along `-H g` nor along `-g`.
    LineSearch,
    /// `f` or `g` at the starting point is not finite.
    NonFiniteStart,
}

impl std::fmt::Display for BfgsStop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            BfgsStop::Gradient => "gradient norm below tolerance",
            BfgsStop::MaxIterations => "iteration limit reached",
            BfgsStop::LineSearch => "no further decrease possible (line search failed twice)",
            BfgsStop::NonFiniteStart => "the starting point has a non-finite value or gradient",
        })
    }
}

/// What [`Bfgs::tell`] asks for next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BfgsStatus {
    /// Evaluate `f` and `g` at [`Bfgs::point`].
    Evaluate,
    /// A new iterate was accepted ([`Bfgs::x`]; after the first evaluation, the start). If the
    /// run stopped there, [`Bfgs::stopped`] says why; otherwise [`Bfgs::point`] is the next trial.
    Iterate,
    /// Stopped without a new iterate.
    Stopped(BfgsStop),
}

/// A `tell` that does not fit the optimiser.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BfgsError {
    /// The gradient has the wrong length.
    #[error("a gradient of {got} values was told to an optimiser of {expected} variables")]
    GradientLength {
        /// Variables.
        expected: usize,
        /// Values told.
        got: usize,
    },
    /// The optimiser already stopped.
    #[error("the optimiser already stopped ({0}); it wants no more evaluations")]
    Stopped(BfgsStop),
    /// No variables.
    #[error("an optimiser needs at least one variable")]
    Empty,
}

/// Counters of a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BfgsStats {
    /// Accepted iterates after the start.
    pub iterations: usize,
    /// Function and gradient evaluations told.
    pub evaluations: usize,
    /// Updates skipped for small curvature.
    pub skipped_updates: usize,
    /// Resets of `H` to a scaled identity (non-descent direction or failed line search).
    pub resets: usize,
    /// Line searches that ended without a strong-Wolfe point.
    pub line_search_warnings: usize,
}

#[derive(Debug, Clone)]
enum Phase {
    Start,
    Search(MoreThuente),
    Stopped(BfgsStop),
}

/// One BFGS run (see the module docs).
///
/// ```
/// use vestim::optim::bfgs::{Bfgs, BfgsSettings, BfgsStatus};
/// // f(x) = (x0 - 1)^2 + 10 (x1 + 2)^2
/// let fg = |x: &[f64]| ((x[0] - 1.0).powi(2) + 10.0 * (x[1] + 2.0).powi(2),
///                       vec![2.0 * (x[0] - 1.0), 20.0 * (x[1] + 2.0)]);
/// let mut opt = Bfgs::new(vec![0.0, 0.0], BfgsSettings::default()).unwrap();
/// while opt.stopped().is_none() {
///     let (f, g) = fg(opt.point());
///     opt.tell(f, &g).unwrap();
/// }
/// assert!((opt.x()[0] - 1.0).abs() < 1e-6 && (opt.x()[1] + 2.0).abs() < 1e-6);
/// ```
#[derive(Debug, Clone)]
pub struct Bfgs {
    settings: BfgsSettings,
    x: DVector<f64>,
    f: f64,
    g: DVector<f64>,
    h: DMatrix<f64>,
    d: DVector<f64>,
    /// `d = -H g` is already computed for the current `H` and `g` (by the fused update).
    d_ready: bool,
    trial: DVector<f64>,
    /// The gradient at the last trial point.
    trial_g: DVector<f64>,
    /// Lowest value seen in the current search, with its step; its gradient is `best_g`.
    best: Option<(f64, f64)>,
    best_g: DVector<f64>,
    /// Scratch of the update: the step `s`, `y = g+ - g`, `H y` and `u`, kept so that an
    /// iteration allocates nothing.
    s: DVector<f64>,
    y: DVector<f64>,
    hy: DVector<f64>,
    u: DVector<f64>,
    phase: Phase,
    /// `y's / y'y` of the last accepted update; `None` before the first.
    gamma: Option<f64>,
    /// `H` is a (scaled) identity that has not been updated since.
    h_fresh: bool,
    failures: usize,
    stats: BfgsStats,
}

impl Bfgs {
    /// An optimiser starting at `x0`; its first request is `f` and `g` at `x0`.
    pub fn new(x0: Vec<f64>, settings: BfgsSettings) -> Result<Self, BfgsError> {
        let n = x0.len();
        if n == 0 {
            return Err(BfgsError::Empty);
        }
        let x = DVector::from_vec(x0);
        Ok(Self {
            settings,
            trial: x.clone(),
            x,
            f: f64::NAN,
            g: DVector::zeros(n),
            h: DMatrix::identity(n, n),
            d: DVector::zeros(n),
            d_ready: false,
            trial_g: DVector::zeros(n),
            best: None,
            best_g: DVector::zeros(n),
            s: DVector::zeros(n),
            y: DVector::zeros(n),
            hy: DVector::zeros(n),
            u: DVector::zeros(n),
            phase: Phase::Start,
            gamma: None,
            h_fresh: true,
            failures: 0,
            stats: BfgsStats::default(),
        })
    }

    /// Where `f` and `g` are wanted next (meaningless once stopped).
    pub fn point(&self) -> &[f64] {
        self.trial.as_slice()
    }

    /// The current iterate.
    pub fn x(&self) -> &[f64] {
        self.x.as_slice()
    }

    /// `f` at the current iterate (NaN before the first evaluation).
    pub fn f(&self) -> f64 {
        self.f
    }

    /// `g` at the current iterate.
    pub fn gradient(&self) -> &[f64] {
        self.g.as_slice()
    }

    /// `|g|_2` at the current iterate.
    pub fn gradient_norm(&self) -> f64 {
        self.g.norm()
    }

    /// The inverse Hessian approximation.
    pub fn inverse_hessian(&self) -> &DMatrix<f64> {
        &self.h
    }

    /// Counters.
    pub fn stats(&self) -> BfgsStats {
        self.stats
    }

    /// Why the run stopped, if it did.
    pub fn stopped(&self) -> Option<BfgsStop> {
        match self.phase {
            Phase::Stopped(s) => Some(s),
            _ => None,
        }
    }

    /// Takes `f` and `g` at [`point`](Self::point) and advances the state machine.
    pub fn tell(&mut self, f: f64, g: &[f64]) -> Result<BfgsStatus, BfgsError> {
        let n = self.x.len();
        if g.len() != n {
            return Err(BfgsError::GradientLength {
                expected: n,
                got: g.len(),
            });
        }
        self.stats.evaluations += 1;
        match std::mem::replace(&mut self.phase, Phase::Start) {
            Phase::Stopped(s) => {
                self.phase = Phase::Stopped(s);
                self.stats.evaluations -= 1;
                Err(BfgsError::Stopped(s))
            }
            Phase::Start => {
                self.f = f;
                self.g.copy_from_slice(g);
                if !(f.is_finite() && self.g.iter().all(|v| v.is_finite())) {
                    return Ok(self.stop(BfgsStop::NonFiniteStart));
                }
                Ok(self.after_iterate())
            }
            Phase::Search(mut ls) => {
                let stp = ls.step();
                self.trial_g.copy_from_slice(g);
                let slope = self.trial_g.dot(&self.d);
                if f.is_finite() && slope.is_finite() && self.best.is_none_or(|b| f < b.0) {
                    self.best = Some((f, stp));
                    self.best_g.copy_from(&self.trial_g);
                }
                match ls.tell(f, slope) {
                    LineSearchStatus::Evaluate(next) => {
                        self.set_trial(next);
                        self.phase = Phase::Search(ls);
                        Ok(BfgsStatus::Evaluate)
                    }
                    LineSearchStatus::Converged => Ok(self.accept(stp, f, false)),
                    LineSearchStatus::Failed(_) => {
                        self.stats.line_search_warnings += 1;
                        match self.best.take() {
                            Some((fb, sb)) if fb < self.f => Ok(self.accept(sb, fb, true)),
                            _ => Ok(self.search_failed()),
                        }
                    }
                }
            }
        }
    }

    fn stop(&mut self, why: BfgsStop) -> BfgsStatus {
        self.phase = Phase::Stopped(why);
        BfgsStatus::Stopped(why)
    }

    fn set_trial(&mut self, stp: f64) {
        self.trial.copy_from(&self.x);
        self.trial.axpy(stp, &self.d, 1.0);
    }

    /// A new iterate is in `x, f, g`: test for the end, else start the next search.
    fn after_iterate(&mut self) -> BfgsStatus {
        if self.g.norm() <= self.settings.gtol {
            self.phase = Phase::Stopped(BfgsStop::Gradient);
        } else if self.stats.iterations >= self.settings.max_iterations {
            self.phase = Phase::Stopped(BfgsStop::MaxIterations);
        } else if !self.start_search() {
            // Not even steepest descent can start: the gradient is tiny or broken.
            self.phase = Phase::Stopped(BfgsStop::LineSearch);
        }
        BfgsStatus::Iterate
    }

    fn reset_h(&mut self) {
        let gamma = self.gamma.unwrap_or(1.0);
        self.h.fill(0.0);
        self.h.fill_diagonal(gamma);
        self.h_fresh = true;
        self.d_ready = false;
        self.stats.resets += 1;
    }

    /// Computes the direction and the first trial; false if no descent direction exists.
    fn start_search(&mut self) -> bool {
        if !std::mem::take(&mut self.d_ready) {
            self.d.gemv(-1.0, &self.h, &self.g, 0.0);
        }
        let gd = self.g.dot(&self.d);
        let eps = self.settings.descent_eps;
        let descent = gd < -eps * self.g.norm() * self.d.norm();
        if !descent {
            self.reset_h();
            self.d.gemv(-1.0, &self.h, &self.g, 0.0);
        }
        let gd = self.g.dot(&self.d);
        // Before any curvature is known a unit step in x (N&W p. 59's first-step heuristic
        // for an unscaled H0 = I); afterwards the quasi-Newton step a = 1.
        let stp0 = if self.gamma.is_none() {
            (1.0 / self.d.norm()).min(1.0)
        } else {
            1.0
        };
        let ls = self.settings.line_search;
        let stp0 = stp0.clamp(ls.stpmin(), ls.stpmax());
        match MoreThuente::new(&ls, self.f, gd, stp0) {
            Ok(search) => {
                self.best = None;
                self.set_trial(stp0);
                self.phase = Phase::Search(search);
                true
            }
            Err(_) => false,
        }
    }

    /// Accepts the step `stp` with value `f` and the gradient of the last trial (or, with
    /// `best`, of the best trial of the search), updates `H`.
    fn accept(&mut self, stp: f64, f: f64, best: bool) -> BfgsStatus {
        let g = if best { &self.best_g } else { &self.trial_g };
        // s = stp d, y = g+ - g, x += s, elementwise as nalgebra's `&d * stp`, `&g+ - &g`, `+=`.
        for (((s, y), (&d, &gn)), (x, g0)) in self
            .s
            .iter_mut()
            .zip(self.y.iter_mut())
            .zip(self.d.iter().zip(g.iter()))
            .zip(self.x.iter_mut().zip(self.g.iter_mut()))
        {
            *s = d * stp;
            *y = gn - *g0;
            *x += *s;
            *g0 = gn;
        }
        self.f = f;
        self.failures = 0;
        self.stats.iterations += 1;
        self.update();
        self.after_iterate()
    }

    fn search_failed(&mut self) -> BfgsStatus {
        self.failures += 1;
        if self.failures >= 2 || self.h_fresh {
            return self.stop(BfgsStop::LineSearch);
        }
        self.reset_h();
        if self.start_search() {
            BfgsStatus::Evaluate
        } else {
            self.stop(BfgsStop::LineSearch)
        }
    }

    /// The BFGS update of `H` (N&W 6.17) with `s` and `y` of the step just accepted, skipped
    /// when the curvature is too small. The pass that updates `H` also computes the next
    /// direction `d = -H+ g+` column by column (`d_ready`), in the order and with the
    /// operations of nalgebra's `gemv`, so that the direction is bit for bit the one a separate
    /// `gemv` gives and `H` is read once less per iteration.
    fn update(&mut self) {
        let (s, y) = (&self.s, &self.y);
        let sy = s.dot(y);
        let yy = y.dot(y);
        let curved = sy > self.settings.curvature_eps * s.norm() * yy.sqrt();
        if !curved || !sy.is_finite() {
            self.stats.skipped_updates += 1;
            return;
        }
        let gamma = sy / yy;
        if self.gamma.is_none() && self.settings.initial_scaling {
            // N&W (6.20): scale H0 before the first update.
            self.h.fill(0.0);
            self.h.fill_diagonal(gamma);
        }
        self.gamma = Some(gamma);
        let rho = 1.0 / sy;
        times_vector(self.h.as_slice(), y.as_slice(), self.hy.as_mut_slice());
        let yhy = y.dot(&self.hy);
        let c = rho + rho * rho * yhy;
        // H += c s s' - rho (Hy s' + s (Hy)') = u s' + s u' with u = (c/2) s - rho Hy, a
        // symmetric rank-2 update. Each entry gets u_i s_j + s_i u_j, a sum of the same two
        // products for (i, j) and (j, i), so H stays exactly symmetric; the loop runs down
        // contiguous columns.
        for ((u, &si), &hyi) in self.u.iter_mut().zip(s.iter()).zip(self.hy.iter()) {
            *u = si * (0.5 * c) - hyi * rho;
        }
        rank2_and_direction(
            self.h.as_mut_slice(),
            self.u.as_slice(),
            s.as_slice(),
            self.g.as_slice(),
            self.d.as_mut_slice(),
        );
        self.d_ready = true;
        self.h_fresh = false;
    }
}

/// `hy = H y` for the column-major `n x n` matrix `h`, with the operations and in the order of
/// nalgebra's `gemv(1, H, y, 0)` (which `&H * y` runs for one column): `hy_i = (1 h_i0) y_0`,
/// then `hy_i = (1 h_ij) y_j + 1 hy_i` for `j = 1..n` (multiplying by one is exact, so the
/// factors are left out). Compiled for AVX2 where the processor has it: the same operations
/// four lanes wide, without fused multiply-adds, so the result is bit for bit the same.
fn times_vector(h: &[f64], y: &[f64], hy: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if crate::simd::Avx2Fma::detect().is_some() {
        #[target_feature(enable = "avx2")]
        unsafe fn run(h: &[f64], y: &[f64], hy: &mut [f64]) {
            times_vector_body(h, y, hy);
        }
        // SAFETY: the token exists, so the processor has AVX2.
        unsafe { run(h, y, hy) };
        return;
    }
    times_vector_body(h, y, hy);
}

#[inline(always)]
fn times_vector_body(h: &[f64], y: &[f64], hy: &mut [f64]) {
    let n = y.len();
    let mut cols = h.chunks_exact(n).zip(y);
    if let Some((col, &y0)) = cols.next() {
        for (o, &hij) in hy.iter_mut().zip(col) {
            *o = hij * y0;
        }
    }
    for (col, &yj) in cols {
        for (o, &hij) in hy.iter_mut().zip(col) {
            *o += hij * yj;
        }
    }
}

/// The symmetric rank-2 update `H += u s' + s u'` (entry `h_ij += u_i s_j + s_i u_j`, down
/// contiguous columns) and, in the same pass, the next direction `d = -H g` with the
/// operations and in the order of nalgebra's `gemv(-1, H, g, 0)`: `d_i = (-1 h_i0) g_0`, then
/// `d_i = (-1 h_ij) g_j + 1 d_i` (negation and multiplying by one are exact). AVX2 where the
/// processor has it, bit for bit the same as the portable copy (no fused multiply-adds).
fn rank2_and_direction(h: &mut [f64], u: &[f64], s: &[f64], g: &[f64], d: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if crate::simd::Avx2Fma::detect().is_some() {
        #[target_feature(enable = "avx2")]
        unsafe fn run(h: &mut [f64], u: &[f64], s: &[f64], g: &[f64], d: &mut [f64]) {
            rank2_and_direction_body(h, u, s, g, d);
        }
        // SAFETY: the token exists, so the processor has AVX2.
        unsafe { run(h, u, s, g, d) };
        return;
    }
    rank2_and_direction_body(h, u, s, g, d);
}

#[inline(always)]
fn rank2_and_direction_body(h: &mut [f64], u: &[f64], s: &[f64], g: &[f64], d: &mut [f64]) {
    let n = s.len();
    let mut cols = h.chunks_exact_mut(n).zip(s.iter().zip(u).zip(g));
    if let Some((col, ((&sj, &uj), &gj))) = cols.next() {
        for (((h, &ui), &si), di) in col.iter_mut().zip(u).zip(s).zip(d.iter_mut()) {
            *h += ui * sj + si * uj;
            *di = -*h * gj;
        }
    }
    for (col, ((&sj, &uj), &gj)) in cols {
        for (((h, &ui), &si), di) in col.iter_mut().zip(u).zip(s).zip(d.iter_mut()) {
            *h += ui * sj + si * uj;
            *di += -*h * gj;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    /// The update's own loops give bit for bit what nalgebra's `&H * y` and `gemv(-1, H, g, 0)`
    /// gave before them, on every path (AVX2 where present, and the portable body).
    #[test]
    fn update_loops_match_nalgebra_bit_for_bit() {
        let mut rng = Rng::seed_from_u64(19);
        for n in [1, 2, 3, 5, 6, 7, 77, 241] {
            let mut r = |scale: f64| DVector::from_fn(n, |_, _| scale * rng.uniform(-1.0, 1.0));
            let (y, g, u, s) = (r(1e-3), r(1.0), r(10.0), r(1e-2));
            let h = DMatrix::from_fn(n, n, |i, j| ((i * 7 + j * 3) % 11) as f64 / 3.0 - 1.7);

            let want_hy = &h * &y;
            let mut hy = vec![0.0; n];
            times_vector(h.as_slice(), y.as_slice(), &mut hy);
            assert_eq!(bits(&hy), bits(want_hy.as_slice()), "H y, n = {n}");
            times_vector_body(h.as_slice(), y.as_slice(), &mut hy);
            assert_eq!(bits(&hy), bits(want_hy.as_slice()), "H y portable, n = {n}");

            let mut want_h = h.clone();
            for (col, (&sj, &uj)) in want_h
                .as_mut_slice()
                .chunks_exact_mut(n)
                .zip(s.iter().zip(u.iter()))
            {
                for ((h, &ui), &si) in col.iter_mut().zip(u.iter()).zip(s.iter()) {
                    *h += ui * sj + si * uj;
                }
            }
            let mut want_d = DVector::zeros(n);
            want_d.gemv(-1.0, &want_h, &g, 0.0);
            for portable in [false, true] {
                let (mut h2, mut d) = (h.clone(), vec![0.0; n]);
                let (hs, us, ss, gs) =
                    (h2.as_mut_slice(), u.as_slice(), s.as_slice(), g.as_slice());
                if portable {
                    rank2_and_direction_body(hs, us, ss, gs, &mut d);
                } else {
                    rank2_and_direction(hs, us, ss, gs, &mut d);
                }
                assert_eq!(bits(h2.as_slice()), bits(want_h.as_slice()), "H+, n = {n}");
                assert_eq!(
                    bits(&d),
                    bits(want_d.as_slice()),
                    "d, n = {n}, portable {portable}"
                );
            }
        }
    }
}
