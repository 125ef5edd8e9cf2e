//! `vestim reproduce`: the paper's study end to end, written up as report.md and report.html.

use crate::cli::output::{note, outln};
use crate::cli::{engine, interrupt, BackendArg};
use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::Instant;
use vestim::experiments::reproduce::{self, Event, ReproduceConfig};
use vestim::experiments::scan::ScanProgress;
use vestim::experiments::training_set::{self, TrainingSet};

/// Arguments of `vestim reproduce`.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    vestim reproduce --out out\n  \
    vestim reproduce --out out-full --full --seed 7\n  \
    vestim reproduce --out out-1 --seeds 1          (one training seed: quicker, one draw)\n  \
    vestim reproduce --out out-s --seeds 11..20     (ten training seeds)\n  \
    vestim reproduce --out out-x --training-set extended   (train on the extended set)\n  \
    vestim reproduce --out out-p --no-compare       (the paper's set alone)\n\
    Every estimator is trained once per training seed (5 from --seed on by default), all\n\
    seeds' networks in one batch, and every figure is the median over the seeds with its\n\
    smallest and largest value; Table 3 judges the median and shows the worst seed. Table 3\n\
    has two configurations: the paper's plain MLPs and the best one (--best-arch, by default\n\
    auto: per estimator the plain MLP, the cascade, the grey-box estimator or the physical\n\
    structure alone (for the yaw rate also the last two with vx as an input), whichever\n\
    validates best on the training runs' validation blocks and on\n\
    held-in runs: the extended set's runs that the training set lacks, never a test).\n\
    Writes OUT/report.md and a self-contained OUT/report.html (every figure embedded), with the\n\
    logs, the trained estimators, every table as CSV and the figures beside them; the same\n\
    seed gives the same files. Stage timings go to OUT/timings.json and stderr.\n\
    Training sets: the estimators train on --training-set (default `paper`, the paper's slalom\n\
    and velocity profile); the other built-in set (`extended`: braking and accelerating in\n\
    bends at 45-120 km/h, friction 0.6-1.0, mass x0.8-x1.15; assets/training_sets/) is trained\n\
    on the first --compare-seeds seeds (quick 2, --full 5) and the report puts both side by side\n\
    (Tables 8-9, training-sets.csv and .json). The tests (double lane change, cease manoeuvre,\n\
    60 km/h dry, loaded and wet) are in neither set.")]
pub struct Args {
    /// Output folder.
    #[arg(long, default_value = "out", value_name = "DIR")]
    pub out: PathBuf,
    /// The complete study: scans of every H in 1..60 with 5 restarts, more epochs and restarts
    /// for the estimators, the noise sweep at every 5 % (much longer without a GPU).
    #[arg(long)]
    pub full: bool,
    /// Master seed: the first training seed, the noise draws and the scan.
    #[arg(long, default_value_t = 1, allow_hyphen_values = true, value_parser = crate::cli::values::seed)]
    pub seed: u64,
    /// Training seeds: K (K seeds from --seed on; default 5), a range A..B or a list A,B,C.
    #[arg(long, allow_hyphen_values = true, value_parser = crate::cli::values::seeds)]
    pub seeds: Option<crate::cli::values::Seeds>,
    /// Architectures of the best configuration beside the paper's plain MLPs: `auto` (plain,
    /// cascade, grey-box or physics per estimator, whichever validates best), `mlp` (no second
    /// configuration), `cascade`, `greybox`, `physics`, or exceptions as NAME=CHOICE
    /// (`mlp,fz=auto`).
    #[arg(long, default_value = "auto", value_name = "PLAN")]
    pub best_arch: String,
    /// Train only these estimators (comma-separated catalogue names; default: all 14).
    #[arg(long, value_delimiter = ',')]
    pub estimators: Vec<String>,
    /// Hidden sizes of the scan instead of the mode's (e.g. `1..60`, `5,19,40`).
    #[arg(long, allow_hyphen_values = true, value_parser = crate::cli::values::hidden_list)]
    pub scan_hidden: Option<String>,
    /// Estimators whose hidden size is scanned (comma-separated; `none` for no scan).
    #[arg(long, value_delimiter = ',')]
    pub scan: Vec<String>,
    /// Restarts per scanned size instead of the mode's.
    #[arg(long, allow_hyphen_values = true, value_parser = crate::cli::values::restarts)]
    pub scan_restarts: Option<usize>,
    /// Most epochs per network (estimators and scan) instead of the mode's.
    #[arg(long, allow_hyphen_values = true, value_parser = crate::cli::values::epochs)]
    pub epochs: Option<usize>,
    /// Noise-sweep levels in % instead of the mode's (comma-separated, e.g. `0,20,50`).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, value_parser = crate::cli::values::percent)]
    pub sweep_levels: Vec<f64>,
    /// Noise draws per sweep level instead of the mode's.
    #[arg(long, allow_hyphen_values = true, value_parser = crate::cli::values::draws)]
    pub sweep_seeds: Option<usize>,
    /// Skip the untrained conditions (the double lane change at 60 km/h: dry, loaded car, wet road).
    #[arg(long)]
    pub no_conditions: bool,
    /// What the estimators train on: `paper` (the paper's slalom and velocity profile),
    /// `extended` (the paper's runs plus braking and accelerating in bends, friction 0.6-1.0,
    /// mass x0.8-x1.15) or a training-set TOML file.
    #[arg(long, value_name = "SET", default_value = "paper", value_parser = crate::cli::values::training_set)]
    pub training_set: vestim::experiments::training_set::TrainingSet,
    /// Training seeds of the other built-in set in the comparison of training sets (the first K
    /// of --seeds; quick 2, --full 5).
    #[arg(long, value_name = "K", allow_hyphen_values = true, value_parser = crate::cli::values::draws, conflicts_with = "no_compare")]
    pub compare_seeds: Option<usize>,
    /// Skip the comparison of training sets (the other set is not trained).
    #[arg(long)]
    pub no_compare: bool,
}

/// The configuration the arguments ask for.
pub fn config(args: &Args) -> Result<ReproduceConfig> {
    let mut cfg = if args.full {
        ReproduceConfig::full(args.seed)
    } else {
        ReproduceConfig::quick(args.seed)
    };
    let all: Vec<String> =
        vestim::estimators::spec::catalogue(&vestim::estimators::spec::CatalogueConfig::default())
            .into_iter()
            .map(|s| s.name)
            .collect();
    for name in &args.estimators {
        if !all.contains(name) {
            anyhow::bail!(
                "--estimators {name}: no such estimator; choose from {}",
                all.join(", ")
            );
        }
    }
    if args.scan.iter().any(|s| s == "none") && args.scan.len() > 1 {
        anyhow::bail!("--scan none means no scan; do not list estimators beside it");
    }
    for name in args.scan.iter().filter(|s| *s != "none") {
        if !all.contains(name) {
            anyhow::bail!(
                "--scan {name}: no such estimator; choose from {} (or `none`)",
                all.join(", ")
            );
        }
        if !args.estimators.is_empty() && !args.estimators.contains(name) {
            anyhow::bail!(
                "--scan {name}: the estimator is not trained in this run (--estimators {}); add it to --estimators or scan another",
                args.estimators.join(",")
            );
        }
    }
    if let Some(s) = &args.seeds {
        cfg.seeds = s.resolve(args.seed).map_err(anyhow::Error::msg)?;
    }
    cfg.estimators = args.estimators.clone();
    let mut names: Vec<String> = vestim::estimators::spec::catalogue(&Default::default())
        .into_iter()
        .map(|s| s.name)
        .collect();
    names.extend(["fz", "fy", "slip"].map(String::from));
    cfg.best_arch = vestim::estimators::spec::ArchPlan::parse(&args.best_arch, &names)
        .map_err(|e| anyhow::anyhow!("--best-arch: {e}"))?;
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
    let set = args.training_set.clone();
    // The comparison is with the other built-in set; a set of one's own is compared with the
    // paper's.
    let other = if args.no_compare {
        None
    } else if set.name == training_set::PAPER {
        Some(TrainingSet::extended())
    } else {
        Some(TrainingSet::paper())
    };
    cfg = cfg.with_training_sets(set, other);
    if let Some(k) = args.compare_seeds {
        if k > cfg.seeds.len() {
            anyhow::bail!(
                "--compare-seeds {k}: only {} training seeds are trained (--seeds); give at most that many",
                cfg.seeds.len()
            );
        }
        cfg.compare_seeds = k;
    }
    Ok(cfg)
}

pub fn run(args: &Args, backend: BackendArg) -> Result<()> {
    let cfg = config(args)?;
    vestim::fsio::check_output_folder(&args.out)?;
    let mut engine = engine(backend)?;
    // OUT is built aside and swapped in whole when the run completes; its scan moves along so
    // that a rerun resumes it.
    const KEEP: &[&str] = &["scan"];
    let staged = vestim::fsio::OutputDir::begin(&args.out, KEEP)?;
    let dir = staged.path().to_path_buf();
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
        &dir,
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
            Event::Note(n) => bar.suspend(|| note!("{n}")),
        },
        &|| stop.load(Ordering::SeqCst),
    );
    bar.finish_and_clear();
    let outputs = match result {
        Ok(o) => o,
        Err(e) => {
            staged.abort(KEEP);
            return Err(e).context("vestim reproduce");
        }
    };
    let total = started.elapsed().as_secs_f64();
    let mut timings = serde_json::Map::new();
    for (stage, secs) in &outputs.timings {
        note!("{:>10}: {secs:7.1} s", stage.name());
        timings.insert(stage.name().into(), serde_json::json!(secs));
    }
    note!("{:>10}: {total:7.1} s on {}", "total", outputs.engine);
    timings.insert("total".into(), serde_json::json!(total));
    timings.insert("engine".into(), serde_json::json!(outputs.engine));
    let tpath = dir.join("timings.json");
    vestim::fsio::atomic_write_bytes(&tpath, serde_json::to_string_pretty(&timings)?.as_bytes())?;
    let out = staged.commit()?;
    let moved = |p: &std::path::Path| out.join(p.strip_prefix(&dir).unwrap_or(p));
    outln!("{}", moved(&outputs.report_md).display());
    outln!("{}", moved(&outputs.report_html).display());
    Ok(())
}
