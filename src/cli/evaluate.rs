//! `vestim evaluate`: every metric for every estimator and its physical baseline on the
//! manoeuvres the networks never saw, as tables, CSV, JSON and figures.

use crate::cli::output::{note, outln};
use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use vestim::estimators::evaluate::{paper_comparison, EvalOptions, Segment};
use vestim::estimators::reference::{Reference, ReferenceParams};
use vestim::experiments::evaluation::{
    evaluate_runs_over_seeds, folder_name, paper_table, summary_table, write_estimate_figures,
    write_tables,
};
use vestim::experiments::reproduce::seed_model_path;
use vestim::experiments::study::{self, Run, CEASE, DLC, TEST};
use vestim::fsio;
use vestim::vehicle::VehicleParams;

/// Arguments of `vestim evaluate`.
#[derive(Debug, clap::Args)]
#[command(after_long_help = "\
For each estimator of the model and each test log, on the samples the estimator is meant for
(Fy only while turning, slip and sideslip only while moving), vestim reports the maximum,
mean and total error in % (max|e-y|/max|y|, mean|e-y|/mean|y|, ||e-y||/||y||), the RMSE
in the signal's unit, the bias and the share of samples within the tolerance band (a share
of the target's peak over the test, full scale: slip +-6 %, yaw rate +-5 %, others +-10 %), for
  - the network inside the integrated estimator (slip networks read the estimated Fz),
  - the slip networks alone, fed the logged Fz they were trained on,
  - the physical baseline: eq. 1 (Fz), eq. 3 (slip, with the static radius and with the
    load-dependent effective rolling radius), eq. 4 (yaw rate) of the paper, and vestim's
    references for Fy (axle split by load) and sideslip (linear single-track),
over all samples, over the transients (jerk above --transient-jerk), where the quasi-static
baselines' assumptions break, and for slip over the samples where |slip| > 1 % (traction
and braking).

Over seeds: with --seeds K (K seeds from --seed on, a range A..B or a list A,B,C) the models
written by `vestim train-estimators --seeds` are read (--model estimators.json reads
estimators.seed-S.json for each seed S), each is evaluated, and every metric is reported as
the median over the seeds with its minimum and maximum (the tables show `median [min-max]`,
the CSV and JSON have `_min` and `_max` columns); the paper's figures are judged on the
median, with the worst seed beside it. The figures are drawn for the first seed's model.

Written to --out: evaluation.csv and evaluation.json (every row), paper.csv (the paper's
figures beside vestim's) and one PNG and one SVG per estimator and manoeuvre
(<manoeuvre>/<estimator>.png: target, network and baseline over time, like the paper's
Figs. 4-7 and 9).

Examples:
  vestim evaluate --model estimators.json
  vestim train-estimators --seeds 5 --out est.json && vestim evaluate --model est.json --seeds 5
  vestim evaluate --model estimators.json --data measured.csv --out eval-measured")]
pub struct Args {
    /// The integrated-estimator file written by `vestim train-estimators` (with --seeds: the
    /// `--out` given to `train-estimators --seeds`, whose FILE.seed-S.json files are read).
    #[arg(long, value_name = "FILE")]
    pub model: PathBuf,
    /// The first seed of --seeds K.
    #[arg(long, default_value_t = 1, allow_hyphen_values = true, value_parser = crate::cli::values::seed)]
    pub seed: u64,
    /// Evaluate one model per seed: K (K seeds from --seed on), a range A..B or a list A,B,C.
    #[arg(long, allow_hyphen_values = true, value_parser = crate::cli::values::seeds)]
    pub seeds: Option<crate::cli::values::Seeds>,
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
    /// Channel map (TOML) for logs with a logger's channel names and units, CSV or MDF 4;
    /// `vestim channels --map-template` prints one.
    #[arg(long, value_name = "FILE")]
    pub map: Option<PathBuf>,
    /// Road friction scale of the simulated test manoeuvres, at their own speeds (1 dry): the
    /// networks were trained on a dry road, the baselines assume nothing about friction. Below
    /// about 0.9 the car spins on the lane change at 80 km/h; for a wet road at a drivable
    /// speed simulate the log (`vestim simulate double_lane_change --friction 0.5 --speed-scale
    /// 0.75 --out wet.csv`) and pass it with --data.
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true, value_parser = crate::cli::values::friction)]
    pub friction: f64,
    /// Jerk above which a sample counts as transient [m/s^3].
    #[arg(long, default_value_t = EvalOptions::default().transient_jerk, allow_hyphen_values = true, value_parser = crate::cli::values::jerk)]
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
    runs.map_err(|e| {
        let lost = matches!(
            &e,
            vestim::experiments::study::StudyLogError::Simulate { source, .. }
                if matches!(**source, vestim::sim::SimError::LossOfControl { .. })
        );
        let e = anyhow::Error::new(e);
        if lost {
            e.context(format!("the test manoeuvres cannot be driven at their speeds with --friction {friction}: simulate a slower one (`vestim simulate double_lane_change --friction {friction} --speed-scale 0.75 --out wet.csv`) and evaluate it with --data wet.csv"))
        } else {
            e
        }
    })
}

pub fn run(args: &Args) -> Result<()> {
    let paths: Vec<(u64, PathBuf)> = match &args.seeds {
        Some(s) => s
            .resolve(args.seed)
            .map_err(anyhow::Error::msg)?
            .into_iter()
            .map(|seed| (seed, seed_model_path(&args.model, seed)))
            .collect(),
        None => vec![(args.seed, args.model.clone())],
    };
    let mut inputs: Vec<(&str, &Path)> = paths
        .iter()
        .map(|(_, p)| ("--model", p.as_path()))
        .collect();
    inputs.extend(args.data.iter().map(|d| ("--data", d.as_path())));
    if let Some(v) = &args.vehicle {
        inputs.push(("--vehicle", v));
    }
    fsio::refuse_folder_over_input("--out", &args.out, &inputs)?;
    fsio::check_output_folder(&args.out)?;
    let mut models = Vec::with_capacity(paths.len());
    for (seed, path) in &paths {
        if args.seeds.is_some() && !path.exists() {
            anyhow::bail!(
                "--seeds: {} does not exist; train every seed first with `vestim train-estimators --seeds ... --out {}` (it writes one file per seed), or evaluate one model without --seeds",
                path.display(),
                args.model.display()
            );
        }
        let model = crate::cli::estimate::load_model(path)?;
        if args.seeds.is_some() && model.metadata.seed != *seed {
            anyhow::bail!(
                "{} was trained with seed {}, not {seed}; name the seeds it was trained with in --seeds",
                path.display(),
                model.metadata.seed
            );
        }
        models.push((*seed, model));
    }
    let model = &models[0].1;
    let (vehicle, _) = study::vehicle_or_builtin(args.vehicle.as_deref())?;
    let reference = Reference::new(ReferenceParams::from_vehicle(&vehicle))?;
    let runs = if args.data.is_empty() {
        simulate_all(&TEST, &vehicle, args.friction)?
    } else {
        let mut runs = Vec::with_capacity(args.data.len());
        for p in &args.data {
            let log = crate::cli::channels::read_log(p, args.map.as_deref())?;
            crate::cli::estimate::check_units(model, &log, p)?;
            runs.push(study::Run {
                label: p.display().to_string(),
                log,
            });
        }
        runs
    };
    let opts = EvalOptions {
        transient_jerk: args.transient_jerk,
    };
    let refs: Vec<(u64, &vestim::estimators::integrated::IntegratedModel)> =
        models.iter().map(|(s, m)| (*s, m)).collect();
    let evals = evaluate_runs_over_seeds(&refs, &reference, &runs, &opts)?;
    let paper = if args.data.is_empty() && args.friction == 1.0 {
        paper_comparison(&evals.table, DLC, CEASE)
    } else {
        Vec::new()
    };

    // The folder is built aside and swapped in whole: a failed run leaves the old one, a
    // rerun never leaves files of another run (a dry-road paper.csv beside wet-road tables).
    fsio::OutputDir::build(&args.out, &[], |dir| {
        write_folder(args, dir, &evals, &paper)
    })?;
    note!("wrote {}", args.out.display());
    Ok(())
}

/// Writes every file of the evaluation folder into `out`, and the tables to stdout.
fn write_folder(
    args: &Args,
    out: &Path,
    evals: &vestim::experiments::evaluation::Evaluations,
    paper: &[vestim::estimators::evaluate::PaperRow],
) -> Result<()> {
    write_tables(out, &evals.table, paper)?;
    outln!("## All samples the estimators are meant for\n");
    outln!(
        "{}",
        summary_table(&evals.table, Segment::All).to_markdown()
    );
    outln!("## Transients (jerk above {} m/s^3)\n", args.transient_jerk);
    outln!(
        "{}",
        summary_table(&evals.table, Segment::Transient).to_markdown()
    );
    if !paper.is_empty() {
        outln!("## The paper's figures\n");
        outln!("{}", paper_table(paper).to_markdown());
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
            let dir = out.join(folder_name(label));
            write_estimate_figures(e, &dir, &mut || bar.inc(1))
                .with_context(|| format!("drawing the figures of {label}"))?;
        }
        bar.finish_and_clear();
    }
    Ok(())
}
