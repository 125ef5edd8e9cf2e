//! `vestim train-estimators`: train every virtual sensor of the paper in one batch and save the
//! integrated estimator.

use crate::cli::output::{note, outln};
use crate::cli::BackendArg;
use anyhow::{bail, Result};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use vestim::data::trim::TrimRule;
use vestim::estimators::spec::{catalogue, ArchPlan, CatalogueConfig};
use vestim::estimators::train::{
    train_estimators_over_seeds, RestartUse, TrainConfig, TrainProgress,
};
use vestim::experiments::reproduce::seed_model_path;
use vestim::experiments::study::{self, Run};
use vestim::experiments::training_set::TrainingSet;
use vestim::fsio;
use vestim::report::table::fmt_sig;
use vestim::vehicle::VehicleParams;

/// What `--keep` keeps of the restarts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Keep {
    /// The mean of every restart.
    Ensemble,
    /// The restart with the lowest validation error.
    Best,
}

/// Arguments of `vestim train-estimators`.
#[derive(Debug, clap::Args)]
#[command(after_long_help = "\
What is trained (Khaled et al., section 4): per wheel an Fz network (inputs ax, ay; 19 hidden),
an Fy network (ay, delta_sw; 40 hidden; trained only while turning) and a slip network (vx,
omega_w, fz_w; 53 hidden), one yaw-rate network (omega_fl-omega_fr, omega_fl-omega_rl, ay;
37 hidden) and one body-sideslip network (ay, yaw_rate, vx, delta_sw; --beta-hidden), all in
one lock-step BFGS batch with --restarts initialisations each, kept as an averaged ensemble
(or only the best on validation, --keep best).

Training data: a simulated training set (--training-set: `paper`, the paper's slalom and
velocity profile, by default; `extended`, the paper's runs plus braking and accelerating in
bends at 45, 95 and 120 km/h on friction 0.6-1.0 with the car x0.8-x1.15; or a training-set
TOML file like assets/training_sets/extended.toml), or your own logs with --data (CSV with
vestim's channel names and a `name [unit]` header). Each log is filtered, trimmed and split
into training and validation blocks on its own, so validation data come from the training
logs only. The double lane change and the cease manoeuvre are never used here, nor the test
conditions (60 km/h, friction 0.5, the loaded car; a set that holds one is refused); judge the
result with `vestim evaluate`.

Seeds: --seeds K trains the whole catalogue once per seed (K seeds from --seed on, or a
range A..B or a list A,B,C), every seed's networks in one batch, and writes one model per
seed beside --out: estimators.json -> estimators.seed-1.json, estimators.seed-2.json, ...
`vestim evaluate --model estimators.json --seeds K` (the same seeds) then reports every figure
as the median over the seeds with its range. The defaults (epochs, max-fail, restarts) are
the library's, the same as `vestim reproduce`'s.

Architectures: --arch mlp (the paper's networks, the default), cascade (each network also has
direct input-to-output weights, MATLAB's cascadeforwardnet: beyond the training data its
estimate continues along a plane instead of going flat), greybox (the estimator's physical
structure, linear in its parameters: eq. 1's 1, ax, ay, ax*ay for Fz, eq. 4's wheel-speed
differences for the yaw rate, the single-track model's terms for Fy and beta, fitted by least
squares on the training samples, with a plain network on the residual; slip has no such
structure and stays plain), physics (that structure alone, no network), greybox+vx and
physics+vx (the yaw rate's structure with vx as a fourth input: eq. 4 with the rolling radius
shrinking under the lateral load transfer, the term ay*vx; the others have no such input and
take greybox or physics), greybox+lp and physics+lp (Fz's structure with ax and ay also
through a second-order low-pass, the load that follows the sprung body's pitch and roll:
1, ax, ay, ax*ay, lowpass(ax), lowpass(ay), each filter chosen from a grid by least squares
on the training blocks; stepped on the log's time t, which the exports then read too; the
others take greybox or physics), greybox+fz and physics+fz (the yaw rate's structure with each
front wheel's rolling radius at its load, vx*fz_fl and vx*fz_fr, the loads read from the Fz
estimators at run time and from the Fz structures with the body's dynamics in training; only
with fz_fl and fz_fr in the model), or auto (all of them trained from the same starts, and per
estimator one kept). Exceptions per estimator or family: --arch mlp,fz=greybox,yaw_rate=auto.

The choice (auto): each candidate's RMSE on the validation blocks and its median absolute
error on each held-in log, driving that is neither trained on nor a test (by default the
extended set's runs that the simulated training set lacks: braking and throttle in bends on
other roads and loads; with --data, the logs given with --held-in), each as a ratio to the
best candidate's; the candidate whose worst ratio is smallest is kept, so it must hold where
the training drove and on driving it never saw. (The median, because locked and spinning
wheels in a few hundred samples of a held-in run make every estimator fail there, and would
decide an RMSE.) The summary lists every candidate's validation RMSE and worst
ratio. With --no-held-in (or no held-in logs) the lowest validation RMSE wins.

Examples:
  vestim train-estimators --out estimators.json
  vestim train-estimators --arch auto --out estimators.json
  vestim train-estimators --data a.csv --data b.csv --held-in c.csv --arch auto
  vestim train-estimators --seeds 5 --out estimators.json   (estimators.seed-1..5.json)
  vestim --backend cpu train-estimators --epochs 300 --seed 7
  vestim train-estimators --training-set extended --out extended.json
  vestim train-estimators --training-set my_set.toml --out mine.json
  vestim train-estimators --data slalom.csv --data accel.csv --out measured.json")]
pub struct Args {
    /// Where to write the integrated estimator (one JSON file).
    #[arg(long, value_name = "FILE", default_value = "estimators.json")]
    pub out: PathBuf,
    /// Seed of the validation split and the initial weights (the first seed with --seeds).
    #[arg(long, default_value_t = 1, allow_hyphen_values = true, value_parser = crate::cli::values::seed)]
    pub seed: u64,
    /// Train once per seed: K (K seeds from --seed on), a range A..B or a list A,B,C; writes
    /// OUT's stem.seed-S.json for each seed S instead of OUT.
    #[arg(long, allow_hyphen_values = true, value_parser = crate::cli::values::seeds)]
    pub seeds: Option<crate::cli::values::Seeds>,
    /// Most BFGS iterations per network (MATLAB trainbfg's `epochs`).
    #[arg(long, default_value_t = TrainConfig::new(1).epochs, allow_hyphen_values = true, value_parser = crate::cli::values::epochs)]
    pub epochs: usize,
    /// Consecutive validation failures that stop a network (trainbfg's `max_fail`; its 6 stops
    /// the slip networks far too early on block validation). The best-validation epoch is kept.
    #[arg(long, default_value_t = TrainConfig::new(1).max_fail, allow_hyphen_values = true, value_parser = crate::cli::values::max_fail)]
    pub max_fail: usize,
    /// Initialisations per estimator.
    #[arg(long, default_value_t = TrainConfig::new(1).restarts, allow_hyphen_values = true, value_parser = crate::cli::values::restarts)]
    pub restarts: usize,
    /// What to keep of the restarts: `ensemble` averages them all (tamer where a test
    /// manoeuvre leaves the training data), `best` keeps the one with the lowest validation
    /// error (one network per estimator, as the paper).
    #[arg(long, value_enum, default_value_t = Keep::Ensemble)]
    pub keep: Keep,
    /// Architecture per estimator: `mlp`, `cascade`, `greybox`, `physics` or `auto` (keep
    /// whichever validates best), with exceptions as NAME=CHOICE (`mlp,fz=greybox`); see the
    /// long help.
    #[arg(long, default_value = "mlp", value_name = "PLAN")]
    pub arch: String,
    /// Share of each training log held out (in 1 s blocks) for early stopping, in [0, 1).
    #[arg(long, default_value_t = 0.15, allow_hyphen_values = true, value_parser = crate::cli::values::share)]
    pub validation: f64,
    /// Trimming: keep a sample when its range-normalised inputs moved more than this from the
    /// last kept one (0 keeps everything that changes; see `vestim::data::trim`).
    #[arg(long, default_value_t = TrimRule::default().input_step, allow_hyphen_values = true, value_parser = crate::cli::values::trim_step)]
    pub trim_step: f64,
    /// Trimming: keep at least one sample in every N (0: no floor), so that long steady
    /// stretches keep their weight in the fit.
    #[arg(long, default_value_t = TrimRule::default().max_gap, allow_hyphen_values = true, value_parser = crate::cli::values::gap)]
    pub trim_max_gap: usize,
    /// Do not trim the training logs at all.
    #[arg(long)]
    pub no_trim: bool,
    /// Hidden units of the body-sideslip network (the paper has none; `vestim scan --estimator
    /// beta` chooses one).
    #[arg(long, default_value_t = CatalogueConfig::DEFAULT_BETA_HIDDEN, allow_hyphen_values = true, value_parser = crate::cli::values::hidden)]
    pub beta_hidden: usize,
    /// Smallest steering-wheel angle at which the Fy networks are trained [deg].
    #[arg(long, default_value_t = CatalogueConfig::DEFAULT_FY_MIN_STEERING.to_degrees(), allow_hyphen_values = true, value_parser = crate::cli::values::angle_deg)]
    pub fy_min_steering_deg: f64,
    /// Vehicle parameter file (TOML) to simulate with; the built-in E30 325i by default.
    #[arg(long, value_name = "FILE")]
    pub vehicle: Option<PathBuf>,
    /// Train on these logs instead of the simulated training manoeuvres (repeatable).
    #[arg(long = "data", value_name = "FILE", conflicts_with = "training_set")]
    pub data: Vec<PathBuf>,
    /// The simulated training set: `paper` (the paper's slalom and velocity profile),
    /// `extended` (plus braking and accelerating in bends, friction 0.6-1.0, mass x0.8-x1.15)
    /// or a training-set TOML file.
    #[arg(long, value_name = "SET", value_parser = crate::cli::values::training_set)]
    pub training_set: Option<vestim::experiments::training_set::TrainingSet>,
    /// Channel map (TOML) for logs with a logger's channel names and units, CSV or MDF 4;
    /// `vestim channels --map-template` prints one.
    #[arg(long, value_name = "FILE")]
    pub map: Option<PathBuf>,
    /// Held-in logs for the choice between candidates (--arch auto): driving that is neither
    /// trained on nor a test (repeatable; with --map like --data). By default, the extended
    /// set's runs that the simulated training set lacks; none with --data.
    #[arg(long = "held-in", value_name = "FILE")]
    pub held_in: Vec<PathBuf>,
    /// Choose between candidates on the training logs' validation blocks alone.
    #[arg(long, conflicts_with = "held_in")]
    pub no_held_in: bool,
}

/// Logs from files (CSV or MDF 4, through `map`), labelled by their paths.
fn read_logs(paths: &[PathBuf], map: Option<&Path>) -> Result<Vec<Run>> {
    paths
        .iter()
        .map(|p| {
            Ok(study::Run {
                label: p.display().to_string(),
                log: crate::cli::channels::read_log(p, map)?,
            })
        })
        .collect()
}

/// The held-in logs the choice between candidates is judged on (see `--held-in`).
fn held_in_logs(args: &Args, vehicle: &VehicleParams) -> Result<Vec<Run>> {
    if args.no_held_in {
        return Ok(Vec::new());
    }
    if !args.held_in.is_empty() {
        return read_logs(&args.held_in, args.map.as_deref());
    }
    if !args.data.is_empty() {
        return Ok(Vec::new());
    }
    let set = args.training_set.clone().unwrap_or_else(TrainingSet::paper);
    Ok(set.held_in().simulate(vehicle, &mut |_, _| {})?)
}

/// The training logs: `--data` files, or the simulated training manoeuvres.
fn training_logs(args: &Args, vehicle: &VehicleParams) -> Result<Vec<Run>> {
    if !args.data.is_empty() {
        return read_logs(&args.data, args.map.as_deref());
    }
    let set = args.training_set.clone().unwrap_or_else(TrainingSet::paper);
    let bar = ProgressBar::new(1000);
    bar.set_style(
        ProgressStyle::with_template("{spinner} simulating {msg} [{bar:40}] {percent:>3}%")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    let runs = set.simulate(vehicle, &mut |name, fraction| {
        if bar.message() != name {
            bar.set_message(name.to_string());
        }
        bar.set_position((1000.0 * fraction) as u64);
    });
    bar.finish_and_clear();
    Ok(runs?)
}

pub fn run(args: &Args, backend: BackendArg) -> Result<()> {
    let mut inputs: Vec<(&str, &Path)> =
        args.data.iter().map(|d| ("--data", d.as_path())).collect();
    inputs.extend(args.held_in.iter().map(|d| ("--held-in", d.as_path())));
    if let Some(both) = args.held_in.iter().find(|h| args.data.contains(h)) {
        anyhow::bail!(
            "{} is given both as --data and as --held-in: a held-in log must not be trained on; give each log once",
            both.display()
        );
    }
    if let Some(v) = &args.vehicle {
        inputs.push(("--vehicle", v));
    }
    let seeds = args
        .seeds
        .as_ref()
        .map(|s| s.resolve(args.seed))
        .transpose()
        .map_err(anyhow::Error::msg)?;
    if seeds.is_some() {
        // One file per seed beside --out's name: it must name a file, not a stream, a device
        // or a folder.
        let out = &args.out;
        let not_a_file = if out.is_dir() || out.as_os_str().to_string_lossy().ends_with('/') {
            Some("a folder")
        } else if fsio::is_stdout(out) {
            Some("standard output")
        } else if fsio::is_special(out) {
            Some("a device")
        } else {
            None
        };
        if let Some(what) = not_a_file {
            bail!(
                "--out {} with --seeds: each seed is written to its own file beside --out's name (--out m.json writes m.seed-1.json, ...), so --out must name a file, not {what}",
                out.display()
            );
        }
    }
    let outs: Vec<PathBuf> = match &seeds {
        Some(seeds) => seeds
            .iter()
            .map(|s| seed_model_path(&args.out, *s))
            .collect(),
        None => vec![args.out.clone()],
    };
    for out in &outs {
        fsio::refuse_output_over_input("--out", out, &inputs)?;
    }
    let seeds = seeds.unwrap_or_else(|| vec![args.seed]);
    let (vehicle, vehicle_label) = study::vehicle_or_builtin(args.vehicle.as_deref())?;
    let logs = training_logs(args, &vehicle)?;
    let labelled = study::labelled(&logs);
    let specs = catalogue(&CatalogueConfig {
        fy_min_steering: args.fy_min_steering_deg.to_radians(),
        beta_hidden: args.beta_hidden,
        ..CatalogueConfig::default()
    });
    let mut names: Vec<String> = specs.iter().map(|s| s.name.clone()).collect();
    for v in vestim::estimators::spec::Variable::ALL {
        if v.per_wheel() {
            names.push(v.name().to_string());
        }
    }
    let arch = ArchPlan::parse(&args.arch, &names).map_err(|e| anyhow::anyhow!("--arch: {e}"))?;
    // The whole batch trains at once: check that it fits before anything is allocated.
    let need = specs
        .iter()
        .map(|s| {
            vestim::resources::bfgs_network_bytes(
                vestim::resources::mlp_params(s.inputs.len(), s.hidden) + s.inputs.len(),
            )
            .saturating_mul(arch.choice(s).candidates().len() as u64)
        })
        .fold(0u64, u64::saturating_add)
        .saturating_mul(args.restarts as u64)
        .saturating_mul(seeds.len() as u64);
    vestim::resources::check(
        need,
        None,
        format!(
            "training {} estimators with {} restarts each over {} seeds ({} networks in one batch)",
            specs.len(),
            args.restarts,
            seeds.len(),
            specs.len() * args.restarts * seeds.len()
        ),
        "use fewer --restarts or --seeds",
    )?;
    let mut cfg = TrainConfig::new(args.seed);
    cfg.arch = arch;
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
    // Held-in logs only where the plan leaves a choice.
    let choice = specs.iter().any(|s| cfg.arch.leaves_choice(s));
    let held_in = if choice {
        held_in_logs(args, &vehicle)?
    } else {
        if !args.held_in.is_empty() {
            note!("--held-in is not used: --arch leaves no estimator a choice between candidates");
        }
        Vec::new()
    };
    if choice {
        let blocks = if args.validation > 0.0 {
            "the validation blocks and "
        } else {
            ""
        };
        if held_in.is_empty() {
            note!("choosing between candidates on the validation blocks alone (no held-in logs)");
        } else {
            note!(
                "choosing between candidates on {blocks}{} held-in logs: {}",
                held_in.len(),
                held_in
                    .iter()
                    .map(|r| r.label.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
    }
    let held_in_labelled = study::labelled(&held_in);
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
    let models = train_estimators_over_seeds(
        &specs,
        &labelled,
        &held_in_labelled,
        &cfg,
        &seeds,
        engine.as_mut(),
        &mut |p| match p {
            TrainProgress::Datasets(reports) => {
                bar.suspend(|| {
                    for r in reports {
                        note!("{r}");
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
        },
    )?;
    bar.finish_and_clear();
    let secs = started.elapsed().as_secs_f64();
    // Every seed's file or none: a failed write leaves the last run's set as it was.
    let texts: Vec<String> = models.iter().map(|m| m.to_json()).collect();
    let files: Vec<(&Path, &[u8])> = outs
        .iter()
        .zip(&texts)
        .map(|(o, t)| (o.as_path(), t.as_bytes()))
        .collect();
    fsio::write_all_or_none(&files)?;
    let networks: usize = specs
        .iter()
        .map(|s| {
            let c = cfg.arch.choice(s).candidates_for(s);
            c.iter().filter(|c| c.network).count()
        })
        .sum();
    note!(
        "trained {} estimators ({} networks) over {} seed{} on {} in {secs:.1} s",
        specs.len(),
        networks * args.restarts * seeds.len(),
        seeds.len(),
        if seeds.len() == 1 { "" } else { "s" },
        engine.name()
    );
    for ((model, out), seed) in models.iter().zip(&outs).zip(&seeds) {
        if seeds.len() > 1 {
            note!("seed {seed}:");
        }
        for e in model.estimators() {
            let t = &e.training;
            let chosen = if t.candidates.is_empty() {
                String::new()
            } else {
                let sig = |v: Option<f64>| v.map_or("-".into(), |v| fmt_sig(v, 4));
                let held = t.candidates.iter().map(|c| c.held_in_rmse.len()).max();
                let c: Vec<String> = t
                    .candidates
                    .iter()
                    .map(|c| match c.score.filter(|_| held > Some(0)) {
                        Some(r) => format!("{} {} x{r:.3}", c.candidate, sig(c.validation_rmse)),
                        None => format!("{} {}", c.candidate, sig(c.validation_rmse)),
                    })
                    .collect();
                match held.filter(|&h| h > 0) {
                    Some(h) => format!(
                        "  [validation RMSE, and worst ratio to the best over validation and {h} held-in logs: {}]",
                        c.join(", ")
                    ),
                    None => format!("  [validation RMSE {}]", c.join(", ")),
                }
            };
            if e.networks.is_empty() {
                note!(
                    "  {:<9} {}  train MSE {:.3e}  validation MSE {}{chosen}",
                    e.spec.name,
                    e.describe(),
                    t.train_loss,
                    t.validation_loss.map_or("-".into(), |v| format!("{v:.3e}")),
                );
                continue;
            }
            note!(
                "  {:<9} {}-{}-1 {}  restart {}/{}  {} epochs  train MSE {:.3e}  validation MSE {}  ({}){chosen}",
                e.spec.name,
                e.spec.inputs.len(),
                e.spec.hidden,
                e.structure(),
                t.restart + 1,
                t.restarts,
                t.epochs,
                t.train_loss,
                t.validation_loss.map_or("-".into(), |v| format!("{v:.3e}")),
                t.stop_reason
            );
        }
        outln!("{}", out.display());
    }
    Ok(())
}
