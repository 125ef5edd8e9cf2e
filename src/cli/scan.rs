//! `vestim scan`: train every (estimator, H, restart) of a hidden-size scan as one batch,
//! resumable and shardable.

use crate::cli::{interrupt, BackendArg};
use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::time::{Duration, Instant};
use vestim::data::TrainingSet;
use vestim::engine::GradientEngine;
use vestim::experiments::scan::{
    self, paper_hidden, store, train::EngineTrainer, EstimatorSummary, RunOptions, ScanConfig,
    ScanPlan, ScanProgress, Shard,
};
use vestim::log::Log;
use vestim::optim::train::TrainSettings;

/// Arguments of `vestim scan`.
#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["estimator", "data"])))]
#[command(after_help = "Examples:\n  \
    vestim scan --estimator fz_rl --hidden 1..60 --restarts 5 --out scan-fz\n  \
    vestim scan --estimator fz,yaw_rate --hidden 1..60 --restarts 20 --shard 2/8 --out scan\n  \
    vestim scan --data run.csv --inputs ax,ay --target fz_rl --hidden 1..60 --restarts 5 --out scan\n\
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
    /// Hidden sizes: `1..60`, `1..60:5`, `19,40` (ranges are inclusive).
    #[arg(long, default_value = "1..60")]
    pub hidden: String,
    /// Restarts (independent initialisations) per hidden size.
    #[arg(long, default_value_t = 5)]
    pub restarts: usize,
    /// Base seed: each network's seed is derived from (seed, estimator, H, restart).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder (results, description, summary, plots).
    #[arg(long, default_value = "scan")]
    pub out: PathBuf,
    /// Train only part I of N of the jobs (e.g. a Slurm array task); merge with scan-merge.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Networks per batch; 0 trains the whole shard as one batch. Smaller chunks lose less to
    /// a hard kill (finished networks are saved at least every --checkpoint seconds anyway).
    #[arg(long, default_value_t = 0)]
    pub chunk: usize,
    /// Seconds between saves of finished networks while a batch trains.
    #[arg(long, default_value_t = 30.0)]
    pub checkpoint: f64,
    /// Most BFGS epochs per network.
    #[arg(long, default_value_t = 1000)]
    pub epochs: usize,
    /// Validation failures in a row that stop a network (early stopping; 20 as vestim's
    /// estimator training).
    #[arg(long, default_value_t = 20)]
    pub max_fail: usize,
    /// Size rule: the smallest H whose median validation error is within this fraction of
    /// the best median.
    #[arg(long, default_value_t = 0.05, value_name = "FRACTION")]
    pub tolerance: f64,
}

pub fn run(args: &Args, backend: BackendArg) -> Result<()> {
    let shard = match &args.shard {
        Some(s) => Shard::parse(s)?,
        None => Shard::WHOLE,
    };
    let hidden = scan::parse_hidden(&args.hidden)?;
    let datasets = match &args.data {
        Some(data) => vec![csv_dataset(args, data)?],
        None => estimator_datasets(args)?,
    };
    let names = datasets.iter().map(|d| d.name.clone()).collect();
    let plan = ScanPlan::new(names, hidden, args.restarts, args.seed)?;
    let settings = TrainSettings::default()
        .with_epochs(args.epochs)
        .with_max_fail(args.max_fail)?;
    let mut engine = crate::cli::engine(backend)?;
    run_scan(
        &mut *engine,
        &datasets,
        plan,
        settings,
        shard,
        args.chunk,
        Duration::from_secs_f64(args.checkpoint.max(0.0)),
        &args.out,
        args.tolerance,
    )
}

/// The dataset of `--data FILE --inputs .. --target ..`.
fn csv_dataset(args: &Args, data: &std::path::Path) -> Result<TrainingSet> {
    let Some(target) = &args.target else {
        bail!("--data needs --target (the channel to estimate) and --inputs");
    };
    if args.inputs.is_empty() {
        bail!("--data needs --inputs (comma-separated channel names)");
    }
    let log = Log::read_csv(data)?;
    let test = args.test.as_deref().map(Log::read_csv).transpose()?;
    let name = args.name.clone().unwrap_or_else(|| target.clone());
    let inputs: Vec<&str> = args.inputs.iter().map(String::as_str).collect();
    let split = vestim::data::split::SplitSpec::new(args.seed);
    TrainingSet::from_logs(&name, &log, test.as_ref(), &inputs, target, &split)
        .with_context(|| format!("building the scan data from {}", data.display()))
}

/// The datasets of `--estimator`: as `vestim reproduce` builds them for the same seed.
fn estimator_datasets(args: &Args) -> Result<Vec<TrainingSet>> {
    use vestim::data::dataset::{DatasetConfig, LabelledLog};
    use vestim::estimators::spec::{catalogue, CatalogueConfig, Variable};
    use vestim::experiments::reproduce::{DLC, TRAINING};
    let all = catalogue(&CatalogueConfig::default());
    let mut specs = Vec::new();
    for name in &args.estimator {
        let family: Vec<_> = Variable::ALL
            .iter()
            .filter(|v| v.name() == name && v.per_wheel())
            .flat_map(|v| all.iter().filter(move |s| s.variable == *v))
            .collect();
        let found: Vec<_> = if family.is_empty() {
            all.iter().filter(|s| &s.name == name).collect()
        } else {
            family
        };
        if found.is_empty() {
            let names: Vec<&str> = all.iter().map(|s| s.name.as_str()).collect();
            bail!(
                "--estimator {name:?} is not in the catalogue; use one of {} or a family (fz, fy, slip)",
                names.join(", ")
            );
        }
        for s in found {
            if !specs
                .iter()
                .any(|x: &&vestim::estimators::spec::EstimatorSpec| x.name == s.name)
            {
                specs.push(s);
            }
        }
    }
    let mut logs: Vec<(String, Log)> = Vec::new();
    for m in TRAINING.iter().chain([&DLC]) {
        let log = match &args.logs {
            Some(dir) => {
                let p = dir.join(format!("{m}.csv"));
                Log::read_csv(&p).with_context(|| format!("reading the {m} log"))?
            }
            None => {
                let car = vestim::vehicle::VehicleParams::e30_325i();
                let man = vestim::sim::Manoeuvre::builtin(m)?;
                eprintln!("simulating {m}");
                vestim::sim::simulate(&car, &man, &mut |_| {})
                    .with_context(|| format!("simulating {m}"))?
            }
        };
        logs.push((m.to_string(), log));
    }
    let labelled: Vec<LabelledLog<'_>> = logs
        .iter()
        .map(|(label, log)| LabelledLog { log, label })
        .collect();
    let (train, test) = labelled.split_at(TRAINING.len());
    let cfg = DatasetConfig::new(args.seed);
    specs
        .into_iter()
        .map(|spec| {
            vestim::data::dataset::build_with_test(spec, train, Some(test[0]), &cfg)
                .with_context(|| format!("building the data of {}", spec.name))
        })
        .collect()
}

/// Opens or resumes the scan in `out`, trains what is missing with a progress bar, and, when
/// the whole scan is done, writes the summary and plots.
#[allow(clippy::too_many_arguments)]
pub fn run_scan(
    engine: &mut dyn GradientEngine,
    datasets: &[TrainingSet],
    plan: ScanPlan,
    settings: TrainSettings,
    shard: Shard,
    chunk: usize,
    checkpoint: Duration,
    out: &std::path::Path,
    tolerance: f64,
) -> Result<()> {
    let init = vestim::nn::Init::NguyenWidrow;
    let config = ScanConfig::new(
        plan,
        shard,
        EngineTrainer::ERROR_METRIC,
        EngineTrainer::settings_text(&settings, init, datasets),
    );
    let (mut table, opened) = store::open(out, &config)?;
    let files = store::ScanFiles::new(out, shard);
    if let store::Opened::Resumed(n) = opened {
        eprintln!(
            "resuming {}: {n} networks already trained",
            files.csv.display()
        );
    }
    let mut trainer = EngineTrainer::new(engine, datasets, settings)?
        .with_init(init)
        .with_checkpoint(checkpoint);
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
    let report = scan::run(
        &mut table,
        &mut trainer,
        RunOptions {
            shard,
            chunk_size: chunk,
            persist_interval: Duration::ZERO,
        },
        &mut |t| t.write_csv(&files.csv),
        &mut |p| match p {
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
        },
        &|| stop.load(std::sync::atomic::Ordering::SeqCst),
    )?;
    bar.finish_and_clear();
    eprintln!(
        "{} networks trained in {:.1} s on {}; {} were done before; {} missing",
        report.trained,
        started.elapsed().as_secs_f64(),
        trainer_name(&trainer),
        report.resumed,
        report.remaining
    );
    println!("{}", files.csv.display());
    if report.interrupted {
        bail!(
            "interrupted with {} networks still to train; run the same command again to resume",
            report.remaining
        );
    }
    if !shard.is_whole() {
        eprintln!(
            "shard {shard} is complete; when every shard is, run `vestim scan-merge {}`",
            out.display()
        );
        return Ok(());
    }
    let (summaries, written) = store::write_outputs(out, &config, &table, tolerance)
        .context("writing the scan summary and plots")?;
    print_summary(&summaries);
    for p in written {
        println!("{}", p.display());
    }
    Ok(())
}

fn trainer_name(t: &EngineTrainer<'_>) -> String {
    use vestim::experiments::scan::ChunkTrainer;
    t.describe()
}

/// Prints one line per estimator: the chosen size, the best one, the paper's.
pub fn print_summary(summaries: &[EstimatorSummary]) {
    for s in summaries {
        let show = |h: Option<usize>| h.map_or_else(|| "-".to_string(), |h| h.to_string());
        let best = s
            .best
            .and_then(|h| s.size(h))
            .map(|z| {
                let v = vestim::report::table::fmt_sig(z.validation.median, 4);
                format!(" (median validation RMSE {v})")
            })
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
