//! `vestim evaluate`: every metric for every estimator and its physical baseline on the
//! manoeuvres the networks never saw, as tables, CSV, JSON and figures.

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use vestim::estimators::evaluate::{paper_comparison, EvalOptions, Segment};
use vestim::estimators::reference::{Reference, ReferenceParams};
use vestim::experiments::evaluation::{
    evaluate_runs, folder_name, paper_table, summary_table, write_estimate_figures, write_tables,
};
use vestim::experiments::study::{self, Run, CEASE, DLC, TEST};
use vestim::vehicle::VehicleParams;

/// Arguments of `vestim evaluate`.
#[derive(Debug, clap::Args)]
#[command(after_long_help = "\
For each estimator of the model and each test log, on the samples the estimator is meant for
(Fy only while turning, slip and sideslip only while moving), vestim reports the maximum,
mean and total error in % (max|e-y|/max|y|, mean|e-y|/mean|y|, ||e-y||/||y||), the RMSE
in the signal's unit, the bias and the share of samples within the tolerance band (a share
of the target's peak: slip +-6 %, yaw rate +-5 %, others +-10 %), for
  - the network inside the integrated estimator (slip networks read the estimated Fz),
  - the slip networks alone, fed the logged Fz they were trained on,
  - the physical baseline: eq. 1 (Fz), eq. 3 (slip), eq. 4 (yaw rate) of the paper, and
    vestim's references for Fy (axle split by load) and sideslip (linear single-track),
both over all samples and over the transients (jerk above --transient-jerk), where the
quasi-static baselines' assumptions break.

Written to --out: evaluation.csv and evaluation.json (every row), paper.csv (the paper's
figures beside vestim's) and one PNG and one SVG per estimator and manoeuvre
(<manoeuvre>/<estimator>.png: target, network and baseline over time, like the paper's
Figs. 4-7 and 9).

Examples:
  vestim evaluate --model estimators.json
  vestim evaluate --model estimators.json --data measured.csv --out eval-measured")]
pub struct Args {
    /// The integrated-estimator file written by `vestim train-estimators`.
    #[arg(long, value_name = "FILE")]
    pub model: PathBuf,
    /// Output folder.
    #[arg(long, value_name = "DIR", default_value = "evaluation")]
    pub out: PathBuf,
    /// Vehicle parameter file (TOML) for simulation and baselines; the built-in E30 by default.
    #[arg(long, value_name = "FILE")]
    pub vehicle: Option<PathBuf>,
    /// Evaluate on these logs instead of the simulated double lane change and cease manoeuvre
    /// (repeatable; CSV with vestim's channel names, targets included).
    #[arg(long = "data", value_name = "FILE")]
    pub data: Vec<PathBuf>,
    /// Road friction scale of the simulated test manoeuvres (1 dry, 0.5 wet): the networks were
    /// trained on a dry road, the baselines assume nothing about friction.
    #[arg(long, default_value_t = 1.0)]
    pub friction: f64,
    /// Jerk above which a sample counts as transient [m/s^3].
    #[arg(long, default_value_t = EvalOptions::default().transient_jerk)]
    pub transient_jerk: f64,
    /// Skip the figures (tables only).
    #[arg(long)]
    pub no_plots: bool,
}

/// Simulates built-in manoeuvres by name on a road of friction scale `friction`, with a
/// progress bar.
pub fn simulate_all(names: &[&str], vehicle: &VehicleParams, friction: f64) -> Result<Vec<Run>> {
    let bar = ProgressBar::new(1000);
    bar.set_style(
        ProgressStyle::with_template("{spinner} simulating {msg} [{bar:40}] {percent:>3}%")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    let runs = study::simulate_all(vehicle, names, friction, &mut |name, fraction| {
        if bar.message() != name {
            bar.set_message(name.to_string());
        }
        bar.set_position((1000.0 * fraction) as u64);
    });
    bar.finish_and_clear();
    Ok(runs?)
}

pub fn run(args: &Args) -> Result<()> {
    let model = crate::cli::estimate::load_model(&args.model)?;
    let (vehicle, _) = study::vehicle_or_builtin(args.vehicle.as_deref())?;
    let reference = Reference::new(ReferenceParams::from_vehicle(&vehicle))?;
    let runs = if args.data.is_empty() {
        simulate_all(&TEST, &vehicle, args.friction)?
    } else {
        study::read_csv_logs(&args.data)?
    };
    let opts = EvalOptions {
        transient_jerk: args.transient_jerk,
    };
    let evals = evaluate_runs(&model, &reference, &runs, &opts)?;
    let paper = if args.data.is_empty() && args.friction == 1.0 {
        paper_comparison(&evals.table, DLC, CEASE)
    } else {
        Vec::new()
    };
    write_tables(&args.out, &evals.table, &paper)?;

    println!("## All samples the estimators are meant for\n");
    println!(
        "{}",
        summary_table(&evals.table, Segment::All).to_markdown()
    );
    println!("## Transients (jerk above {} m/s^3)\n", args.transient_jerk);
    println!(
        "{}",
        summary_table(&evals.table, Segment::Transient).to_markdown()
    );
    if !paper.is_empty() {
        println!("## The paper's figures\n");
        println!("{}", paper_table(&paper).to_markdown());
    }

    if !args.no_plots {
        let total: usize = evals.per_log.iter().map(|(_, e)| e.series.len()).sum();
        let bar = ProgressBar::new(total as u64);
        bar.set_style(
            ProgressStyle::with_template("{spinner} figures [{bar:40}] {pos}/{len} {msg}")
                .expect("a valid template")
                .progress_chars("=> "),
        );
        for (label, e) in &evals.per_log {
            bar.set_message(label.clone());
            let dir = args.out.join(folder_name(label));
            write_estimate_figures(e, &dir, &mut || bar.inc(1))
                .with_context(|| format!("drawing the figures of {label}"))?;
        }
        bar.finish_and_clear();
    }
    eprintln!("wrote {}", args.out.display());
    Ok(())
}
