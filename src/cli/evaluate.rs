//! `vestim evaluate`: every metric for every estimator and its physical baseline on the
//! manoeuvres the networks never saw, as tables, CSV, JSON and figures.

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use vestim::data::dataset::LabelledLog;
use vestim::estimators::evaluate::{
    evaluate, paper_comparison, EvalOptions, EvalTable, Evaluation, Method, PaperRow, Segment,
};
use vestim::estimators::reference::{Reference, ReferenceParams};
use vestim::fsio;
use vestim::log::Log;
use vestim::plot::{self, Figure, Line, TimeSeries};
use vestim::report::table::{fmt_sig, Table};
use vestim::sim::{simulate_with, Manoeuvre, SimOptions};
use vestim::vehicle::VehicleParams;

/// The simulated test manoeuvres, as `vestim simulate` names them.
pub const TEST_MANOEUVRES: [&str; 2] = ["double_lane_change", "cease"];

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
    /// Channel map (TOML) for logs with a logger's channel names and units, CSV or MDF 4;
    /// `vestim channels --map-template` prints one.
    #[arg(long, value_name = "FILE")]
    pub map: Option<PathBuf>,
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
/// progress bar per manoeuvre.
pub fn simulate_all(
    names: &[&str],
    vehicle: &VehicleParams,
    friction: f64,
) -> Result<Vec<(String, Log)>> {
    let options = SimOptions {
        friction_scale: friction,
        ..SimOptions::default()
    };
    names
        .iter()
        .map(|name| {
            let m = Manoeuvre::builtin(name)?;
            let bar = ProgressBar::new(1000);
            bar.set_style(
                ProgressStyle::with_template("{spinner} simulating {msg} [{bar:40}] {percent:>3}%")
                    .expect("a valid template")
                    .progress_chars("=> "),
            );
            bar.set_message(name.to_string());
            let log = simulate_with(vehicle, &m, &options, &mut |p| {
                bar.set_position((1000.0 * p.fraction()) as u64);
            })
            .with_context(|| format!("simulating the {name} manoeuvre"))?;
            bar.finish_and_clear();
            Ok((name.to_string(), log))
        })
        .collect()
}

/// A folder name for a log label: its file stem, or the label itself.
fn folder_of(label: &str) -> String {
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

fn num(v: f64) -> String {
    fmt_sig(v, 4)
}

/// The compact stdout table of one segment.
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
        match &r.metrics {
            Some(m) => cells.extend([
                m.n.to_string(),
                num(m.max_error_pct),
                num(m.mean_error_pct),
                num(m.total_error_pct),
                num(m.rmse),
                r.unit.clone(),
                num(m.within_pct),
            ]),
            None => cells.extend(["0", "", "", "", "", r.unit.as_str(), ""].map(String::from)),
        }
        t.push_row(cells).expect("ten cells");
    }
    t
}

/// The paper-versus-vestim table.
pub fn paper_table(rows: &[PaperRow]) -> Table {
    // The CLI's own short names for the last two of PaperRow::HEADERS.
    let mut t = Table::new([
        "paper figure",
        "manoeuvre",
        "paper %",
        "vestim %",
        "vestim worst wheel %",
        "baseline %",
        "met",
    ]);
    for r in rows {
        t.push_row(r.cells(num)).expect("seven cells");
    }
    t
}

fn write_plots(eval: &Evaluation, dir: &Path, bar: &ProgressBar) -> Result<()> {
    for s in &eval.series {
        let baseline = eval
            .table
            .rows
            .iter()
            .find(|r| r.estimator == s.estimator && r.method == Method::Baseline)
            .map(|r| r.method_detail.clone())
            .unwrap_or_else(|| "baseline".into());
        let manoeuvre = eval
            .table
            .rows
            .first()
            .map(|r| r.manoeuvre.clone())
            .unwrap_or_default();
        // Gaps where the filter dropped samples: break the lines between non-adjacent rows.
        let (t, target, network, base) = with_gaps(s);
        let figure = Figure::TimeSeries(TimeSeries {
            title: format!("{}: {} on {manoeuvre}", s.estimator, "estimate vs target"),
            x_label: "t [s]".into(),
            y_label: format!("{} [{}]", s.estimator, s.unit),
            lines: vec![
                Line::new("target (simulated)", &t, &target),
                Line::new("network", &t, &network),
                Line::new(baseline, &t, &base),
            ],
        });
        plot::write_png_and_svg(&figure, &dir.join(&s.estimator))?;
        bar.inc(1);
    }
    Ok(())
}

/// The series with a NaN inserted wherever consecutive samples are more than 1.5 sample
/// periods apart (filtered-out stretches), so the plot shows a gap.
fn with_gaps(
    s: &vestim::estimators::evaluate::EstimateSeries,
) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
    let dt =
        s.t.windows(2)
            .map(|w| w[1] - w[0])
            .filter(|d| *d > 0.0)
            .fold(f64::INFINITY, f64::min);
    let mut out = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for i in 0..s.t.len() {
        if i > 0 && dt.is_finite() && s.t[i] - s.t[i - 1] > 1.5 * dt {
            out.0.push(0.5 * (s.t[i] + s.t[i - 1]));
            out.1.push(f64::NAN);
            out.2.push(f64::NAN);
            out.3.push(f64::NAN);
        }
        out.0.push(s.t[i]);
        out.1.push(s.target[i]);
        out.2.push(s.network[i]);
        out.3.push(s.baseline[i]);
    }
    out
}

pub fn run(args: &Args) -> Result<()> {
    let model = crate::cli::estimate::load_model(&args.model)?;
    let (vehicle, _) = crate::cli::train_estimators::vehicle(args.vehicle.as_deref())?;
    let reference = Reference::new(ReferenceParams::from_vehicle(&vehicle))?;
    let logs: Vec<(String, Log)> = if args.data.is_empty() {
        simulate_all(&TEST_MANOEUVRES, &vehicle, args.friction)?
    } else {
        args.data
            .iter()
            .map(|p| {
                Ok((
                    p.display().to_string(),
                    crate::cli::channels::read_log(p, args.map.as_deref())?,
                ))
            })
            .collect::<Result<_>>()?
    };
    let opts = EvalOptions {
        transient_jerk: args.transient_jerk,
    };
    let mut table = EvalTable::default();
    let mut evaluations = Vec::new();
    for (label, log) in &logs {
        let e = evaluate(&model, &reference, LabelledLog { label, log }, &opts)?;
        table.rows.extend(e.table.rows.iter().cloned());
        evaluations.push((label.clone(), e));
    }
    let paper = if args.data.is_empty() && args.friction == 1.0 {
        paper_comparison(&table, TEST_MANOEUVRES[0], TEST_MANOEUVRES[1])
    } else {
        Vec::new()
    };

    let mut csv = Table::new(EvalTable::headers());
    for row in table.cells() {
        csv.push_row(row).expect("one cell per header");
    }
    fsio::atomic_write_bytes(&args.out.join("evaluation.csv"), csv.to_csv().as_bytes())?;
    let json = serde_json::json!({ "rows": table.rows, "paper": paper });
    fsio::atomic_write_bytes(
        &args.out.join("evaluation.json"),
        serde_json::to_string_pretty(&json)?.as_bytes(),
    )?;
    if !paper.is_empty() {
        fsio::atomic_write_bytes(
            &args.out.join("paper.csv"),
            paper_table(&paper).to_csv().as_bytes(),
        )?;
    }

    println!("## All samples the estimators are meant for\n");
    println!("{}", summary_table(&table, Segment::All).to_markdown());
    println!("## Transients (jerk above {} m/s^3)\n", args.transient_jerk);
    println!(
        "{}",
        summary_table(&table, Segment::Transient).to_markdown()
    );
    if !paper.is_empty() {
        println!("## The paper's figures\n");
        println!("{}", paper_table(&paper).to_markdown());
    }

    if !args.no_plots {
        let total: usize = evaluations.iter().map(|(_, e)| e.series.len()).sum();
        let bar = ProgressBar::new(total as u64);
        bar.set_style(
            ProgressStyle::with_template("{spinner} figures [{bar:40}] {pos}/{len} {msg}")
                .expect("a valid template")
                .progress_chars("=> "),
        );
        for (label, e) in &evaluations {
            bar.set_message(label.clone());
            write_plots(e, &args.out.join(folder_of(label)), &bar)?;
        }
        bar.finish_and_clear();
    }
    eprintln!("wrote {}", args.out.display());
    Ok(())
}
