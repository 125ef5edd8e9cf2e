//! `vestim export`: a trained model as C99 source, an ONNX graph or an FMI 2.0 FMU.

use anyhow::Result;
use std::path::PathBuf;
use vestim::export::{self, ExportModel, Format};

/// The export formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FormatArg {
    /// C99 header and source, in double (NAME.h/.c) and float (NAME_f32.h/.c).
    C,
    /// ONNX graphs in double (NAME.onnx) and float (NAME_f32.onnx).
    Onnx,
    /// An FMI 2.0 co-simulation FMU (NAME.fmu) with its C sources and a linux64 binary.
    Fmu,
}

impl From<FormatArg> for Format {
    fn from(f: FormatArg) -> Self {
        match f {
            FormatArg::C => Format::C,
            FormatArg::Onnx => Format::Onnx,
            FormatArg::Fmu => Format::Fmu,
        }
    }
}

/// Arguments of `vestim export`.
#[derive(Debug, clap::Args)]
#[command(after_long_help = "\
What is exported: the integrated estimator of `vestim train-estimators` (every network, each
input clamped to its training range, ensembles averaged, the Fz estimates fed to the slip
networks, and the 0/1 validity flags `turning` and `moving`), so that the outputs equal
`vestim estimate`'s; or one network of `vestim train`, equal to `vestim predict`'s. Inputs
are vestim's channels in SI units (ax [m/s^2], delta_sw [rad], vx [m/s], omega_fl [rad/s],
...); outputs are named like `vestim estimate`'s columns (fz_fl_est [N], ..., turning [-]).

The folder gets the files and export.json (every input and output with its unit). It must
be new, empty or a previous export; it is built aside and renamed into place, so a failed
export leaves nothing behind. The FMU's binary is built with the system's C compiler (cc,
or CC).

Examples:
  vestim export --model estimators.json --format c --out export/c
  cc -std=c99 -O2 -c export/c/vestim.c        # or vestim_f32.c for float
  vestim export --model estimators.json --format onnx --out export/onnx
  vestim export --model estimators.json --format fmu --out export/fmu
  vestim export --model fz_fl.json --format c --name fz_fl --out fz_fl-c")]
pub struct Args {
    /// A model file: estimators.json from `vestim train-estimators`, or a network from `vestim train`.
    #[arg(long, value_name = "FILE")]
    pub model: PathBuf,
    /// What to write.
    #[arg(long, value_enum)]
    pub format: FormatArg,
    /// The folder to write (new, empty, or a previous export to replace).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Name of the files, prefix of the C symbols and the FMU's model identifier (a C identifier).
    #[arg(long, default_value = export::DEFAULT_NAME)]
    pub name: String,
}

pub fn run(args: &Args) -> Result<()> {
    let model = ExportModel::load(&args.model)?;
    let done = export::export(
        &model,
        &args.model,
        args.format.into(),
        &args.out,
        &args.name,
    )?;
    let m = &done.manifest;
    eprintln!(
        "exported {} ({} {} inputs -> {} outputs, {} parameters) as {} to {}:",
        args.model.display(),
        m.model_kind,
        m.inputs.len(),
        m.outputs.len(),
        m.parameters,
        m.export.as_str(),
        args.out.display()
    );
    for f in &done.files {
        let size = std::fs::metadata(f).map(|m| m.len()).unwrap_or(0);
        eprintln!("  {} ({} bytes)", f.display(), size);
    }
    Ok(())
}
