//! `vestim channels`: the log's channel catalogue.

use crate::cli::output::outln;
use vestim::log::channels;

/// List the channels of a simulated log: name, unit, description.
///
/// Axes follow ISO 8855 (x forward, y left, z up; yaw positive to the left, roll positive
/// right side down, pitch positive nose down). `ax`, `ay`, `az` are what an accelerometer
/// at the CoG measures (specific force in body axes: `az` is +9.81 at rest); `ax_road`,
/// `ay_road` are the kinematic accelerations in the road plane. Tire forces are in the wheel
/// frame. Slip is the paper's eq. 3.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Print the CSV header line only.
    #[arg(long)]
    pub header: bool,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let cat = channels::catalogue();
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
