//! `vestim reproduce`: the paper's study end to end, written up as report.md and report.html.

use crate::cli::{engine, interrupt, BackendArg};
use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::Instant;
use vestim::experiments::reproduce::{self, Event, ReproduceConfig};
use vestim::experiments::scan::ScanProgress;

/// Arguments of `vestim reproduce`.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    vestim reproduce --out out\n  \
    vestim reproduce --out out-full --full --seed 7\n\
    Writes OUT/report.md and a self-contained OUT/report.html (every figure embedded), with the\n\
    logs, the trained estimators, every table as CSV and the figures beside them; the same\n\
    seed gives the same files. Stage timings go to OUT/timings.json and stderr.")]
pub struct Args {
    /// Output folder.
    #[arg(long, default_value = "out", value_name = "DIR")]
    pub out: PathBuf,
    /// The complete study: scans of every H in 1..60 with 5 restarts, more epochs and restarts
    /// for the estimators, the noise sweep at every 5 % (much longer without a GPU).
    #[arg(long)]
    pub full: bool,
    /// Master seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Train only these estimators (comma-separated catalogue names; default: all 14).
    #[arg(long, value_delimiter = ',')]
    pub estimators: Vec<String>,
    /// Hidden sizes of the scan instead of the mode's (e.g. `1..60`, `5,19,40`).
    #[arg(long)]
    pub scan_hidden: Option<String>,
    /// Estimators whose hidden size is scanned (comma-separated; `none` for no scan).
    #[arg(long, value_delimiter = ',')]
    pub scan: Vec<String>,
    /// Restarts per scanned size instead of the mode's.
    #[arg(long)]
    pub scan_restarts: Option<usize>,
    /// Most epochs per network (estimators and scan) instead of the mode's.
    #[arg(long)]
    pub epochs: Option<usize>,
    /// Noise-sweep levels in % instead of the mode's (comma-separated, e.g. `0,20,50`).
    #[arg(long, value_delimiter = ',')]
    pub sweep_levels: Vec<f64>,
    /// Noise draws per sweep level instead of the mode's.
    #[arg(long)]
    pub sweep_seeds: Option<usize>,
    /// Skip the untrained conditions (the double lane change at 60 km/h: dry, loaded car, wet road).
    #[arg(long)]
    pub no_conditions: bool,
}

/// The configuration the arguments ask for.
pub fn config(args: &Args) -> Result<ReproduceConfig> {
    let mut cfg = if args.full {
        ReproduceConfig::full(args.seed)
    } else {
        ReproduceConfig::quick(args.seed)
    };
    cfg.estimators = args.estimators.clone();
    if args.scan.iter().any(|s| s == "none") {
        cfg.scan_estimators.clear();
    } else if !args.scan.is_empty() {
        cfg.scan_estimators = args.scan.clone();
    }
    if let Some(h) = &args.scan_hidden {
        cfg.scan_hidden = vestim::experiments::scan::parse_hidden(h)?;
    }
    if let Some(r) = args.scan_restarts {
        cfg.scan_restarts = r;
    }
    if let Some(e) = args.epochs {
        cfg.epochs = e;
        cfg.scan_epochs = e;
    }
    if !args.sweep_levels.is_empty() {
        cfg.sweep.levels = args.sweep_levels.iter().map(|l| l / 100.0).collect();
    }
    if let Some(s) = args.sweep_seeds {
        cfg.sweep.seeds = s;
    }
    cfg.conditions = !args.no_conditions;
    Ok(cfg)
}

pub fn run(args: &Args, backend: BackendArg) -> Result<()> {
    let cfg = config(args)?;
    let mut engine = engine(backend)?;
    let stop = interrupt::flag();
    let bar = ProgressBar::new_spinner();
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} {prefix:>10} {wide_msg}")
            .expect("a valid template"),
    );
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    let started = Instant::now();
    let result = reproduce::reproduce(
        &cfg,
        &mut *engine,
        &args.out,
        &mut |e| match e {
            Event::Stage(s) => {
                bar.set_prefix(s.name());
                bar.set_message("");
            }
            Event::Simulate { name, fraction } => {
                bar.set_message(format!("{name} {:.0} %", fraction * 100.0))
            }
            Event::Train {
                round,
                active,
                networks,
            } => bar.set_message(format!(
                "round {round}: {active} of {networks} networks training"
            )),
            Event::Sweep { done, total } => {
                bar.set_message(format!("noise sweep {done}/{total} evaluations"))
            }
            Event::Scan(ScanProgress::Finished { done, total, .. }) => {
                bar.set_message(format!("{done}/{total} networks"))
            }
            Event::Scan(ScanProgress::Round { round, active }) => {
                bar.set_message(format!("round {round}: {active} networks training"))
            }
            Event::Scan(_) => {}
            Event::Note(n) => bar.suspend(|| eprintln!("{n}")),
        },
        &|| stop.load(Ordering::SeqCst),
    );
    bar.finish_and_clear();
    let outputs = result.context("vestim reproduce")?;
    let total = started.elapsed().as_secs_f64();
    let mut timings = serde_json::Map::new();
    for (stage, secs) in &outputs.timings {
        eprintln!("{:>10}: {secs:7.1} s", stage.name());
        timings.insert(stage.name().into(), serde_json::json!(secs));
    }
    eprintln!("{:>10}: {total:7.1} s on {}", "total", outputs.engine);
    timings.insert("total".into(), serde_json::json!(total));
    timings.insert("engine".into(), serde_json::json!(outputs.engine));
    let tpath = args.out.join("timings.json");
    vestim::fsio::atomic_write_bytes(&tpath, serde_json::to_string_pretty(&timings)?.as_bytes())?;
    println!("{}", outputs.report_md.display());
    println!("{}", outputs.report_html.display());
    Ok(())
}
