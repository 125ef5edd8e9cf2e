//! `vestim scan`: train every (estimator, H, restart) of a hidden-size scan as one batch,
//! resumable and shardable.

use vestim::experiments::scan::{paper_hidden, EstimatorSummary};

/// Prints one line per estimator: the chosen size, the best one, the paper's.
pub fn print_summary(summaries: &[EstimatorSummary]) {
    for s in summaries {
        let show = |h: Option<usize>| h.map_or_else(|| "-".to_string(), |h| h.to_string());
        let best = s
            .best
            .and_then(|h| s.size(h))
            .map(|z| format!(" (median validation error {:.4e})", z.validation.median))
            .unwrap_or_default();
        println!(
            "{}: chosen H = {} (within {:.0} % of the best), best H = {}{best}, paper H = {}",
            s.estimator,
            show(s.chosen),
            s.tolerance * 100.0,
            show(s.best),
            show(paper_hidden(&s.estimator)),
        );
    }
}
