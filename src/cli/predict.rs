//! `vestim predict`: apply a saved model to a CSV and write its estimates as CSV.

use crate::cli::output::note;
use crate::cli::train::columns;
use anyhow::{bail, Context, Result};
use std::path::PathBuf;
use vestim::log::{ChannelInfo, Log};
use vestim::nn::Model;

/// Arguments of `vestim predict`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Model written by `vestim train`.
    #[arg(long, value_name = "FILE")]
    pub model: PathBuf,
    /// CSV with (at least) the model's input columns; `name [unit]` or plain header names.
    #[arg(long, value_name = "FILE")]
    pub data: PathBuf,
    /// Channel map (TOML) for logs with a logger's channel names and units, CSV or MDF 4;
    /// `vestim channels --map-template` prints one.
    #[arg(long, value_name = "FILE")]
    pub map: Option<PathBuf>,
    /// Where to write the estimates (CSV); standard output if absent or `-`.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

pub fn run(args: &Args, backend: crate::cli::BackendArg) -> Result<()> {
    if let Some(out) = &args.out {
        let mut inputs = vec![("--model", args.model.as_path()), ("--data", &args.data)];
        if let Some(m) = &args.map {
            inputs.push(("--map", m));
        }
        vestim::fsio::refuse_output_over_input("--out", out, &inputs)?;
    }
    let model = Model::load(&args.model)?;
    let log = crate::cli::channels::read_table(&args.data, args.map.as_deref())
        .with_context(|| format!("reading {}", args.data.display()))?;
    if log.is_empty() {
        bail!(
            "{} has a header but no data rows: there is nothing to estimate",
            args.data.display()
        );
    }
    let names: Vec<String> = model.inputs.iter().map(|c| c.name.clone()).collect();
    let (_, x) = columns(&log, &names, &args.data)?;
    for (c, info) in model.inputs.iter().zip(&names) {
        let unit = &log.channels()[log.index_of(info).expect("column exists")].unit;
        if !unit.is_empty() && !c.unit.is_empty() && unit != &c.unit {
            bail!(
                "column `{}` of {} is in [{unit}] but the model was trained on [{}]",
                c.name,
                args.data.display(),
                c.unit
            );
        }
        if !unit.is_empty() && c.unit.is_empty() {
            note!(
                "note: column `{}` of {} is in [{unit}], but the model records no unit for it (it was trained on a header without units): nothing can check that it is the unit the model learned",
                c.name,
                args.data.display()
            );
        }
    }
    if let Some(i) = log.index_of(&model.output.name) {
        let unit = &log.channels()[i].unit;
        if !unit.is_empty() && !model.output.unit.is_empty() && unit != &model.output.unit {
            bail!(
                "target column `{}` of {} is in [{unit}] but the model estimates it in [{}]; convert it with --map",
                model.output.name,
                args.data.display(),
                model.output.unit
            );
        }
    }
    let mut engine = crate::cli::engine(backend)?;
    let estimate = vestim::engine::predict_model(&mut *engine, &model, &x)?;

    // The output: a time column if the data has one, the inputs, the estimate and, when the
    // data holds it, the measured target.
    let est_name = format!("{}_est", model.output.name);
    let mut channels = Vec::new();
    let mut cols: Vec<Vec<f64>> = Vec::new();
    if let (Some(i), false) = (log.index_of("t"), names.iter().any(|n| n == "t")) {
        channels.push(log.channels()[i].clone());
        cols.push(log.column_at(i).to_vec());
    }
    for name in &names {
        let i = log.index_of(name).expect("column exists");
        channels.push(log.channels()[i].clone());
        cols.push(log.column_at(i).to_vec());
    }
    channels.push(ChannelInfo::new(
        &est_name,
        &model.output.unit,
        &format!(
            "estimate of {} by {}",
            model.output.name,
            args.model.display()
        ),
    ));
    cols.push(estimate.clone());
    if let Some(i) = log.index_of(&model.output.name) {
        channels.push(log.channels()[i].clone());
        let target = log.column_at(i).to_vec();
        let n = target.len() as f64;
        let mse = estimate
            .iter()
            .zip(&target)
            .map(|(e, y)| (e - y).powi(2))
            .sum::<f64>()
            / n;
        note!(
            "RMSE against the `{}` column: {:.4e} {}",
            model.output.name,
            mse.sqrt(),
            model.output.unit
        );
        cols.push(target);
    }
    let out = Log::from_columns(channels, cols).context("assembling the output table")?;
    // Standard output when --out is absent or `-`.
    let path = args.out.clone().unwrap_or_else(|| PathBuf::from("-"));
    out.write_csv(&path)
        .with_context(|| format!("writing the estimates of {}", args.data.display()))?;
    if !vestim::fsio::is_stdout(&path) {
        note!("{} estimates written to {}", out.len(), path.display());
    }
    Ok(())
}
