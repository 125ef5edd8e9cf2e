//! What a scan says: per hidden size, the median and spread of the errors over restarts, and
//! the hidden size the data supports.
//!
//! ## The size rule
//! The chosen size of an estimator is the **smallest `H` whose median validation error is
//! within `tolerance` (default 5 %) of the best median validation error over all scanned
//! sizes**: `median_val(H) <= (1 + tolerance) * min_H' median_val(H')`. The median over
//! restarts makes one lucky or unlucky initialisation irrelevant; the tolerance prefers the
//! smaller network when a larger one is better only by noise (Occam's razor, as in the
//! "one-standard-error rule" of Breiman et al. 1984, with a relative margin instead of a
//! standard error because a handful of restarts gives no reliable one).
//!
//! Pure maths: no I/O.

use super::table::ScanTable;
use serde::{Deserialize, Serialize};

/// Median and spread of one error over the restarts of one hidden size.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    /// Smallest value.
    pub min: f64,
    /// First quartile (linear interpolation between order statistics, Hyndman and Fan type 7).
    pub q1: f64,
    /// Median.
    pub median: f64,
    /// Third quartile.
    pub q3: f64,
    /// Largest value.
    pub max: f64,
}

impl Spread {
    /// The spread of `values` (finite ones only); `None` when none is finite.
    pub fn of(values: &[f64]) -> Option<Self> {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        Some(Self {
            min: v[0],
            q1: quantile(&v, 0.25),
            median: quantile(&v, 0.5),
            q3: quantile(&v, 0.75),
            max: v[v.len() - 1],
        })
    }
}

/// The `p`-quantile of sorted `v` (Hyndman and Fan 1996, type 7: linear between order
/// statistics at `h = (n - 1) p`).
pub fn quantile(v: &[f64], p: f64) -> f64 {
    debug_assert!(!v.is_empty());
    let h = (v.len() - 1) as f64 * p.clamp(0.0, 1.0);
    let lo = h.floor() as usize;
    let hi = h.ceil() as usize;
    v[lo] + (h - lo as f64) * (v[hi] - v[lo])
}

/// Errors of one (estimator, H) over its restarts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SizeSummary {
    /// Hidden units.
    pub hidden: usize,
    /// Restarts with a result.
    pub runs: usize,
    /// Training error.
    pub train: Spread,
    /// Validation error.
    pub validation: Spread,
    /// Test error, when the scan had test data.
    pub test: Option<Spread>,
}

/// The scan of one estimator, condensed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstimatorSummary {
    /// Estimator name.
    pub estimator: String,
    /// One entry per scanned hidden size that has results, ascending.
    pub sizes: Vec<SizeSummary>,
    /// The size picked by the rule (see the module documentation), if any size has results.
    pub chosen: Option<usize>,
    /// The size with the lowest median validation error.
    pub best: Option<usize>,
    /// The tolerance used by the rule (a fraction, 0.05 for 5 %).
    pub tolerance: f64,
}

impl EstimatorSummary {
    /// The summary of hidden size `h`, if scanned.
    pub fn size(&self, h: usize) -> Option<&SizeSummary> {
        self.sizes.iter().find(|s| s.hidden == h)
    }
}

/// Condenses every estimator of `table`, choosing sizes with `tolerance`.
pub fn summarise(table: &ScanTable, tolerance: f64) -> Vec<EstimatorSummary> {
    let plan = table.plan();
    plan.estimators
        .iter()
        .map(|e| {
            let sizes: Vec<SizeSummary> = plan
                .hidden
                .iter()
                .filter_map(|&h| {
                    let rows: Vec<_> = table
                        .records()
                        .filter(|r| r.key.estimator == *e && r.key.hidden == h)
                        .collect();
                    let pick = |f: &dyn Fn(&super::table::JobOutcome) -> Option<f64>| {
                        rows.iter()
                            .filter_map(|r| f(&r.outcome))
                            .collect::<Vec<f64>>()
                    };
                    Some(SizeSummary {
                        hidden: h,
                        runs: rows.len(),
                        train: Spread::of(&pick(&|o| Some(o.train_error)))?,
                        validation: Spread::of(&pick(&|o| Some(o.validation_error)))?,
                        test: Spread::of(&pick(&|o| o.test_error)),
                    })
                })
                .collect();
            let medians: Vec<(usize, f64)> = sizes
                .iter()
                .map(|s| (s.hidden, s.validation.median))
                .collect();
            let (best, chosen) = match choose_size(&medians, tolerance) {
                Some((b, c)) => (Some(b), Some(c)),
                None => (None, None),
            };
            EstimatorSummary {
                estimator: e.clone(),
                sizes,
                chosen,
                best,
                tolerance,
            }
        })
        .collect()
}

/// The size rule on `(H, median validation error)` pairs: returns `(best H, chosen H)`, where
/// the chosen one is the smallest `H` with `error <= (1 + tolerance) * best error`. Pairs with a
/// non-finite error are ignored; `None` when no pair is left.
pub fn choose_size(medians: &[(usize, f64)], tolerance: f64) -> Option<(usize, usize)> {
    let finite = || medians.iter().filter(|(_, e)| e.is_finite());
    let &(best_h, best_e) = finite().min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))?;
    let limit = best_e + tolerance.max(0.0) * best_e.abs();
    let chosen = finite()
        .filter(|(_, e)| *e <= limit)
        .map(|(h, _)| *h)
        .min()
        .unwrap_or(best_h);
    Some((best_h, chosen))
}

/// One line per estimator, as the scan commands print them: the chosen size, the best one
/// (with its median validation RMSE) and the paper's.
pub fn summary_lines(summaries: &[EstimatorSummary]) -> Vec<String> {
    let show = |h: Option<usize>| h.map_or_else(|| "-".to_string(), |h| h.to_string());
    summaries
        .iter()
        .map(|s| {
            let best = s
                .best
                .and_then(|h| s.size(h))
                .map(|z| {
                    let v = crate::report::table::fmt_sig(z.validation.median, 4);
                    format!(" (median validation RMSE {v})")
                })
                .unwrap_or_default();
            format!(
                "{}: chosen H = {} (within {:.0} % of the best), best H = {}{best}, paper H = {}",
                s.estimator,
                show(s.chosen),
                s.tolerance * 100.0,
                show(s.best),
                show(super::paper_hidden(&s.estimator)),
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_interpolate_between_order_statistics() {
        let v = [1.0, 2.0, 4.0, 8.0];
        assert_eq!(quantile(&v, 0.0), 1.0);
        assert_eq!(quantile(&v, 1.0), 8.0);
        assert_eq!(quantile(&v, 0.5), 3.0);
        assert_eq!(quantile(&[5.0], 0.25), 5.0);
        let s = Spread::of(&[3.0, f64::NAN, 1.0, 2.0]).unwrap();
        assert_eq!((s.min, s.median, s.max), (1.0, 2.0, 3.0));
        assert_eq!((s.q1, s.q3), (1.5, 2.5));
        assert!(Spread::of(&[f64::NAN]).is_none());
    }

    #[test]
    fn spread_is_ordered_and_invariant_under_permutation() {
        let v = [0.3, 9.0, 0.01, 4.0, 4.0, 2.5, 7.0];
        let s = Spread::of(&v).unwrap();
        assert!(s.min <= s.q1 && s.q1 <= s.median && s.median <= s.q3 && s.q3 <= s.max);
        let mut r = v;
        r.reverse();
        assert_eq!(Spread::of(&r).unwrap(), s);
    }

    #[test]
    fn the_rule_takes_the_smallest_size_within_tolerance() {
        let m = [(1, 10.0), (2, 5.0), (3, 1.04), (4, 1.0), (5, 1.01)];
        assert_eq!(choose_size(&m, 0.05), Some((4, 3)));
        assert_eq!(choose_size(&m, 0.0), Some((4, 4)));
        assert_eq!(choose_size(&m, 10.0), Some((4, 1)));
        assert_eq!(choose_size(&[(7, f64::NAN), (9, 2.0)], 0.05), Some((9, 9)));
        assert_eq!(choose_size(&[], 0.05), None);
    }

    #[test]
    fn the_chosen_size_never_exceeds_the_best_one() {
        // Property over a family of error curves: chosen <= best, and chosen is within tolerance.
        for shift in 0..20 {
            let m: Vec<(usize, f64)> = (1..=30)
                .map(|h| (h, 1.0 + ((h as f64 - shift as f64) / 7.0).powi(2)))
                .collect();
            let (best, chosen) = choose_size(&m, 0.05).unwrap();
            assert!(chosen <= best);
            let e = |h: usize| m.iter().find(|p| p.0 == h).unwrap().1;
            assert!(e(chosen) <= 1.05 * e(best));
        }
    }
}
