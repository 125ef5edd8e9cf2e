//! `vestim train-estimators`: train every virtual sensor of the paper in one batch and save the
//! integrated estimator.

use crate::cli::BackendArg;
use anyhow::{bail, Result};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use vestim::data::dataset::LabelledLog;
use vestim::data::trim::TrimRule;
use vestim::estimators::spec::{catalogue, CatalogueConfig};
use vestim::estimators::train::{train_estimators, RestartUse, TrainConfig, TrainProgress};
use vestim::fsio;
use vestim::log::Log;
use vestim::vehicle::VehicleParams;

/// What `--keep` keeps of the restarts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Keep {
    /// The mean of every restart.
    Ensemble,
    /// The restart with the lowest validation error.
    Best,
}

/// The simulated training manoeuvres (the paper's §3.1).
pub const TRAINING_MANOEUVRES: [&str; 2] = ["slalom", "velocity_profile"];

/// Arguments of `vestim train-estimators`.
#[derive(Debug, clap::Args)]
#[command(after_long_help = "\
What is trained (Khaled et al., section 4): per wheel an Fz network (inputs ax, ay; 19 hidden),
an Fy network (ay, delta_sw; 40 hidden; trained only while turning) and a slip network (vx,
omega_w, fz_w; 53 hidden), one yaw-rate network (omega_fl-omega_fr, omega_fl-omega_rl, ay;
37 hidden) and one body-sideslip network (ay, yaw_rate, vx, delta_sw; --beta-hidden), all in
one lock-step BFGS batch with --restarts initialisations each, kept as an averaged ensemble
(or only the best on validation, --keep best).

Training data: the simulated slalom and velocity profile, or your own logs with --data (CSV
with vestim's channel names and a `name [unit]` header). Each log is filtered, trimmed and
split into training and validation blocks on its own. The double lane change and the cease
manoeuvre are never used here; judge the result with `vestim evaluate`.

Examples:
  vestim train-estimators --out estimators.json
  vestim --backend cpu train-estimators --epochs 300 --seed 7
  vestim train-estimators --data slalom.csv --data accel.csv --out measured.json")]
pub struct Args {
    /// Where to write the integrated estimator (one JSON file).
    #[arg(long, value_name = "FILE", default_value = "estimators.json")]
    pub out: PathBuf,
    /// Seed of the validation split and the initial weights.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Most BFGS iterations per network (MATLAB trainbfg's `epochs`).
    #[arg(long, default_value_t = 1000)]
    pub epochs: usize,
    /// Consecutive validation failures that stop a network (trainbfg's `max_fail`; its 6 stops
    /// the slip networks far too early on block validation). The best-validation epoch is kept.
    #[arg(long, default_value_t = 100)]
    pub max_fail: usize,
    /// Initialisations per estimator.
    #[arg(long, default_value_t = 3)]
    pub restarts: usize,
    /// What to keep of the restarts: `ensemble` averages them all (tamer where a test
    /// manoeuvre leaves the training data), `best` keeps the one with the lowest validation
    /// error (one network per estimator, as the paper).
    #[arg(long, value_enum, default_value_t = Keep::Ensemble)]
    pub keep: Keep,
    /// Share of each training log held out (in 1 s blocks) for early stopping, in [0, 1).
    #[arg(long, default_value_t = 0.15)]
    pub validation: f64,
    /// Trimming: keep a sample when its range-normalised inputs moved more than this from the
    /// last kept one (0 keeps everything that changes; see `vestim::data::trim`).
    #[arg(long, default_value_t = TrimRule::default().input_step)]
    pub trim_step: f64,
    /// Trimming: keep at least one sample in every N (0: no floor), so that long steady
    /// stretches keep their weight in the fit.
    #[arg(long, default_value_t = TrimRule::default().max_gap)]
    pub trim_max_gap: usize,
    /// Do not trim the training logs at all.
    #[arg(long)]
    pub no_trim: bool,
    /// Hidden units of the body-sideslip network (the paper has none; `vestim scan --estimator
    /// beta` chooses one).
    #[arg(long, default_value_t = CatalogueConfig::DEFAULT_BETA_HIDDEN)]
    pub beta_hidden: usize,
    /// Smallest steering-wheel angle at which the Fy networks are trained [deg].
    #[arg(long, default_value_t = CatalogueConfig::DEFAULT_FY_MIN_STEERING.to_degrees())]
    pub fy_min_steering_deg: f64,
    /// Vehicle parameter file (TOML) to simulate with; the built-in E30 325i by default.
    #[arg(long, value_name = "FILE")]
    pub vehicle: Option<PathBuf>,
    /// Train on these logs instead of the simulated training manoeuvres (repeatable).
    #[arg(long = "data", value_name = "FILE")]
    pub data: Vec<PathBuf>,
}

/// The vehicle of `--vehicle`, or the built-in one, with a label for reports.
pub fn vehicle(path: Option<&Path>) -> Result<(VehicleParams, String)> {
    match path {
        Some(p) => Ok((VehicleParams::load(p)?, p.display().to_string())),
        None => {
            let v = VehicleParams::e30_325i();
            let name = v.name.clone();
            Ok((v, name))
        }
    }
}

/// The training logs: `--data` files, or the simulated training manoeuvres.
fn training_logs(args: &Args, vehicle: &VehicleParams) -> Result<Vec<(String, Log)>> {
    if !args.data.is_empty() {
        return args
            .data
            .iter()
            .map(|p| Ok((p.display().to_string(), Log::read_csv(p)?)))
            .collect();
    }
    crate::cli::evaluate::simulate_all(&TRAINING_MANOEUVRES, vehicle, 1.0)
}

pub fn run(args: &Args, backend: BackendArg) -> Result<()> {
    if !(0.0..1.0).contains(&args.validation) {
        bail!(
            "--validation {} must be in [0, 1): it is the share of each training log held out",
            args.validation
        );
    }
    let (vehicle, vehicle_label) = vehicle(args.vehicle.as_deref())?;
    let logs = training_logs(args, &vehicle)?;
    let labelled: Vec<LabelledLog> = logs
        .iter()
        .map(|(label, log)| LabelledLog { label, log })
        .collect();
    let specs = catalogue(&CatalogueConfig {
        fy_min_steering: args.fy_min_steering_deg.to_radians(),
        beta_hidden: args.beta_hidden,
        ..CatalogueConfig::default()
    });
    let mut cfg = TrainConfig::new(args.seed);
    cfg.epochs = args.epochs;
    cfg.max_fail = args.max_fail;
    cfg.restarts = args.restarts;
    cfg.use_restarts = match args.keep {
        Keep::Ensemble => RestartUse::Ensemble,
        Keep::Best => RestartUse::Best,
    };
    cfg.dataset.split.validation_fraction = args.validation;
    cfg.dataset.trim = (!args.no_trim).then(|| TrimRule {
        input_step: args.trim_step,
        max_gap: args.trim_max_gap,
        ..TrimRule::default()
    });
    cfg.vehicle = Some(if args.data.is_empty() {
        vehicle_label
    } else {
        "measured or user logs".into()
    });
    let mut engine = crate::cli::engine(backend)?;
    let bar = ProgressBar::new(1);
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} training [{bar:40}] {percent:>3}% {elapsed_precise} eta {eta} {msg}",
        )
        .expect("a valid template")
        .progress_chars("=> "),
    );
    let started = std::time::Instant::now();
    let model = train_estimators(&specs, &labelled, &cfg, engine.as_mut(), &mut |p| match p {
        TrainProgress::Datasets(reports) => {
            bar.suspend(|| {
                for r in reports {
                    eprintln!("{r}");
                }
            });
        }
        TrainProgress::Round {
            round,
            active,
            networks,
            epochs_done,
            epochs_total,
        } => {
            bar.set_length(*epochs_total as u64);
            bar.set_position(*epochs_done as u64);
            bar.set_message(format!(
                "round {round}, {active} of {networks} networks active"
            ));
        }
    })?;
    bar.finish_and_clear();
    let secs = started.elapsed().as_secs_f64();
    fsio::atomic_write_bytes(&args.out, model.to_json().as_bytes())?;
    eprintln!(
        "trained {} estimators ({} networks) on {} in {secs:.1} s",
        model.estimators().len(),
        model.estimators().len() * args.restarts,
        model.metadata.engine
    );
    for e in model.estimators() {
        let t = &e.training;
        eprintln!(
            "  {:<9} {}-{}-1  restart {}/{}  {} epochs  train MSE {:.3e}  validation MSE {}  ({})",
            e.spec.name,
            e.spec.inputs.len(),
            e.spec.hidden,
            t.restart + 1,
            t.restarts,
            t.epochs,
            t.train_loss,
            t.validation_loss.map_or("-".into(), |v| format!("{v:.3e}")),
            t.stop_reason
        );
    }
    println!("{}", args.out.display());
    Ok(())
}
