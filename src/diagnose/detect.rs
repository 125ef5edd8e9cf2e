//! Detection: each residual normalised by what the estimators and the calibration know about
//! its fault-free error, then a two-sided CUSUM (Page 1954; Basseville and Nikiforov,
//! "Detection of Abrupt Changes", 1993, §2.2) run sample by sample.
//!
//! # The error model
//!
//! A residual's fault-free error is not constant: the networks and the quasi-static relations
//! err most in transients and hard manoeuvres. Its standard deviation at sample `k` is modelled
//! as
//!
//! ```text
//! sigma(k)^2 = s0^2 + (a jerk)^2 + (b |ax|)^2 + (c |ay|)^2 + (d steer rate)^2 + (e spread)^2
//! ```
//!
//! times `envelope` (and at least three times the network's validation error) while the yaw
//! network is outside what it learned (an input outside its training range, or its envelope
//! score, [`crate::estimators::integrated::TrainedEstimator::assess`], above
//! [`crate::nn::envelope::INSIDE`]), infinite (the residual is not tested) where the operating
//! point lies outside what the calibration logs covered ([`OperatingEnvelope`]), and times `scale`,
//! which puts the 99.9th percentile of the calibration logs' `|r - mean| / sigma` at 1: `sigma`
//! is an error envelope rather than a standard deviation. `jerk`, `|ax|`, `|ay|` and the steering rate ([`super::residual::Residuals`]) measure how hard the car
//! is driven, `spread` is the ensemble's disagreement; `s0` is at least the estimator's own
//! modelled error in the calmest quarter of the calibration samples. The coefficients are fitted on fault-free training logs
//! ([`super::calibrate`]). The normalised residual is `z = (r - mean) / sigma`; with the
//! CUSUM's reference `nu = 1` only what exceeds the envelope accumulates.
//!
//! # The CUSUM
//!
//! `g+(k) = max(0, g+(k-1) + z(k) - nu)`, `g-(k) = max(0, g-(k-1) - z(k) - nu)`; an alarm
//! when either exceeds `h`. The last sample where the alarming sum was 0 estimates the change
//! time.

use super::residual::{Residuals, COUNT};
use serde::{Deserialize, Serialize};

/// Error model of one residual (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ErrorModel {
    /// Fault-free mean.
    pub mean: f64,
    /// Floor of the standard deviation.
    pub s0: f64,
    /// Coefficient of the jerk.
    pub jerk: f64,
    /// Coefficient of `|ax|`.
    pub load_x: f64,
    /// Coefficient of `|ay|`.
    pub load_y: f64,
    /// Coefficient of the steering rate.
    pub steer: f64,
    /// Coefficient of the ensemble spread.
    pub spread: f64,
    /// Factor while the network is outside its training envelope.
    pub envelope: f64,
    /// Smallest sigma while outside the envelope (three times the network's validation error).
    pub outside_floor: f64,
    /// Scale that puts the calibration's 99.9th percentile of `|r - mean| / sigma` at 1.
    pub scale: f64,
    /// Speed below which the residual is not tested (infinite sigma) \[m/s\]
    /// ([`super::residual::min_speed`]; 0 in files written before it existed).
    #[serde(default)]
    pub min_speed: f64,
}

impl ErrorModel {
    /// The standard deviation at sample `k` of `r`.
    pub fn sigma(&self, r: &Residuals, k: usize) -> f64 {
        let s2 = self.s0 * self.s0
            + (self.jerk * r.jerk[k]).powi(2)
            + (self.load_x * r.load_x[k]).powi(2)
            + (self.load_y * r.load_y[k]).powi(2)
            + (self.steer * r.steer_rate[k]).powi(2)
            + (self.spread * r.spread[k]).powi(2);
        let s = s2.sqrt() * self.scale;
        if r.unseen.get(k).copied().unwrap_or(false)
            || r.speed.get(k).is_some_and(|v| v.abs() < self.min_speed)
        {
            return f64::INFINITY;
        }
        if r.outside[k] {
            (s * self.envelope).max(self.outside_floor)
        } else {
            s
        }
    }
}

/// The operating points (longitudinal and lateral acceleration, [`Residuals::op_ax`] and
/// [`Residuals::op_ay`]) the calibration logs covered, and how far from them an error model is
/// still trusted.
///
/// The error models are fitted on the calibration logs only; where the car is driven in a way
/// those logs never were (the cease manoeuvre brakes at 4 m/s^2 in a 4 m/s^2 curve; the
/// training logs brake only straight and corner only at constant speed), neither the networks
/// nor the physical relations were checked, and their errors there are no evidence of a fault:
/// a sample whose operating point lies farther than [`OperatingEnvelope::tolerance`] from every
/// representative calibration point, and the [`OperatingEnvelope::hold`] samples after it (the
/// transient dies out and `yaw_mean`'s window empties), is not tested ([`ErrorModel::sigma`]
/// is infinite, `z = 0`). Nor is a sample below [`super::residual::MIN_TEST_SPEED`] (and the
/// hold after it). The representative points are a farthest-point sample
/// ([`crate::nn::envelope::Envelope`]) of the calibration logs' operating points, in m/s^2.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OperatingEnvelope {
    /// Representative calibration operating points `(ax, ay)` \[m/s^2\].
    pub points: crate::nn::envelope::Envelope,
    /// Largest distance to the nearest point, beyond the points' covering radius, that still
    /// counts as covered \[m/s^2\].
    pub tolerance: f64,
    /// Samples after an uncovered one that are not tested either.
    pub hold: usize,
}

impl OperatingEnvelope {
    /// The envelope of the operating points of `res` (fault-free calibration residuals).
    pub fn fit(res: &[Residuals], tolerance: f64, hold: usize) -> Result<Self, String> {
        let mut x = Vec::new();
        for r in res {
            for (a, b) in r.op_ax.iter().zip(&r.op_ay) {
                x.push(*a);
                x.push(*b);
            }
        }
        let points = crate::nn::envelope::Envelope::fit(2, &x, 256).map_err(|e| e.to_string())?;
        Ok(OperatingEnvelope {
            points,
            tolerance,
            hold,
        })
    }

    /// Whether `(ax, ay)` is covered.
    pub fn covers(&self, ax: f64, ay: f64) -> bool {
        self.beyond(ax, ay) <= self.tolerance
    }

    /// How far `(ax, ay)` lies beyond the representative points' covering radius \[m/s^2\]
    /// (at most 0 inside it).
    pub fn beyond(&self, ax: f64, ay: f64) -> f64 {
        self.points.distance(&[ax, ay]) - self.points.radius
    }

    /// [`OperatingEnvelope::beyond`] at every sample of `r`.
    pub fn distances(&self, r: &Residuals) -> Vec<f64> {
        r.op_ax
            .iter()
            .zip(&r.op_ay)
            .map(|(a, b)| self.beyond(*a, *b))
            .collect()
    }

    /// Marks [`Residuals::unseen`] (causally: sample `k` reads the operating points up to `k`).
    pub fn mark(&self, r: &mut Residuals) {
        let d = self.distances(r);
        self.mark_with(&d, r);
    }

    /// [`OperatingEnvelope::mark`] with the distances already computed
    /// ([`OperatingEnvelope::distances`]; they do not depend on the tolerance).
    pub fn mark_with(&self, distances: &[f64], r: &mut Residuals) {
        let mut unseen = vec![false; distances.len()];
        let mut left = 0usize;
        for (k, (u, d)) in unseen.iter_mut().zip(distances).enumerate() {
            let slow = r
                .speed
                .get(k)
                .is_some_and(|v| v.abs() < super::residual::MIN_TEST_SPEED);
            if *d > self.tolerance || slow {
                left = self.hold + 1;
            }
            if left > 0 {
                *u = true;
                left -= 1;
            }
        }
        r.unseen = unseen;
    }
}

/// Normalised residuals `z[i][k]`.
pub fn normalise(r: &Residuals, models: &[ErrorModel; COUNT]) -> [Vec<f64>; COUNT] {
    std::array::from_fn(|i| {
        (0..r.jerk.len())
            .map(|k| (r.values[i][k] - models[i].mean) / models[i].sigma(r, k))
            .collect()
    })
}

/// A two-sided CUSUM.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cusum {
    /// Reference (drift) value, in sigmas.
    pub nu: f64,
    /// Threshold.
    pub h: f64,
    up: f64,
    down: f64,
    up_start: usize,
    down_start: usize,
}

/// A CUSUM crossing its threshold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crossing {
    /// +1 for an upward change, -1 for a downward one.
    pub sign: f64,
    /// The estimated change sample (the last one where the sum was 0, plus 1).
    pub start: usize,
}

impl Cusum {
    /// A CUSUM at rest.
    pub fn new(nu: f64, h: f64) -> Self {
        Cusum {
            nu,
            h,
            up: 0.0,
            down: 0.0,
            up_start: 0,
            down_start: 0,
        }
    }

    /// Back to rest at sample `k`.
    pub fn reset(&mut self, k: usize) {
        self.up = 0.0;
        self.down = 0.0;
        self.up_start = k;
        self.down_start = k;
    }

    /// The larger of the two sums.
    pub fn statistic(&self) -> f64 {
        self.up.max(self.down)
    }

    /// Feeds `z` at sample `k`; a crossing when a sum exceeds the threshold.
    pub fn step(&mut self, z: f64, k: usize) -> Option<Crossing> {
        self.up = (self.up + z - self.nu).max(0.0);
        self.down = (self.down - z - self.nu).max(0.0);
        if self.up == 0.0 {
            self.up_start = k + 1;
        }
        if self.down == 0.0 {
            self.down_start = k + 1;
        }
        if self.up > self.h {
            Some(Crossing {
                sign: 1.0,
                start: self.up_start.min(k),
            })
        } else if self.down > self.h {
            Some(Crossing {
                sign: -1.0,
                start: self.down_start.min(k),
            })
        } else {
            None
        }
    }
}

/// Siegmund's approximation of the CUSUM threshold whose mean run length between false
/// alarms is `arl` samples for a unit-variance white input and reference `nu` (Siegmund,
/// "Sequential Analysis", 1985; Basseville and Nikiforov eq. 5.2.44), solved by bisection.
pub fn siegmund_threshold(nu: f64, arl: f64) -> f64 {
    let arl_of = |h: f64| {
        let b = 2.0 * nu * (h + 1.166);
        (b.exp() - b - 1.0) / (2.0 * nu * nu)
    };
    let (mut lo, mut hi) = (0.0, 200.0);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if arl_of(mid) < arl {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cusum_finds_a_step_and_its_start() {
        let mut c = Cusum::new(0.5, 5.0);
        let mut hit = None;
        for k in 0..100 {
            let z = if k >= 40 { 2.0 } else { 0.0 };
            if let Some(x) = c.step(z, k) {
                hit = Some((k, x));
                break;
            }
        }
        let (k, x) = hit.unwrap();
        // 1.5 per sample over 5: the fourth sample after the step.
        assert_eq!(k, 43);
        assert_eq!(x.start, 40);
        assert_eq!(x.sign, 1.0);
    }

    #[test]
    fn siegmund_grows_with_the_run_length() {
        let a = siegmund_threshold(0.5, 1e4);
        let b = siegmund_threshold(0.5, 1e6);
        assert!(a > 5.0 && b > a + 3.0, "{a} {b}");
    }
}
