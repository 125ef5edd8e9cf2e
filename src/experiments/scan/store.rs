//! Where a scan keeps its files, and how a run finds the results of an earlier one.
//!
//! In the output folder `DIR`:
//!
//! | file | content |
//! |---|---|
//! | `scan.csv`, `scan.json` | results and description of an unsharded scan (or of a merge) |
//! | `scan.shard-I-of-N.csv`, `.json` | the same for shard `I/N`; shards may share one folder |
//! | `scan-summary.csv` | per estimator and `H`: median, quartiles and range over restarts |
//! | `scan-ESTIMATOR.png`, `.svg` | error against `H` (written by the CLI) |
//!
//! Every file is replaced atomically ([`crate::fsio`]).

use super::plan::Shard;
use super::summary::{EstimatorSummary, Spread};
use super::table::{fmt_f64, read_part, Part, ScanConfig, ScanTable, TableError};
use crate::fsio::{self, WriteError};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The results and description files of one scan or shard.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ScanFiles {
    /// Results table.
    pub csv: PathBuf,
    /// Description.
    pub json: PathBuf,
}

impl ScanFiles {
    /// The files of `shard` in `dir`.
    pub fn new(dir: &Path, shard: Shard) -> Self {
        let stem = if shard.is_whole() {
            "scan".to_string()
        } else {
            format!("scan.shard-{}-of-{}", shard.index, shard.count)
        };
        Self {
            csv: dir.join(format!("{stem}.csv")),
            json: dir.join(format!("{stem}.json")),
        }
    }
}

/// How [`open`] found the folder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Opened {
    /// No earlier results: a new scan.
    Fresh,
    /// Earlier results of the same scan, with this many finished jobs.
    Resumed(usize),
}

/// Opens the results of `config` in `dir`: resumes them when the folder holds an earlier run of
/// the same scan and shard, starts afresh when it holds none, and refuses a folder that holds a
/// different scan (so numbers of different settings are never mixed). The description is
/// (re)written, so even an empty run leaves a resumable folder.
pub fn open(dir: &Path, config: &ScanConfig) -> Result<(ScanTable, Opened), TableError> {
    check_resumable(dir, config.shard)?;
    let files = ScanFiles::new(dir, config.shard);
    let (table, how) = if files.json.exists() {
        let old = ScanConfig::read(&files.json)?;
        if let Some(why) = old.incompatibility(config) {
            return Err(TableError::Incompatible {
                a: files.json.clone(),
                b: PathBuf::from("this run's options"),
                why,
            });
        }
        if files.csv.exists() {
            let t = ScanTable::read_csv(&files.csv, &config.plan)?;
            let n = t.len();
            (t, Opened::Resumed(n))
        } else {
            (ScanTable::new(config.plan.clone()), Opened::Resumed(0))
        }
    } else {
        (ScanTable::new(config.plan.clone()), Opened::Fresh)
    };
    config.write(&files.json)?;
    Ok((table, how))
}

/// Refuses a folder whose results of `shard` have lost their description: they cannot be
/// checked against a run, so they are neither extended nor overwritten.
pub fn check_resumable(dir: &Path, shard: Shard) -> Result<(), TableError> {
    let files = ScanFiles::new(dir, shard);
    if files.csv.exists() && !files.json.exists() {
        // Results without their description cannot be checked against this run: never
        // overwrite or extend them blindly.
        return Err(TableError::Incompatible {
            a: files.csv.clone(),
            b: PathBuf::from("this run's options"),
            why: format!(
                "{} is missing, so the results' settings are unknown; restore it, or move {} away (or pick another --out) to start afresh",
                files.json.display(),
                files.csv.display()
            ),
        });
    }
    Ok(())
}

/// The setting under which a scan description records the engine that trained it.
pub const ENGINE_SETTING: &str = "engine";

/// The part of an engine's name that changes its numbers: `cpu (2 threads, avx2)` gives
/// `cpu (avx2)` (the thread count does not change results), a GPU engine its adapter, and a
/// fallback wrapper the engine it starts on.
pub fn engine_identity(name: &str) -> String {
    let name = name
        .split(" (falls back to the CPU")
        .next()
        .unwrap_or(name)
        .trim();
    if let Some(rest) = name.strip_prefix("cpu (") {
        let parts: Vec<&str> = rest
            .trim_end_matches(')')
            .split(", ")
            .filter(|p| !p.ends_with("thread") && !p.ends_with("threads"))
            .collect();
        return format!("cpu ({})", parts.join(", "));
    }
    name.to_string()
}

/// The shard results files (`scan.shard-*-of-*.csv`) in `dir`, sorted by shard index.
pub fn find_shards(dir: &Path) -> Result<Vec<PathBuf>, TableError> {
    let entries = std::fs::read_dir(dir).map_err(|source| TableError::Read {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut found: Vec<(usize, usize, PathBuf)> = Vec::new();
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(rest) = name
            .strip_prefix("scan.shard-")
            .and_then(|r| r.strip_suffix(".csv"))
        else {
            continue;
        };
        if let Some((i, n)) = rest.split_once("-of-") {
            if let (Ok(i), Ok(n)) = (i.parse(), n.parse()) {
                found.push((n, i, e.path()));
            }
        }
    }
    found.sort();
    Ok(found.into_iter().map(|(_, _, p)| p).collect())
}

/// Reads the given results files (each with its `.json` beside it) for [`super::merge`].
pub fn read_parts(paths: &[PathBuf]) -> Result<Vec<Part>, TableError> {
    paths.iter().map(|p| read_part(p)).collect()
}

/// The columns of `scan-summary.csv`.
pub const SUMMARY_COLUMNS: &str = "estimator,hidden,runs,train_median,train_q1,train_q3,train_min,train_max,validation_median,validation_q1,validation_q3,validation_min,validation_max,test_median,test_q1,test_q3,test_min,test_max,chosen,paper";

/// Writes the per-size summary as CSV text: one row per estimator and `H`; `chosen` and
/// `paper` are 1 on the row of the chosen size and of the paper's size.
pub fn write_summary(
    w: &mut dyn Write,
    summaries: &[EstimatorSummary],
    paper: &dyn Fn(&str) -> Option<usize>,
) -> std::io::Result<()> {
    writeln!(w, "{SUMMARY_COLUMNS}")?;
    let spread = |s: Option<&Spread>| match s {
        Some(s) => [s.median, s.q1, s.q3, s.min, s.max].map(fmt_f64).join(","),
        None => ",,,,".to_string(),
    };
    for e in summaries {
        let p = paper(&e.estimator);
        for s in &e.sizes {
            writeln!(
                w,
                "{},{},{},{},{},{},{},{}",
                e.estimator,
                s.hidden,
                s.runs,
                spread(Some(&s.train)),
                spread(Some(&s.validation)),
                spread(s.test.as_ref()),
                u8::from(e.chosen == Some(s.hidden)),
                u8::from(p == Some(s.hidden)),
            )?;
        }
    }
    Ok(())
}

/// Writes `scan-summary.csv` in `dir` atomically and returns its path.
pub fn save_summary(
    dir: &Path,
    summaries: &[EstimatorSummary],
    paper: &dyn Fn(&str) -> Option<usize>,
) -> Result<PathBuf, WriteError> {
    let path = dir.join("scan-summary.csv");
    fsio::atomic_write(&path, |w| write_summary(w, summaries, paper))?;
    Ok(path)
}

/// Why a scan's summary or plots could not be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// A file could not be written.
    #[error(transparent)]
    Write(#[from] WriteError),
    /// A plot could not be drawn.
    #[error("plot of estimator {estimator}: {source}")]
    Plot {
        /// Whose plot.
        estimator: String,
        /// Why.
        #[source]
        source: crate::plot::PlotError,
    },
}

/// The scan figure of one estimator: training and validation error against `H` (median and
/// range over restarts), marking the chosen size and the paper's.
pub fn scan_figure(
    config: &ScanConfig,
    table: &ScanTable,
    summary: &EstimatorSummary,
) -> crate::plot::Scan {
    let points: Vec<crate::plot::ScanPoint> = summary
        .sizes
        .iter()
        .map(|s| {
            let rows: Vec<_> = table
                .records()
                .filter(|r| r.key.estimator == summary.estimator && r.key.hidden == s.hidden)
                .collect();
            crate::plot::ScanPoint {
                hidden: s.hidden,
                train: rows.iter().map(|r| r.outcome.train_error).collect(),
                validation: rows.iter().map(|r| r.outcome.validation_error).collect(),
            }
        })
        .collect();
    // A logarithmic axis only pays when the errors span two decades: plotters labels a log
    // axis at powers of ten, so a narrower range would show one tick label or none.
    let (lo, hi) = points_values(&points).fold((f64::INFINITY, 0.0f64), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    let log_y = lo > 0.0 && hi / lo > 100.0;
    crate::plot::Scan {
        title: format!(
            "Hidden-size scan of {}: {} restarts per size (chosen H = {})",
            summary.estimator,
            config.plan.restarts,
            summary
                .chosen
                .map_or_else(|| "none".to_string(), |h| h.to_string())
        ),
        y_label: error_label(config, &summary.estimator),
        points,
        chosen: summary.chosen,
        paper: super::paper_hidden(&summary.estimator),
        log_y,
    }
}

/// Every finite error of a scan figure's points.
fn points_values(points: &[crate::plot::ScanPoint]) -> impl Iterator<Item = f64> + '_ {
    points
        .iter()
        .flat_map(|p| p.train.iter().chain(&p.validation).copied())
        .filter(|v| v.is_finite())
}

/// The y-axis label of an estimator's errors: the metric with the estimator's unit from the
/// description's `unit:NAME` setting (e.g. `RMSE [N]`).
pub fn error_label(config: &ScanConfig, estimator: &str) -> String {
    match config.settings.get(&format!("unit:{estimator}")) {
        Some(u) if !u.is_empty() => format!("{} [{u}]", config.error_metric),
        _ => config.error_metric.clone(),
    }
}

/// Writes what a finished (or merged) scan says: `scan-summary.csv` and, per estimator with
/// results, `scan-ESTIMATOR.png` and `.svg`; returns the summaries and the paths written. The
/// paper's sizes come from [`super::paper_hidden`].
pub fn write_outputs(
    dir: &Path,
    config: &ScanConfig,
    table: &ScanTable,
    tolerance: f64,
) -> Result<(Vec<EstimatorSummary>, Vec<PathBuf>), OutputError> {
    let summaries = super::summary::summarise(table, tolerance);
    let mut written = vec![save_summary(dir, &summaries, &super::paper_hidden)?];
    for s in summaries.iter().filter(|s| !s.sizes.is_empty()) {
        let fig = crate::plot::Figure::Scan(scan_figure(config, table, s));
        let stem = dir.join(format!("scan-{}", s.estimator));
        let paths =
            crate::plot::write_png_and_svg(&fig, &stem).map_err(|source| OutputError::Plot {
                estimator: s.estimator.clone(),
                source,
            })?;
        written.extend(paths);
    }
    Ok((summaries, written))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiments::scan::plan::ScanPlan;
    use crate::experiments::scan::summary::summarise;
    use crate::experiments::scan::table::{JobOutcome, ScanRecord};
    use std::collections::BTreeMap;

    fn scratch(name: &str) -> PathBuf {
        let d =
            std::env::temp_dir().join(format!("vestim-scan-store-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn config(shard: Shard, epochs: &str) -> ScanConfig {
        let plan = ScanPlan::new(vec!["fz_rl".into()], vec![1, 2, 19], 2, 3).unwrap();
        let mut s = BTreeMap::new();
        s.insert("epochs".to_string(), epochs.to_string());
        ScanConfig::new(plan, shard, "RMSE [N]", s)
    }

    #[test]
    fn open_starts_resumes_and_refuses_another_scan() {
        let dir = scratch("open");
        let c = config(Shard::WHOLE, "100");
        let (mut t, how) = open(&dir, &c).unwrap();
        assert_eq!(how, Opened::Fresh);
        assert!(ScanFiles::new(&dir, Shard::WHOLE).json.exists());
        let j = c.plan.jobs()[2].clone();
        t.insert(ScanRecord {
            key: j.key,
            seed: j.seed,
            parameters: 9,
            outcome: JobOutcome {
                train_error: 1.0,
                validation_error: 2.0,
                test_error: None,
                epochs: 3,
                stop_reason: "epochs".into(),
            },
        })
        .unwrap();
        t.write_csv(&ScanFiles::new(&dir, Shard::WHOLE).csv)
            .unwrap();
        let (back, how) = open(&dir, &c).unwrap();
        assert_eq!(how, Opened::Resumed(1));
        assert_eq!(back, t);
        let e = open(&dir, &config(Shard::WHOLE, "200"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("setting epochs") && e.contains("fresh --out"),
            "{e}"
        );
        // A shard in the same folder is a separate file set.
        let (s, how) = open(&dir, &config(Shard::new(2, 3).unwrap(), "100")).unwrap();
        assert_eq!((s.len(), how), (0, Opened::Fresh));
    }

    #[test]
    fn shards_are_found_in_index_order() {
        let dir = scratch("find");
        for name in [
            "scan.shard-10-of-12.csv",
            "scan.shard-2-of-12.csv",
            "scan.csv",
            "x.csv",
        ] {
            std::fs::write(dir.join(name), "").unwrap();
        }
        let found: Vec<String> = find_shards(&dir)
            .unwrap()
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(found, ["scan.shard-2-of-12.csv", "scan.shard-10-of-12.csv"]);
    }

    #[test]
    fn the_summary_marks_the_chosen_and_the_paper_size() {
        let c = config(Shard::WHOLE, "1");
        let mut t = ScanTable::new(c.plan.clone());
        for j in c.plan.jobs() {
            let v = 1.0 / j.key.hidden as f64 + j.key.restart as f64 * 0.01;
            t.insert(ScanRecord {
                key: j.key.clone(),
                seed: j.seed,
                parameters: 1,
                outcome: JobOutcome {
                    train_error: v,
                    validation_error: v,
                    test_error: Some(v),
                    epochs: 1,
                    stop_reason: "x".into(),
                },
            })
            .unwrap();
        }
        let s = summarise(&t, 0.05);
        let mut out = Vec::new();
        write_summary(&mut out, &s, &|_| Some(19)).unwrap();
        let text = String::from_utf8(out).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 4);
        let cols = SUMMARY_COLUMNS.split(',').count();
        assert!(lines.iter().all(|l| l.split(',').count() == cols));
        assert!(
            lines[3].starts_with("fz_rl,19,2,") && lines[3].ends_with(",1,1"),
            "{text}"
        );
        assert!(lines[1].ends_with(",0,0"), "{text}");
    }

    #[test]
    fn outputs_are_a_summary_and_a_png_and_svg_per_estimator() {
        let dir = scratch("outputs");
        let plan = ScanPlan::new(
            vec!["fz_rl".into(), "beta".into()],
            (1..=30).collect(),
            3,
            1,
        )
        .unwrap();
        let mut settings = BTreeMap::new();
        settings.insert("unit:fz_rl".to_string(), "N".to_string());
        let c = ScanConfig::new(plan.clone(), Shard::WHOLE, "RMSE", settings);
        assert_eq!(error_label(&c, "fz_rl"), "RMSE [N]");
        assert_eq!(error_label(&c, "beta"), "RMSE");
        let mut t = ScanTable::new(plan.clone());
        for j in plan.jobs() {
            let h = j.key.hidden as f64;
            let wobble = (j.seed % 100) as f64 / 400.0;
            let train = 100.0 / h + 5.0 + wobble;
            t.insert(ScanRecord {
                key: j.key.clone(),
                seed: j.seed,
                parameters: 4 * j.key.hidden + 1,
                outcome: JobOutcome {
                    train_error: train,
                    validation_error: train * (1.05 + 0.002 * h),
                    test_error: None,
                    epochs: 10,
                    stop_reason: "x".into(),
                },
            })
            .unwrap();
        }
        let (summaries, written) = write_outputs(&dir, &c, &t, 0.05).unwrap();
        assert_eq!(summaries.len(), 2);
        let names: Vec<String> = written
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            names,
            [
                "scan-summary.csv",
                "scan-fz_rl.png",
                "scan-fz_rl.svg",
                "scan-beta.png",
                "scan-beta.svg"
            ]
        );
        let png = std::fs::read(dir.join("scan-fz_rl.png")).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        let svg = std::fs::read_to_string(dir.join("scan-beta.svg")).unwrap();
        assert!(svg.contains("<svg"));
    }
}
