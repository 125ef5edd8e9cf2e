//! The strong-Wolfe line search of Moré and Thuente, as a reverse-communication state machine.
//!
//! J. J. Moré and D. J. Thuente, "Line search algorithms with guaranteed sufficient decrease",
//! ACM TOMS 20(3), 286-307, 1994; this is a transcription of MINPACK-2's `dcsrch` and `dcstep`
//! (Averick, Carter and Moré 1993), the routine behind L-BFGS-B and scipy's `line_search_wolfe1`.
//! Along a descent direction `d` from `x`, with `phi(a) = f(x + a d)`, it finds a step `a` with
//!
//! ```text
//! phi(a) <= phi(0) + ftol a phi'(0)        (sufficient decrease, c1 = ftol)
//! |phi'(a)| <= gtol |phi'(0)|              (curvature, c2 = gtol)
//! ```
//!
//! The caller owns the function: [`MoreThuente::new`] takes `phi(0)`, `phi'(0)` and the first
//! trial step; [`MoreThuente::tell`] takes `phi` and `phi'` at the requested step and answers
//! with the next step to evaluate, convergence, or a failure. One addition to MINPACK: a trial
//! whose value or slope is not finite (an overflowing network) shrinks the step towards the
//! best point so far and caps later extrapolation below it.

/// Settings of the line search (MINPACK-2 names in parentheses).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineSearchSettings {
    ftol: f64,
    gtol: f64,
    xtol: f64,
    stpmin: f64,
    stpmax: f64,
    max_evaluations: usize,
}

pub use crate::setting::SettingError;

impl Default for LineSearchSettings {
    /// `c1 = 1e-4`, `c2 = 0.9` (Nocedal and Wright 2006, p. 142, for quasi-Newton methods),
    /// `xtol = 1e-14` and step bounds `[1e-20, 1e20]` as scipy uses `dcsrch`, at most 30
    /// evaluations per search.
    fn default() -> Self {
        Self {
            ftol: 1e-4,
            gtol: 0.9,
            xtol: 1e-14,
            stpmin: 1e-20,
            stpmax: 1e20,
            max_evaluations: 30,
        }
    }
}

impl LineSearchSettings {
    /// Sets the sufficient-decrease constant `c1` and the curvature constant `c2`;
    /// `0 < c1 < c2 < 1` (Moré and Thuente 1994, section 1).
    pub fn with_wolfe(mut self, c1: f64, c2: f64) -> Result<Self, SettingError> {
        if !(c1 > 0.0 && c1 < 1.0) {
            return Err(SettingError::new("c1", c1, "0 < c1 < c2 < 1"));
        }
        if !(c2 > c1 && c2 < 1.0) {
            return Err(SettingError::new("c2", c2, "0 < c1 < c2 < 1"));
        }
        self.ftol = c1;
        self.gtol = c2;
        Ok(self)
    }

    /// Relative width of the bracket below which the search stops (`xtol >= 0`).
    pub fn with_xtol(mut self, xtol: f64) -> Result<Self, SettingError> {
        if !(xtol >= 0.0 && xtol.is_finite()) {
            return Err(SettingError::new("xtol", xtol, "a finite value >= 0"));
        }
        self.xtol = xtol;
        Ok(self)
    }

    /// Bounds of the step, `0 <= stpmin < stpmax`.
    pub fn with_step_bounds(mut self, stpmin: f64, stpmax: f64) -> Result<Self, SettingError> {
        if !(stpmin >= 0.0 && stpmin.is_finite()) {
            return Err(SettingError::new("stpmin", stpmin, "a finite value >= 0"));
        }
        let ordered = stpmax > stpmin;
        if !ordered {
            return Err(SettingError::new("stpmax", stpmax, "a value > stpmin"));
        }
        self.stpmin = stpmin;
        self.stpmax = stpmax;
        Ok(self)
    }

    /// Most function evaluations in one search (at least 1).
    pub fn with_max_evaluations(mut self, n: usize) -> Result<Self, SettingError> {
        if n == 0 {
            return Err(SettingError::new("max_evaluations", n, "at least 1"));
        }
        self.max_evaluations = n;
        Ok(self)
    }

    /// `c1`.
    pub fn c1(&self) -> f64 {
        self.ftol
    }

    /// `c2`.
    pub fn c2(&self) -> f64 {
        self.gtol
    }

    /// Smallest step.
    pub fn stpmin(&self) -> f64 {
        self.stpmin
    }

    /// Largest step.
    pub fn stpmax(&self) -> f64 {
        self.stpmax
    }
}

/// A line search that cannot start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LineSearchError {
    /// `phi'(0) >= 0`: the direction does not go downhill.
    #[error("the search direction is not a descent direction (phi'(0) = {0})")]
    NotDescent(f64),
    /// `phi(0)` or `phi'(0)` not finite.
    #[error("the line search starts from a non-finite value (phi(0) = {f}, phi'(0) = {g})")]
    NonFinite {
        /// `phi(0)`.
        f: f64,
        /// `phi'(0)`.
        g: f64,
    },
    /// First trial step outside the bounds.
    #[error("the first trial step {0} is outside the step bounds")]
    StepOutOfBounds(f64),
}

/// Why a search ended without satisfying the strong Wolfe conditions (MINPACK's warnings).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LineSearchFailure {
    /// `WARNING: ROUNDING ERRORS PREVENT PROGRESS`.
    RoundingErrors,
    /// `WARNING: XTOL TEST SATISFIED`: the bracket shrank below `xtol`.
    Xtol,
    /// `WARNING: STP = STPMAX`.
    StepMax,
    /// `WARNING: STP = STPMIN`.
    StepMin,
    /// The evaluation budget ran out.
    MaxEvaluations,
}

/// What the caller does next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LineSearchStatus {
    /// Evaluate `phi` and `phi'` at this step and call [`MoreThuente::tell`].
    Evaluate(f64),
    /// The last evaluated step satisfies both strong Wolfe conditions.
    Converged,
    /// The search gave up; [`MoreThuente::tell`]'s caller should fall back to the best point
    /// it evaluated.
    Failed(LineSearchFailure),
}

const P5: f64 = 0.5;
const P66: f64 = 0.66;
const XTRAPL: f64 = 1.1;
const XTRAPU: f64 = 4.0;

/// The state of one search (MINPACK-2 `dcsrch`'s saved variables).
#[derive(Debug, Clone)]
pub struct MoreThuente {
    gtol: f64,
    xtol: f64,
    stpmin: f64,
    stpmax: f64,
    max_evaluations: usize,
    evaluations: usize,
    brackt: bool,
    stage: u8,
    finit: f64,
    ginit: f64,
    gtest: f64,
    width: f64,
    width1: f64,
    stx: f64,
    fx: f64,
    gx: f64,
    sty: f64,
    fy: f64,
    gy: f64,
    stmin: f64,
    stmax: f64,
    stp: f64,
}

impl MoreThuente {
    /// Starts a search with `phi(0) = f0`, `phi'(0) = g0 < 0` and first trial step `stp`;
    /// evaluate at [`step`](Self::step) next.
    pub fn new(
        settings: &LineSearchSettings,
        f0: f64,
        g0: f64,
        stp: f64,
    ) -> Result<Self, LineSearchError> {
        if !(f0.is_finite() && g0.is_finite()) {
            return Err(LineSearchError::NonFinite { f: f0, g: g0 });
        }
        if g0 >= 0.0 {
            return Err(LineSearchError::NotDescent(g0));
        }
        if !(stp >= settings.stpmin && stp <= settings.stpmax) {
            return Err(LineSearchError::StepOutOfBounds(stp));
        }
        let width = settings.stpmax - settings.stpmin;
        Ok(Self {
            gtol: settings.gtol,
            xtol: settings.xtol,
            stpmin: settings.stpmin,
            stpmax: settings.stpmax,
            max_evaluations: settings.max_evaluations,
            evaluations: 0,
            brackt: false,
            stage: 1,
            finit: f0,
            ginit: g0,
            gtest: settings.ftol * g0,
            width,
            width1: width / P5,
            stx: 0.0,
            fx: f0,
            gx: g0,
            sty: 0.0,
            fy: f0,
            gy: g0,
            stmin: 0.0,
            stmax: stp + XTRAPU * stp,
            stp,
        })
    }

    /// The step to evaluate.
    pub fn step(&self) -> f64 {
        self.stp
    }

    /// Evaluations told so far.
    pub fn evaluations(&self) -> usize {
        self.evaluations
    }

    /// Whether `(stp, f)` satisfies the sufficient-decrease condition.
    pub fn sufficient_decrease(&self, stp: f64, f: f64) -> bool {
        f <= self.finit + stp * self.gtest
    }

    /// Takes `phi(step)` and `phi'(step)` and says what to do next.
    pub fn tell(&mut self, f: f64, g: f64) -> LineSearchStatus {
        self.evaluations += 1;
        let stp = self.stp;
        if !(f.is_finite() && g.is_finite()) {
            // Not in MINPACK: the trial overflowed. Never go this far again, and retreat
            // towards the best step so far.
            if self.evaluations >= self.max_evaluations {
                return LineSearchStatus::Failed(LineSearchFailure::MaxEvaluations);
            }
            if stp <= self.stx || stp <= self.stpmin {
                return LineSearchStatus::Failed(LineSearchFailure::StepMin);
            }
            let cap = self.stx + P5 * (stp - self.stx);
            self.stpmax = cap.max(self.stpmin);
            self.stmax = self.stmax.min(cap);
            let next = (self.stx + 0.25 * (stp - self.stx)).max(self.stpmin);
            if next >= stp {
                return LineSearchStatus::Failed(LineSearchFailure::StepMin);
            }
            self.stp = next;
            return LineSearchStatus::Evaluate(next);
        }

        let ftest = self.finit + stp * self.gtest;
        if self.stage == 1 && f <= ftest && g >= 0.0 {
            self.stage = 2;
        }
        // Warnings (in MINPACK's order: a later one overrides an earlier one).
        let mut failure = None;
        if self.brackt && (stp <= self.stmin || stp >= self.stmax) {
            failure = Some(LineSearchFailure::RoundingErrors);
        }
        if self.brackt && self.stmax - self.stmin <= self.xtol * self.stmax {
            failure = Some(LineSearchFailure::Xtol);
        }
        if stp == self.stpmax && f <= ftest && g <= self.gtest {
            failure = Some(LineSearchFailure::StepMax);
        }
        if stp == self.stpmin && (f > ftest || g >= self.gtest) {
            failure = Some(LineSearchFailure::StepMin);
        }
        if f <= ftest && g.abs() <= self.gtol * (-self.ginit) {
            return LineSearchStatus::Converged;
        }
        if let Some(w) = failure {
            return LineSearchStatus::Failed(w);
        }
        if self.evaluations >= self.max_evaluations {
            return LineSearchStatus::Failed(LineSearchFailure::MaxEvaluations);
        }

        // In the first stage, while a lower value than at stx has been found but not a
        // sufficient decrease, step on the modified function psi(a) = phi(a) - phi(0) - ftol a phi'(0).
        let mut s = Step {
            stx: self.stx,
            fx: self.fx,
            dx: self.gx,
            sty: self.sty,
            fy: self.fy,
            dy: self.gy,
        };
        let mut stp_new;
        if self.stage == 1 && f <= self.fx && f > ftest {
            let gt = self.gtest;
            let mut m = Step {
                stx: s.stx,
                fx: s.fx - s.stx * gt,
                dx: s.dx - gt,
                sty: s.sty,
                fy: s.fy - s.sty * gt,
                dy: s.dy - gt,
            };
            stp_new = dcstep(
                &mut m,
                stp,
                f - stp * gt,
                g - gt,
                &mut self.brackt,
                self.stmin,
                self.stmax,
            );
            s = Step {
                stx: m.stx,
                fx: m.fx + m.stx * gt,
                dx: m.dx + gt,
                sty: m.sty,
                fy: m.fy + m.sty * gt,
                dy: m.dy + gt,
            };
        } else {
            stp_new = dcstep(&mut s, stp, f, g, &mut self.brackt, self.stmin, self.stmax);
        }
        self.stx = s.stx;
        self.fx = s.fx;
        self.gx = s.dx;
        self.sty = s.sty;
        self.fy = s.fy;
        self.gy = s.dy;

        // Bisect when the bracket does not shrink fast enough.
        if self.brackt {
            if (self.sty - self.stx).abs() >= P66 * self.width1 {
                stp_new = self.stx + P5 * (self.sty - self.stx);
            }
            self.width1 = self.width;
            self.width = (self.sty - self.stx).abs();
        }
        if self.brackt {
            self.stmin = self.stx.min(self.sty);
            self.stmax = self.stx.max(self.sty);
        } else {
            self.stmin = stp_new + XTRAPL * (stp_new - self.stx);
            self.stmax = stp_new + XTRAPU * (stp_new - self.stx);
        }
        stp_new = stp_new.max(self.stpmin).min(self.stpmax);
        // If no further progress is possible, let the step be the best point obtained.
        if self.brackt
            && (stp_new <= self.stmin
                || stp_new >= self.stmax
                || self.stmax - self.stmin <= self.xtol * self.stmax)
        {
            stp_new = self.stx;
        }
        self.stp = stp_new;
        LineSearchStatus::Evaluate(stp_new)
    }
}

/// `(stx, fx, dx)` the best step, `(sty, fy, dy)` the other end of the interval.
struct Step {
    stx: f64,
    fx: f64,
    dx: f64,
    sty: f64,
    fy: f64,
    dy: f64,
}

/// MINPACK-2 `dcstep`: a safeguarded cubic or quadratic step from the interval `s` and the
/// trial `(stp, fp, dp)`; updates the interval and returns the next trial step.
fn dcstep(
    s: &mut Step,
    stp: f64,
    fp: f64,
    dp: f64,
    brackt: &mut bool,
    stpmin: f64,
    stpmax: f64,
) -> f64 {
    let (stx, fx, dx, sty, fy, dy) = (s.stx, s.fx, s.dx, s.sty, s.fy, s.dy);
    let sgnd = dp * (dx / dx.abs());
    let stpf;
    if fp > fx {
        // Case 1: a higher function value; the minimum is bracketed.
        let theta = 3.0 * (fx - fp) / (stp - stx) + dx + dp;
        let sc = theta.abs().max(dx.abs()).max(dp.abs());
        let mut gamma = sc * ((theta / sc).powi(2) - (dx / sc) * (dp / sc)).sqrt();
        if stp < stx {
            gamma = -gamma;
        }
        let p = (gamma - dx) + theta;
        let q = ((gamma - dx) + gamma) + dp;
        let r = p / q;
        let stpc = stx + r * (stp - stx);
        let stpq = stx + ((dx / ((fx - fp) / (stp - stx) + dx)) / 2.0) * (stp - stx);
        stpf = if (stpc - stx).abs() < (stpq - stx).abs() {
            stpc
        } else {
            stpc + (stpq - stpc) / 2.0
        };
        *brackt = true;
    } else if sgnd < 0.0 {
        // Case 2: lower value, derivatives of opposite sign; bracketed.
        let theta = 3.0 * (fx - fp) / (stp - stx) + dx + dp;
        let sc = theta.abs().max(dx.abs()).max(dp.abs());
        let mut gamma = sc * ((theta / sc).powi(2) - (dx / sc) * (dp / sc)).sqrt();
        if stp > stx {
            gamma = -gamma;
        }
        let p = (gamma - dp) + theta;
        let q = ((gamma - dp) + gamma) + dx;
        let r = p / q;
        let stpc = stp + r * (stx - stp);
        let stpq = stp + (dp / (dp - dx)) * (stx - stp);
        stpf = if (stpc - stp).abs() > (stpq - stp).abs() {
            stpc
        } else {
            stpq
        };
        *brackt = true;
    } else if dp.abs() < dx.abs() {
        // Case 3: lower value, same-sign derivatives, the slope decreases in magnitude.
        let theta = 3.0 * (fx - fp) / (stp - stx) + dx + dp;
        let sc = theta.abs().max(dx.abs()).max(dp.abs());
        let mut gamma = sc
            * ((theta / sc).powi(2) - (dx / sc) * (dp / sc))
                .max(0.0)
                .sqrt();
        if stp > stx {
            gamma = -gamma;
        }
        let p = (gamma - dp) + theta;
        let q = (gamma + (dx - dp)) + gamma;
        let r = p / q;
        let stpc = if r < 0.0 && gamma != 0.0 {
            stp + r * (stx - stp)
        } else if stp > stx {
            stpmax
        } else {
            stpmin
        };
        let stpq = stp + (dp / (dp - dx)) * (stx - stp);
        if *brackt {
            let f = if (stpc - stp).abs() < (stpq - stp).abs() {
                stpc
            } else {
                stpq
            };
            stpf = if stp > stx {
                (stp + P66 * (sty - stp)).min(f)
            } else {
                (stp + P66 * (sty - stp)).max(f)
            };
        } else {
            let f = if (stpc - stp).abs() > (stpq - stp).abs() {
                stpc
            } else {
                stpq
            };
            stpf = f.min(stpmax).max(stpmin);
        }
    } else {
        // Case 4: lower value, same-sign derivatives, the slope does not decrease.
        stpf = if *brackt {
            let theta = 3.0 * (fp - fy) / (sty - stp) + dy + dp;
            let sc = theta.abs().max(dy.abs()).max(dp.abs());
            let mut gamma = sc * ((theta / sc).powi(2) - (dy / sc) * (dp / sc)).sqrt();
            if stp > sty {
                gamma = -gamma;
            }
            let p = (gamma - dp) + theta;
            let q = ((gamma - dp) + gamma) + dy;
            let r = p / q;
            stp + r * (sty - stp)
        } else if stp > stx {
            stpmax
        } else {
            stpmin
        };
    }
    // Update the interval that contains a minimiser.
    if fp > fx {
        s.sty = stp;
        s.fy = fp;
        s.dy = dp;
    } else {
        if sgnd < 0.0 {
            s.sty = stx;
            s.fy = fx;
            s.dy = dx;
        }
        s.stx = stp;
        s.fx = fp;
        s.dx = dp;
    }
    stpf
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs a search on `phi` (value and slope) from step `a0`; returns the final step, status and
    /// number of evaluations.
    fn search(
        phi: impl Fn(f64) -> (f64, f64),
        a0: f64,
        s: &LineSearchSettings,
    ) -> (f64, LineSearchStatus, usize) {
        let (f0, g0) = phi(0.0);
        let mut ls = MoreThuente::new(s, f0, g0, a0).unwrap();
        loop {
            let a = ls.step();
            let (f, g) = phi(a);
            match ls.tell(f, g) {
                LineSearchStatus::Evaluate(_) => {}
                st => return (a, st, ls.evaluations()),
            }
        }
    }

    fn assert_strong_wolfe(phi: &impl Fn(f64) -> (f64, f64), a: f64, s: &LineSearchSettings) {
        let (f0, g0) = phi(0.0);
        let (f, g) = phi(a);
        assert!(
            f <= f0 + s.c1() * a * g0,
            "sufficient decrease fails at {a}"
        );
        assert!(
            g.abs() <= s.c2() * g0.abs(),
            "curvature fails at {a}: {g} vs {g0}"
        );
    }

    /// Moré and Thuente (1994), section 6, function 1: phi(a) = -a / (a^2 + beta), beta = 2.
    fn mt1(a: f64) -> (f64, f64) {
        let b = 2.0;
        (-a / (a * a + b), (a * a - b) / (a * a + b).powi(2))
    }

    /// Function 2: phi(a) = (a + beta)^5 - 2 (a + beta)^4, beta = 0.004.
    fn mt2(a: f64) -> (f64, f64) {
        let b = 0.004;
        let x = a + b;
        (
            x.powi(5) - 2.0 * x.powi(4),
            5.0 * x.powi(4) - 8.0 * x.powi(3),
        )
    }

    /// Function 3: phi(a) = phi0(a) + 2 (1 - beta) / (l pi) sin(l pi a / 2), beta = 0.01, l = 39,
    /// with phi0(a) = 1 - a for a <= 1 - beta, (a - 1)^2 / (2 beta) + beta/2 in between, a - 1 after.
    fn mt3(a: f64) -> (f64, f64) {
        let b = 0.01;
        let l = 39.0;
        let pi = std::f64::consts::PI;
        let (p0, d0) = if a <= 1.0 - b {
            (1.0 - a, -1.0)
        } else if a >= 1.0 + b {
            (a - 1.0, 1.0)
        } else {
            ((a - 1.0).powi(2) / (2.0 * b) + b / 2.0, (a - 1.0) / b)
        };
        (
            p0 + 2.0 * (1.0 - b) / (l * pi) * (l * pi * a / 2.0).sin(),
            d0 + (1.0 - b) * (l * pi * a / 2.0).cos(),
        )
    }

    #[test]
    fn the_papers_test_functions_end_at_strong_wolfe_points() {
        // Moré and Thuente's tables 1-3 use ftol = 0.001 and gtol = 0.1.
        for (k, phi) in [mt1 as fn(f64) -> (f64, f64), mt2, mt3].iter().enumerate() {
            let s = LineSearchSettings::default()
                .with_wolfe(0.001, 0.1)
                .unwrap();
            for a0 in [1e-3, 1e-1, 1e1, 1e3] {
                let (a, st, n) = search(phi, a0, &s);
                assert_eq!(
                    st,
                    LineSearchStatus::Converged,
                    "function {} from {a0}",
                    k + 1
                );
                assert_strong_wolfe(phi, a, &s);
                assert!(n <= 20, "function {} from {a0}: {n} evaluations", k + 1);
            }
        }
    }

    #[test]
    fn a_quadratic_with_a_good_guess_converges_at_once() {
        let phi = |a: f64| ((a - 1.0).powi(2), 2.0 * (a - 1.0));
        let s = LineSearchSettings::default();
        let (a, st, n) = search(phi, 1.0, &s);
        assert_eq!((a, st, n), (1.0, LineSearchStatus::Converged, 1));
        // From far too short a step it extrapolates, then interpolates to the minimiser.
        let s = LineSearchSettings::default().with_wolfe(1e-4, 0.1).unwrap();
        let (a, st, _) = search(phi, 1e-3, &s);
        assert_eq!(st, LineSearchStatus::Converged);
        assert_strong_wolfe(&phi, a, &s);
    }

    #[test]
    fn overflowing_trials_are_retreated_from() {
        // Finite only below a = 2; minimum at a = 1.
        let phi = |a: f64| {
            if a < 2.0 {
                ((a - 1.0).powi(2), 2.0 * (a - 1.0))
            } else {
                (f64::INFINITY, f64::NAN)
            }
        };
        let s = LineSearchSettings::default();
        let (a, st, _) = search(phi, 100.0, &s);
        assert_eq!(st, LineSearchStatus::Converged);
        assert!(a < 2.0);
        assert_strong_wolfe(&phi, a, &s);
    }

    #[test]
    fn a_function_without_a_minimum_hits_the_step_bound() {
        let phi = |a: f64| (-a, -1.0);
        let s = LineSearchSettings::default()
            .with_step_bounds(0.0, 100.0)
            .unwrap();
        let (a, st, _) = search(phi, 1.0, &s);
        assert_eq!(st, LineSearchStatus::Failed(LineSearchFailure::StepMax));
        assert_eq!(a, 100.0);
    }

    #[test]
    fn bad_starts_and_settings_are_refused() {
        let s = LineSearchSettings::default();
        assert_eq!(
            MoreThuente::new(&s, 1.0, 0.5, 1.0).unwrap_err(),
            LineSearchError::NotDescent(0.5)
        );
        assert!(MoreThuente::new(&s, f64::NAN, -1.0, 1.0).is_err());
        assert!(MoreThuente::new(&s, 1.0, -1.0, 0.0).is_err());
        assert!(LineSearchSettings::default().with_wolfe(0.9, 0.1).is_err());
        assert!(LineSearchSettings::default().with_wolfe(0.0, 0.5).is_err());
        assert!(LineSearchSettings::default().with_wolfe(1e-4, 1.0).is_err());
        assert!(LineSearchSettings::default().with_xtol(-1.0).is_err());
        assert!(LineSearchSettings::default()
            .with_step_bounds(1.0, 1.0)
            .is_err());
        assert!(LineSearchSettings::default()
            .with_max_evaluations(0)
            .is_err());
        let e = LineSearchSettings::default()
            .with_wolfe(0.5, 0.2)
            .unwrap_err();
        assert!(e.to_string().contains("c2 = 0.2"), "{e}");
    }
}
