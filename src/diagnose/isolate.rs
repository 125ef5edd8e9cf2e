//! Isolation: which sensor failed, from the direction of the residuals' response, and which
//! kind of fault, from the shape of its own residual and signal.
//!
//! # Which sensor
//!
//! Each sensor's fault moves the normalised residuals along its own direction, the column
//! `s_f` of the fault signature matrix at the current operating point
//! ([`super::calibrate::local_signatures`]: the relations' derivatives at the current speed
//! and steering, the networks' calibrated sensitivity, over each residual's current sigma,
//! averaged over the window).
//! At an alarm, the residuals' mean `v` over the last [`ISOLATION_SAMPLES`] samples up to
//! [`KIND_DELAY`] after it (at most back to the estimated change) is compared with every column: the sensor is the one of the
//! largest `|v . s_f| / (|v| |s_f|)` (directional residuals; Gertler, "Fault Detection and
//! Diagnosis in Engineering Systems", 1998, ch. 7); among the wheels, the one whose own
//! residual moved most, and the gyro over a wheel its own residual does not confirm when the
//! two tie ([`pick`]).
//!
//! # Which kind
//!
//! Over the window from the estimated change to [`KIND_DELAY`] seconds after the alarm, on the
//! isolated sensor's signal `x` and its own residual `r` (normalised `z`), in this order:
//!
//! 1. `dropout`: `x` is exactly 0 over the window's last 5 samples;
//! 2. `stuck_at`: `x` does not change over the window's last 10 samples (at least 3);
//! 3. `spikes`: `max |z| > 6` and fewer than 20 % of the samples have `|z| > 4`;
//! 4. `noise`: `|mean z| < 0.5 std z` with `std z > 2`;
//! 5. otherwise the best of three one-parameter least-squares fits of `r - mean`: a constant
//!    (`bias`), a ramp from the change (`drift`), a multiple of the healthy value `x - r`
//!    (`gain`).

use super::detect::ErrorModel;
use super::fault::FaultKind;
use super::residual::{Residuals, COUNT, PRIMARY};
use super::Sensor;

/// Samples averaged for isolation (0.4 s at 100 Hz), ending [`KIND_DELAY`] after the alarm.
pub const ISOLATION_SAMPLES: usize = 40;
/// Time after the alarm over which the kind is judged \[s\].
pub const KIND_DELAY: f64 = 0.3;

/// Cosine scores of every sensor (in [`Sensor::ALL`] order) for the residual vector `v`.
pub fn scores(v: &[f64; COUNT], signatures: &[[f64; COUNT]; 8]) -> [f64; 8] {
    let nv = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    std::array::from_fn(|f| {
        let s = &signatures[f];
        let ns = s.iter().map(|x| x * x).sum::<f64>().sqrt();
        if nv == 0.0 || ns == 0.0 {
            0.0
        } else {
            (v.iter().zip(s).map(|(a, b)| a * b).sum::<f64>() / (nv * ns)).abs()
        }
    })
}

/// The sensor of the largest score.
pub fn best(scores: &[f64; 8]) -> Sensor {
    let mut k = 0;
    for i in 1..8 {
        if scores[i] > scores[k] {
            k = i;
        }
    }
    Sensor::ALL[k]
}

/// When the best direction is a wheel's, the wheel whose own residual moved most: a wheel
/// fault moves its own residual three times as much as the others (the common part is
/// removed), while the yaw residual, which the front wheels share with opposite signs, can
/// make the two front wheels' directions alike.
pub fn refine_wheel(best: Sensor, v: &[f64; COUNT]) -> Sensor {
    use crate::log::channels::Wheel;
    if !matches!(best, Sensor::Wheel(_)) {
        return best;
    }
    let mut k = 0;
    for i in 1..4 {
        if v[4 + i].abs() > v[4 + k].abs() {
            k = i;
        }
    }
    Sensor::Wheel(Wheel::ALL[k])
}

/// Scores within this factor of the best count as a tie ([`pick`]).
pub const TIE: f64 = 0.9;

/// The isolated sensor: the best score ([`best`]); when that is a wheel, the wheel whose own
/// residual moved most ([`refine_wheel`]). And when that wheel's own residual does not confirm it
/// (`|v|` of `wheel_w` below 1, inside its error envelope) while the gyro ties with it, the
/// gyro: such a wheel fault is seen only through the yaw-rate network (which reads
/// `omega_fl`, `omega_fr`, `omega_rl`), whose residuals a gyro fault moves alike, and the `ay`
/// residual that would tell them apart may be hidden by its own model error in a manoeuvre
/// (0.6 m/s^2 in the lane change at 60 km/h, as much as a 2 deg/s gyro bias moves it).
pub fn pick(scores: &[f64; 8], v: &[f64; COUNT]) -> Sensor {
    let top = best(scores);
    let Sensor::Wheel(_) = top else {
        return top;
    };
    let b = scores[top.index()];
    let w = refine_wheel(top, v);
    match w {
        Sensor::Wheel(ww)
            if v[4 + ww.index()].abs() < 1.0 && scores[Sensor::YawRate.index()] >= TIE * b =>
        {
            Sensor::YawRate
        }
        _ => w,
    }
}

/// The mean normalised residual vector over `start..=end`, at most the last
/// [`ISOLATION_SAMPLES`].
pub fn mean_vector(z: &[Vec<f64>; COUNT], start: usize, end: usize) -> [f64; COUNT] {
    let from = start
        .max(end.saturating_sub(ISOLATION_SAMPLES - 1))
        .min(end);
    let n = (end - from + 1) as f64;
    std::array::from_fn(|i| z[i][from..=end].iter().sum::<f64>() / n)
}

/// The kind of fault on `sensor` over samples `start..=end` (see the module documentation).
#[allow(clippy::too_many_arguments)] // the signal, its residuals and their error model, one episode
pub fn kind(
    sensor: Sensor,
    x: &[f64],
    t: &[f64],
    r: &Residuals,
    z: &[Vec<f64>; COUNT],
    model: &[ErrorModel; COUNT],
    start: usize,
    end: usize,
) -> FaultKind {
    let p = PRIMARY[sensor.index()];
    let start = start.min(end);
    let xs = &x[start..=end];
    let last = |n: usize| &xs[xs.len().saturating_sub(n)..];
    if xs.len() >= 3 && last(5).iter().all(|v| *v == 0.0) {
        return FaultKind::Dropout;
    }
    if xs.len() >= 3 && last(10).windows(2).all(|w| w[0] == w[1]) {
        return FaultKind::StuckAt;
    }
    let zs = &z[p][start..=end];
    let n = zs.len() as f64;
    let max = zs.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let big = zs.iter().filter(|v| v.abs() > 4.0).count() as f64 / n;
    if max > 6.0 && big < 0.2 {
        return FaultKind::Spikes;
    }
    let mean = zs.iter().sum::<f64>() / n;
    let sd = (zs.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
    if mean.abs() < 0.5 * sd && sd > 2.0 {
        return FaultKind::Noise;
    }
    // One-parameter fits of the residual's change.
    let rs: Vec<f64> = (start..=end)
        .map(|k| r.values[p][k] - model[p].mean)
        .collect();
    let fit = |basis: &dyn Fn(usize) -> f64| {
        let (mut sxy, mut sxx) = (0.0, 0.0);
        for (j, y) in rs.iter().enumerate() {
            let b = basis(start + j);
            sxy += b * y;
            sxx += b * b;
        }
        let c = if sxx > 0.0 { sxy / sxx } else { 0.0 };
        rs.iter()
            .enumerate()
            .map(|(j, y)| (y - c * basis(start + j)).powi(2))
            .sum::<f64>()
    };
    let t0 = t[start] - (t[1] - t[0]);
    let bias = fit(&|_| 1.0);
    let drift = fit(&|k| t[k] - t0);
    let gain = fit(&|k| x[k] - (r.values[p][k] - model[p].mean) * scale(sensor, r, k));
    if drift < bias && drift <= gain {
        FaultKind::Drift
    } else if gain < bias {
        FaultKind::Gain
    } else {
        FaultKind::Bias
    }
}

/// The factor from the sensor's own residual to the sensor's unit (wheel residuals are
/// speeds, `R w`; the others are in the sensor's unit).
fn scale(sensor: Sensor, _r: &Residuals, _k: usize) -> f64 {
    match sensor {
        // r = R w - v; the healthy w is (r_healthy + v) / R ~ w - r / R; R ~ 0.3 m.
        Sensor::Wheel(_) => 1.0 / 0.3,
        _ => 1.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::channels::Wheel;

    #[test]
    fn an_unconfirmed_wheel_that_ties_with_the_gyro_is_named_the_gyro() {
        // omega_fl best, the gyro close behind; the wheel's own residual inside its envelope.
        let scores = [0.95, 0.0, 0.3, 1.0, 0.99, 0.2, 0.1, 0.0];
        let mut v = [0.0; COUNT];
        v[0] = 0.6;
        v[super::super::residual::YAW_MEAN] = 2.5;
        v[4] = 0.2;
        assert_eq!(pick(&scores, &v), Sensor::YawRate);
        // Confirmed by its own residual: the wheel.
        v[4] = 3.0;
        assert_eq!(pick(&scores, &v), Sensor::Wheel(Wheel::FL));
        // Unconfirmed, but the gyro does not tie: the wheel.
        v[4] = 0.2;
        let far = [0.5, 0.0, 0.3, 1.0, 0.99, 0.2, 0.1, 0.0];
        assert_eq!(pick(&far, &v), Sensor::Wheel(Wheel::FL));
        // Not a wheel: the best, whatever the wheels say.
        let ay = [0.5, 0.0, 0.99, 0.2, 0.2, 0.2, 0.1, 0.0];
        assert_eq!(pick(&ay, &v), Sensor::Ay);
    }
}
