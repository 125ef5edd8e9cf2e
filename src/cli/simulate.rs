//! `vestim simulate`: run a manoeuvre with the full-vehicle model and write its log as CSV.

use crate::cli::output::note;
use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use vestim::log::channels;
use vestim::sim::{simulate_with, Manoeuvre, SimOptions};
use vestim::vehicle::VehicleParams;

/// The long help text of the subcommand (`--help`).
pub const LONG_ABOUT: &str = concat!(
    "Simulate a manoeuvre and write the 56-channel log as CSV.\n",
    "\n",
    "The car (by default the built-in 1988 BMW 325i E30, a 14-DOF model with Magic Formula\n",
    "tires) is driven through the manoeuvre at a fixed 1 ms step; every 10th step is logged\n",
    "(100 Hz, as in the paper). The CSV has one header line of `name [unit]` cells and plain\n",
    "numbers below; `vestim channels` explains every column.\n",
    "\n",
    "Examples:\n",
    "  vestim simulate double_lane_change                  # writes double_lane_change.csv\n",
    "  vestim simulate slalom --out data/slalom.csv\n",
    "  vestim simulate slalom --out slalom.mf4             # MDF 4 (asammdf, CANape, ... read it)\n",
    "  vestim simulate my_manoeuvre.toml --vehicle my_car.toml\n",
    "  vestim simulate double_lane_change --friction 0.5 --speed-scale 0.75 --mass-scale 1.2 --cog-raise 0.05\n",
    "\n",
    "Start your own manoeuvre or car from the built-in files:\n",
    "  vestim manoeuvres --show cease > my_manoeuvre.toml\n",
    "  vestim manoeuvres --show-vehicle > my_car.toml",
);

/// Arguments.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A built-in manoeuvre (`vestim manoeuvres` lists them) or a manoeuvre TOML file.
    pub manoeuvre: String,

    /// Vehicle parameter file (TOML); default: the built-in 1988 BMW 325i (E30).
    #[arg(long, value_name = "FILE")]
    pub vehicle: Option<PathBuf>,

    /// Output file: CSV, or MDF 4 when it ends in `.mf4`; default: `<manoeuvre name>.csv`;
    /// `-` for CSV on standard output (`vestim simulate double_lane_change --out - | head`).
    #[arg(long, short, value_name = "FILE")]
    pub out: Option<PathBuf>,

    /// Multiplies the road friction of the manoeuvre (1 = dry asphalt, 0.5 = wet).
    #[arg(long, default_value_t = 1.0, value_name = "SCALE", allow_hyphen_values = true, value_parser = crate::cli::values::friction)]
    pub friction: f64,

    /// Multiplies every target speed of the manoeuvre (initial, cruise, profile, end conditions).
    #[arg(long, default_value_t = 1.0, value_name = "SCALE", allow_hyphen_values = true, value_parser = crate::cli::values::speed_scale)]
    pub speed_scale: f64,

    /// Multiplies the vehicle mass and inertias (payload), e.g. 1.2 for +20 %.
    #[arg(long, default_value_t = 1.0, value_name = "SCALE", allow_hyphen_values = true, value_parser = crate::cli::values::mass_scale)]
    pub mass_scale: f64,

    /// Raises the centre of gravity by this many metres.
    #[arg(
        long,
        default_value_t = 0.0,
        value_name = "METRES",
        allow_negative_numbers = true,
        value_parser = crate::cli::values::cog_raise
    )]
    pub cog_raise: f64,

    /// Log every n-th 1 ms step (10 = 100 Hz, the paper's rate).
    #[arg(long, default_value_t = 10, value_name = "N", allow_hyphen_values = true, value_parser = crate::cli::values::log_every)]
    pub log_every: usize,

    /// Keep simulating when the car loses control (rolls over, spins or runs away from the
    /// driver's target speed) instead of stopping with an error; the log then shows it.
    #[arg(long)]
    pub allow_loss_of_control: bool,

    /// Do not draw a progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let manoeuvre = Manoeuvre::resolve(&args.manoeuvre).context("cannot use the manoeuvre")?;
    let mut car = match &args.vehicle {
        Some(path) => VehicleParams::load(path).context("cannot use the vehicle file")?,
        None => VehicleParams::e30_325i(),
    };
    if args.mass_scale != 1.0 || args.cog_raise != 0.0 {
        car = car.scaled_load(args.mass_scale, args.cog_raise);
        car.validate()
            .context("--mass-scale/--cog-raise give an invalid vehicle")?;
    }
    let options = SimOptions {
        friction_scale: args.friction,
        speed_scale: args.speed_scale,
        log_every: args.log_every,
        control_limits: (!args.allow_loss_of_control).then(Default::default),
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("{}.csv", manoeuvre.name)));
    let manoeuvre_file = std::path::Path::new(&args.manoeuvre);
    let mut inputs: Vec<(&str, &std::path::Path)> = vec![("MANOEUVRE", manoeuvre_file)];
    if let Some(v) = &args.vehicle {
        inputs.push(("--vehicle", v));
    }
    vestim::fsio::refuse_output_over_input("--out", &out, &inputs)?;

    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::new(1000);
        b.set_style(
            ProgressStyle::with_template("{msg} [{bar:40}] {percent:>3}% {elapsed_precise}")
                .expect("valid template")
                .progress_chars("=> "),
        );
        b.set_message(format!("simulating {}", manoeuvre.name));
        b
    };
    let start = std::time::Instant::now();
    let log = simulate_with(&car, &manoeuvre, &options, &mut |p| {
        bar.set_position((p.fraction() * 1000.0) as u64)
    })
    .map_err(|e| {
        let hint = if matches!(e, vestim::sim::SimError::LossOfControl { .. }) {
            " (--speed-scale lowers the speed; --allow-loss-of-control keeps simulating)"
        } else {
            ""
        };
        anyhow::Error::new(e).context(format!("simulating {} failed{hint}", manoeuvre.name))
    })?;
    bar.finish_and_clear();
    let elapsed = start.elapsed().as_secs_f64();
    log.write_any(&out).context("cannot write the log")?;

    let t = log.column(channels::T)?;
    let simulated = t.last().copied().unwrap_or(0.0) + 0.001 * args.log_every as f64;
    let peak = |name: &str| {
        log.column(name)
            .map(|c| c.iter().fold(0.0f64, |m, v| m.max(v.abs())))
    };
    note!(
        "{}: {} samples ({:.1} s simulated in {:.3} s, {:.0}x real time) on {}",
        manoeuvre.name,
        log.len(),
        simulated,
        elapsed,
        simulated / elapsed.max(1e-9),
        car.name
    );
    note!(
        "  peak speed {:.1} km/h, |ax| {:.2} m/s^2, |ay| {:.2} m/s^2, |yaw rate| {:.3} rad/s",
        peak(channels::SPEED)? * 3.6,
        peak(channels::AX)?,
        peak(channels::AY)?,
        peak(channels::YAW_RATE)?
    );
    note!(
        "  wrote {} ({} channels; `vestim channels` lists them)",
        out.display(),
        log.channels().len()
    );
    Ok(())
}
