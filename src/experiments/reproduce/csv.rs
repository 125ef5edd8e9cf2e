//! The CSV files of a reproduction's robustness stage (`evaluation.csv` is written by
//! [`crate::experiments::evaluation`], the scan's files by [`crate::experiments::scan`]).

use crate::experiments::robustness::{DegradationRow, SweepPoint};
use crate::fsio::{self, WriteError};
use crate::report::table::Table;
use std::path::{Path, PathBuf};

/// `robustness.csv`: per estimator and method, the nominal total error and the total error
/// under each of `tests`, at full precision (empty where there is none): the median over
/// seeds, with the smallest and largest per-seed value in the `_min` and `_max` columns.
pub(super) fn write_degradation(
    path: &Path,
    rows: &[DegradationRow],
    tests: &[String],
) -> Result<PathBuf, WriteError> {
    let mut headers = vec![
        "estimator".to_string(),
        "method".to_string(),
        "nominal_total_error_pct".to_string(),
        "nominal_total_error_pct_min".to_string(),
        "nominal_total_error_pct_max".to_string(),
    ];
    for t in tests {
        headers.push(format!("{t} total_error_pct"));
        headers.push(format!("{t} total_error_pct_min"));
        headers.push(format!("{t} total_error_pct_max"));
    }
    let mut t = Table::new(headers);
    let f = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
    for r in rows {
        let mut cells = vec![r.estimator.clone(), r.method.name().to_string()];
        let ranges = std::iter::once(r.nominal_range).chain(r.test_ranges.iter().copied());
        for (v, range) in std::iter::once(r.nominal)
            .chain(r.tests.iter().copied())
            .zip(ranges)
        {
            cells.push(f(v));
            cells.push(f(range.map(|x| x.0)));
            cells.push(f(range.map(|x| x.1)));
        }
        t.push_row(cells).expect("one cell per header");
    }
    fsio::atomic_write_bytes(path, t.to_csv().as_bytes())?;
    Ok(path.to_path_buf())
}

/// `noise-sweep.csv`: every point of the noise sweep, at full precision.
pub(super) fn write_sweep(path: &Path, points: &[SweepPoint]) -> Result<PathBuf, WriteError> {
    let mut t = Table::new([
        "noise",
        "level",
        "estimator",
        "method",
        "total_error_pct",
        "max_error_pct",
    ]);
    let f = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
    for p in points {
        t.push_row([
            p.kind.name().to_string(),
            p.level.to_string(),
            p.estimator.clone(),
            p.method.name().to_string(),
            f(p.total_error_pct),
            f(p.max_error_pct),
        ])
        .expect("six cells");
    }
    fsio::atomic_write_bytes(path, t.to_csv().as_bytes())?;
    Ok(path.to_path_buf())
}
