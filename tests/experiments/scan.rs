//! Hidden-size scans end to end on a tiny problem with the real trainer (CPU engine): shards
//! partition the jobs, an interrupted scan resumes without redoing finished networks and ends
//! with the table of an uninterrupted run, and merged shards equal an unsharded run, both
//! through the library and through the `vestim` binary.

use crate::common;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;
use vestim::data::TrainingSet;
use vestim::engine::cpu::CpuEngine;
use vestim::experiments::scan::{
    self, store, train::EngineTrainer, JobKey, RunOptions, ScanConfig, ScanPlan, ScanProgress,
    ScanTable, Shard,
};
use vestim::log::{ChannelInfo, Log};
use vestim::optim::train::TrainSettings;

/// `y = sin(2a) cos(b) + 0.3 a b` along a smooth trajectory (the peers' benchmark function),
/// sampled every 10 ms like the simulator's logs.
fn log(n: usize, phase: f64) -> Log {
    let ch = |name: &str, unit: &str| ChannelInfo {
        name: name.into(),
        unit: unit.into(),
        description: String::new(),
    };
    let mut cols = vec![Vec::new(), Vec::new(), Vec::new(), Vec::new()];
    for k in 0..n {
        let t = k as f64 * 0.01;
        let a = (0.7 * t + phase).sin() * (0.13 * t).cos();
        let b = (0.31 * t + 2.0 * phase).cos();
        let y = common::problem::target(&[a, b]);
        for (c, v) in cols.iter_mut().zip([t, a, b, y]) {
            c.push(v);
        }
    }
    Log::from_columns(
        vec![
            ch("t", "s"),
            ch("a", "m/s^2"),
            ch("b", "m/s^2"),
            ch("y", "N"),
        ],
        cols,
    )
    .unwrap()
}

fn dataset(name: &str, phase: f64) -> TrainingSet {
    let split = vestim::data::split::SplitSpec::new(3);
    TrainingSet::from_logs(
        name,
        &log(700, phase),
        Some(&log(300, phase + 0.5)),
        &["a", "b"],
        "y",
        &split,
    )
    .unwrap()
}

fn settings() -> TrainSettings {
    TrainSettings::default().with_epochs(60)
}

fn plan() -> ScanPlan {
    ScanPlan::new(vec!["p".into(), "q".into()], (1..=5).collect(), 2, 11).unwrap()
}

fn datasets() -> Vec<TrainingSet> {
    vec![dataset("p", 0.0), dataset("q", 1.0)]
}

fn config(shard: Shard) -> ScanConfig {
    let init = vestim::nn::Init::NguyenWidrow;
    ScanConfig::new(
        plan(),
        shard,
        EngineTrainer::ERROR_METRIC,
        EngineTrainer::settings_text(&settings(), init, vestim::nn::Arch::Mlp, &datasets()),
    )
}

/// Runs (part of) a scan into `dir` the way the CLI does; `stop_after` finished networks
/// simulates an interruption. Returns the keys trained by this run.
fn run_into(dir: &Path, shard: Shard, chunk: usize, stop_after: Option<usize>) -> Vec<JobKey> {
    let cfg = config(shard);
    let (mut table, _) = store::open(dir, &cfg).unwrap();
    let files = store::ScanFiles::new(dir, shard);
    let mut engine = CpuEngine::new();
    let data = datasets();
    let mut trainer = EngineTrainer::new(&mut engine, &data, settings())
        .unwrap()
        .with_checkpoint(Duration::ZERO);
    let mut trained = Vec::new();
    let finished = std::cell::Cell::new(0usize);
    scan::run(
        &mut table,
        &mut trainer,
        RunOptions {
            shard,
            chunk_size: chunk,
            persist_interval: Duration::ZERO,
        },
        &mut |t| t.write_csv(&files.csv),
        &mut |p| {
            if let ScanProgress::Finished { record, .. } = p {
                finished.set(finished.get() + 1);
                trained.push(record.key);
            }
        },
        &|| stop_after.is_some_and(|k| finished.get() >= k),
    )
    .unwrap();
    trained
}

fn read(dir: &Path, shard: Shard) -> ScanTable {
    ScanTable::read_csv(&store::ScanFiles::new(dir, shard).csv, &plan()).unwrap()
}

#[test]
fn the_networks_learn_far_below_a_constant_predictor() {
    let dir = common::scratch_dir("scan-learns");
    run_into(&dir, Shard::WHOLE, 0, None);
    let t = read(&dir, Shard::WHOLE);
    assert!(t.missing().is_empty());
    let d = dataset("p", 0.0);
    let mean = d.validation.y.iter().sum::<f64>() / d.validation.y.len() as f64;
    let constant = (d
        .validation
        .y
        .iter()
        .map(|y| (y - mean).powi(2))
        .sum::<f64>()
        / d.validation.y.len() as f64)
        .sqrt();
    let best = t
        .records()
        .filter(|r| r.key.estimator == "p")
        .map(|r| r.outcome.validation_error)
        .fold(f64::INFINITY, f64::min);
    assert!(best < 0.3 * constant, "best {best} vs constant {constant}");
    for r in t.records() {
        assert_eq!(r.parameters, r.key.hidden * 4 + 1);
        assert!(r.outcome.epochs <= 60);
        assert!(r.outcome.test_error.is_some_and(f64::is_finite));
    }
}

#[test]
fn shards_cover_every_job_once_and_merge_into_the_unsharded_table() {
    let whole_dir = common::scratch_dir("scan-whole");
    run_into(&whole_dir, Shard::WHOLE, 0, None);
    let whole = read(&whole_dir, Shard::WHOLE);
    let dir = common::scratch_dir("scan-shards");
    let mut seen = BTreeSet::new();
    for i in 1..=3 {
        let shard = Shard::new(i, 3).unwrap();
        for k in run_into(&dir, shard, 4, None) {
            assert!(seen.insert(k.clone()), "{k} trained by two shards");
        }
    }
    let all: BTreeSet<JobKey> = plan().jobs().into_iter().map(|j| j.key).collect();
    assert_eq!(seen, all);
    let parts = store::read_parts(&store::find_shards(&dir).unwrap()).unwrap();
    let (cfg, merged) = scan::merge(&parts).unwrap();
    assert_eq!(cfg, config(Shard::WHOLE));
    assert_eq!(merged, whole, "merged shards differ from the unsharded run");
}

#[test]
fn an_interrupted_scan_resumes_without_redoing_and_ends_with_the_same_table() {
    let whole_dir = common::scratch_dir("scan-ref");
    run_into(&whole_dir, Shard::WHOLE, 0, None);
    let whole = read(&whole_dir, Shard::WHOLE);

    let dir = common::scratch_dir("scan-interrupted");
    let first = run_into(&dir, Shard::WHOLE, 0, Some(5));
    let saved = read(&dir, Shard::WHOLE);
    assert!(
        saved.len() >= 5 && saved.len() < plan().len(),
        "{}",
        saved.len()
    );
    assert_eq!(saved.len(), first.len(), "every reported network is saved");
    for r in saved.records() {
        assert_eq!(
            Some(r),
            whole.get(&r.key),
            "a saved network differs from the reference"
        );
    }
    // A second interruption inside the resumed run, then the rest.
    let second = run_into(&dir, Shard::WHOLE, 3, Some(2));
    let third = run_into(&dir, Shard::WHOLE, 0, None);
    let mut all: Vec<JobKey> = first.into_iter().chain(second).chain(third).collect();
    let n = all.len();
    all.sort();
    all.dedup();
    assert_eq!(all.len(), n, "a finished network was trained again");
    assert_eq!(read(&dir, Shard::WHOLE), whole);
}

#[test]
fn a_folder_of_another_scan_is_refused() {
    let dir = common::scratch_dir("scan-foreign");
    run_into(&dir, Shard::WHOLE, 0, Some(1));
    let mut other = config(Shard::WHOLE);
    other.settings.insert("epochs".into(), "61".into());
    let e = store::open(&dir, &other).unwrap_err().to_string();
    assert!(e.contains("epochs"), "{e}");
}

// ---- through the binary ----

fn write_csv(dir: &Path, name: &str, phase: f64, n: usize) -> PathBuf {
    let p = dir.join(name);
    log(n, phase).write_csv(&p).unwrap();
    p
}

fn vestim(dir: &Path, extra: &[&str]) -> std::process::Output {
    vestim_with_hidden(dir, "1..6", extra)
}

fn vestim_with_hidden(dir: &Path, hidden: &str, extra: &[&str]) -> std::process::Output {
    let data = write_csv(dir, "train.csv", 0.0, 700);
    let test = write_csv(dir, "test.csv", 0.5, 300);
    let mut args: Vec<String> = ["--backend", "cpu", "scan", "--data"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    args.push(data.display().to_string());
    args.extend(["--test".to_string(), test.display().to_string()]);
    args.extend(
        [
            "--inputs",
            "a,b",
            "--target",
            "y",
            "--hidden",
            hidden,
            "--restarts",
            "2",
            "--epochs",
            "60",
            "--checkpoint",
            "0",
        ]
        .iter()
        .map(|s| s.to_string()),
    );
    args.extend(extra.iter().map(|s| s.to_string()));
    Command::new(common::vestim_bin())
        .args(&args)
        .output()
        .unwrap()
}

fn ok(out: &std::process::Output) -> String {
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "vestim failed:\n{err}");
    err
}

#[test]
fn cli_shards_merge_into_the_unsharded_files_and_a_truncated_scan_resumes() {
    let dir = common::scratch_dir("scan-cli");
    let whole = dir.join("whole");
    let sharded = dir.join("sharded");
    ok(&vestim(&dir, &["--out", whole.to_str().unwrap()]));
    for f in [
        "scan.csv",
        "scan.json",
        "scan-summary.csv",
        "scan-y.png",
        "scan-y.svg",
    ] {
        assert!(whole.join(f).exists(), "{f} missing");
    }
    for i in 1..=2 {
        let err = ok(&vestim(
            &dir,
            &[
                "--out",
                sharded.to_str().unwrap(),
                "--shard",
                &format!("{i}/2"),
            ],
        ));
        assert!(err.contains("scan-merge"), "{err}");
    }
    let out = Command::new(common::vestim_bin())
        .args(["scan-merge", sharded.to_str().unwrap()])
        .output()
        .unwrap();
    ok(&out);
    for f in ["scan.csv", "scan.json", "scan-summary.csv", "scan-y.png"] {
        assert_eq!(
            std::fs::read(whole.join(f)).unwrap(),
            std::fs::read(sharded.join(f)).unwrap(),
            "{f} of the merge differs from the unsharded run"
        );
    }
    // Keep the header and 5 rows, as if the run had been killed there; the same command
    // trains only the other 7 networks and writes the same table.
    let csv = whole.join("scan.csv");
    let full = std::fs::read_to_string(&csv).unwrap();
    let partial: String = full.lines().take(6).map(|l| format!("{l}\n")).collect();
    std::fs::write(&csv, partial).unwrap();
    let err = ok(&vestim(&dir, &["--out", whole.to_str().unwrap()]));
    assert!(err.contains("5 networks already trained"), "{err}");
    assert!(err.contains("7 networks trained"), "{err}");
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), full);
}

#[test]
fn cli_merge_refuses_missing_jobs_unless_partial() {
    let dir = common::scratch_dir("scan-cli-partial");
    let sharded = dir.join("s");
    ok(&vestim(
        &dir,
        &["--out", sharded.to_str().unwrap(), "--shard", "1/3"],
    ));
    let out = Command::new(common::vestim_bin())
        .args(["scan-merge", sharded.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no result yet") && err.contains("--partial"),
        "{err}"
    );
    let out = Command::new(common::vestim_bin())
        .args(["scan-merge", sharded.to_str().unwrap(), "--partial"])
        .output()
        .unwrap();
    ok(&out);
}

#[test]
fn cli_rejects_bad_hidden_lists_and_shards_with_a_clear_message() {
    let dir = common::scratch_dir("scan-cli-bad");
    for (hidden, shard, want) in [("5..1", "1/3", "runs downwards"), ("1..3", "4/3", "i/n")] {
        let out_dir = dir.join("unused");
        let out_dir = out_dir.to_str().unwrap();
        let out = vestim_with_hidden(&dir, hidden, &["--out", out_dir, "--shard", shard]);
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(want), "{err}");
    }
}

#[test]
fn cli_scans_catalogue_estimators_on_simulated_or_given_logs_alike() {
    let dir = common::scratch_dir("scan-cli-estimator");
    let logs = dir.join("logs");
    for m in ["slalom", "velocity_profile", "double_lane_change"] {
        let out = Command::new(common::vestim_bin())
            .args(["simulate", m, "--out"])
            .arg(logs.join(format!("{m}.csv")))
            .output()
            .unwrap();
        ok(&out);
    }
    let scan = |out: &Path, extra: &[&str]| {
        let mut args = vec![
            "--backend",
            "cpu",
            "scan",
            "--estimator",
            "yaw_rate",
            "--hidden",
            "2,5",
            "--restarts",
            "2",
            "--epochs",
            "15",
            "--out",
        ];
        let out = out.to_str().unwrap().to_string();
        args.push(&out);
        args.extend(extra);
        ok(&Command::new(common::vestim_bin())
            .args(&args)
            .output()
            .unwrap())
    };
    let (a, b) = (dir.join("simulated"), dir.join("given"));
    scan(&a, &[]);
    scan(&b, &["--logs", logs.to_str().unwrap()]);
    let table = std::fs::read_to_string(a.join("scan.csv")).unwrap();
    assert_eq!(table, std::fs::read_to_string(b.join("scan.csv")).unwrap());
    let rows: Vec<&str> = table.lines().skip(1).collect();
    assert_eq!(rows.len(), 4);
    for r in rows {
        let cols: Vec<&str> = r.split(',').collect();
        assert_eq!(cols[0], "yaw_rate");
        assert!(
            cols[7].parse::<f64>().is_ok_and(f64::is_finite),
            "no test error: {r}"
        );
    }
    let cfg = std::fs::read_to_string(a.join("scan.json")).unwrap();
    assert!(cfg.contains("\"unit:yaw_rate\": \"rad/s\""), "{cfg}");
}
