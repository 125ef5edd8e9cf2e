//! Grey-box estimators: a physical structure that is linear in its parameters, fitted by least
//! squares on the training samples, with a network on what it leaves (the residual).
//!
//! A user with a real car does not know its exact mass, centre-of-gravity height or tire
//! stiffness, but knows the *form* of the physics: the vertical force of a wheel is a constant
//! plus load transfers proportional to `ax`, `ay` and `ax ay` (the paper's eq. 1, whose
//! coefficients hold the mass, the height and the geometry); the yaw rate from the wheel speeds
//! is proportional to their left-right difference (eq. 4, the radius over the track width),
//! and, given the speed, the load-dependent rolling radius adds a term in `ay vx`
//! ([`super::spec::EstimatorSpec::with_speed`]);
//! lateral force and sideslip follow the linear single-track model in `ay`, the steering angle
//! and the path curvature (Rajamani, "Vehicle Dynamics and Control", 2012, §3.3). Fitting those
//! terms to the training samples by least squares gives the physics with the car's own
//! parameters; the network then learns only what the structure misses (transients, tire
//! saturation). Outside the training data the estimate continues as the physics does, and the
//! network's share is clamped with its inputs like any network's.
//!
//! Pure maths: no I/O. The terms are products of the estimator's own network inputs (in their
//! physical units), so every export can compute them from the inputs it already has.

use super::spec::{EstimatorSpec, Variable};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// A structure linear in its coefficients: `sum_k coef[k] prod_{i in terms[k]} x[i]` (an empty
/// term is the constant 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinearPhysics {
    /// What the structure is, in words (e.g. "eq. 1 terms: 1, ax, ay, ax*ay").
    pub describe: String,
    /// Each term as the input indices it multiplies.
    pub terms: Vec<Vec<usize>>,
    /// The least-squares coefficients, one per term, in the target's unit.
    pub coef: Vec<f64>,
}

/// A structure that cannot be fitted or applied.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GreyBoxError {
    /// No samples, or inputs of the wrong width.
    #[error("least squares needs at least as many samples ({samples}) as terms ({terms}), each with {inputs} inputs")]
    Samples {
        /// Samples given.
        samples: usize,
        /// Terms of the structure.
        terms: usize,
        /// Inputs per sample.
        inputs: usize,
    },
    /// A term names an input that does not exist.
    #[error("a term reads input {index}, but the estimator has {inputs} inputs")]
    Term {
        /// The input index.
        index: usize,
        /// Inputs per sample.
        inputs: usize,
    },
    /// The fit has no finite solution.
    #[error("the least-squares fit of the physical structure is not finite")]
    NonFinite,
}

impl LinearPhysics {
    /// The structure of an estimator's physics in terms of its inputs, `None` where vestim has
    /// none (slip: eq. 3 divides by the speed, which is not linear in its parameters).
    pub fn structure(spec: &EstimatorSpec) -> Option<(Vec<Vec<usize>>, &'static str)> {
        match (spec.variable, spec.inputs.len()) {
            // ax, ay.
            (Variable::Fz, 2) => Some((
                vec![vec![], vec![0], vec![1], vec![0, 1]],
                "eq. 1 terms: 1, ax, ay, ax*ay",
            )),
            // ay, delta_sw.
            (Variable::Fy, 2) => Some((
                vec![vec![], vec![0], vec![1]],
                "single-track terms: 1, ay, delta_sw",
            )),
            // omega_fl-omega_fr, omega_fl-omega_rl, ay.
            (Variable::YawRate, 3) => Some((
                vec![vec![], vec![0], vec![1]],
                "eq. 4 terms: 1, omega_fl-omega_fr, omega_fl-omega_rl",
            )),
            // The same and vx (EstimatorSpec::with_speed): the load-dependent rolling radius
            // adds ay times the wheels' speed.
            (Variable::YawRate, 4) => Some((
                vec![vec![], vec![0], vec![1], vec![2, 3]],
                "eq. 4 terms with the loaded radius: 1, omega_fl-omega_fr, omega_fl-omega_rl, ay*vx",
            )),
            // ax, ay and their low-passed copies (EstimatorSpec::with_dynamics): eq. 1's terms
            // for the load that follows the accelerations at once, and the lagged part that
            // follows the sprung body.
            (Variable::Fz, 4) => Some((
                vec![vec![], vec![0], vec![1], vec![0, 1], vec![2], vec![3]],
                "eq. 1 terms with the body's lag: 1, ax, ay, ax*ay, lowpass(ax), lowpass(ay)",
            )),
            // The same, vx and the front Fz estimates (EstimatorSpec::with_loads): each front
            // wheel's rolling radius at its load, times the wheels' speed.
            (Variable::YawRate, 6) => Some((
                vec![vec![], vec![0], vec![1], vec![3, 4], vec![3, 5]],
                "eq. 4 terms with the radii at the front loads: 1, omega_fl-omega_fr, omega_fl-omega_rl, vx*fz_fl, vx*fz_fr",
            )),
            // ay, yaw_rate/vx, delta_sw.
            (Variable::Beta, 3) => Some((
                vec![vec![], vec![0], vec![1], vec![2]],
                "single-track terms: 1, ay, yaw_rate/vx, delta_sw",
            )),
            _ => None,
        }
    }

    /// The least-squares coefficients of `terms` for sample-major inputs `x` (`inputs` per
    /// sample) and targets `y`, by a singular value decomposition of the design matrix
    /// (columns scaled to unit norm first, singular values below 1e-12 of the largest
    /// dropped), so that a term that is constant or repeats another on the data gets no
    /// arbitrary weight.
    pub fn fit(
        describe: &str,
        terms: Vec<Vec<usize>>,
        inputs: usize,
        x: &[f64],
        y: &[f64],
    ) -> Result<Self, GreyBoxError> {
        let n = y.len();
        if inputs == 0 || x.len() != n * inputs || n < terms.len() {
            return Err(GreyBoxError::Samples {
                samples: n,
                terms: terms.len(),
                inputs,
            });
        }
        if let Some(&index) = terms.iter().flatten().find(|&&i| i >= inputs) {
            return Err(GreyBoxError::Term { index, inputs });
        }
        let mut a = DMatrix::from_fn(n, terms.len(), |r, k| {
            term_value(&terms[k], &x[r * inputs..(r + 1) * inputs])
        });
        let scale: Vec<f64> = (0..terms.len())
            .map(|k| {
                let s = a.column(k).norm();
                if s > 0.0 {
                    s
                } else {
                    1.0
                }
            })
            .collect();
        for (k, s) in scale.iter().enumerate() {
            a.column_mut(k).unscale_mut(*s);
        }
        let b = DVector::from_column_slice(y);
        let svd = a.svd(true, true);
        let eps = 1e-12 * svd.singular_values.max();
        let c = svd.solve(&b, eps).map_err(|_| GreyBoxError::NonFinite)?;
        let coef: Vec<f64> = c.iter().zip(&scale).map(|(c, s)| c / s).collect();
        if coef.iter().any(|v| !v.is_finite()) {
            return Err(GreyBoxError::NonFinite);
        }
        Ok(Self {
            describe: describe.to_string(),
            terms,
            coef,
        })
    }

    /// The structure's value for one sample's inputs.
    pub fn value(&self, x: &[f64]) -> f64 {
        self.terms
            .iter()
            .zip(&self.coef)
            .map(|(t, c)| c * term_value(t, x))
            .sum()
    }

    /// The structure's value for every sample of sample-major inputs (`inputs` per sample).
    pub fn values(&self, x: &[f64], inputs: usize) -> Vec<f64> {
        x.chunks_exact(inputs).map(|r| self.value(r)).collect()
    }

    /// The largest input index a term reads, plus one (0 for a constant structure).
    pub fn inputs_read(&self) -> usize {
        self.terms
            .iter()
            .flatten()
            .map(|&i| i + 1)
            .max()
            .unwrap_or(0)
    }
}

/// `prod_{i in term} x[i]` (1 for the empty term).
fn term_value(term: &[usize], x: &[f64]) -> f64 {
    term.iter().map(|&i| x[i]).product()
}

/// The natural frequencies \[rad/s\] tried for each low-passed acceleration of
/// [`crate::estimators::spec::EstimatorSpec::with_dynamics`]: 1 to 6.4 Hz, from a car body's
/// pitch and roll (1-2 Hz) to the faster part of the load's response that the tires and
/// the dampers give.
pub const LOW_PASS_FREQUENCIES: [f64; 9] = [6.0, 8.0, 10.0, 12.0, 15.0, 20.0, 25.0, 30.0, 40.0];
/// The damping ratios tried with each frequency.
pub const LOW_PASS_DAMPINGS: [f64; 6] = [0.1, 0.2, 0.3, 0.5, 0.7, 1.0];

/// Every `(natural frequency, damping)` of the grid, frequency-major.
pub fn low_pass_grid() -> Vec<(f64, f64)> {
    LOW_PASS_FREQUENCIES
        .iter()
        .flat_map(|&w| LOW_PASS_DAMPINGS.iter().map(move |&z| (w, z)))
        .collect()
}

/// The pair `(i, j)` for which the least-squares fit of `y` on the columns `fixed`, `a[i]`
/// and `b[j]` leaves the smallest sum of squares (the first such pair on a tie), `None`
/// where no pair gives a finite fit. The fits are solved on the normal equations of the
/// columns scaled to unit norm (one Gram matrix of every column, then a small solve per
/// pair): the filters of two inputs are chosen jointly by the same least squares that fits
/// the coefficients, a separable nonlinear fit by exhaustive search over the grid.
pub fn best_pair(
    fixed: &[Vec<f64>],
    a: &[Vec<f64>],
    b: &[Vec<f64>],
    y: &[f64],
) -> Option<(usize, usize)> {
    let cols: Vec<&Vec<f64>> = fixed.iter().chain(a).chain(b).collect();
    let m = cols.len();
    let norm: Vec<f64> = cols
        .iter()
        .map(|c| {
            c.iter()
                .map(|v| v * v)
                .sum::<f64>()
                .sqrt()
                .max(f64::MIN_POSITIVE)
        })
        .collect();
    let mut gram = vec![0.0; m * m];
    for p in 0..m {
        for q in p..m {
            let d: f64 = cols[p].iter().zip(cols[q]).map(|(u, v)| u * v).sum();
            gram[p * m + q] = d / (norm[p] * norm[q]);
            gram[q * m + p] = gram[p * m + q];
        }
    }
    let gy: Vec<f64> = cols
        .iter()
        .zip(&norm)
        .map(|(c, n)| c.iter().zip(y).map(|(u, v)| u * v).sum::<f64>() / n)
        .collect();
    let yy: f64 = y.iter().map(|v| v * v).sum();
    let f = fixed.len();
    let mut best: Option<(f64, usize, usize)> = None;
    for i in 0..a.len() {
        for j in 0..b.len() {
            let idx: Vec<usize> = (0..f).chain([f + i, f + a.len() + j]).collect();
            let k = idx.len();
            let g = DMatrix::from_fn(k, k, |r, c| gram[idx[r] * m + idx[c]]);
            let rhs = DVector::from_fn(k, |r, _| gy[idx[r]]);
            let Some(sol) = g.cholesky().map(|c| c.solve(&rhs)) else {
                continue;
            };
            // The residual sum of squares of the least-squares solution: y'y - x'X'y.
            let ss = yy - sol.dot(&rhs);
            if ss.is_finite() && best.is_none_or(|(b, _, _)| ss < b) {
                best = Some((ss, i, j));
            }
        }
    }
    best.map(|(_, i, j)| (i, j))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_best_pair_is_the_one_that_made_the_data() {
        // y = 2 + 3 a[1] - b[2] exactly: that pair leaves no residual; every other leaves some.
        let n = 200;
        let col = |f: &dyn Fn(f64) -> f64| -> Vec<f64> { (0..n).map(|k| f(k as f64)).collect() };
        let fixed = vec![col(&|_| 1.0)];
        let a = vec![
            col(&|k| (k * 0.1).sin()),
            col(&|k| (k * 0.13).cos()),
            col(&|k| k * 0.01),
        ];
        let b = vec![
            col(&|k| (k * 0.07).sin()),
            col(&|k| (k * 0.3).sin()),
            col(&|k| (k * 0.05).cos()),
        ];
        let y: Vec<f64> = (0..n).map(|k| 2.0 + 3.0 * a[1][k] - b[2][k]).collect();
        assert_eq!(best_pair(&fixed, &a, &b, &y), Some((1, 2)));
        assert_eq!(
            low_pass_grid().len(),
            LOW_PASS_FREQUENCIES.len() * LOW_PASS_DAMPINGS.len()
        );
    }
    use crate::rng::Rng;

    #[test]
    fn least_squares_recovers_a_structure_exactly_and_ignores_a_degenerate_term() {
        let mut rng = Rng::seed_from_u64(4);
        let x: Vec<f64> = (0..400).map(|_| rng.uniform(-5.0, 5.0)).collect();
        let truth = |r: &[f64]| 3200.0 - 250.0 * r[0] + 350.0 * r[1] + 12.5 * r[0] * r[1];
        let y: Vec<f64> = x.chunks_exact(2).map(truth).collect();
        let terms = vec![vec![], vec![0], vec![1], vec![0, 1]];
        let p = LinearPhysics::fit("eq. 1", terms, 2, &x, &y).unwrap();
        for (c, want) in p.coef.iter().zip([3200.0, -250.0, 350.0, 12.5]) {
            assert!((c - want).abs() < 1e-9 * 3200.0, "{c} vs {want}");
        }
        for r in x.chunks_exact(2) {
            assert!((p.value(r) - truth(r)).abs() < 1e-8);
        }
        // A second constant term: the fit stays finite and the values the same.
        let terms = vec![vec![], vec![0], vec![1], vec![0, 1], vec![]];
        let q = LinearPhysics::fit("twice 1", terms, 2, &x, &y).unwrap();
        for r in x.chunks_exact(2).take(20) {
            assert!((q.value(r) - truth(r)).abs() < 1e-7);
        }
    }

    #[test]
    fn the_yaw_rate_structure_with_the_speed_has_the_loaded_radius_term() {
        use crate::estimators::spec::{catalogue, find, CatalogueConfig};
        let specs = catalogue(&CatalogueConfig::default());
        let yaw = find(&specs, "yaw_rate").unwrap();
        let (paper, _) = LinearPhysics::structure(yaw).unwrap();
        let (terms, describe) = LinearPhysics::structure(&yaw.with_speed().unwrap()).unwrap();
        assert_eq!(terms[..3], paper[..]);
        assert_eq!(terms[3], [2, 3]);
        assert!(describe.contains("ay*vx"), "{describe}");
        // psi' from the front wheel-speed difference with a rolling radius that shrinks with
        // the lateral load transfer (the Kalman filter's fit on the training runs has the
        // same form: 0.222 (omega_fr - omega_fl) - 8.97e-4 vx ay).
        let mut rng = Rng::seed_from_u64(7);
        let x: Vec<f64> = (0..300)
            .flat_map(|_| {
                [
                    rng.uniform(-2.0, 2.0),
                    rng.uniform(-5.0, 5.0),
                    rng.uniform(-8.0, 8.0),
                    rng.uniform(5.0, 35.0),
                ]
            })
            .collect();
        let y: Vec<f64> = x
            .chunks_exact(4)
            .map(|r| -0.222 * r[0] + 1e-4 * r[1] - 8.97e-4 * r[2] * r[3])
            .collect();
        let p = LinearPhysics::fit(describe, terms, 4, &x, &y).unwrap();
        for (c, want) in p.coef.iter().zip([0.0, -0.222, 1e-4, -8.97e-4]) {
            assert!((c - want).abs() < 1e-12, "{c} vs {want}");
        }
    }

    #[test]
    fn the_fit_is_the_least_squares_one_on_noisy_data() {
        // The residual of a least-squares fit is orthogonal to every term.
        let mut rng = Rng::seed_from_u64(5);
        let x: Vec<f64> = (0..300).map(|_| rng.uniform(-2.0, 2.0)).collect();
        let y: Vec<f64> = x.iter().map(|v| v.sin() + 0.1 * rng.normal()).collect();
        let terms = vec![vec![], vec![0]];
        let p = LinearPhysics::fit("line", terms.clone(), 1, &x, &y).unwrap();
        for t in &terms {
            let dot: f64 = x
                .iter()
                .zip(&y)
                .map(|(xv, yv)| (yv - p.value(&[*xv])) * term_value(t, &[*xv]))
                .sum();
            assert!(dot.abs() < 1e-9, "{dot}");
        }
    }

    #[test]
    fn bad_inputs_are_refused() {
        let t = vec![vec![], vec![3]];
        assert!(matches!(
            LinearPhysics::fit("", t, 2, &[1.0, 2.0, 3.0, 4.0], &[1.0, 2.0]),
            Err(GreyBoxError::Term { index: 3, .. })
        ));
        assert!(matches!(
            LinearPhysics::fit("", vec![vec![]; 3], 1, &[1.0, 2.0], &[1.0, 2.0]),
            Err(GreyBoxError::Samples { .. })
        ));
    }
}
