//! `vestim diagnose`: detect and isolate sensor faults in a log, or run the fault campaign.

use crate::cli::output::{note, outln};
use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use vestim::diagnose::calibrate::{self, Calibration};
use vestim::diagnose::campaign::CampaignConfig;
use vestim::diagnose::residual::{Signals, COUNT, NAMES, SENSOR_NOISE, UNITS};
use vestim::diagnose::scenario::{FaultSpec, Scenario};
use vestim::diagnose::ResidualSet;
use vestim::experiments::diagnosis;
use vestim::fsio;
use vestim::log::{ChannelInfo, Log};
use vestim::plot::{self, Figure, Line, TimeSeries};
use vestim::report::table::Table;

/// Arguments of `vestim diagnose`.
#[derive(Debug, clap::Args)]
#[command(after_long_help = "\
One log: the residuals (each measured signal against the integrated estimator and simple
physical relations), a CUSUM per residual with error models calibrated on the simulated
fault-free training manoeuvres and thresholds raised to what held-in fault-free logs (the
extended training set's bends and low-friction runs, no test) need for no false alarm, and at
each alarm the sensor and the kind of fault. The residual yaw_mean (the yaw residual's moving
mean, its window chosen on the held-in logs) finds small gyro biases; where the car is driven outside what the training manoeuvres covered (combined
braking and cornering, in the (ax, ay) plane) the residuals are not tested. Writes OUT/residuals.csv (raw and normalised residuals, CUSUM statistic
over threshold), OUT/alarms.csv and .json (time, sensor, kind), OUT/calibration.json,
OUT/signals.csv (the signals diagnosed, faults applied) and OUT/diagnosis.png/.svg.

The log needs t, vx and the sensors yaw_rate, ax, ay, omega_fl, omega_fr, omega_rl,
omega_rr, delta_sw in SI units (vestim's channel names; `vestim channels`), at 100 Hz
without gaps. Nothing is tested below 5 m/s (and for 0.5 s after), the steering below
10 m/s. Sensors are
yaw_rate (or gyro), ax, ay, omega_fl .. omega_rr, delta_sw; kinds are bias, drift, gain,
stuck_at, noise, dropout, spikes. Sizes need a unit: 2 deg/s, 0.5 m/s^2, 10 %, 0.1 deg/s/s.

The campaign (--campaign) runs every sensor x kind x size x onset over the double lane
change, the cease manoeuvre and the double lane change at 60 km/h, loaded and wet, plus
fault-free runs, for the network and the physics-only residuals, and writes summary.csv,
cases.csv, false-alarms.csv, smallest-detectable.csv, smallest-by-scale.csv (both sets at
each threshold scale: the same false-alarm rate), confusion-*.csv, targets.csv, tuning-*.csv
(the held-in tuning's candidates), campaign.json and the figures (PNG and SVG).

The network residuals read the model's yaw-rate estimator as the gyro's virtual sensor. The
one that finds gyro faults best on the held-in logs is eq. 4 with the loaded radius
(`vestim train-estimators --arch mlp,yaw_rate=physics+vx`): `vestim reproduce` chooses among
its yaw-rate candidates by that rule (seed 1: this one) and writes the model diagnosed as
estimators-diagnosed.json. The paper's network needs thresholds about 600 times higher there.

Examples:
  vestim simulate double_lane_change --out dlc.csv
  vestim diagnose --model estimators.json --data dlc.csv --out diag
  vestim diagnose --model estimators.json --data dlc.csv --faults assets/faults/gyro-bias.toml --out diag
  vestim diagnose --model estimators.json --data dlc.csv --sensor gyro --kind bias --size '2 deg/s' --onset 3 --out diag
  vestim diagnose --model estimators.json --data dlc.csv --sensor omega_rl --kind dropout --onset 4 --duration 1 --out diag
  vestim diagnose --model estimators.json --campaign --quick --out campaign
  vestim diagnose --model out/estimators-diagnosed.json --campaign --out campaign")]
pub struct Args {
    /// The integrated-estimator file written by `vestim train-estimators`.
    #[arg(long, value_name = "FILE")]
    pub model: PathBuf,
    /// The log to diagnose: CSV with vestim's channel names, or MDF 4 / a logger's CSV through
    /// --map.
    #[arg(
        long,
        value_name = "FILE",
        conflicts_with = "campaign",
        required_unless_present = "campaign"
    )]
    pub data: Option<PathBuf>,
    /// Channel map (TOML) for logs with a logger's channel names and units, CSV or MDF 4;
    /// `vestim channels --map-template` prints one.
    #[arg(long, value_name = "FILE", requires = "data")]
    pub map: Option<PathBuf>,
    /// A fault scenario (TOML, see assets/faults/) applied to the log first.
    #[arg(long, value_name = "FILE", conflicts_with = "sensor")]
    pub faults: Option<PathBuf>,
    /// A single fault: the sensor (yaw_rate/gyro, ax, ay, omega_fl, omega_fr, omega_rl, omega_rr, delta_sw).
    #[arg(long, requires_all = ["kind", "onset"])]
    pub sensor: Option<String>,
    /// A single fault: its kind (bias, drift, gain, stuck_at, noise, dropout, spikes).
    #[arg(long, requires = "sensor")]
    pub kind: Option<String>,
    /// A single fault: its size with a unit, e.g. "2 deg/s" (none for dropout).
    #[arg(long, requires = "sensor", allow_hyphen_values = true)]
    pub size: Option<String>,
    /// A single fault: onset [s].
    #[arg(long, requires = "sensor")]
    pub onset: Option<f64>,
    /// A single fault: duration [s] (to the end of the log when left out).
    #[arg(long, requires = "sensor")]
    pub duration: Option<f64>,
    /// A single fault: spikes per second (spikes only).
    #[arg(long, requires = "sensor")]
    pub spike_rate: Option<f64>,
    /// Add the sensors' typical measurement noise to the log (seeded) before diagnosing.
    #[arg(long)]
    pub noise: bool,
    /// Use the physics-only residuals instead of the networks'.
    #[arg(long)]
    pub physics: bool,
    /// Reuse a calibration.json written by an earlier run instead of calibrating (it may lie
    /// in --out: the new folder holds it again). It must be this vestim's format and, for the
    /// network residuals, made for this model's yaw-rate estimator.
    #[arg(long, value_name = "FILE")]
    pub calibration: Option<PathBuf>,
    /// Run the fault campaign over the test manoeuvres instead of diagnosing one log.
    #[arg(long)]
    pub campaign: bool,
    /// The quick campaign (one onset, every other size), as `vestim reproduce` runs it.
    #[arg(long, requires = "campaign")]
    pub quick: bool,
    /// Seed of the noise, the onsets and the random faults.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

fn bar(len: u64, what: &str) -> ProgressBar {
    let b = ProgressBar::new(len);
    b.set_style(
        ProgressStyle::with_template(&format!(
            "{what} [{{elapsed_precise}}] {{bar:40}} {{pos}}/{{len}} {{msg}}"
        ))
        .expect("template"),
    );
    b
}

pub fn run(args: &Args) -> Result<()> {
    // The output folder never holds an input, and is built aside and swapped in whole: a
    // failed run leaves the old folder as it was, a rerun never mixes two runs' files. A
    // calibration inside it may be reused (`--calibration diag/calibration.json --out diag`):
    // it is read before the swap, and the new folder holds it again.
    let mut inputs: Vec<(&str, &Path)> = vec![("--model", args.model.as_path())];
    for (opt, p) in [
        ("--data", &args.data),
        ("--map", &args.map),
        ("--faults", &args.faults),
    ] {
        if let Some(p) = p {
            inputs.push((opt, p.as_path()));
        }
    }
    fsio::refuse_folder_over_input("--out", &args.out, &inputs)?;
    fsio::check_output_folder(&args.out)?;
    let model = super::estimate::load_model(&args.model)?;
    fsio::OutputDir::build(&args.out, &[], |dir| {
        if args.campaign {
            campaign(args, &model, dir)
        } else {
            one_log(args, &model, dir)
        }
    })?;
    note!("wrote {}", args.out.display());
    Ok(())
}

/// Diagnoses the log of `--data`, writing into `out`.
fn one_log(
    args: &Args,
    model: &vestim::estimators::integrated::IntegratedModel,
    out: &Path,
) -> Result<()> {
    let data = args.data.as_ref().expect("clap: --data or --campaign");
    let log = crate::cli::channels::read_log(data, args.map.as_deref())?;
    let label = data.display().to_string();
    let mut signals = Signals::from_log(&log, &label)?;
    let (t0, t1) = (signals.t[0], signals.t[signals.len() - 1]);
    let faults = if let Some(p) = &args.faults {
        let text = std::fs::read_to_string(p)
            .with_context(|| format!("cannot read fault scenario {}", p.display()))?;
        Scenario::from_toml(&text, &p.display().to_string())?.resolve(
            &p.display().to_string(),
            t0,
            t1,
        )?
    } else if let Some(sensor) = &args.sensor {
        let spec = FaultSpec {
            sensor: sensor.clone(),
            kind: args.kind.clone().expect("clap requires --kind"),
            size: args.size.clone(),
            onset_s: args.onset.expect("clap requires --onset"),
            duration_s: args.duration,
            rate_hz: args.spike_rate,
        };
        let s = Scenario {
            seed: args.seed,
            faults: vec![spec],
        };
        let faults = s.resolve("the command line's fault", t0, t1)?;
        if args.spike_rate.is_some()
            && faults
                .iter()
                .any(|f| f.kind != vestim::diagnose::FaultKind::Spikes)
        {
            bail!("--spike-rate is the rate of spikes: it applies to --kind spikes only; drop it");
        }
        faults
    } else {
        Vec::new()
    };
    if args.noise {
        signals.add_noise(&SENSOR_NOISE, vestim::rng::stream_seed(args.seed, "noise"));
    }
    signals.apply(&faults);
    let set = if args.physics {
        ResidualSet::Physics
    } else {
        ResidualSet::Network
    };
    let cal: Calibration = match &args.calibration {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("cannot read calibration {}", p.display()))?;
            let c: Calibration = serde_json::from_str(&text).with_context(|| {
                format!(
                    "{} is not a calibration.json of vestim diagnose",
                    p.display()
                )
            })?;
            if c.version != calibrate::CALIBRATION_VERSION {
                bail!(
                    "{} was written by another vestim (calibration format {}, this one reads {}): its error models and tests differ; drop --calibration to calibrate anew",
                    p.display(),
                    c.version,
                    calibrate::CALIBRATION_VERSION
                );
            }
            if c.set != set {
                bail!(
                    "{} calibrates the {} residuals but this run uses the {} ones; drop --calibration or {}",
                    p.display(),
                    c.set.name(),
                    set.name(),
                    if set == ResidualSet::Physics { "--physics" } else { "add --physics" }
                );
            }
            c
        }
        None => {
            note!(
                "calibrating the {} residuals on the simulated training manoeuvres",
                set.name()
            );
            diagnosis::calibrate_builtin(set, Some(model), args.seed)?
        }
    };
    let d = calibrate::diagnose(&cal, Some(model), &signals, 1.0)?;
    // Residuals.
    let mut infos = vec![ChannelInfo::new("t", "s", "time")];
    let mut cols = vec![signals.t.clone()];
    for i in 0..COUNT {
        infos.push(ChannelInfo::new(
            &format!("r_{}", NAMES[i]),
            UNITS[i],
            &format!("residual {}", NAMES[i]),
        ));
        cols.push(d.residuals.values[i].clone());
    }
    for (name, z) in NAMES.iter().zip(&d.z) {
        infos.push(ChannelInfo::new(
            &format!("z_{name}"),
            "-",
            "normalised residual",
        ));
        cols.push(z.clone());
    }
    for (name, s) in NAMES.iter().zip(&d.statistic) {
        infos.push(ChannelInfo::new(
            &format!("cusum_{name}"),
            "-",
            "CUSUM statistic over its threshold (1 = alarm)",
        ));
        cols.push(s.clone());
    }
    let res = Log::from_columns(infos, cols).expect("equal lengths");
    res.write_csv(&out.join("residuals.csv"))?;
    signals.to_log().write_csv(&out.join("signals.csv"))?;
    let mut t = Table::new([
        "time_s",
        "sensor",
        "kind",
        "kind_time_s",
        "change_time_s",
        "first_residual",
        "score",
    ]);
    for a in &d.alarms {
        t.push_row([
            format!("{:.2}", a.time),
            a.sensor.name().to_string(),
            a.kind.name().to_string(),
            format!("{:.2}", a.kind_time),
            format!("{:.2}", a.change_time),
            a.residual.clone(),
            format!("{:.3}", a.scores[a.sensor.index()]),
        ])
        .expect("7 cells");
    }
    fsio::atomic_write_bytes(&out.join("alarms.csv"), t.to_csv().as_bytes())?;
    let json = serde_json::json!({ "log": label, "set": set.name(), "faults": faults, "alarms": d.alarms });
    fsio::atomic_write_bytes(
        &out.join("alarms.json"),
        (serde_json::to_string_pretty(&json)? + "\n").as_bytes(),
    )?;
    fsio::atomic_write_bytes(
        &out.join("calibration.json"),
        (serde_json::to_string_pretty(&cal)? + "\n").as_bytes(),
    )?;
    overview(&signals.t, &d, &faults, &out.join("diagnosis"))?;
    for f in &faults {
        note!("fault: {}", f.describe());
    }
    if d.alarms.is_empty() {
        note!("no alarm over {:.1} s of {}", t1 - t0, label);
    }
    for a in &d.alarms {
        note!(
            "alarm at {:.2} s: {} {} (kind decided at {:.2} s; change estimated at {:.2} s; first residual {})",
            a.time, a.sensor, a.kind, a.kind_time, a.change_time, a.residual
        );
    }
    Ok(())
}

/// Every CUSUM statistic over its threshold, with the faults' onsets and the alarms.
fn overview(
    t: &[f64],
    d: &calibrate::Diagnosis,
    faults: &[vestim::diagnose::Fault],
    stem: &Path,
) -> Result<()> {
    let clipped: Vec<Vec<f64>> = d
        .statistic
        .iter()
        .map(|s| s.iter().map(|v| v.min(3.0)).collect())
        .collect();
    let ones = vec![1.0; t.len()];
    let marks: Vec<([f64; 2], String)> = faults
        .iter()
        .map(|f| {
            (
                [f.onset, f.onset],
                format!("onset: {} {}", f.sensor, f.kind),
            )
        })
        .chain(
            d.alarms
                .iter()
                .map(|a| ([a.time, a.time], format!("alarm: {} {}", a.sensor, a.kind))),
        )
        .collect();
    let ys = [0.0, 3.0];
    let mut lines: Vec<Line> = (0..COUNT)
        .map(|i| Line::new(NAMES[i], t, &clipped[i]))
        .collect();
    lines.insert(0, Line::new("threshold", t, &ones));
    for (x, l) in &marks {
        lines.push(Line::new(l.clone(), x, &ys));
    }
    let fig = Figure::TimeSeries(TimeSeries {
        title: "CUSUM statistic of each residual over its threshold".into(),
        x_label: "t [s]".into(),
        y_label: "statistic / threshold [-] (clipped at 3)".into(),
        lines,
    });
    plot::write_png_and_svg(&fig, stem)?;
    Ok(())
}

/// Runs the campaign, writing into `out`.
fn campaign(
    args: &Args,
    model: &vestim::estimators::integrated::IntegratedModel,
    out: &Path,
) -> Result<()> {
    let cfg = if args.quick {
        CampaignConfig::quick(args.seed)
    } else {
        CampaignConfig::full(args.seed)
    };
    let b = bar(1, "campaign");
    let start = std::time::Instant::now();
    let study = diagnosis::run_study(model, &[], &cfg, &mut |d, n| {
        b.set_length(n as u64);
        b.set_position(d as u64);
    })?;
    b.finish_and_clear();
    let wall = start.elapsed().as_secs_f64();
    let files = diagnosis::write_tables(&study, out)?;
    let figs = diagnosis::write_figures(&study, &out.join("figures"))?;
    let ts = diagnosis::targets(&study);
    outln!("{}", diagnosis::targets_table(&ts).to_markdown());
    outln!(
        "{}",
        diagnosis::false_alarm_table(&study.campaign).to_markdown()
    );
    outln!(
        "{}",
        diagnosis::smallest_table(&study.campaign).to_markdown()
    );
    outln!(
        "{}",
        diagnosis::confusion_table(&study.campaign, ResidualSet::Network).to_markdown()
    );
    note!(
        "{} fault runs and {} fault-free logs in {wall:.1} s; {} files and {} figures",
        study.campaign.cases.len(),
        study.campaign.fault_free.len(),
        files.len(),
        figs.len(),
    );
    Ok(())
}
