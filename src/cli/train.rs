//! `vestim train`: fit one network to columns of any CSV and save the model.

use crate::cli::output::note;
use crate::cli::BackendArg;
use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::path::{Path, PathBuf};
use vestim::data::divide::Division;
use vestim::log::Log;
use vestim::nn::{Channel, Init};
use vestim::optim::TrainSettings;
use vestim::training::fit::{fit, Data, FitSettings};

/// Arguments of `vestim train`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// CSV file with a header line; columns may be `name [unit]` (as vestim's logs) or plain names.
    #[arg(long, value_name = "FILE")]
    pub data: PathBuf,
    /// Channel map (TOML) for logs with a logger's channel names and units, CSV or MDF 4;
    /// `vestim channels --map-template` prints one.
    #[arg(long, value_name = "FILE")]
    pub map: Option<PathBuf>,
    /// Input columns, comma-separated (1 to 8), e.g. `ax,ay`.
    #[arg(long, value_delimiter = ',', required = true, value_name = "NAMES")]
    pub inputs: Vec<String>,
    /// The column to estimate.
    #[arg(long, value_name = "NAME")]
    pub target: String,
    /// Hidden tanh units (the paper uses 19 for Fz, 40 for Fy, 53 for slip, 37 for yaw rate).
    #[arg(long, value_name = "H", allow_hyphen_values = true, value_parser = crate::cli::values::hidden)]
    pub hidden: usize,
    /// Network architecture: `mlp` (the paper's) or `cascade` (with direct input-to-output
    /// weights, which extrapolate along a plane beyond the training data).
    #[arg(long, value_enum, default_value_t = crate::cli::values::ArchArg::Mlp)]
    pub arch: crate::cli::values::ArchArg,
    /// Seed of the 70/15/15 split and the initial weights; the same seed gives the same model.
    #[arg(long, default_value_t = 0, allow_hyphen_values = true, value_parser = crate::cli::values::seed)]
    pub seed: u64,
    /// Most BFGS iterations (trainbfg's `epochs`).
    #[arg(long, default_value_t = 1000, allow_hyphen_values = true, value_parser = crate::cli::values::epochs)]
    pub epochs: usize,
    /// Stop when the training MSE (on outputs normalised to [-1, 1]) falls to this value.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true, value_parser = crate::cli::values::non_negative)]
    pub goal: f64,
    /// Stop when the gradient's 2-norm falls to this value.
    #[arg(long, default_value_t = 1e-6, allow_hyphen_values = true, value_parser = crate::cli::values::non_negative)]
    pub min_grad: f64,
    /// Stop after this many validation checks in a row without improvement.
    #[arg(long, default_value_t = 6, allow_hyphen_values = true, value_parser = crate::cli::values::max_fail)]
    pub max_fail: usize,
    /// Percentages for training, validation and test, e.g. `70,15,15`; `100,0,0` trains on all
    /// rows without early stopping.
    #[arg(long, default_value = "70,15,15", value_name = "T,V,E", allow_hyphen_values = true, value_parser = crate::cli::values::split)]
    pub split: crate::cli::values::Split,
    /// Initial weights: Nguyen-Widrow (as MATLAB's initnw) or uniform in [-0.5, 0.5].
    #[arg(long, value_enum, default_value_t = InitArg::NguyenWidrow)]
    pub init: InitArg,
    /// Train on raw values instead of normalising inputs and target to [-1, 1] (mapminmax).
    #[arg(long)]
    pub no_normalize: bool,
    /// Where to write the model (JSON).
    #[arg(long, default_value = "model.json", value_name = "FILE")]
    pub out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Initialisation choices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum InitArg {
    /// Nguyen-Widrow hidden layer, uniform [-1, 1] output layer.
    NguyenWidrow,
    /// Every weight uniform in [-0.5, 0.5].
    Uniform,
}

/// Sample-major inputs and the target column of `log`, with their channels.
pub fn columns(log: &Log, names: &[String], path: &Path) -> Result<(Vec<Channel>, Vec<f64>)> {
    let mut cols = Vec::with_capacity(names.len());
    let mut channels = Vec::with_capacity(names.len());
    for name in names {
        let col = log
            .column(name)
            .with_context(|| format!("reading column `{name}` of {}", path.display()))?;
        let info = &log.channels()[log.index_of(name).expect("the column exists")];
        channels.push(Channel {
            name: info.name.clone(),
            unit: info.unit.clone(),
        });
        cols.push(col);
    }
    let n = log.len();
    let mut x = Vec::with_capacity(n * names.len());
    for k in 0..n {
        x.extend(cols.iter().map(|c| c[k]));
    }
    Ok((channels, x))
}

pub fn run(args: &Args, backend: BackendArg) -> Result<()> {
    crate::cli::values::distinct_names("--inputs", &args.inputs)?;
    if args.inputs.contains(&args.target) {
        bail!(
            "the target `{}` is also listed in --inputs; a network cannot read what it estimates",
            args.target
        );
    }
    let mut inputs: Vec<(&str, &std::path::Path)> = vec![("--data", &args.data)];
    if let Some(m) = &args.map {
        inputs.push(("--map", m));
    }
    vestim::fsio::refuse_output_over_input("--out", &args.out, &inputs)?;
    if args.inputs.contains(&args.target) {
        bail!("the target `{}` is also listed as an input", args.target);
    }
    let log = crate::cli::channels::read_table(&args.data, args.map.as_deref())
        .with_context(|| format!("reading {}", args.data.display()))?;
    if log.is_empty() {
        bail!(
            "{} has a header but no data rows; training needs rows of numbers",
            args.data.display()
        );
    }
    let [t_pct, v_pct, e_pct] = args.split.0;
    // Each share needs at least one row, or it silently disappears.
    for (pct, what) in [(v_pct, "validation"), (e_pct, "test")] {
        if pct > 0.0 && ((log.len() as f64) * pct / 100.0).round() < 1.0 {
            bail!(
                "{} has {} rows: too few for a {what} share of {pct} % (--split {}); use more rows or --split 100,0,0 to train on every row without early stopping",
                args.data.display(),
                log.len(),
                args.split
            );
        }
    }
    let (inputs, x) = columns(&log, &args.inputs, &args.data)?;
    let (mut out, y) = columns(&log, std::slice::from_ref(&args.target), &args.data)?;
    let output = out.remove(0);

    let train = TrainSettings::default()
        .with_epochs(args.epochs)
        .with_goal(args.goal)?
        .with_min_grad(args.min_grad)?
        .with_max_fail(args.max_fail)?;
    let init = match args.init {
        InitArg::NguyenWidrow => Init::NguyenWidrow,
        InitArg::Uniform => Init::Uniform { scale: 0.5 },
    };
    let settings = FitSettings::new(args.hidden)
        .context("--hidden")?
        .with_arch(args.arch.into())
        .with_seed(args.seed)
        .with_init(init)?
        .with_division(Division::new(t_pct, v_pct, e_pct).context("--split")?)
        .with_normalization(!args.no_normalize)
        .with_train(train);

    let mut engine = super::engine(backend)?;
    if !args.quiet {
        note!(
            "training a {}-{}-1 {} network on {} rows of {} with the {} engine",
            inputs.len(),
            args.hidden,
            vestim::nn::Arch::from(args.arch),
            log.len(),
            args.data.display(),
            engine.name()
        );
    }
    let bar = progress_bar(args.epochs, args.quiet);
    let data = Data {
        inputs: &inputs,
        output: &output,
        x: &x,
        y: &y,
    };
    let fitted = fit(engine.as_mut(), &data, &settings, &mut |p| {
        let n = &p.networks[0];
        bar.set_position(n.epoch as u64);
        let val = n
            .validation_loss
            .map_or_else(|| "-".to_string(), |v| format!("{v:.3e}"));
        bar.set_message(format!("loss {:.3e}  val {val}", n.loss));
    })
    .context("training failed")?;
    bar.finish_and_clear();

    fitted
        .model
        .save(&args.out)
        .with_context(|| format!("saving the model to {}", args.out.display()))?;
    let r = &fitted.result;
    let scale = fitted
        .model
        .normalization
        .as_ref()
        .map_or(1.0, |n| n.mse_scale());
    let unit = if output.unit.is_empty() {
        String::new()
    } else {
        format!(" {}", output.unit)
    };
    note!(
        "stopped after {} epochs ({}); kept epoch {}",
        r.epochs,
        r.stop,
        r.best_epoch
    );
    note!(
        "training RMSE {:.4e}{unit}{}{}",
        (r.loss_at_best() * scale).sqrt(),
        r.validation_loss
            .get(r.best_epoch)
            .map_or(String::new(), |v| format!(
                ", validation RMSE {:.4e}{unit}",
                (v * scale).sqrt()
            )),
        fitted.test_loss.map_or(String::new(), |v| format!(
            ", test RMSE {:.4e}{unit}",
            (v * scale).sqrt()
        )),
    );
    note!("model written to {}", args.out.display());
    Ok(())
}

fn progress_bar(epochs: usize, quiet: bool) -> ProgressBar {
    let bar = ProgressBar::new(epochs as u64);
    if quiet {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    bar.set_style(
        ProgressStyle::with_template("epoch {pos:>5}/{len} [{bar:30}] {msg} ({elapsed})")
            .expect("the template is valid")
            .progress_chars("=> "),
    );
    bar
}
