//! `vestim scan`: train every (estimator, H, restart) of a hidden-size scan as one batch,
//! resumable and shardable.

use crate::cli::{interrupt, BackendArg};
use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::time::{Duration, Instant};
use vestim::engine::GradientEngine;
use vestim::experiments::scan::{
    self, paper_hidden, store, train::EngineTrainer, train::ScanDataset, EstimatorSummary,
    RunOptions, ScanConfig, ScanPlan, ScanProgress, Shard,
};
use vestim::log::Log;
use vestim::optim::train::TrainSettings;

/// Arguments of `vestim scan`.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    vestim scan --data run.csv --inputs ax,ay --target fz_rl --hidden 1..60 --restarts 5 --out scan\n  \
    vestim scan --data run.csv --inputs ax,ay --target fz_rl --hidden 1..60 --restarts 5 --shard 2/8 --out scan\n\
    Re-running the same command resumes an interrupted scan; `vestim scan-merge DIR` joins shards.")]
pub struct Args {
    /// A CSV log (vestim's `name [unit]` header) to scan a network on.
    #[arg(long, value_name = "FILE.csv")]
    pub data: PathBuf,
    /// Input channels of the network, comma-separated.
    #[arg(long, value_delimiter = ',', required = true)]
    pub inputs: Vec<String>,
    /// Target channel.
    #[arg(long)]
    pub target: String,
    /// Name of the estimator in the table (default: the target's name).
    #[arg(long)]
    pub name: Option<String>,
    /// A second log to report test errors on (never trained on).
    #[arg(long, value_name = "FILE.csv")]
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
    /// Validation failures in a row that stop a network (early stopping).
    #[arg(long, default_value_t = 6)]
    pub max_fail: usize,
    /// Size rule: the smallest H whose median validation error is within this fraction of
    /// the best median.
    #[arg(long, default_value_t = 0.05, value_name = "FRACTION")]
    pub tolerance: f64,
}

/// Makes the engine `--backend` asks for, saying on stderr which and why. A GPU engine is
/// wrapped in [`vestim::engine::FallbackEngine`], so a device failure mid-run moves the
/// training to the CPU engine instead of ending it.
pub fn engine(backend: BackendArg) -> Result<Box<dyn GradientEngine>> {
    let choice = vestim::backend::choose(backend.into()).context("choosing a compute backend")?;
    eprintln!("{}", choice.reason);
    match choice.target {
        vestim::backend::Target::Cpu => Ok(Box::new(vestim::engine::cpu::CpuEngine::new())),
        #[cfg(feature = "gpu")]
        vestim::backend::Target::Gpu(ctx) => {
            let gpu = match vestim::gpu::engine::GpuEngine::new(std::sync::Arc::new(ctx)) {
                Ok(g) => g,
                Err(e) if backend == BackendArg::Auto => {
                    eprintln!("the GPU engine could not start ({e}); using the f64 CPU engine");
                    return Ok(Box::new(vestim::engine::cpu::CpuEngine::new()));
                }
                Err(e) => return Err(e).context("starting the GPU engine"),
            };
            let engine = vestim::engine::FallbackEngine::new(Box::new(gpu), || {
                Ok(Box::new(vestim::engine::cpu::CpuEngine::new()) as Box<dyn GradientEngine>)
            })
            .on_switch(|m| eprintln!("{m}"));
            Ok(Box::new(engine))
        }
    }
}

pub fn run(args: &Args, backend: BackendArg) -> Result<()> {
    let shard = match &args.shard {
        Some(s) => Shard::parse(s)?,
        None => Shard::WHOLE,
    };
    let hidden = scan::parse_hidden(&args.hidden)?;
    let log = Log::read_csv(&args.data)?;
    let test = args.test.as_deref().map(Log::read_csv).transpose()?;
    let name = args.name.clone().unwrap_or_else(|| args.target.clone());
    let inputs: Vec<&str> = args.inputs.iter().map(String::as_str).collect();
    let split = vestim::data::split::SplitSpec::new(args.seed);
    let dataset = ScanDataset::from_logs(&name, &log, test.as_ref(), &inputs, &args.target, &split)
        .with_context(|| format!("building the scan data from {}", args.data.display()))?;
    let datasets = vec![dataset];
    let plan = ScanPlan::new(vec![name], hidden, args.restarts, args.seed)?;
    let settings = TrainSettings::default()
        .with_epochs(args.epochs)
        .with_max_fail(args.max_fail)?;
    let mut engine = engine(backend)?;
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

/// Opens or resumes the scan in `out`, trains what is missing with a progress bar, and, when
/// the whole scan is done, writes the summary and plots.
#[allow(clippy::too_many_arguments)]
pub fn run_scan(
    engine: &mut dyn GradientEngine,
    datasets: &[ScanDataset],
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
