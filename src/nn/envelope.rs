//! Where a network learned: its training inputs' envelope, and how far an input lies outside it.
//!
//! A network fitted on some inputs says nothing trustworthy about inputs far from all of them:
//! a tanh network extrapolates flat, and no validation error covers it there. The envelope keeps
//! a small set of representative training inputs in the network's normalised input space (each
//! input mapped to `[-1, 1]` over its training range, so inputs of different units weigh alike)
//! and the radius those points cover; an input's **score** is its Euclidean distance to the
//! nearest representative point divided by that radius. Every training input scores at most 1
//! by construction; an input inside the per-input ranges but in a region the training data
//! never visited (a corner of the (ax, ay) plane, say) scores above 1, which a per-input range
//! check would miss; an input 40 % beyond one input's training range scores far above 1.
//!
//! The points are chosen by farthest-point sampling (Gonzalez, "Clustering to minimize the
//! maximum intercluster distance", Theoretical Computer Science 38, 1985): start at the
//! training input nearest the centre of its box, then repeatedly add the input farthest from
//! the points chosen so far. After `k` points the largest distance of any training input to its
//! nearest point is the covering radius, and it is within a factor 2 of the best any `k` points
//! can achieve. Deterministic: ties go to the lower sample index.

use serde::{Deserialize, Serialize};

/// Default number of representative points: 256 covers the 2-input Fz networks' (ax, ay)
/// training plane to a radius of about 0.05 of its half-range, and keeps the model file small
/// (2 KiB to 16 KiB of numbers per estimator).
pub const DEFAULT_POINTS: usize = 256;

/// Score up to which an input counts as inside the envelope ([`Envelope::inside`]): 1.5
/// covering radii. Every learned input scores at most 1; the margin keeps a test input that
/// passes between two learned trajectories inside, where the network interpolates (on the
/// slalom, a training manoeuvre of which 15 % of the rows were held out as the test split,
/// 0.1-1.2 % of the rows score above 1 and the highest 1.58).
pub const INSIDE: f64 = 1.5;

/// The envelope of a network's training inputs (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Envelope {
    /// Inputs per point.
    pub inputs: usize,
    /// Representative training inputs in the normalised input space, sample-major
    /// (`points[p * inputs + i]`).
    pub points: Vec<f64>,
    /// The largest distance from a training input to its nearest point (the points' covering
    /// radius), in the normalised input space.
    pub radius: f64,
}

/// Training inputs that cannot make an envelope.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EnvelopeError {
    /// No inputs, or a length that is not a whole number of samples.
    #[error("an envelope needs at least one sample of {inputs} inputs, got {len} values")]
    Shape {
        /// Inputs per sample.
        inputs: usize,
        /// Values given.
        len: usize,
    },
    /// A NaN or infinite input.
    #[error("training input {sample} is not finite")]
    NonFinite {
        /// The sample.
        sample: usize,
    },
}

fn dist2(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

impl Envelope {
    /// The envelope of the normalised sample-major training inputs `x` (`inputs` values per
    /// sample) with at most `max_points` representative points (at least 1).
    pub fn fit(inputs: usize, x: &[f64], max_points: usize) -> Result<Self, EnvelopeError> {
        if inputs == 0 || x.is_empty() || !x.len().is_multiple_of(inputs) {
            return Err(EnvelopeError::Shape {
                inputs,
                len: x.len(),
            });
        }
        if let Some(k) = x.iter().position(|v| !v.is_finite()) {
            return Err(EnvelopeError::NonFinite { sample: k / inputs });
        }
        let n = x.len() / inputs;
        let row = |k: usize| &x[k * inputs..(k + 1) * inputs];
        // The centre of the inputs' bounding box.
        let centre: Vec<f64> = (0..inputs)
            .map(|i| {
                let (lo, hi) = (0..n).fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), k| {
                    let v = x[k * inputs + i];
                    (lo.min(v), hi.max(v))
                });
                0.5 * (lo + hi)
            })
            .collect();
        let first = (0..n)
            .min_by(|&a, &b| dist2(row(a), &centre).total_cmp(&dist2(row(b), &centre)))
            .expect("n > 0");
        let mut points: Vec<f64> = row(first).to_vec();
        // Squared distance of each sample to its nearest chosen point.
        let mut near: Vec<f64> = (0..n).map(|k| dist2(row(k), row(first))).collect();
        for _ in 1..max_points.max(1) {
            let (far, &d) = near
                .iter()
                .enumerate()
                .max_by(|a, b| a.1.total_cmp(b.1).then(b.0.cmp(&a.0)))
                .expect("n > 0");
            if d == 0.0 {
                break;
            }
            let p = row(far).to_vec();
            for (k, nk) in near.iter_mut().enumerate() {
                *nk = nk.min(dist2(row(k), &p));
            }
            points.extend_from_slice(&p);
        }
        let radius = near.iter().fold(0.0f64, |m, &d| m.max(d)).sqrt();
        Ok(Self {
            inputs,
            points,
            radius,
        })
    }

    /// Why an envelope read from a file cannot score inputs of width `inputs`, if it cannot:
    /// it must have that width, a whole number of finite points (at least one) and a finite,
    /// non-negative radius ([`Self::fit`] makes only such envelopes).
    pub fn check(&self, inputs: usize) -> Result<(), String> {
        if self.inputs != inputs {
            return Err(format!(
                "its envelope has {} inputs per point but the estimator has {inputs}",
                self.inputs
            ));
        }
        if self.inputs == 0
            || self.points.is_empty()
            || !self.points.len().is_multiple_of(self.inputs)
        {
            return Err(format!(
                "its envelope has {} values, not a whole number (at least 1) of points of {} inputs",
                self.points.len(),
                self.inputs
            ));
        }
        if let Some(k) = self.points.iter().position(|v| !v.is_finite()) {
            return Err(format!(
                "its envelope's point {} is not finite",
                k / self.inputs
            ));
        }
        if !(self.radius.is_finite() && self.radius >= 0.0) {
            return Err(format!(
                "its envelope's radius {} is not a finite, non-negative distance",
                self.radius
            ));
        }
        Ok(())
    }

    /// Number of representative points.
    pub fn len(&self) -> usize {
        self.points.len() / self.inputs.max(1)
    }

    /// Never true for a fitted envelope (clippy's `len` convention).
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Distance of the normalised input `x` (one sample) to the nearest representative point.
    pub fn distance(&self, x: &[f64]) -> f64 {
        self.points
            .chunks_exact(self.inputs)
            .map(|p| dist2(p, x))
            .fold(f64::INFINITY, f64::min)
            .sqrt()
    }

    /// Whether a score ([`Self::score`]) lies inside the envelope: at most [`INSIDE`].
    pub fn inside(score: f64) -> bool {
        score <= INSIDE
    }

    /// [`Self::distance`] over the covering radius: at most 1 for every training input, above
    /// 1 outside what the network learned. A degenerate envelope (every training input equal)
    /// scores 0 at that input and infinity elsewhere.
    pub fn score(&self, x: &[f64]) -> f64 {
        let d = self.distance(x);
        if self.radius > 0.0 {
            d / self.radius
        } else if d == 0.0 {
            0.0
        } else {
            f64::INFINITY
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(n: usize) -> Vec<f64> {
        let mut x = Vec::new();
        for a in 0..n {
            for b in 0..n {
                x.push(-1.0 + 2.0 * a as f64 / (n - 1) as f64);
                x.push(-1.0 + 2.0 * b as f64 / (n - 1) as f64);
            }
        }
        x
    }

    #[test]
    fn every_training_input_scores_at_most_one() {
        let x = grid(30);
        let e = Envelope::fit(2, &x, 64).unwrap();
        assert_eq!(e.len(), 64);
        for s in x.chunks(2) {
            assert!(e.score(s) <= 1.0 + 1e-12, "{s:?}: {}", e.score(s));
        }
        // Farthest-point sampling covers the square evenly: 64 points on a 2x2 square leave a
        // radius near the 8x8 grid's half-diagonal, 0.177.
        assert!(e.radius > 0.1 && e.radius < 0.25, "radius {}", e.radius);
    }

    #[test]
    fn inputs_beyond_the_range_or_in_a_hole_score_above_one() {
        // Training inputs fill the square except its top-right quarter.
        let x: Vec<f64> = grid(30)
            .chunks(2)
            .filter(|p| !(p[0] > 0.0 && p[1] > 0.0))
            .flatten()
            .copied()
            .collect();
        let e = Envelope::fit(2, &x, 128).unwrap();
        // 40 % beyond the range in one input.
        assert!(e.score(&[1.8, 0.0]) > 3.0);
        assert!(e.score(&[-0.5, -1.8]) > 3.0);
        // Inside both per-input ranges, but where no training input was.
        assert!(e.score(&[0.6, 0.6]) > 2.0, "{}", e.score(&[0.6, 0.6]));
        // Where the data are.
        assert!(e.score(&[-0.5, 0.5]) <= 1.0);
    }

    #[test]
    fn fitting_is_deterministic_and_checks_its_input() {
        let x = grid(12);
        assert_eq!(
            Envelope::fit(2, &x, 20).unwrap(),
            Envelope::fit(2, &x, 20).unwrap()
        );
        assert!(matches!(
            Envelope::fit(2, &[1.0, 2.0, 3.0], 4),
            Err(EnvelopeError::Shape { .. })
        ));
        assert_eq!(
            Envelope::fit(1, &[0.0, f64::NAN], 4),
            Err(EnvelopeError::NonFinite { sample: 1 })
        );
        // Fewer distinct inputs than points: every one is a point, radius 0.
        let e = Envelope::fit(1, &[0.5, 0.5, -0.5], 10).unwrap();
        assert_eq!((e.len(), e.radius), (2, 0.0));
        assert_eq!(e.score(&[0.5]), 0.0);
        assert_eq!(e.score(&[0.4]), f64::INFINITY);
    }
}
