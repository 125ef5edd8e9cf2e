//! `vestim scan`: train every (estimator, H, restart) of a hidden-size scan as one batch,
//! resumable and shardable.

use crate::cli::output::{note, outln};
use crate::cli::{interrupt, BackendArg};
use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use vestim::data::dataset::DatasetConfig;
use vestim::data::TrainingSet;
use vestim::engine::GradientEngine;
use vestim::experiments::scan::session::{
    self, catalogue_datasets, OtherSettings, Session, SessionEvent,
};
use vestim::experiments::scan::{self, RunOptions, ScanPlan, ScanProgress, Shard};
use vestim::experiments::study::{self, DLC, TRAINING};

use vestim::optim::train::TrainSettings;

/// Arguments of `vestim scan`.
#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["estimator", "data"])))]
#[command(after_help = "Examples:\n  \
    vestim scan --estimator fz_rl --hidden 1..60 --restarts 5 --out scan-fz\n  \
    vestim scan --estimator fz,yaw_rate --hidden 1..60 --restarts 20 --shard 2/8 --out scan\n  \
    vestim scan --data run.csv --inputs ax,ay --target fz_rl --hidden 1..60 --restarts 5 --out scan\n  \
    vestim scan --estimator fz --arch cascade --hidden 1..30 --restarts 5 --out scan-cascade\n\
    With --estimator the built-in car is simulated through the training manoeuvres (slalom,\n\
    velocity profile) and the double lane change (test errors), or the logs in --logs are read.\n\
    Re-running the same command resumes an interrupted scan; `vestim scan-merge DIR` joins shards.")]
pub struct Args {
    /// Catalogue estimators to scan, comma-separated: names (`fz_rl`, `yaw_rate`, `beta`) or
    /// families (`fz`, `fy`, `slip`: all four wheels).
    #[arg(long, value_delimiter = ',')]
    pub estimator: Vec<String>,
    /// With --estimator: a folder with slalom.csv, velocity_profile.csv and
    /// double_lane_change.csv (e.g. `vestim reproduce`'s OUT/logs) instead of simulating.
    #[arg(long, value_name = "DIR", requires = "estimator")]
    pub logs: Option<PathBuf>,
    /// A CSV log (vestim's `name [unit]` header) to scan a network on.
    #[arg(long, value_name = "FILE.csv")]
    pub data: Option<PathBuf>,
    /// With --data: input channels of the network, comma-separated.
    #[arg(long, value_delimiter = ',', requires = "data")]
    pub inputs: Vec<String>,
    /// With --data: the target channel.
    #[arg(long, requires = "data")]
    pub target: Option<String>,
    /// With --data: name of the estimator in the table (default: the target's name).
    #[arg(long, requires = "data")]
    pub name: Option<String>,
    /// With --data: a second log to report test errors on (never trained on).
    #[arg(long, value_name = "FILE.csv", requires = "data")]
    pub test: Option<PathBuf>,
    /// Channel map (TOML) for logs with a logger's channel names and units, CSV or MDF 4;
    /// `vestim channels --map-template` prints one.
    #[arg(long, value_name = "FILE")]
    pub map: Option<PathBuf>,
    /// Network architecture of every scanned network: `mlp` (the paper's) or `cascade` (with
    /// direct input-to-output weights).
    #[arg(long, value_enum, default_value_t = crate::cli::values::ArchArg::Mlp)]
    pub arch: crate::cli::values::ArchArg,
    /// Hidden sizes: `1..60`, `1..60:5`, `19,40` (ranges are inclusive).
    #[arg(long, default_value = "1..60", allow_hyphen_values = true, value_parser = crate::cli::values::hidden_list)]
    pub hidden: String,
    /// Restarts (independent initialisations) per hidden size.
    #[arg(long, default_value_t = 5, allow_hyphen_values = true, value_parser = crate::cli::values::restarts)]
    pub restarts: usize,
    /// Base seed: each network's seed is derived from (seed, estimator, H, restart).
    #[arg(long, default_value_t = 1, allow_hyphen_values = true, value_parser = crate::cli::values::seed)]
    pub seed: u64,
    /// Output folder (results, description, summary, plots).
    #[arg(long, default_value = "scan")]
    pub out: PathBuf,
    /// Train only part I of N of the jobs (e.g. a Slurm array task); merge with scan-merge.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Networks per batch; 0 trains the whole shard as one batch. Smaller chunks lose less to
    /// a hard kill (finished networks are saved at least every --checkpoint seconds anyway).
    #[arg(long, default_value_t = 0, allow_hyphen_values = true, value_parser = crate::cli::values::chunk)]
    pub chunk: usize,
    /// Seconds between saves of finished networks while a batch trains.
    #[arg(long, default_value_t = 30.0, allow_hyphen_values = true, value_parser = crate::cli::values::checkpoint)]
    pub checkpoint: f64,
    /// Most BFGS epochs per network.
    #[arg(long, default_value_t = 1000, allow_hyphen_values = true, value_parser = crate::cli::values::epochs)]
    pub epochs: usize,
    /// Validation failures in a row that stop a network (early stopping; 20 as vestim's
    /// estimator training).
    #[arg(long, default_value_t = vestim::experiments::scan::DEFAULT_MAX_FAIL, allow_hyphen_values = true, value_parser = crate::cli::values::max_fail)]
    pub max_fail: usize,
    /// Size rule: the smallest H whose median validation error is within this fraction of
    /// the best median.
    #[arg(long, default_value_t = 0.05, value_name = "FRACTION", allow_hyphen_values = true, value_parser = crate::cli::values::tolerance)]
    pub tolerance: f64,
}

pub fn run(args: &Args, backend: BackendArg) -> Result<()> {
    let shard = match &args.shard {
        Some(s) => Shard::parse(s)?,
        None => Shard::WHOLE,
    };
    let hidden = scan::parse_hidden(&args.hidden)?;
    // Folder problems are reported before the (long) data preparation.
    vestim::fsio::check_folders_of(&args.out.join("scan.json"))?;
    vestim::experiments::scan::store::check_resumable(&args.out, shard)?;
    let datasets = match &args.data {
        Some(data) => vec![csv_dataset(args, data)?],
        None => estimator_datasets(args)?,
    };
    check_memory(&datasets, &hidden, args.restarts, shard, args.chunk)?;
    let names = datasets.iter().map(|d| d.name.clone()).collect();
    let session = Session {
        datasets: &datasets,
        plan: ScanPlan::new(names, hidden, args.restarts, args.seed)?,
        settings: TrainSettings::default()
            .with_epochs(args.epochs)
            .with_max_fail(args.max_fail)?,
        arch: args.arch.into(),
        run: RunOptions {
            shard,
            chunk_size: args.chunk,
            persist_interval: Duration::ZERO,
        },
        checkpoint: Duration::from_secs_f64(args.checkpoint.max(0.0)),
        tolerance: args.tolerance,
        other_settings: OtherSettings::Refuse,
    };
    let mut engine = crate::cli::engine(backend)?;
    run_session(&mut *engine, session, &args.out)
}

/// Refuses a batch that would not fit in memory, before anything is allocated or written.
fn check_memory(
    datasets: &[TrainingSet],
    hidden: &[usize],
    restarts: usize,
    shard: Shard,
    chunk: usize,
) -> Result<()> {
    use vestim::resources::{bfgs_network_bytes, mlp_params};
    let per_size: Vec<u64> = datasets
        .iter()
        .flat_map(|d| {
            hidden
                .iter()
                .map(|&h| bfgs_network_bytes(mlp_params(d.inputs.len(), h)))
        })
        .collect();
    let networks = (per_size.len() as u64).saturating_mul(restarts as u64) / shard.count as u64;
    let need = if chunk == 0 {
        per_size.iter().fold(0u64, |a, &b| {
            a.saturating_add(b.saturating_mul(restarts as u64))
        }) / shard.count as u64
    } else {
        per_size
            .iter()
            .copied()
            .max()
            .unwrap_or(0)
            .saturating_mul(chunk as u64)
    };
    vestim::resources::check(
        need,
        None,
        format!(
            "a batch of {} networks",
            if chunk == 0 { networks } else { chunk as u64 }
        ),
        "train in smaller batches with --chunk N, split the scan with --shard I/N, or use fewer --restarts",
    )?;
    Ok(())
}

/// The dataset of `--data FILE --inputs .. --target ..`.
fn csv_dataset(args: &Args, data: &std::path::Path) -> Result<TrainingSet> {
    let Some(target) = &args.target else {
        bail!("--data needs --target (the channel to estimate) and --inputs");
    };
    if args.inputs.is_empty() {
        bail!("--data needs --inputs (comma-separated channel names)");
    }
    crate::cli::values::distinct_names("--inputs", &args.inputs)?;
    if args.inputs.contains(target) {
        bail!("the target `{target}` is also listed in --inputs; a network cannot read what it estimates");
    }
    let read = |p: &std::path::Path| crate::cli::channels::read_table(p, args.map.as_deref());
    let log = read(data)?;
    let test = args.test.as_deref().map(read).transpose()?;
    let name = args.name.clone().unwrap_or_else(|| target.clone());
    let inputs: Vec<&str> = args.inputs.iter().map(String::as_str).collect();
    let split = vestim::data::split::SplitSpec::new(args.seed);
    TrainingSet::from_logs(&name, &log, test.as_ref(), &inputs, target, &split)
        .with_context(|| format!("building the scan data from {}", data.display()))
}

/// The datasets of `--estimator`: as `vestim reproduce` builds them for the same seed.
fn estimator_datasets(args: &Args) -> Result<Vec<TrainingSet>> {
    let specs = study::select_estimators(&args.estimator).context("--estimator")?;
    let mut names = TRAINING.to_vec();
    names.push(DLC);
    let runs = study::builtin_or_saved(
        &names,
        args.logs.as_deref(),
        args.map.as_deref(),
        &mut |name, fraction| {
            if fraction == 0.0 {
                note!("simulating {name}");
            }
        },
    )?;
    let logs = study::labelled(&runs);
    let (train, test) = logs.split_at(TRAINING.len());
    let cfg = DatasetConfig::new(args.seed);
    Ok(catalogue_datasets(&specs, train, Some(test[0]), &cfg)?)
}

/// Runs `session` in `out` with a progress bar, and prints what it did and, when the whole
/// scan is done, the summary and the files written.
fn run_session(engine: &mut dyn GradientEngine, session: Session<'_>, out: &Path) -> Result<()> {
    let shard = session.run.shard;
    let stop = interrupt::flag();
    let started = Instant::now();
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] {pos}/{len} networks {msg} (eta {eta})",
        )
        .expect("a valid template")
        .progress_chars("=> "),
    );
    let outcome = session::run_in(
        out,
        engine,
        session,
        &mut |e| match e {
            SessionEvent::Note(n) => bar.suspend(|| note!("{n}")),
            SessionEvent::Progress(p) => show_progress(&bar, p),
        },
        &|| stop.load(std::sync::atomic::Ordering::SeqCst),
    )?;
    bar.finish_and_clear();
    let report = outcome.report;
    note!(
        "{} networks trained in {:.1} s on {}; {} were done before; {} missing",
        report.trained,
        started.elapsed().as_secs_f64(),
        outcome.trainer,
        report.resumed,
        report.remaining
    );
    outln!("{}", outcome.files.csv.display());
    if report.interrupted {
        bail!(
            "interrupted with {} networks still to train; run the same command again to resume",
            report.remaining
        );
    }
    if let Some((summaries, written)) = outcome.finished {
        record_outputs(out, &outcome.files, &written)?;
        for line in scan::summary::summary_lines(&summaries) {
            outln!("{line}");
        }
        for p in written {
            outln!("{}", p.display());
        }
    } else if !shard.is_whole() {
        note!(
            "shard {shard} is complete; when every shard is, run `vestim scan-merge {}`",
            out.display()
        );
    }
    Ok(())
}

/// Lists the files of a finished scan in its folder; summaries and plots of an earlier set
/// (other estimators) that this run did not write are removed, results and shards never are.
pub fn record_outputs(
    out: &std::path::Path,
    files: &vestim::experiments::scan::store::ScanFiles,
    written: &[PathBuf],
) -> Result<()> {
    let mut all = vec![files.csv.clone(), files.json.clone()];
    all.extend(written.iter().cloned());
    vestim::fsio::update_manifest(out, ".vestim-scan-files", &all)?;
    Ok(())
}

fn show_progress(bar: &ProgressBar, p: ScanProgress) {
    match p {
        ScanProgress::Start { total, done, .. } => {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
            bar.reset_eta();
        }
        ScanProgress::Chunk { chunk, jobs } => {
            bar.set_message(format!("chunk {chunk}: {jobs} in one batch"));
        }
        ScanProgress::Round { round, active } => {
            bar.set_message(format!("round {round}, {active} training"));
        }
        ScanProgress::Finished { done, .. } => bar.set_position(done as u64),
    }
}
