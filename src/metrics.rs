//! Error metrics of an estimate against its target: defined once, used by every evaluation,
//! scan, robustness test and report.
//!
//! For a target `y` and an estimate `e` over one manoeuvre (`n` samples), as defined for
//! the figures of Khaled et al., "Vehicle Variable Estimation in Diagnostic Context":
//!
//! ```text
//! max error   = max_n |e_n - y_n| / max_n |y_n|           (in %)
//! mean error  = mean_n |e_n - y_n| / mean_n |y_n|         (in %)
//! total error = ||e - y||_2 / ||y||_2                     (in %)
//! RMSE        = sqrt(mean_n (e_n - y_n)^2)                (in the signal's unit)
//! within      = share of samples inside a tolerance band  (in %, see [`Tolerance`])
//! ```
//!
//! The three relative errors are invariant under a common scaling of `y` and `e` (units do not
//! matter), and an estimate `e = (1 + k) y` gives exactly `100 |k|` % for each of them.
//! A target that is zero everywhere has no relative error; [`compute`] refuses it.
//!
//! Pure maths: no I/O, no printing.

use serde::{Deserialize, Serialize};

/// Which of the two series a problem was found in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Which {
    /// The target (reference) series `y`.
    Target,
    /// The estimate `e`.
    Estimate,
}

impl std::fmt::Display for Which {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Which::Target => "target",
            Which::Estimate => "estimate",
        })
    }
}

/// Metrics that cannot be computed from the given series.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MetricsError {
    /// No samples at all.
    #[error("cannot compute error metrics of an empty series; the manoeuvre or selection has no samples")]
    Empty,
    /// Target and estimate differ in length.
    #[error(
        "target has {target} samples but estimate has {estimate}; evaluate the estimator on exactly the target's samples"
    )]
    LengthMismatch {
        /// Samples in the target.
        target: usize,
        /// Samples in the estimate.
        estimate: usize,
    },
    /// A NaN or infinite value.
    #[error(
        "{which} sample {index} is {value}; clean or drop that sample before computing metrics"
    )]
    NonFinite {
        /// The series that holds it.
        which: Which,
        /// Its index (0-based).
        index: usize,
        /// The value.
        value: f64,
    },
    /// The target is zero everywhere, so relative errors are undefined.
    #[error(
        "the target is zero in all {n} samples, so relative errors (max/mean/total %) are undefined; use the RMSE or an absolute band"
    )]
    ZeroTarget {
        /// Samples in the target.
        n: usize,
    },
    /// A tolerance band with a negative or non-finite width.
    #[error("tolerance {what} must be finite and >= 0, got {value}")]
    BadTolerance {
        /// The offending field.
        what: &'static str,
        /// Its value.
        value: f64,
    },
}

/// A tolerance band: when does a sample count as "within tolerance"?
///
/// The paper reports slip "within +-6 %" and yaw rate "within +-5 %" without defining the
/// reference; a band relative to `|y_n|` alone explodes where the target crosses zero (a yaw
/// rate in a lane change does, twice), so the relative band has a floor tied to the target's
/// peak.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Tolerance {
    /// `|e_n - y_n| <= fraction * max(|y_n|, floor_fraction * max_m |y_m|)`.
    ///
    /// `floor_fraction = 1` gives a band relative to the peak (`fraction * max|y|` everywhere);
    /// `floor_fraction = 0` gives the pure point-wise relative band.
    Relative {
        /// Half-width of the band as a fraction of the local reference (0.05 for +-5 %).
        fraction: f64,
        /// The reference never drops below this fraction of the target's peak `max|y|`.
        floor_fraction: f64,
    },
    /// `|e_n - y_n| <= band`, in the signal's unit.
    Absolute {
        /// Half-width of the band in the signal's unit.
        band: f64,
    },
}

impl Tolerance {
    /// The default floor of a relative band: 10 % of the target's peak.
    pub const DEFAULT_FLOOR_FRACTION: f64 = 0.1;

    /// A relative band of `+-fraction` with the default floor
    /// ([`Tolerance::DEFAULT_FLOOR_FRACTION`] of the peak).
    pub fn relative(fraction: f64) -> Self {
        Tolerance::Relative {
            fraction,
            floor_fraction: Self::DEFAULT_FLOOR_FRACTION,
        }
    }

    /// An absolute band of `+-band` in the signal's unit.
    pub fn absolute(band: f64) -> Self {
        Tolerance::Absolute { band }
    }

    /// The band's half-width at a sample whose target is `target`, on a series whose largest
    /// `|target|` is `peak`.
    pub fn half_width(&self, target: f64, peak: f64) -> f64 {
        match *self {
            Tolerance::Relative {
                fraction,
                floor_fraction,
            } => fraction * target.abs().max(floor_fraction * peak),
            Tolerance::Absolute { band } => band,
        }
    }

    fn validate(&self) -> Result<(), MetricsError> {
        let check = |what, value: f64| {
            if value.is_finite() && value >= 0.0 {
                Ok(())
            } else {
                Err(MetricsError::BadTolerance { what, value })
            }
        };
        match *self {
            Tolerance::Relative {
                fraction,
                floor_fraction,
            } => {
                check("fraction", fraction)?;
                check("floor_fraction", floor_fraction)
            }
            Tolerance::Absolute { band } => check("band", band),
        }
    }
}

impl Default for Tolerance {
    /// +-5 % with a floor of 10 % of the peak.
    fn default() -> Self {
        Tolerance::relative(0.05)
    }
}

/// Every metric of one estimate against one target.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// Number of samples.
    pub n: usize,
    /// `max|e - y| / max|y|`, in %.
    pub max_error_pct: f64,
    /// `mean|e - y| / mean|y|`, in %.
    pub mean_error_pct: f64,
    /// `||e - y||_2 / ||y||_2`, in %.
    pub total_error_pct: f64,
    /// Root-mean-square error, in the signal's unit.
    pub rmse: f64,
    /// Largest absolute error `max|e - y|`, in the signal's unit.
    pub max_abs_error: f64,
    /// Mean signed error `mean(e - y)` (a bias), in the signal's unit.
    pub bias: f64,
    /// Share of samples inside [`Metrics::tolerance`], in %.
    pub within_pct: f64,
    /// The band used for [`Metrics::within_pct`].
    pub tolerance: Tolerance,
}

impl Metrics {
    /// Column names for tables and CSV, in the order of [`Metrics::values`].
    pub const COLUMNS: [&'static str; 8] = [
        "n",
        "max_error_pct",
        "mean_error_pct",
        "total_error_pct",
        "rmse",
        "max_abs_error",
        "bias",
        "within_pct",
    ];

    /// The numeric fields in the order of [`Metrics::COLUMNS`].
    pub fn values(&self) -> [f64; 8] {
        [
            self.n as f64,
            self.max_error_pct,
            self.mean_error_pct,
            self.total_error_pct,
            self.rmse,
            self.max_abs_error,
            self.bias,
            self.within_pct,
        ]
    }
}

/// Checks lengths and finiteness; the common front door of every metric.
fn check(y: &[f64], e: &[f64]) -> Result<(), MetricsError> {
    if y.len() != e.len() {
        return Err(MetricsError::LengthMismatch {
            target: y.len(),
            estimate: e.len(),
        });
    }
    if y.is_empty() {
        return Err(MetricsError::Empty);
    }
    for (which, s) in [(Which::Target, y), (Which::Estimate, e)] {
        if let Some((index, &value)) = s.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(MetricsError::NonFinite {
                which,
                index,
                value,
            });
        }
    }
    Ok(())
}

fn nonzero(y: &[f64], denom: f64) -> Result<f64, MetricsError> {
    if denom > 0.0 {
        Ok(denom)
    } else {
        Err(MetricsError::ZeroTarget { n: y.len() })
    }
}

/// The largest `|y|` of a series (0 for an empty one).
pub fn peak(y: &[f64]) -> f64 {
    y.iter().fold(0.0_f64, |m, v| m.max(v.abs()))
}

/// Max error `max|e - y| / max|y|` in %.
pub fn max_error_pct(y: &[f64], e: &[f64]) -> Result<f64, MetricsError> {
    check(y, e)?;
    let num = y
        .iter()
        .zip(e)
        .fold(0.0_f64, |m, (a, b)| m.max((b - a).abs()));
    Ok(100.0 * num / nonzero(y, peak(y))?)
}

/// Mean error `mean|e - y| / mean|y|` in %.
pub fn mean_error_pct(y: &[f64], e: &[f64]) -> Result<f64, MetricsError> {
    check(y, e)?;
    let num: f64 = y.iter().zip(e).map(|(a, b)| (b - a).abs()).sum();
    let den: f64 = y.iter().map(|a| a.abs()).sum();
    Ok(100.0 * num / nonzero(y, den)?)
}

/// Total error `||e - y||_2 / ||y||_2` in %.
pub fn total_error_pct(y: &[f64], e: &[f64]) -> Result<f64, MetricsError> {
    check(y, e)?;
    let num = l2(y.iter().zip(e).map(|(a, b)| b - a));
    let den = l2(y.iter().copied());
    Ok(100.0 * num / nonzero(y, den)?)
}

/// Euclidean norm, scaled against overflow for large forces.
fn l2(values: impl Iterator<Item = f64> + Clone) -> f64 {
    let scale = values.clone().fold(0.0_f64, |m, v| m.max(v.abs()));
    if scale == 0.0 {
        return 0.0;
    }
    scale
        * values
            .map(|v| (v / scale) * (v / scale))
            .sum::<f64>()
            .sqrt()
}

/// Root-mean-square error in the signal's unit. Defined for a zero target too.
pub fn rmse(y: &[f64], e: &[f64]) -> Result<f64, MetricsError> {
    check(y, e)?;
    let n = y.len() as f64;
    Ok(l2(y.iter().zip(e).map(|(a, b)| b - a)) / n.sqrt())
}

/// Median absolute error in the signal's unit: the typical error, which a few samples far off
/// (a locked wheel, a spike) do not move. Defined for a zero target too.
pub fn median_abs_error(y: &[f64], e: &[f64]) -> Result<f64, MetricsError> {
    check(y, e)?;
    let mut a: Vec<f64> = y.iter().zip(e).map(|(a, b)| (b - a).abs()).collect();
    a.sort_by(f64::total_cmp);
    Ok(sorted_median(&a))
}

/// The median of sorted, non-empty `v` (the mean of the middle two for an even count).
fn sorted_median(v: &[f64]) -> f64 {
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Share of samples inside the tolerance band, in % (0..=100).
///
/// A relative band needs a non-zero target (its floor is a fraction of the peak); an
/// absolute band does not.
pub fn within_pct(y: &[f64], e: &[f64], tolerance: Tolerance) -> Result<f64, MetricsError> {
    let inside = band_excess(y, e, tolerance)?
        .iter()
        .filter(|&&x| x == 0.0)
        .count();
    Ok(100.0 * inside as f64 / y.len() as f64)
}

/// How far each sample's error lies outside the tolerance band, in the signal's unit: 0 for a
/// sample inside (`|e - y|` at most the band's half-width there), else `|e - y|` minus that
/// half-width. [`within_pct`] is the share of zeros.
pub fn band_excess(y: &[f64], e: &[f64], tolerance: Tolerance) -> Result<Vec<f64>, MetricsError> {
    check(y, e)?;
    tolerance.validate()?;
    let peak_y = match tolerance {
        Tolerance::Relative { .. } => nonzero(y, peak(y))?,
        Tolerance::Absolute { .. } => peak(y),
    };
    // For finite values `d - w <= 0` exactly when `d <= w`: inside gives 0, never a rounded
    // positive excess.
    Ok(y.iter()
        .zip(e)
        .map(|(&a, &b)| ((b - a).abs() - tolerance.half_width(a, peak_y)).max(0.0))
        .collect())
}

/// Every metric, with the default tolerance band (+-5 % of `|y|`, floor 10 % of the peak).
pub fn compute(y: &[f64], e: &[f64]) -> Result<Metrics, MetricsError> {
    compute_with(y, e, Tolerance::default())
}

/// Every metric, with the given tolerance band.
///
/// Errors on an empty series, a length mismatch, a NaN or infinity (naming the series and
/// sample), a target that is zero everywhere, or a malformed band.
pub fn compute_with(y: &[f64], e: &[f64], tolerance: Tolerance) -> Result<Metrics, MetricsError> {
    check(y, e)?;
    tolerance.validate()?;
    let n = y.len();
    // Pass 1: the peaks (also the scales of the overflow-safe 2-norms) and the plain sums.
    let (mut peak_y, mut peak_err, mut sum_abs_y, mut sum_abs_err, mut sum_err) =
        (0.0_f64, 0.0_f64, 0.0, 0.0, 0.0);
    for (a, b) in y.iter().zip(e) {
        let d = b - a;
        peak_y = peak_y.max(a.abs());
        peak_err = peak_err.max(d.abs());
        sum_abs_y += a.abs();
        sum_abs_err += d.abs();
        sum_err += d;
    }
    let peak_y = nonzero(y, peak_y)?;
    // Pass 2: scaled squares and the band count.
    let inv_y = 1.0 / peak_y;
    let inv_err = if peak_err > 0.0 { 1.0 / peak_err } else { 0.0 };
    let (mut sq_y, mut sq_err, mut inside) = (0.0, 0.0, 0usize);
    for (a, b) in y.iter().zip(e) {
        let d = b - a;
        sq_y += (a * inv_y) * (a * inv_y);
        sq_err += (d * inv_err) * (d * inv_err);
        inside += usize::from(d.abs() <= tolerance.half_width(*a, peak_y));
    }
    let norm_err = peak_err * sq_err.sqrt();
    Ok(Metrics {
        n,
        max_error_pct: 100.0 * peak_err / peak_y,
        mean_error_pct: 100.0 * sum_abs_err / sum_abs_y,
        total_error_pct: 100.0 * norm_err / (peak_y * sq_y.sqrt()),
        rmse: norm_err / (n as f64).sqrt(),
        max_abs_error: peak_err,
        bias: sum_err / n as f64,
        within_pct: 100.0 * inside as f64 / n as f64,
        tolerance,
    })
}

/// A figure over several seeds (training runs that differ only in their seed): the median of
/// the per-seed figures, the smallest and the largest, and how many seeds there were.
///
/// The median of an even number of figures is the mean of the two middle ones.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SeedStats {
    /// Median of the per-seed figures.
    pub median: f64,
    /// Smallest per-seed figure.
    pub min: f64,
    /// Largest per-seed figure.
    pub max: f64,
    /// Number of seeds.
    pub seeds: usize,
}

impl SeedStats {
    /// The per-seed figure furthest on the bad side: the largest for an error
    /// (`higher_is_better` false), the smallest for a share within tolerance.
    pub fn worst(&self, higher_is_better: bool) -> f64 {
        if higher_is_better {
            self.min
        } else {
            self.max
        }
    }
}

/// The median, minimum and maximum of per-seed figures; `None` for none, or when a figure is
/// not finite (a NaN would make the order meaningless). Pure: the order of `figures` does not
/// matter.
pub fn seed_stats(figures: &[f64]) -> Option<SeedStats> {
    if figures.is_empty() || figures.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let mut v = figures.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(SeedStats {
        median: sorted_median(&v),
        min: v[0],
        max: v[n - 1],
        seeds: n,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn the_median_absolute_error_ignores_a_few_samples_far_off() {
        let y = [0.0, 1.0, 2.0, 3.0, 4.0];
        // Errors 0.1, -0.2, 0.3 and two samples 100 off: the median is 0.3, the RMSE ~63.
        let e = [0.1, 0.8, 2.3, 103.0, -96.0];
        assert!((median_abs_error(&y, &e).unwrap() - 0.3).abs() < 1e-12);
        assert!(rmse(&y, &e).unwrap() > 60.0);
        // An even count: the mean of the middle two.
        let m = median_abs_error(&[0.0; 4], &[1.0, -2.0, 3.0, 4.0]).unwrap();
        assert!((m - 2.5).abs() < 1e-12);
        assert!(median_abs_error(&[1.0], &[]).is_err());
    }

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs()))
    }

    /// Targets with at least one clearly non-zero value.
    fn target() -> impl Strategy<Value = Vec<f64>> {
        prop::collection::vec(-1e4..1e4_f64, 1..200)
            .prop_filter("non-zero target", |y| y.iter().any(|v| v.abs() > 1e-3))
    }

    proptest! {
        #[test]
        fn a_perfect_estimate_has_no_error(y in target()) {
            let m = compute(&y, &y).unwrap();
            prop_assert_eq!(m.max_error_pct, 0.0);
            prop_assert_eq!(m.mean_error_pct, 0.0);
            prop_assert_eq!(m.total_error_pct, 0.0);
            prop_assert_eq!(m.rmse, 0.0);
            prop_assert_eq!(m.max_abs_error, 0.0);
            prop_assert_eq!(m.bias, 0.0);
            prop_assert_eq!(m.within_pct, 100.0);
        }

        #[test]
        fn relative_errors_are_scale_invariant(
            y in target(),
            noise in prop::collection::vec(-1.0..1.0_f64, 200),
            scale in prop_oneof![1e-6..1e-3_f64, 1e-3..1.0, 1.0..1e6],
        ) {
            let e: Vec<f64> = y.iter().zip(&noise).map(|(a, d)| a + 100.0 * d).collect();
            let ys: Vec<f64> = y.iter().map(|v| v * scale).collect();
            let es: Vec<f64> = e.iter().map(|v| v * scale).collect();
            let m = compute(&y, &e).unwrap();
            let s = compute(&ys, &es).unwrap();
            prop_assert!(close(m.max_error_pct, s.max_error_pct, 1e-9));
            prop_assert!(close(m.mean_error_pct, s.mean_error_pct, 1e-9));
            prop_assert!(close(m.total_error_pct, s.total_error_pct, 1e-9));
            prop_assert!(close(m.rmse * scale, s.rmse, 1e-9));
        }

        #[test]
        fn a_proportional_estimate_gives_k_percent(y in target(), k in -0.9..0.9_f64) {
            let e: Vec<f64> = y.iter().map(|v| v * (1.0 + k)).collect();
            let m = compute(&y, &e).unwrap();
            let want = 100.0 * k.abs();
            prop_assert!(close(m.max_error_pct, want, 1e-9), "max {} vs {}", m.max_error_pct, want);
            prop_assert!(close(m.mean_error_pct, want, 1e-9), "mean {} vs {}", m.mean_error_pct, want);
            prop_assert!(close(m.total_error_pct, want, 1e-9), "total {} vs {}", m.total_error_pct, want);
        }

        #[test]
        fn a_constant_offset_gives_that_rmse_bias_and_max_abs(y in target(), c in -50.0..50.0_f64) {
            let e: Vec<f64> = y.iter().map(|v| v + c).collect();
            let m = compute(&y, &e).unwrap();
            prop_assert!(close(m.rmse, c.abs(), 1e-9));
            prop_assert!(close(m.max_abs_error, c.abs(), 1e-9));
            prop_assert!(close(m.bias, c, 1e-9));
        }

        #[test]
        fn the_one_pass_metrics_match_the_single_definitions(
            y in target(),
            noise in prop::collection::vec(-1.0..1.0_f64, 200),
            tol in prop_oneof![
                (0.0..0.3_f64, 0.0..1.0_f64).prop_map(|(f, fl)| Tolerance::Relative { fraction: f, floor_fraction: fl }),
                (0.0..300.0_f64).prop_map(Tolerance::absolute),
            ],
        ) {
            let e: Vec<f64> = y.iter().zip(&noise).map(|(a, d)| a + 200.0 * d).collect();
            let m = compute_with(&y, &e, tol).unwrap();
            prop_assert!(close(m.max_error_pct, max_error_pct(&y, &e).unwrap(), 1e-12));
            prop_assert!(close(m.mean_error_pct, mean_error_pct(&y, &e).unwrap(), 1e-12));
            prop_assert!(close(m.total_error_pct, total_error_pct(&y, &e).unwrap(), 1e-12));
            prop_assert!(close(m.rmse, rmse(&y, &e).unwrap(), 1e-12));
            // The band test may flip a sample sitting exactly on the edge by rounding.
            let w = within_pct(&y, &e, tol).unwrap();
            prop_assert!((m.within_pct - w).abs() <= 100.0 / y.len() as f64 + 1e-9);
        }

        #[test]
        fn metrics_are_ordered_and_bounded(y in target(), noise in prop::collection::vec(-1.0..1.0_f64, 200)) {
            let e: Vec<f64> = y.iter().zip(&noise).map(|(a, d)| a + 500.0 * d).collect();
            let m = compute(&y, &e).unwrap();
            prop_assert!(m.rmse <= m.max_abs_error * (1.0 + 1e-12));
            prop_assert!((0.0..=100.0).contains(&m.within_pct));
            // A relative band is monotone in its width.
            let narrow = within_pct(&y, &e, Tolerance::relative(0.01)).unwrap();
            let wide = within_pct(&y, &e, Tolerance::relative(0.2)).unwrap();
            prop_assert!(narrow <= wide);
        }
    }

    #[test]
    fn the_within_band_counts_samples() {
        let y = [10.0, 10.0, 10.0, 10.0];
        let e = [10.4, 9.6, 10.6, 11.0];
        // +-5 % of 10 is 0.5: two inside.
        assert_eq!(within_pct(&y, &e, Tolerance::relative(0.05)).unwrap(), 50.0);
        assert_eq!(within_pct(&y, &e, Tolerance::absolute(0.7)).unwrap(), 75.0);
    }

    #[test]
    fn band_excess_is_zero_inside_and_the_overshoot_outside() {
        let y = [10.0, 10.0, 10.0, 10.0];
        let e = [10.4, 9.6, 10.6, 11.0];
        let x = band_excess(&y, &e, Tolerance::relative(0.05)).unwrap();
        assert_eq!(x[..2], [0.0, 0.0]);
        assert!((x[2] - 0.1).abs() < 1e-12 && (x[3] - 0.5).abs() < 1e-12);
        // Its zeros are exactly the samples within_pct counts, for both kinds of band.
        for tol in [Tolerance::relative(0.05), Tolerance::absolute(0.7)] {
            let zeros = band_excess(&y, &e, tol)
                .unwrap()
                .iter()
                .filter(|&&v| v == 0.0)
                .count();
            assert_eq!(100.0 * zeros as f64 / 4.0, within_pct(&y, &e, tol).unwrap());
            assert_eq!(
                compute_with(&y, &e, tol).unwrap().within_pct,
                within_pct(&y, &e, tol).unwrap()
            );
        }
    }

    #[test]
    fn the_relative_band_floor_protects_zero_crossings() {
        // The target crosses zero; a point-wise band would demand e = 0 exactly there.
        let y = [-1.0, 0.0, 1.0];
        let e = [-1.0, 0.04, 1.0];
        let pointwise = Tolerance::Relative {
            fraction: 0.05,
            floor_fraction: 0.0,
        };
        assert!(within_pct(&y, &e, pointwise).unwrap() < 100.0);
        // Floor 100 % of the peak: band 0.05 everywhere.
        let of_peak = Tolerance::Relative {
            fraction: 0.05,
            floor_fraction: 1.0,
        };
        assert_eq!(within_pct(&y, &e, of_peak).unwrap(), 100.0);
    }

    #[test]
    fn bad_input_is_refused_with_where_it_is() {
        assert_eq!(compute(&[], &[]), Err(MetricsError::Empty));
        assert_eq!(
            compute(&[1.0, 2.0], &[1.0]),
            Err(MetricsError::LengthMismatch {
                target: 2,
                estimate: 1
            })
        );
        match compute(&[1.0, 2.0, 3.0], &[1.0, f64::NAN, 3.0]) {
            Err(MetricsError::NonFinite {
                which: Which::Estimate,
                index: 1,
                ..
            }) => {}
            other => panic!("expected a NaN error at estimate sample 1, got {other:?}"),
        }
        match compute(&[1.0, f64::INFINITY], &[1.0, 2.0]) {
            Err(
                e @ MetricsError::NonFinite {
                    which: Which::Target,
                    index: 1,
                    ..
                },
            ) => {
                assert!(e.to_string().contains("target sample 1"));
            }
            other => panic!("expected an infinity error at target sample 1, got {other:?}"),
        }
        assert_eq!(
            compute(&[0.0, 0.0], &[1.0, 0.0]),
            Err(MetricsError::ZeroTarget { n: 2 })
        );
        // The RMSE and an absolute band still work on a zero target.
        assert!(close(
            rmse(&[0.0, 0.0], &[3.0, 4.0]).unwrap(),
            (12.5_f64).sqrt(),
            1e-15
        ));
        assert_eq!(
            within_pct(&[0.0, 0.0], &[0.5, 2.0], Tolerance::absolute(1.0)).unwrap(),
            50.0
        );
        assert!(matches!(
            within_pct(&[1.0], &[1.0], Tolerance::relative(-0.1)),
            Err(MetricsError::BadTolerance {
                what: "fraction",
                ..
            })
        ));
    }

    #[test]
    fn metrics_serialise_with_named_fields() {
        let m = compute(&[1.0, 2.0], &[1.1, 1.9]).unwrap();
        let json = serde_json::to_string(&m).unwrap();
        for c in Metrics::COLUMNS {
            assert!(
                json.contains(&format!("\"{c}\"")),
                "{c} missing from {json}"
            );
        }
        assert!(json.contains("\"kind\":\"relative\""));
        let back: Metrics = serde_json::from_str(&json).unwrap();
        assert_eq!(back.tolerance, m.tolerance);
        for (a, b) in back.values().iter().zip(m.values()) {
            assert!(close(*a, b, 1e-15), "{a} vs {b}");
        }
        assert_eq!(m.values()[0], 2.0);
    }
}
