//! Hidden-size scans: train every (estimator, H, restart) as a batch, keep the results safe
//! from interruptions, split the work into shards and merge them, and condense the results into
//! the size each estimator needs.
//!
//! - [`plan`]: jobs, seeds, shards;
//! - [`table`]: the results table, its CSV and description files, merging;
//! - [`mod@run`]: the resumable runner over a batched [`run::ChunkTrainer`];
//! - [`session`]: a whole scan in one folder (open or resume, train, summarise), as the
//!   commands run it;
//! - [`store`]: file names in the output folder, open-or-resume, the summary CSV;
//! - [`train`]: the trainer over a gradient engine (one lock-step BFGS batch per chunk);
//! - [`summary`]: medians and spreads over restarts, and the size rule.

pub mod plan;
pub mod run;
pub mod session;
pub mod store;
pub mod summary;
pub mod table;
pub mod train;

/// Validation failures in a row that stop a scanned network, by default (`vestim scan` and
/// the scan of `vestim reproduce`). Lower than the estimators' (100,
/// [`crate::estimators::train::TrainConfig::new`]): a scan compares sizes over many networks,
/// where the time matters more than the last few percent of each network's validation error.
pub const DEFAULT_MAX_FAIL: usize = 20;

pub use plan::{job_seed, parse_hidden, Job, JobKey, PlanError, ScanPlan, Shard};
pub use run::{run, ChunkTrainer, RunError, RunOptions, RunReport, ScanProgress, TrainEvent};
pub use summary::{choose_size, summarise, EstimatorSummary, SizeSummary, Spread};
pub use table::{
    merge, read_part, JobOutcome, Part, ScanConfig, ScanRecord, ScanTable, TableError,
};

/// The paper's hidden size for an estimator name (`fz_rl` -> 19; Khaled et al., section 4),
/// from its variable's [`crate::estimators::spec::Variable::paper_hidden`]; `None` for names
/// outside the catalogue's families and for the sideslip, which the paper does not report.
pub fn paper_hidden(estimator: &str) -> Option<usize> {
    crate::estimators::spec::Variable::ALL
        .iter()
        .find(|v| {
            estimator == v.name()
                || estimator
                    .strip_prefix(v.name())
                    .is_some_and(|rest| rest.starts_with('_'))
        })
        .and_then(|v| v.paper_hidden())
}

#[cfg(test)]
mod tests {
    #[test]
    fn paper_sizes_follow_the_family_prefix() {
        assert_eq!(super::paper_hidden("fz_rl"), Some(19));
        assert_eq!(super::paper_hidden("fy"), Some(40));
        assert_eq!(super::paper_hidden("slip_fr"), Some(53));
        assert_eq!(super::paper_hidden("yaw_rate"), Some(37));
        assert_eq!(super::paper_hidden("beta"), None);
        assert_eq!(super::paper_hidden("fzx"), None);
    }
}
