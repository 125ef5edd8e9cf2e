//! An integrated estimator judged on test logs, tabulated and drawn one way for `vestim
//! evaluate` and `vestim reproduce`: the metric table as CSV, the compact summary, the paper's
//! figures beside vestim's, and each estimator's estimate-against-target figure.

use super::figures;
use crate::estimators::evaluate::{
    self, EvalOptions, EvalTable, EvaluateError, Evaluation, Method, PaperRow, Segment,
};
use crate::estimators::integrated::IntegratedModel;
use crate::estimators::reference::Reference;
use crate::fsio::{self, WriteError};
use crate::plot::PlotError;
use crate::report::table::{fmt_sig, Table};
use std::path::{Path, PathBuf};

use super::study::Run;

/// Table numbers: three significant digits.
pub fn num(v: f64) -> String {
    fmt_sig(v, 3)
}

/// A missing value as `-`, else [`num`].
pub fn opt(v: Option<f64>) -> String {
    v.map_or_else(|| "-".to_string(), num)
}

/// Every log's evaluation, and all their rows in one table.
#[derive(Debug, Clone)]
pub struct Evaluations {
    /// Every row of every log, in log order.
    pub table: EvalTable,
    /// Each log's label and evaluation.
    pub per_log: Vec<(String, Evaluation)>,
}

/// Evaluates `model` and the baselines of `reference` on each run.
pub fn evaluate_runs(
    model: &IntegratedModel,
    reference: &Reference,
    runs: &[Run],
    opts: &EvalOptions,
) -> Result<Evaluations, EvaluateError> {
    let per_log = runs
        .iter()
        .map(|r| {
            let e = evaluate::evaluate(model, reference, r.labelled(), opts)?;
            Ok((r.label.clone(), e))
        })
        .collect::<Result<Vec<_>, EvaluateError>>()?;
    let evals: Vec<&Evaluation> = per_log.iter().map(|(_, e)| e).collect();
    Ok(Evaluations {
        table: combined(&evals),
        per_log,
    })
}

/// Evaluates the models of several training seeds (`(seed, model)`, the same estimators) on
/// each run: each log's table is the medians over the seeds with their ranges
/// ([`EvalTable::over_seeds`]); its series are the first seed's, for the figures.
pub fn evaluate_runs_over_seeds(
    models: &[(u64, &IntegratedModel)],
    reference: &Reference,
    runs: &[Run],
    opts: &EvalOptions,
) -> Result<Evaluations, EvaluateError> {
    let each = models
        .iter()
        .map(|(s, m)| Ok((*s, evaluate_runs(m, reference, runs, opts)?)))
        .collect::<Result<Vec<_>, EvaluateError>>()?;
    let mut per_log = Vec::with_capacity(runs.len());
    for (i, run) in runs.iter().enumerate() {
        let tables: Vec<(u64, &EvalTable)> = each
            .iter()
            .map(|(s, e)| (*s, &e.per_log[i].1.table))
            .collect();
        let table = EvalTable::over_seeds(&tables)?;
        let series = each
            .first()
            .map(|(_, e)| e.per_log[i].1.series.clone())
            .unwrap_or_default();
        per_log.push((run.label.clone(), Evaluation { table, series }));
    }
    let evals: Vec<&Evaluation> = per_log.iter().map(|(_, e)| e).collect();
    Ok(Evaluations {
        table: combined(&evals),
        per_log,
    })
}

/// The rows of several evaluations in one table, in order.
pub fn combined(evals: &[&Evaluation]) -> EvalTable {
    EvalTable {
        rows: evals
            .iter()
            .flat_map(|e| e.table.rows.iter().cloned())
            .collect(),
    }
}

/// Every row with every metric at full precision (`evaluation.csv`).
pub fn metrics_table(table: &EvalTable) -> Table {
    let mut t = Table::new(EvalTable::headers());
    for row in table.cells() {
        t.push_row(row).expect("one cell per header");
    }
    t
}

/// Writes [`metrics_table`] as CSV to `path`.
pub fn write_metrics_csv(path: &Path, table: &EvalTable) -> Result<PathBuf, WriteError> {
    fsio::atomic_write_bytes(path, metrics_table(table).to_csv().as_bytes())?;
    Ok(path.to_path_buf())
}

/// The compact table of one segment: the main metrics of every row; over several seeds each
/// is the median with `[min-max]` beside it.
pub fn summary_table(table: &EvalTable, segment: Segment) -> Table {
    let mut t = Table::new([
        "manoeuvre",
        "estimator",
        "method",
        "n",
        "max %",
        "mean %",
        "total %",
        "RMSE",
        "unit",
        "within %",
    ]);
    for r in table.rows.iter().filter(|r| r.segment == segment) {
        let mut cells = vec![
            r.manoeuvre.clone(),
            r.estimator.clone(),
            r.method.name().to_string(),
        ];
        let spread = r.seeds.as_ref().filter(|s| s.seeds.len() > 1);
        let cell =
            |f: fn(&crate::metrics::Metrics) -> f64, m: &crate::metrics::Metrics| match spread {
                // A range of zero width (a baseline, the same for every seed) is not shown.
                Some(s) if f(&s.min) != f(&s.max) => {
                    format!("{} [{}-{}]", num(f(m)), num(f(&s.min)), num(f(&s.max)))
                }
                _ => num(f(m)),
            };
        match &r.metrics {
            Some(m) => cells.extend([
                m.n.to_string(),
                cell(|m| m.max_error_pct, m),
                cell(|m| m.mean_error_pct, m),
                cell(|m| m.total_error_pct, m),
                cell(|m| m.rmse, m),
                r.unit.clone(),
                cell(|m| m.within_pct, m),
            ]),
            None => cells.extend(["0", "", "", "", "", r.unit.as_str(), ""].map(String::from)),
        }
        t.push_row(cells).expect("ten cells");
    }
    t
}

/// The paper's figures beside vestim's.
pub fn paper_table(rows: &[PaperRow]) -> Table {
    let mut t = Table::new(PaperRow::HEADERS);
    for r in rows {
        t.push_row(r.cells(num)).expect("seven cells");
    }
    t
}

/// Writes `evaluation.csv`, `evaluation.json` (every row and the paper rows) and, when there
/// are paper rows, `paper.csv` into `out`; returns the paths written.
pub fn write_tables(
    out: &Path,
    table: &EvalTable,
    paper: &[PaperRow],
) -> Result<Vec<PathBuf>, WriteError> {
    let mut written = vec![write_metrics_csv(&out.join("evaluation.csv"), table)?];
    let json = serde_json::json!({ "rows": table.rows, "paper": paper });
    let path = out.join("evaluation.json");
    let text = serde_json::to_string_pretty(&json).expect("the rows serialise");
    fsio::atomic_write_bytes(&path, text.as_bytes())?;
    written.push(path);
    if !paper.is_empty() {
        let path = out.join("paper.csv");
        fsio::atomic_write_bytes(&path, paper_table(paper).to_csv().as_bytes())?;
        written.push(path);
    }
    Ok(written)
}

/// The legend of an estimator's physical baseline in `eval` (`baseline: eq. 1 ...`).
pub fn baseline_label(eval: &Evaluation, estimator: &str) -> Option<String> {
    eval.table
        .rows
        .iter()
        .find(|r| r.estimator == estimator && r.method == Method::Baseline)
        .map(|r| format!("baseline: {}", r.method_detail))
}

/// One figure per estimator of `eval`: target, network and baseline over time, as
/// `dir/ESTIMATOR.png` and `.svg`, with gaps where the estimator's filter drops samples;
/// `drawn` is called after each. Returns the paths written.
pub fn write_estimate_figures(
    eval: &Evaluation,
    dir: &Path,
    drawn: &mut dyn FnMut(),
) -> Result<Vec<PathBuf>, PlotError> {
    let manoeuvre = eval
        .table
        .rows
        .first()
        .map(|r| r.manoeuvre.clone())
        .unwrap_or_default();
    let mut written = Vec::new();
    for s in &eval.series {
        let baseline = baseline_label(eval, &s.estimator).unwrap_or_else(|| "baseline".to_string());
        let paths = figures::write_estimate(
            &dir.join(&s.estimator),
            &format!("{}: estimate vs target on {manoeuvre}", s.estimator),
            &format!("{} [{}]", s.estimator, s.unit),
            s,
            Some(&baseline),
            &[],
        )?;
        written.extend(paths);
        drawn();
    }
    Ok(written)
}

/// A folder name for a log label: its file stem, or the label itself, with every character
/// other than ASCII letters, digits, `-` and `_` replaced by `_`.
pub fn folder_name(label: &str) -> String {
    let stem = Path::new(label)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| label.to_string());
    stem.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folder_names_keep_the_stem_and_replace_odd_characters() {
        assert_eq!(folder_name("logs/run 1.csv"), "run_1");
        assert_eq!(folder_name("double_lane_change"), "double_lane_change");
    }
}
