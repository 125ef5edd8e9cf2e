//! `vestim manoeuvres`: list the built-in manoeuvres, or print one (or the built-in car) as
//! TOML to start your own from.

use crate::cli::output::{out, outln};
use anyhow::Context;
use vestim::sim::manoeuvre::BUILTIN;
use vestim::sim::Manoeuvre;
use vestim::vehicle::params::E30_325I_TOML;

/// The long help text of the subcommand (`--help`).
pub const LONG_ABOUT: &str = concat!(
    "List the built-in manoeuvres, or print one as an editable TOML file.\n",
    "\n",
    "Each manoeuvre is a TOML file: road friction, an optional reference path (straight, sine,\n",
    "iso3888_1, circle, offsets) and segments of driver instructions (longitudinal: cruise,\n",
    "profile, accpedal; lateral: straight, fixed, lintable, path) that end on time, distance\n",
    "or speed. Copy one, edit it, and pass the file to `vestim simulate`.\n",
    "\n",
    "Examples:\n",
    "  vestim manoeuvres\n",
    "  vestim manoeuvres --show cease > my_cease.toml\n",
    "  vestim manoeuvres --show-vehicle > my_car.toml",
);

/// Arguments.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Print this built-in manoeuvre's TOML file instead of the list.
    #[arg(long, value_name = "NAME", conflicts_with = "show_vehicle")]
    pub show: Option<String>,

    /// Print the built-in vehicle parameter file (1988 BMW 325i) instead of the list.
    #[arg(long)]
    pub show_vehicle: bool,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.show_vehicle {
        out!("{E30_325I_TOML}");
        return Ok(());
    }
    if let Some(name) = args.show {
        let text = BUILTIN.iter().find(|b| b.0 == name).map(|b| b.1);
        let text = text.with_context(|| {
            format!(
                "no built-in manoeuvre `{name}`; choose one of {}",
                Manoeuvre::builtin_names().join(", ")
            )
        })?;
        out!("{text}");
        return Ok(());
    }
    outln!("{:<20} {:>6} {:>8}  description", "name", "time", "samples");
    for name in Manoeuvre::builtin_names() {
        let m = Manoeuvre::builtin(name)?;
        let (time, samples) = match m.duration {
            Some(d) => (format!("{d:.0} s"), format!("{:.0}", d * 100.0)),
            None => ("-".into(), "-".into()),
        };
        outln!("{:<20} {:>6} {:>8}  {}", name, time, samples, m.description);
    }
    outln!("\nsimulate one with `vestim simulate <name>`; print its file with `vestim manoeuvres --show <name>`");
    Ok(())
}
