//! `vestim channels`: the log's channel catalogue.

use crate::cli::output::{note, out, outln};
use std::path::Path;
use vestim::log::{channels, map, Log};

/// List the channels of a simulated log: name, unit, description.
///
/// Axes follow ISO 8855 (x forward, y left, z up; yaw positive to the left, roll positive
/// right side down, pitch positive nose down). `ax`, `ay`, `az` are what an accelerometer
/// at the CoG measures (specific force in body axes: `az` is +9.81 at rest); `ax_road`,
/// `ay_road` are the kinematic accelerations in the road plane. Tire forces are in the wheel
/// frame. Slip is the paper's eq. 3.
#[derive(Debug, clap::Args)]
#[command(after_long_help = "\
Logs from a data logger (MDF 4 .mf4 or CSV) with their own channel names and units are read
through a channel map: `vestim channels --map-template > map.toml`, edit the left-hand names
and the units, then pass `--map map.toml` to train, predict, train-estimators, evaluate,
estimate or scan.

Examples:
  vestim channels
  vestim channels --header
  vestim channels --map-template > car.toml")]
pub struct Args {
    /// Print the CSV header line only.
    #[arg(long, conflicts_with = "map_template")]
    pub header: bool,
    /// Print a channel map (TOML) to fill in: logger channel names and units to vestim's.
    #[arg(long)]
    pub map_template: bool,
}

/// Reads a log (CSV or MDF 4, through a channel map when given) and tells on standard error
/// what was resampled or left out.
pub fn read_log(path: &Path, map: Option<&Path>) -> anyhow::Result<Log> {
    let read = vestim::log::read_any_report(path, map)?;
    noted(path, read)
}

/// Reads a table whose columns are the user's own ([`vestim::log::read_table_report`]), and
/// prints the notes of the read.
pub fn read_table(path: &Path, map: Option<&Path>) -> anyhow::Result<Log> {
    let read = vestim::log::read_table_report(path, map)?;
    noted(path, read)
}

fn noted(path: &Path, (log, report): (Log, vestim::log::ReadReport)) -> anyhow::Result<Log> {
    for note in &report.notes {
        note!("note: {}: {note}", path.display());
    }
    if log.is_empty() {
        anyhow::bail!(
            "{} has channels but no data rows: there is nothing to read; give a log with samples",
            path.display()
        );
    }
    Ok(log)
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let cat = channels::catalogue();
    if args.map_template {
        out!("{}", map::template());
        return Ok(());
    }
    if args.header {
        let h: Vec<String> = cat.iter().map(|c| c.header()).collect();
        outln!("{}", h.join(","));
        return Ok(());
    }
    outln!("{:<14} {:<7} description", "name", "unit");
    for c in &cat {
        outln!("{:<14} {:<7} {}", c.name, c.unit, c.description);
    }
    outln!(
        "\n{} channels; slip: {}",
        cat.len(),
        channels::slip_definition()
    );
    Ok(())
}
