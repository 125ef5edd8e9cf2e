//! Scan results: one row per trained network, kept in the plan's canonical order, written and
//! read as CSV, merged from shards.
//!
//! A results file always comes with its description (`*.json`, a [`ScanConfig`]): the plan, the
//! shard, the error metric and the training settings. Resume and merge refuse files whose
//! description does not match, so numbers made under different settings are never mixed.
//!
//! Every file is written through [`crate::fsio::atomic_write`]: an interrupted scan leaves the
//! previous complete table, never a torn one. Floats are written in Rust's shortest
//! round-trip form, so reading a table back gives bit-identical numbers.

use super::plan::{Job, JobKey, ScanPlan, Shard};
use crate::fsio::{self, WriteError};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::io::Write;
use std::path::{Path, PathBuf};

/// What training one network produced.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobOutcome {
    /// Error on the training samples, in the metric named by [`ScanConfig::error_metric`].
    pub train_error: f64,
    /// Error on the validation split (early stopping's data).
    pub validation_error: f64,
    /// Error on the test data, when the scan has test data.
    pub test_error: Option<f64>,
    /// Optimiser iterations (epochs) run.
    pub epochs: usize,
    /// Why training stopped (e.g. `max_fail`, `min_grad`, `epochs`).
    pub stop_reason: String,
}

/// One row of a scan table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScanRecord {
    /// Which network.
    pub key: JobKey,
    /// Its seed (see [`super::plan::job_seed`]).
    pub seed: u64,
    /// Its parameter count `H (I + 2) + 1`.
    pub parameters: usize,
    /// What training gave.
    pub outcome: JobOutcome,
}

/// The description stored next to a results table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScanConfig {
    /// Always [`ScanConfig::FORMAT`].
    pub format: String,
    /// File format version, [`ScanConfig::VERSION`].
    pub version: u32,
    /// What is scanned.
    pub plan: ScanPlan,
    /// Which part of the plan this file holds.
    pub shard: Shard,
    /// What the error columns measure, e.g. `RMSE`; each estimator's unit is the setting
    /// `unit:NAME` (see [`super::store::error_label`]).
    pub error_metric: String,
    /// Everything else that changes the numbers: training settings, data fingerprints.
    pub settings: BTreeMap<String, String>,
}

impl ScanConfig {
    /// Format tag.
    pub const FORMAT: &'static str = "vestim-scan";
    /// Current version.
    pub const VERSION: u32 = 1;

    /// A description of the current format.
    pub fn new(
        plan: ScanPlan,
        shard: Shard,
        error_metric: impl Into<String>,
        settings: BTreeMap<String, String>,
    ) -> Self {
        Self {
            format: Self::FORMAT.into(),
            version: Self::VERSION,
            plan,
            shard,
            error_metric: error_metric.into(),
            settings,
        }
    }

    /// The first difference that makes results under `self` and `other` incomparable (the
    /// shard aside), or `None` when they may be combined.
    pub fn incompatibility(&self, other: &ScanConfig) -> Option<String> {
        if self.plan.estimators != other.plan.estimators {
            return Some(format!(
                "estimators {:?} vs {:?}",
                self.plan.estimators, other.plan.estimators
            ));
        }
        if self.plan.hidden != other.plan.hidden {
            return Some(format!(
                "hidden sizes {} vs {}",
                compact(&self.plan.hidden),
                compact(&other.plan.hidden)
            ));
        }
        if self.plan.restarts != other.plan.restarts {
            return Some(format!(
                "restarts {} vs {}",
                self.plan.restarts, other.plan.restarts
            ));
        }
        if self.plan.seed != other.plan.seed {
            return Some(format!("seed {} vs {}", self.plan.seed, other.plan.seed));
        }
        if self.error_metric != other.error_metric {
            return Some(format!(
                "error metric {:?} vs {:?}",
                self.error_metric, other.error_metric
            ));
        }
        let keys: BTreeSet<&String> = self.settings.keys().chain(other.settings.keys()).collect();
        for k in keys {
            let (a, b) = (self.settings.get(k), other.settings.get(k));
            if a != b {
                let show =
                    |v: Option<&String>| v.map_or("not recorded".to_string(), |v| format!("`{v}`"));
                let why = if k == "engine" {
                    " (engines round differently, so their numbers are not comparable; run every part on one engine with --backend)"
                } else {
                    ""
                };
                return Some(format!("setting {k}: {} vs {}{why}", show(a), show(b)));
            }
        }
        None
    }

    /// Reads a description written by [`ScanConfig::write`].
    pub fn read(path: &Path) -> Result<Self, TableError> {
        let text = std::fs::read_to_string(path).map_err(|source| TableError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let cfg: ScanConfig = serde_json::from_str(&text).map_err(|e| TableError::Config {
            path: path.to_path_buf(),
            why: format!("line {}, column {}: {e}", e.line(), e.column()),
        })?;
        if cfg.format != Self::FORMAT || cfg.version != Self::VERSION {
            return Err(TableError::Config {
                path: path.to_path_buf(),
                why: format!(
                    "format {:?} version {} is not {:?} version {}; re-run the scan with this vestim",
                    cfg.format,
                    cfg.version,
                    Self::FORMAT,
                    Self::VERSION
                ),
            });
        }
        // Re-validate the plan: a hand-edited file must not smuggle in an impossible one.
        ScanPlan::new(
            cfg.plan.estimators.clone(),
            cfg.plan.hidden.clone(),
            cfg.plan.restarts,
            cfg.plan.seed,
        )
        .map_err(|e| TableError::Config {
            path: path.to_path_buf(),
            why: e.to_string(),
        })?;
        Shard::new(cfg.shard.index, cfg.shard.count).map_err(|e| TableError::Config {
            path: path.to_path_buf(),
            why: e.to_string(),
        })?;
        Ok(cfg)
    }

    /// Writes the description as pretty JSON, atomically.
    pub fn write(&self, path: &Path) -> Result<(), WriteError> {
        let text = serde_json::to_string_pretty(self).expect("a ScanConfig always serialises");
        fsio::atomic_write(path, |w| writeln!(w, "{text}"))
    }
}

/// `[1, 2, 3, 7]` as `1..3,7`.
pub(crate) fn compact(hidden: &[usize]) -> String {
    let mut parts = Vec::new();
    let mut k = 0;
    while k < hidden.len() {
        let mut j = k;
        while j + 1 < hidden.len() && hidden[j + 1] == hidden[j] + 1 {
            j += 1;
        }
        parts.push(if j > k {
            format!("{}..{}", hidden[k], hidden[j])
        } else {
            hidden[k].to_string()
        });
        k = j + 1;
    }
    parts.join(",")
}

/// A results file that cannot be read, written or combined.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// The file could not be written.
    #[error(transparent)]
    Write(#[from] WriteError),
    /// Malformed CSV.
    #[error("{path}, line {line}: {why}")]
    Csv {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// What is wrong.
        why: String,
    },
    /// A header that is not the scan table's.
    #[error("{path}, line 1: the header is {got:?}, expected {expected:?}; is this a vestim scan table?")]
    Header {
        /// The file.
        path: PathBuf,
        /// The columns found.
        got: String,
        /// The columns expected.
        expected: String,
    },
    /// A field that does not parse.
    #[error("{path}, line {line}, column {column}: {value:?} is not {expected}")]
    Field {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// Column name.
        column: &'static str,
        /// The text found.
        value: String,
        /// What it should be.
        expected: &'static str,
    },
    /// A row whose job is not in the plan, or whose seed is not the plan's.
    #[error("{path}, line {line}: {why}")]
    Foreign {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// What does not match.
        why: String,
    },
    /// A malformed or foreign description file.
    #[error("{path}: {why}")]
    Config {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        why: String,
    },
    /// Two descriptions that may not be combined.
    #[error("{a} and {b} describe different scans ({why}); resume or merge only results of the same scan, or pick a fresh --out folder")]
    Incompatible {
        /// One file.
        a: PathBuf,
        /// The other.
        b: PathBuf,
        /// The first difference.
        why: String,
    },
    /// Two files disagree on one job.
    #[error("{key} has different results in {a} and {b}; they were not made by the same scan")]
    Conflict {
        /// The job.
        key: JobKey,
        /// One file.
        a: PathBuf,
        /// The other.
        b: PathBuf,
    },
    /// A record added to a table of another plan.
    #[error("{0} is not part of this scan's plan")]
    NotInPlan(JobKey),
}

/// The columns of a scan table, in order.
pub const COLUMNS: [&str; 10] = [
    "estimator",
    "hidden",
    "restart",
    "seed",
    "parameters",
    "train_error",
    "validation_error",
    "test_error",
    "epochs",
    "stop_reason",
];

/// Finished jobs of one plan, indexed by canonical position.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanTable {
    plan: ScanPlan,
    rows: BTreeMap<usize, ScanRecord>,
}

impl ScanTable {
    /// An empty table for `plan`.
    pub fn new(plan: ScanPlan) -> Self {
        Self {
            plan,
            rows: BTreeMap::new(),
        }
    }

    /// The plan.
    pub fn plan(&self) -> &ScanPlan {
        &self.plan
    }

    /// Number of finished jobs.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether nothing is finished.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// Rows in canonical order.
    pub fn records(&self) -> impl Iterator<Item = &ScanRecord> {
        self.rows.values()
    }

    /// Whether `job` is finished.
    pub fn contains(&self, job: &Job) -> bool {
        self.rows.contains_key(&job.position)
    }

    /// The record of `key`, if finished.
    pub fn get(&self, key: &JobKey) -> Option<&ScanRecord> {
        self.plan.position(key).and_then(|p| self.rows.get(&p))
    }

    /// Adds (or replaces) a finished job; refuses a key outside the plan or a wrong seed.
    pub fn insert(&mut self, record: ScanRecord) -> Result<(), TableError> {
        let pos = self
            .plan
            .position(&record.key)
            .ok_or_else(|| TableError::NotInPlan(record.key.clone()))?;
        self.rows.insert(pos, record);
        Ok(())
    }

    /// The plan's jobs of `shard` that are not finished, in canonical order.
    pub fn pending(&self, shard: Shard) -> Vec<Job> {
        self.plan
            .shard_jobs(shard)
            .into_iter()
            .filter(|j| !self.contains(j))
            .collect()
    }

    /// Jobs of the whole plan without a result.
    pub fn missing(&self) -> Vec<JobKey> {
        self.pending(Shard::WHOLE)
            .into_iter()
            .map(|j| j.key)
            .collect()
    }

    /// Writes the table as CSV, atomically.
    pub fn write_csv(&self, path: &Path) -> Result<(), WriteError> {
        fsio::atomic_write(path, |w| self.write_to(w))
    }

    /// Writes the CSV text to `w`.
    pub fn write_to(&self, w: &mut dyn Write) -> std::io::Result<()> {
        writeln!(w, "{}", COLUMNS.join(","))?;
        for r in self.rows.values() {
            let o = &r.outcome;
            let test = o.test_error.map(fmt_f64).unwrap_or_default();
            writeln!(
                w,
                "{},{},{},{},{},{},{},{},{},{}",
                r.key.estimator,
                r.key.hidden,
                r.key.restart,
                r.seed,
                r.parameters,
                fmt_f64(o.train_error),
                fmt_f64(o.validation_error),
                test,
                o.epochs,
                csv_field(&o.stop_reason)
            )?;
        }
        Ok(())
    }

    /// Reads a table written by [`ScanTable::write_csv`] for `plan`; every row must be a job of
    /// the plan with the plan's seed.
    pub fn read_csv(path: &Path, plan: &ScanPlan) -> Result<Self, TableError> {
        let file = std::fs::File::open(path).map_err(|source| TableError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(true)
            .flexible(false)
            .from_reader(std::io::BufReader::new(file));
        let p = || path.to_path_buf();
        let csv_err = |e: csv::Error| TableError::Csv {
            path: p(),
            line: e.position().map_or(0, |pos| pos.line()),
            why: e.to_string(),
        };
        let header = rdr.headers().map_err(csv_err)?.clone();
        if header.iter().ne(COLUMNS.iter().copied()) {
            return Err(TableError::Header {
                path: p(),
                got: header.iter().collect::<Vec<_>>().join(","),
                expected: COLUMNS.join(","),
            });
        }
        let mut table = Self::new(plan.clone());
        for rec in rdr.records() {
            let rec = rec.map_err(csv_err)?;
            let line = rec.position().map_or(0, |pos| pos.line());
            let field = |k: usize| rec.get(k).unwrap_or("");
            let bad = |k: usize, expected: &'static str| TableError::Field {
                path: p(),
                line,
                column: COLUMNS[k],
                value: field(k).to_string(),
                expected,
            };
            let uint = |k: usize| {
                field(k)
                    .parse::<usize>()
                    .map_err(|_| bad(k, "a whole number"))
            };
            let float = |k: usize| {
                field(k)
                    .parse::<f64>()
                    .ok()
                    .filter(|v| !v.is_nan())
                    .ok_or_else(|| bad(k, "a number"))
            };
            let key = JobKey {
                estimator: field(0).to_string(),
                hidden: uint(1)?,
                restart: uint(2)?,
            };
            let seed = field(3)
                .parse::<u64>()
                .map_err(|_| bad(3, "a 64-bit seed"))?;
            let test_error = if field(7).is_empty() {
                None
            } else {
                Some(float(7)?)
            };
            let record = ScanRecord {
                seed,
                parameters: uint(4)?,
                outcome: JobOutcome {
                    train_error: float(5)?,
                    validation_error: float(6)?,
                    test_error,
                    epochs: uint(8)?,
                    stop_reason: field(9).to_string(),
                },
                key,
            };
            let Some(pos) = plan.position(&record.key) else {
                return Err(TableError::Foreign {
                    path: p(),
                    line,
                    why: format!("{} is not part of the scan's plan", record.key),
                });
            };
            let expected = plan.jobs()[pos].seed;
            if record.seed != expected {
                return Err(TableError::Foreign {
                    path: p(),
                    line,
                    why: format!(
                        "{} has seed {}, but the plan's base seed {} gives {expected}",
                        record.key, record.seed, plan.seed
                    ),
                });
            }
            if table.rows.insert(pos, record).is_some() {
                return Err(TableError::Foreign {
                    path: p(),
                    line,
                    why: format!("{} appears twice", plan.jobs()[pos].key),
                });
            }
        }
        Ok(table)
    }
}

/// One results file to merge: its description, its table and where it came from.
#[derive(Debug, Clone)]
pub struct Part {
    /// Where the table was read from (for messages).
    pub path: PathBuf,
    /// Its description.
    pub config: ScanConfig,
    /// Its rows.
    pub table: ScanTable,
}

/// Reads a results table and its description (`name.csv` with `name.json` beside it).
pub fn read_part(csv_path: &Path) -> Result<Part, TableError> {
    let json = csv_path.with_extension("json");
    let config = ScanConfig::read(&json)?;
    let table = ScanTable::read_csv(csv_path, &config.plan)?;
    Ok(Part {
        path: csv_path.to_path_buf(),
        config,
        table,
    })
}

/// Combines results of the same scan (shards, or partial runs) into one table over the whole
/// plan. Descriptions must agree (see [`ScanConfig::incompatibility`]); a job present in two
/// parts must have identical results there. The merged description has shard 1/1.
pub fn merge(parts: &[Part]) -> Result<(ScanConfig, ScanTable), TableError> {
    let first = parts.first().ok_or_else(|| TableError::Config {
        path: PathBuf::from("(none)"),
        why: "no results files to merge".into(),
    })?;
    let mut config = first.config.clone();
    config.shard = Shard::WHOLE;
    let mut table = ScanTable::new(config.plan.clone());
    let mut origin: BTreeMap<usize, &Path> = BTreeMap::new();
    for part in parts {
        if let Some(why) = first.config.incompatibility(&part.config) {
            return Err(TableError::Incompatible {
                a: first.path.clone(),
                b: part.path.clone(),
                why,
            });
        }
        for (&pos, rec) in &part.table.rows {
            match table.rows.get(&pos) {
                Some(old) if old != rec => {
                    return Err(TableError::Conflict {
                        key: rec.key.clone(),
                        a: origin[&pos].to_path_buf(),
                        b: part.path.clone(),
                    })
                }
                Some(_) => {}
                None => {
                    table.rows.insert(pos, rec.clone());
                    origin.insert(pos, &part.path);
                }
            }
        }
    }
    Ok((config, table))
}

/// Shortest round-trip text of `v` (`{:e}` keeps tiny and huge values short).
pub(crate) fn fmt_f64(v: f64) -> String {
    if v == 0.0 || (1e-4..1e6).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// Quotes a CSV field when it needs it.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan() -> ScanPlan {
        ScanPlan::new(vec!["a".into(), "b_2".into()], vec![1, 3, 4], 2, 9).unwrap()
    }

    fn record(job: &Job, v: f64) -> ScanRecord {
        ScanRecord {
            key: job.key.clone(),
            seed: job.seed,
            parameters: job.key.hidden * 4 + 1,
            outcome: JobOutcome {
                train_error: v,
                validation_error: v * 1.5e-7,
                test_error: (job.key.restart == 0).then_some(v * 3e9),
                epochs: job.key.hidden * 10,
                stop_reason: "max_fail, \"validation\"".into(),
            },
        }
    }

    fn scratch(name: &str) -> PathBuf {
        let d =
            std::env::temp_dir().join(format!("vestim-scan-table-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn csv_round_trips_bit_for_bit() {
        let p = plan();
        let mut t = ScanTable::new(p.clone());
        for (k, j) in p.jobs().iter().enumerate().filter(|(k, _)| k % 3 != 1) {
            t.insert(record(j, 0.1 + k as f64 / 7.0)).unwrap();
        }
        let dir = scratch("roundtrip");
        let path = dir.join("scan.csv");
        t.write_csv(&path).unwrap();
        let back = ScanTable::read_csv(&path, &p).unwrap();
        assert_eq!(back, t);
    }

    #[test]
    fn rows_come_out_in_canonical_order_whatever_the_insertion_order() {
        let p = plan();
        let (mut fwd, mut rev) = (ScanTable::new(p.clone()), ScanTable::new(p.clone()));
        for j in p.jobs() {
            fwd.insert(record(&j, j.position as f64)).unwrap();
        }
        for j in p.jobs().iter().rev() {
            rev.insert(record(j, j.position as f64)).unwrap();
        }
        let (mut a, mut b) = (Vec::new(), Vec::new());
        fwd.write_to(&mut a).unwrap();
        rev.write_to(&mut b).unwrap();
        assert_eq!(a, b);
        let positions: Vec<usize> = fwd.records().map(|r| p.position(&r.key).unwrap()).collect();
        assert!(positions.windows(2).all(|w| w[0] < w[1]));
    }

    #[test]
    fn foreign_rows_and_bad_fields_are_reported_with_their_line() {
        let p = plan();
        let dir = scratch("bad");
        let path = dir.join("scan.csv");
        let header = COLUMNS.join(",");
        let seed = p.jobs()[0].seed;
        let cases = [
            (
                format!("{header}\na,1,0,{seed},5,0.1,0.2,,3,x\na,2,0,1,5,0.1,0.2,,3,x\n"),
                "line 3",
            ),
            (
                format!("{header}\na,1,0,{},5,0.1,0.2,,3,x\n", seed ^ 1),
                "seed",
            ),
            (
                format!("{header}\na,1,0,{seed},5,zero,0.2,,3,x\n"),
                "train_error",
            ),
            (
                format!("{header}\na,1,0,{seed},5,0.1,0.2,,3,x\na,1,0,{seed},5,0.1,0.2,,3,x\n"),
                "twice",
            ),
            ("estimator,hidden\na,1\n".to_string(), "header"),
            (format!("{header}\na,1,0,{seed},5,0.1\n"), "line 2"),
        ];
        for (text, want) in cases {
            std::fs::write(&path, &text).unwrap();
            let e = ScanTable::read_csv(&path, &p).unwrap_err().to_string();
            assert!(e.contains(want), "{e:?} lacks {want:?} for\n{text}");
        }
    }

    #[test]
    fn merge_unites_parts_and_refuses_conflicts_and_foreign_scans() {
        let p = plan();
        let cfg = |shard| ScanConfig::new(p.clone(), shard, "RMSE [N]", BTreeMap::new());
        let mut whole = ScanTable::new(p.clone());
        let mut parts = Vec::new();
        for i in 1..=3 {
            let shard = Shard::new(i, 3).unwrap();
            let mut t = ScanTable::new(p.clone());
            for j in p.shard_jobs(shard) {
                t.insert(record(&j, j.position as f64)).unwrap();
                whole.insert(record(&j, j.position as f64)).unwrap();
            }
            parts.push(Part {
                path: format!("s{i}.csv").into(),
                config: cfg(shard),
                table: t,
            });
        }
        let (mc, mt) = merge(&parts).unwrap();
        assert_eq!(mt, whole);
        assert_eq!(mc, cfg(Shard::WHOLE));
        assert!(mt.missing().is_empty());
        // The same part twice is harmless; a different number for one job is not.
        let mut twice = parts.clone();
        twice.push(parts[0].clone());
        assert_eq!(merge(&twice).unwrap().1, whole);
        let mut bad = parts[0].clone();
        let j = p.shard_jobs(Shard::new(1, 3).unwrap())[0].clone();
        bad.table.insert(record(&j, 1e9)).unwrap();
        bad.path = "other.csv".into();
        twice.push(bad);
        let e = merge(&twice).unwrap_err().to_string();
        assert!(
            e.contains("different results") && e.contains("other.csv"),
            "{e}"
        );
        // A part made with other settings is refused.
        let mut other = parts[1].clone();
        other.config.settings.insert("epochs".into(), "5".into());
        let e = merge(&[parts[0].clone(), other]).unwrap_err().to_string();
        assert!(e.contains("setting epochs"), "{e}");
        // Missing jobs are reported, not invented.
        let (_, partial) = merge(&parts[..2]).unwrap();
        assert_eq!(partial.missing().len(), parts[2].table.len());
    }

    #[test]
    fn configs_round_trip_and_refuse_foreign_json() {
        let dir = scratch("cfg");
        let path = dir.join("scan.json");
        let mut settings = BTreeMap::new();
        settings.insert("epochs".into(), "200".into());
        let c = ScanConfig::new(plan(), Shard::new(2, 5).unwrap(), "RMSE [N]", settings);
        c.write(&path).unwrap();
        assert_eq!(ScanConfig::read(&path).unwrap(), c);
        std::fs::write(&path, "{\"format\": 3}").unwrap();
        let e = ScanConfig::read(&path).unwrap_err().to_string();
        assert!(e.contains("line 1"), "{e}");
        let mut wrong = c.clone();
        wrong.version = 99;
        std::fs::write(&path, serde_json::to_string(&wrong).unwrap()).unwrap();
        assert!(ScanConfig::read(&path)
            .unwrap_err()
            .to_string()
            .contains("version 99"));
    }

    #[test]
    fn compact_writes_runs_as_ranges() {
        assert_eq!(compact(&[1, 2, 3, 7, 9, 10]), "1..3,7,9..10");
        assert_eq!(compact(&[5]), "5");
    }
}
