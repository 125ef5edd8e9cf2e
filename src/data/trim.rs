//! Trimming monotone and redundant stretches from training data (the paper's §3.1: "we can
//! eliminate the parts that correspond to a monotone or redundant situation on the road in
//! order to accelerate the training process").
//!
//! # The rule
//!
//! Each input channel `c` is normalised by its range over the data, `r_c = max x_c - min x_c`
//! (a constant channel, `r_c = 0`, contributes nothing), and the target by its range `r_y`.
//! Walking through the samples in time order, sample `i` is kept when any of these holds:
//!
//! 1. it is the first or the last sample;
//! 2. it is a global maximum or minimum of the target or of any input (first occurrence);
//! 3. it is a local extremum of the target or of any input whose swing (how far the signal
//!    retreats before turning again) is more than `extremum_swing` times that signal's range
//!    (peak detection with hysteresis; `extremum_swing = 0` keeps every strict turning point);
//! 4. its normalised input vector has moved more than `input_step` (Euclidean distance) from
//!    that of the last kept sample, `sqrt(sum_c ((x_c[i] - x_c[k]) / r_c)^2) > input_step`;
//! 5. its target has moved more than `target_step * r_y` from the last kept sample's;
//! 6. `max_gap` samples have passed since the last kept one (when `max_gap > 0`).
//!
//! Everything else is redundant: a network sees nearly the same input and target at the last
//! kept sample. A constant stretch thins to one sample in `max_gap`; a slow ramp keeps about
//! one sample per `input_step` of travel; a signal that changes a lot from sample to sample
//! keeps nearly all. Rule 6 matters for accuracy: without it a steady state collapses to its
//! ends, and the most common operating point of all (driving straight at constant speed) gets
//! almost no weight in the fit. Trained with rules 1-5 alone (about 1800 of the 9500
//! training samples kept), the vertical-force networks carried a 20-50 N bias on the straight
//! parts of the double lane change, total error 1.38-1.87 % against eq. 1's 1.47-1.91 %; with
//! `max_gap = 5` (about 2700 kept) 1.17-1.45 %, below eq. 1 on every wheel
//! (`vestim --backend cpu train-estimators --max-fail 20`, then `vestim evaluate`). Rules 2 and 3 make sure the trimmed set spans the same input and target range as the
//! full one, so no peak load is lost. Trim each manoeuvre separately (each keeps its own ends).

use serde::{Deserialize, Serialize};

/// The thresholds of the trimming rule (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrimRule {
    /// Keep a sample whose range-normalised inputs moved more than this (Euclidean) from the
    /// last kept sample's. `>= 0`.
    pub input_step: f64,
    /// Keep a sample whose target moved more than this fraction of the target's range from
    /// the last kept sample's. `>= 0`.
    pub target_step: f64,
    /// Always keep local extrema whose swing exceeds this fraction of the signal's range.
    /// `>= 0`.
    pub extremum_swing: f64,
    /// Keep at least one sample in every `max_gap` (0: no such floor), so that a state the car
    /// holds for long keeps a weight in proportion to its time.
    #[serde(default)]
    pub max_gap: usize,
}

impl Default for TrimRule {
    /// 2 % steps in inputs and target, extrema with a 1 % swing, at least every 5th sample
    /// (20 Hz in a 100 Hz log).
    fn default() -> Self {
        TrimRule {
            input_step: 0.02,
            target_step: 0.02,
            extremum_swing: 0.01,
            max_gap: 5,
        }
    }
}

/// How many samples trimming kept, and why.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct TrimReport {
    /// Samples before trimming.
    pub total: usize,
    /// Samples kept.
    pub kept: usize,
    /// Of those, kept as ends, global or local extrema (rules 1-3).
    pub forced: usize,
}

impl TrimReport {
    /// `kept / total` (1 for an empty set).
    pub fn kept_fraction(&self) -> f64 {
        if self.total == 0 {
            1.0
        } else {
            self.kept as f64 / self.total as f64
        }
    }
}

impl std::fmt::Display for TrimReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "kept {} of {} samples ({:.1} %; {} as ends or extrema)",
            self.kept,
            self.total,
            100.0 * self.kept_fraction(),
            self.forced
        )
    }
}

/// The result of [`trim`]: indices of the kept samples (ascending) and the report.
#[derive(Debug, Clone, PartialEq)]
pub struct Trimmed {
    /// Kept sample indices into the original series, strictly ascending.
    pub kept: Vec<usize>,
    /// Counts.
    pub report: TrimReport,
}

/// Data that cannot be trimmed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrimError {
    /// No samples.
    #[error("nothing to trim: the target has no samples")]
    Empty,
    /// No input channels.
    #[error("trimming needs at least one input channel")]
    NoInputs,
    /// An input channel of the wrong length.
    #[error("input channel {channel} has {len} samples but the target has {target}; all channels must come from the same log")]
    LengthMismatch {
        /// Index of the channel in `inputs`.
        channel: usize,
        /// Its length.
        len: usize,
        /// The target's length.
        target: usize,
    },
    /// A NaN or infinite value.
    #[error("{series} sample {index} is {value}; clean or drop that sample before trimming")]
    NonFinite {
        /// `"target"` or `"input channel N"`.
        series: String,
        /// Index of the sample.
        index: usize,
        /// The value.
        value: f64,
    },
    /// A threshold that is negative or not finite.
    #[error("trim rule {what} = {value} must be finite and >= 0")]
    BadRule {
        /// The field.
        what: &'static str,
        /// Its value.
        value: f64,
    },
}

/// Trims `target` and its `inputs` (one column per channel, all of the target's length) by
/// `rule`; returns the kept indices and a report.
pub fn trim(inputs: &[&[f64]], target: &[f64], rule: &TrimRule) -> Result<Trimmed, TrimError> {
    validate(inputs, target, rule)?;
    let n = target.len();
    let mut forced = vec![false; n];
    forced[0] = true;
    forced[n - 1] = true;
    for series in inputs.iter().copied().chain(std::iter::once(target)) {
        let (lo, hi) = extreme_indices(series);
        forced[lo] = true;
        forced[hi] = true;
        let swing = rule.extremum_swing * range(series);
        for i in turning_points(series, swing) {
            forced[i] = true;
        }
    }

    let scales: Vec<f64> = inputs.iter().map(|c| range(c)).collect();
    let ry = range(target);
    let input_moved = |i: usize, k: usize| {
        let d2: f64 = inputs
            .iter()
            .zip(&scales)
            .filter(|(_, &r)| r > 0.0)
            .map(|(c, r)| ((c[i] - c[k]) / r).powi(2))
            .sum();
        d2.sqrt() > rule.input_step
    };
    let target_moved =
        |i: usize, k: usize| ry > 0.0 && (target[i] - target[k]).abs() > rule.target_step * ry;

    let mut kept = Vec::new();
    let mut last = 0;
    for (i, &force) in forced.iter().enumerate() {
        let gap = rule.max_gap > 0 && i - last >= rule.max_gap;
        if force || gap || input_moved(i, last) || target_moved(i, last) {
            kept.push(i);
            last = i;
        }
    }
    let report = TrimReport {
        total: n,
        kept: kept.len(),
        forced: forced.iter().filter(|&&f| f).count(),
    };
    Ok(Trimmed { kept, report })
}

/// The values of `column` at `kept` (as [`trim`] returns them).
///
/// Panics if an index is out of range: pass indices from a trim of the same series.
pub fn select(column: &[f64], kept: &[usize]) -> Vec<f64> {
    kept.iter().map(|&i| column[i]).collect()
}

fn validate(inputs: &[&[f64]], target: &[f64], rule: &TrimRule) -> Result<(), TrimError> {
    for (what, value) in [
        ("input_step", rule.input_step),
        ("target_step", rule.target_step),
        ("extremum_swing", rule.extremum_swing),
    ] {
        if !(value.is_finite() && value >= 0.0) {
            return Err(TrimError::BadRule { what, value });
        }
    }
    if target.is_empty() {
        return Err(TrimError::Empty);
    }
    if inputs.is_empty() {
        return Err(TrimError::NoInputs);
    }
    for (channel, c) in inputs.iter().enumerate() {
        if c.len() != target.len() {
            return Err(TrimError::LengthMismatch {
                channel,
                len: c.len(),
                target: target.len(),
            });
        }
    }
    let named = inputs
        .iter()
        .enumerate()
        .map(|(c, s)| (format!("input channel {c}"), *s));
    for (series, s) in std::iter::once(("target".to_string(), target)).chain(named) {
        if let Some((index, &value)) = s.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(TrimError::NonFinite {
                series,
                index,
                value,
            });
        }
    }
    Ok(())
}

fn range(x: &[f64]) -> f64 {
    let (lo, hi) = extreme_indices(x);
    x[hi] - x[lo]
}

/// Indices of the first minimum and the first maximum of a non-empty slice.
fn extreme_indices(x: &[f64]) -> (usize, usize) {
    let mut lo = 0;
    let mut hi = 0;
    for (i, &v) in x.iter().enumerate() {
        if v < x[lo] {
            lo = i;
        }
        if v > x[hi] {
            hi = i;
        }
    }
    (lo, hi)
}

/// Local extrema of `x` whose swing exceeds `delta`: a maximum is confirmed once the signal
/// has fallen more than `delta` below it, a minimum once it has risen more than `delta`
/// above it (peak detection with hysteresis). For a plateau, its first sample is returned.
/// With `delta = 0` every strict turning point is found; a constant signal has none.
pub fn turning_points(x: &[f64], delta: f64) -> Vec<usize> {
    let mut out = Vec::new();
    if x.is_empty() {
        return out;
    }
    // +1: looking for a maximum, -1: for a minimum, 0: direction not known yet.
    let mut dir = 0i8;
    let (mut imax, mut imin) = (0, 0);
    for i in 1..x.len() {
        if x[i] > x[imax] {
            imax = i;
        }
        if x[i] < x[imin] {
            imin = i;
        }
        if dir >= 0 && x[imax] - x[i] > delta {
            if imax != 0 {
                out.push(imax);
            }
            dir = -1;
            imin = i;
        } else if dir <= 0 && x[i] - x[imin] > delta {
            if imin != 0 {
                out.push(imin);
            }
            dir = 1;
            imax = i;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;
    use proptest::prelude::*;

    #[test]
    fn a_constant_signal_collapses_to_its_ends_without_a_gap_floor() {
        let c = vec![2.5; 1000];
        let y = vec![-7.0; 1000];
        let rule = TrimRule {
            max_gap: 0,
            ..TrimRule::default()
        };
        let t = trim(&[&c, &c], &y, &rule).unwrap();
        assert_eq!(t.kept, vec![0, 999]);
        assert_eq!(
            t.report,
            TrimReport {
                total: 1000,
                kept: 2,
                forced: 2
            }
        );
    }

    #[test]
    fn a_slow_ramp_keeps_about_one_sample_per_step() {
        let n = 10_000;
        let x: Vec<f64> = (0..n).map(|i| i as f64 / (n - 1) as f64).collect();
        let rule = TrimRule {
            input_step: 0.02,
            target_step: 1.0,
            extremum_swing: 0.01,
            max_gap: 0,
        };
        let t = trim(&[&x], &x, &rule).unwrap();
        // 1 / 0.02 = 50 steps of travel, plus the ends.
        assert!((49..=53).contains(&t.kept.len()), "kept {}", t.kept.len());
        for w in t.kept.windows(2) {
            assert!(x[w[1]] - x[w[0]] <= 0.02 + 2.0 / n as f64);
        }
    }

    #[test]
    fn a_constant_stretch_keeps_one_sample_per_max_gap() {
        let x = vec![1.0; 1001];
        for (gap, expected) in [(0, 2), (10, 101), (5, 201), (1, 1001)] {
            let rule = TrimRule {
                max_gap: gap,
                ..TrimRule::default()
            };
            let t = trim(&[&x], &x, &rule).unwrap();
            assert_eq!(t.kept.len(), expected, "max_gap {gap}");
            if gap > 0 {
                assert!(t.kept.windows(2).all(|w| w[1] - w[0] <= gap));
            }
        }
    }

    #[test]
    fn a_rich_signal_keeps_most_samples() {
        let mut g = Rng::seed_from_u64(4);
        let n = 2000;
        let a: Vec<f64> = (0..n).map(|_| g.next_f64()).collect();
        let b: Vec<f64> = (0..n).map(|_| g.next_f64()).collect();
        let y: Vec<f64> = a.iter().zip(&b).map(|(p, q)| p * q).collect();
        let t = trim(&[&a, &b], &y, &TrimRule::default()).unwrap();
        assert!(t.report.kept_fraction() > 0.95, "{}", t.report);
    }

    #[test]
    fn extremes_and_turning_points_of_target_and_inputs_are_kept() {
        // A slalom-like target with slow inputs and a large input step: only forced samples
        // and target steps keep anything.
        let n = 4000;
        let t: Vec<f64> = (0..n).map(|i| i as f64 * 0.01).collect();
        let ay: Vec<f64> = t
            .iter()
            .map(|s| (0.7 * s).sin() * (1.0 + 0.1 * s))
            .collect();
        let ax: Vec<f64> = t.iter().map(|s| 0.3 * (0.23 * s).cos()).collect();
        let fz: Vec<f64> = ay
            .iter()
            .zip(&ax)
            .map(|(a, b)| 3000.0 - 400.0 * a + 150.0 * b)
            .collect();
        let rule = TrimRule {
            input_step: 10.0,
            target_step: 0.2,
            extremum_swing: 0.0,
            max_gap: 0,
        };
        let tr = trim(&[&ax, &ay], &fz, &rule).unwrap();
        let kept: std::collections::BTreeSet<usize> = tr.kept.iter().copied().collect();
        for series in [&ax, &ay, &fz] {
            let (lo, hi) = extreme_indices(series);
            assert!(kept.contains(&lo) && kept.contains(&hi));
            // Every strict local extremum, found here by brute force.
            for i in 1..n - 1 {
                let (p, c, q) = (series[i - 1], series[i], series[i + 1]);
                if (c > p && c > q) || (c < p && c < q) {
                    assert!(kept.contains(&i), "turning point {i} dropped");
                }
            }
        }
        assert!(kept.contains(&0) && kept.contains(&(n - 1)));
        assert!(tr.kept.len() < n / 10, "{}", tr.report);
    }

    #[test]
    fn turning_points_respect_the_swing() {
        // Small ripples (0.01) on a big wave (1.0).
        let x: Vec<f64> = (0..2000)
            .map(|i| (i as f64 * 0.005).sin() + 0.01 * (i as f64 * 0.9).sin())
            .collect();
        let all = turning_points(&x, 0.0);
        let big = turning_points(&x, 0.1);
        assert!(all.len() > 100);
        // sin(0.005 i) over 10 rad: maxima near pi/2 and 5 pi/2, minimum near 3 pi/2.
        assert_eq!(big.len(), 3, "{big:?}");
        assert!(turning_points(&[1.0, 1.0, 1.0], 0.0).is_empty());
        assert_eq!(turning_points(&[0.0, 1.0, 1.0, 0.0], 0.0), vec![1]);
    }

    proptest! {
        #[test]
        fn every_dropped_sample_is_redundant(
            values in prop::collection::vec(-1.0..1.0_f64, 3..300),
            steps in (0.0..0.5_f64, 0.0..0.5_f64, 0.0..0.5_f64),
        ) {
            // Inputs: a smoothed walk; target: a function of it.
            let mut acc = 0.0;
            let x: Vec<f64> = values.iter().map(|v| { acc += 0.1 * v; acc }).collect();
            let y: Vec<f64> = x.iter().map(|v| v * v).collect();
            let rule = TrimRule { input_step: steps.0, target_step: steps.1, extremum_swing: steps.2, max_gap: 0 };
            let t = trim(&[&x], &y, &rule).unwrap();
            prop_assert!(t.kept.windows(2).all(|w| w[0] < w[1]));
            prop_assert_eq!(t.kept[0], 0);
            prop_assert_eq!(*t.kept.last().unwrap(), x.len() - 1);
            let (rx, ry) = (range(&x), range(&y));
            let mut k = 0;
            for i in 0..x.len() {
                if t.kept.binary_search(&i).is_ok() {
                    k = i;
                } else {
                    prop_assert!(rx == 0.0 || ((x[i] - x[k]) / rx).abs() <= rule.input_step);
                    prop_assert!(ry == 0.0 || (y[i] - y[k]).abs() <= rule.target_step * ry);
                }
            }
            prop_assert_eq!(t.report.kept, t.kept.len());
            prop_assert!(t.report.forced <= t.report.kept);
        }
    }

    #[test]
    fn zero_steps_keep_every_sample_that_changes() {
        let x = [0.0, 1.0, 1.0, 2.0, 3.0];
        let rule = TrimRule {
            input_step: 0.0,
            target_step: 0.0,
            extremum_swing: 0.0,
            max_gap: 0,
        };
        let t = trim(&[&x], &x, &rule).unwrap();
        assert_eq!(t.kept, vec![0, 1, 3, 4]);
        assert_eq!(select(&x, &t.kept), vec![0.0, 1.0, 2.0, 3.0]);
    }

    #[test]
    fn bad_data_and_rules_are_refused() {
        let y = [1.0, 2.0, 3.0];
        let r = TrimRule::default();
        assert_eq!(trim(&[&y], &[], &r), Err(TrimError::Empty));
        assert_eq!(trim(&[], &y, &r), Err(TrimError::NoInputs));
        assert_eq!(
            trim(&[&y, &[1.0]], &y, &r),
            Err(TrimError::LengthMismatch {
                channel: 1,
                len: 1,
                target: 3
            })
        );
        let e = trim(&[&y, &[1.0, f64::NAN, 0.0]], &y, &r).unwrap_err();
        assert_eq!(
            e.to_string(),
            "input channel 1 sample 1 is NaN; clean or drop that sample before trimming"
        );
        let bad = TrimRule {
            input_step: -1.0,
            ..r
        };
        assert!(matches!(
            trim(&[&y], &y, &bad),
            Err(TrimError::BadRule {
                what: "input_step",
                ..
            })
        ));
        // A single sample is kept as is.
        assert_eq!(trim(&[&[5.0]], &[1.0], &r).unwrap().kept, vec![0]);
    }
}
