//! `vestim estimate`: run the integrated estimator (the paper's Fig. 8) over a log.

use crate::cli::output::note;
use anyhow::{Context, Result};
use std::path::PathBuf;
use vestim::data::dataset::LabelledLog;
use vestim::estimators::integrated::IntegratedModel;
use vestim::log::Log;

/// Arguments of `vestim estimate`.
#[derive(Debug, clap::Args)]
#[command(after_long_help = "\
The log needs the channels the networks read, with vestim's names: ax, ay, delta_sw, vx,
yaw_rate and omega_fl, omega_fr, omega_rl, omega_rr (header cells `name [unit]`, SI units;
see `vestim channels`). Extra columns are ignored; the targets (fz_fl, ...) are not needed.
The output has one column per estimator, `<target>_est` (fz_fl_est [N], ..., beta_est [rad]),
`t` when the input has it, and 0/1 columns `turning` and `moving` that mark where the
lateral-force networks (turning) and the slip and sideslip networks (moving) were trained
to be valid.

Examples:
  vestim estimate --model estimators.json --data dlc.csv
  vestim estimate --model estimators.json --data measured.csv --out measured-est.csv")]
pub struct Args {
    /// The integrated-estimator file written by `vestim train-estimators`.
    #[arg(long, value_name = "FILE")]
    pub model: PathBuf,
    /// A CSV log with vestim's channel names: simulated (`vestim simulate`) or measured.
    #[arg(long, value_name = "FILE")]
    pub data: PathBuf,
    /// Channel map (TOML) for logs with a logger's channel names and units, CSV or MDF 4;
    /// `vestim channels --map-template` prints one.
    #[arg(long, value_name = "FILE")]
    pub map: Option<PathBuf>,
    /// Where to write the estimates (CSV); `-` for standard output.
    #[arg(long, value_name = "FILE", default_value = "estimates.csv")]
    pub out: PathBuf,
}

/// Reads an integrated-estimator file.
pub fn load_model(path: &std::path::Path) -> Result<IntegratedModel> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read model file {}", path.display()))?;
    Ok(IntegratedModel::from_json(
        &text,
        &path.display().to_string(),
    )?)
}

/// Refuses a log whose header gives a channel the networks read in another unit than they
/// were trained on (`ax [g]` for networks of `ax [m/s^2]`): they would read the numbers as
/// their own unit. A header cell without a unit is taken to be in the networks' unit.
pub fn check_units(model: &IntegratedModel, log: &Log, path: &std::path::Path) -> Result<()> {
    for e in model.estimators() {
        for input in e.input_channels() {
            let Some(i) = log.index_of(&input.name) else {
                continue;
            };
            let unit = &log.channels()[i].unit;
            if !unit.is_empty() && !input.unit.is_empty() && *unit != input.unit {
                anyhow::bail!(
                    "column `{}` of {} is in [{unit}] but the {} estimator was trained on [{}]; convert the column to [{}] (see `vestim channels`)",
                    input.name,
                    path.display(),
                    e.spec.name,
                    input.unit,
                    input.unit
                );
            }
        }
    }
    Ok(())
}

pub fn run(args: &Args) -> Result<()> {
    let mut inputs: Vec<(&str, &std::path::Path)> =
        vec![("--model", &args.model), ("--data", &args.data)];
    if let Some(m) = &args.map {
        inputs.push(("--map", m));
    }
    vestim::fsio::refuse_output_over_input("--out", &args.out, &inputs)?;
    let model = load_model(&args.model)?;
    let log = crate::cli::channels::read_log(&args.data, args.map.as_deref())?;
    if log.is_empty() {
        anyhow::bail!(
            "{} has a header but no data rows: there is nothing to estimate",
            args.data.display()
        );
    }
    check_units(&model, &log, &args.data)?;
    let label = args.data.display().to_string();
    let est = model.estimate(LabelledLog {
        label: &label,
        log: &log,
    })?;
    est.write_csv(&args.out)?;
    note!(
        "estimated {} channels over {} rows of {} -> {}",
        model.estimators().len(),
        est.len(),
        args.data.display(),
        args.out.display()
    );
    Ok(())
}
