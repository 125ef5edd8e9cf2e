//! Argument parsing and dispatch: one file per subcommand.

use clap::{Parser, Subcommand, ValueEnum};
use std::process::ExitCode;

mod adapters;
mod channels;
mod diagnose;
mod estimate;
mod evaluate;
mod export;
mod interrupt;
mod manoeuvres;
pub mod output;
mod predict;
mod reproduce;
mod scan;
mod scan_merge;
mod simulate;
mod train;
mod train_estimators;
pub mod values;

/// Which engine trains and evaluates networks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BackendArg {
    /// The fastest engine: a hardware GPU if there is one, else the f64 CPU engine (the
    /// software adapter only when asked for).
    Auto,
    /// A hardware GPU; fails if there is none.
    Gpu,
    /// The software Vulkan adapter (Mesa lavapipe); fails if it is not installed.
    Software,
    /// The f64 CPU reference engine (multi-threaded).
    Cpu,
    /// The CPU engine in f32: about twice as fast, gradients within about 1e-5 of the f64
    /// engine's (sums over chunks and the optimiser stay in f64).
    CpuF32,
}

/// vestim builds neural-network virtual sensors for cars.
///
/// It simulates a 1988 BMW 325i (E30) through the manoeuvres of Khaled et al.'s paper
/// "Vehicle Variable Estimation in Diagnostic Context", trains one-hidden-layer MLP estimators
/// of tire forces, wheel slip, yaw rate and body sideslip with batched BFGS (on the GPU when
/// there is one), and measures how well and how robustly they estimate.
#[derive(Debug, Parser)]
#[command(name = "vestim", version, about, long_about, propagate_version = true)]
pub struct Cli {
    /// Engine for training (train, train-estimators, scan, reproduce) and for predict: auto
    /// picks a hardware GPU, else the CPU engine. estimate, evaluate, diagnose and export run
    /// the integrated estimator in f64 on the CPU whatever it says.
    #[arg(long, global = true, value_enum, default_value_t = BackendArg::Auto)]
    pub backend: BackendArg,

    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Reproduce the paper end to end: simulate, train, evaluate, robustness, scan, report.
    ///
    /// Writes OUT/report.md and a self-contained OUT/report.html with every figure and the
    /// paper's numbers beside vestim's. Examples: `vestim reproduce --out out` (the quick study),
    /// `vestim reproduce --out out --full` (complete scans and 5-network ensembles); README.md
    /// gives measured durations.
    Reproduce(reproduce::Args),
    /// Simulate a manoeuvre with the full-vehicle model and write its log as CSV.
    #[command(long_about = simulate::LONG_ABOUT)]
    Simulate(simulate::Args),
    /// List the built-in manoeuvres, or print one (or the built-in car) as editable TOML.
    #[command(long_about = manoeuvres::LONG_ABOUT)]
    Manoeuvres(manoeuvres::Args),
    /// List the channels of a simulated log (name, unit, description).
    Channels(channels::Args),
    /// Train every virtual sensor of the paper (Fz, Fy, slip per wheel, yaw rate, sideslip) in
    /// one batch on the simulated slalom and velocity profile, and save the integrated estimator.
    ///
    /// Example: `vestim train-estimators --out estimators.json`.
    TrainEstimators(train_estimators::Args),
    /// Judge a trained integrated estimator and its physical baselines on the double lane change
    /// and the cease manoeuvre: every metric as a table, CSV and JSON, and figures over time.
    ///
    /// Example: `vestim evaluate --model estimators.json --out evaluation`.
    Evaluate(evaluate::Args),
    /// Run the integrated estimator (every trained network) over a log and write the estimates.
    ///
    /// Example: `vestim estimate --model estimators.json --data dlc.csv --out dlc-est.csv`.
    Estimate(estimate::Args),
    /// Export a trained model as C99 source, an ONNX graph or an FMI 2.0 co-simulation FMU.
    ///
    /// Example: `vestim export --model estimators.json --format c --out export/c`. Outputs equal
    /// `vestim estimate`'s (integrated estimator) or `vestim predict`'s (one network).
    Export(export::Args),
    /// Train one network on columns of a CSV (70/15/15 split, BFGS, early stopping) and save it.
    ///
    /// Example: `vestim train --data log.csv --inputs ax,ay --target fz_fl --hidden 19
    /// --out fz_fl.json`. Header cells may carry units (`ax [m/s^2]`) or be plain names. With
    /// `--arch cascade` the network also has direct input-to-output weights, so that beyond the
    /// training range its estimate continues along a plane instead of going flat.
    Train(train::Args),
    /// Apply a saved model to a CSV and write its estimates as CSV.
    ///
    /// Example: `vestim predict --model fz_fl.json --data test.csv --out estimates.csv`.
    /// If the data holds the target column too, its RMSE is printed.
    Predict(predict::Args),
    /// Train a hidden-size scan: every (H, restart) as one batch, resumable, shardable.
    ///
    /// Writes scan.csv (one row per network), scan-summary.csv and a plot of training and
    /// validation error against H marking the chosen size and the paper's.
    Scan(scan::Args),
    /// Combine the shard results of a scan (`vestim scan --shard I/N`) into one table.
    ///
    /// The merged `scan.csv` equals the table an unsharded run writes. Examples:
    /// `vestim scan-merge out/scan`, `vestim scan-merge a/scan.shard-1-of-2.csv b/scan.shard-2-of-2.csv --out merged`.
    ScanMerge(scan_merge::Args),
    /// Detect and isolate sensor faults with the virtual sensors, or run the fault campaign.
    ///
    /// Examples: `vestim diagnose --model estimators.json --data dlc.csv --sensor gyro --kind
    /// bias --size '2 deg/s' --onset 3 --out diag`, `vestim diagnose --model estimators.json
    /// --campaign --out campaign`.
    Diagnose(diagnose::Args),
    /// List the GPU adapters wgpu finds, their compute limits, and which one --backend picks.
    ///
    /// Examples: `vestim adapters`, `vestim --backend software adapters --check`.
    Adapters(adapters::Args),
}

/// The engine `--backend` asks for, from the library's one selector; says on stderr which
/// engine and why, and later whether a GPU failure moved the work to the CPU engine.
pub fn engine(backend: BackendArg) -> anyhow::Result<Box<dyn vestim::engine::GradientEngine>> {
    use anyhow::Context;
    let opened = vestim::engine::open_engine(backend.into(), |m| output::note!("{m}"))
        .context("choosing a compute backend")?;
    output::note!("{}", opened.reason);
    Ok(opened.engine)
}

impl From<BackendArg> for vestim::engine::Backend {
    fn from(b: BackendArg) -> Self {
        match b {
            BackendArg::Auto => Self::Auto,
            BackendArg::Gpu => Self::Gpu,
            BackendArg::Software => Self::Software,
            BackendArg::Cpu => Self::Cpu,
            BackendArg::CpuF32 => Self::CpuF32,
        }
    }
}

/// Parses the command line, runs it, and prints any error with its causes.
pub fn run() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        // Help, version and usage errors: printed by clap, but a failed write (a full disk
        // under `vestim --help > file`) is an error, not success; a closed pipe is not.
        Err(e) => {
            let status = ExitCode::from(u8::try_from(e.exit_code()).unwrap_or(1));
            return match e.print() {
                Ok(()) => status,
                // A reader that closed the pipe changes no exit status.
                Err(io) if io.kind() == std::io::ErrorKind::BrokenPipe => status,
                Err(io) => {
                    output::write_stderr(format_args!(
                        "error: cannot write to standard output: {io}"
                    ));
                    ExitCode::FAILURE
                }
            };
        }
    };
    let backend = cli.backend;
    let cpu_only = match &cli.command {
        Command::Estimate(_) => Some("estimate"),
        Command::Evaluate(_) => Some("evaluate"),
        Command::Diagnose(_) => Some("diagnose"),
        Command::Export(_) => Some("export"),
        _ => None,
    };
    if let (Some(cmd), BackendArg::Gpu | BackendArg::Software | BackendArg::CpuF32) =
        (cpu_only, backend)
    {
        output::note!(
            "{cmd} runs the integrated estimator in f64 on the CPU; --backend {} applies to training and predict",
            backend
                .to_possible_value()
                .map(|v| v.get_name().to_string())
                .unwrap_or_default()
        );
    }
    let result: anyhow::Result<()> = match cli.command {
        Command::Adapters(args) => adapters::run(&args, backend),
        Command::Estimate(args) => estimate::run(&args),
        Command::Export(args) => export::run(&args),
        Command::Diagnose(args) => diagnose::run(&args),
        Command::TrainEstimators(args) => train_estimators::run(&args, backend),
        Command::Evaluate(args) => evaluate::run(&args),
        Command::Train(args) => train::run(&args, backend),
        Command::Predict(args) => predict::run(&args, backend),
        Command::Scan(args) => scan::run(&args, backend),
        Command::ScanMerge(args) => scan_merge::run(&args),
        Command::Simulate(a) => simulate::run(a),
        Command::Manoeuvres(a) => manoeuvres::run(a),
        Command::Channels(a) => channels::run(a),
        Command::Reproduce(args) => reproduce::run(&args, backend),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        // A closed pipe is how a reader says it has seen enough: exit quietly (as ripgrep).
        Err(e) if output::is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            let mut shown = e.to_string();
            output::write_stderr(format_args!("error: {shown}"));
            // A cause whose text a message above already holds (errors that quote their
            // source) is not printed twice.
            for cause in e.chain().skip(1) {
                let text = cause.to_string();
                if !shown.contains(&text) {
                    output::write_stderr(format_args!("  caused by: {text}"));
                    shown.push('\n');
                    shown.push_str(&text);
                }
            }
            ExitCode::FAILURE
        }
    }
}
