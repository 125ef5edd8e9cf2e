//! The `simulate`, `manoeuvres` and `channels` subcommands through the real binary.

use std::path::PathBuf;
use std::process::Command;
use vestim::log::{channels as ch, Log};

fn vestim() -> Command {
    Command::new(env!("CARGO_BIN_EXE_vestim"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vestim-cli-sim-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn simulate_writes_a_csv_that_reads_back() {
    let out = scratch("dlc.csv");
    let o = vestim()
        .args(["simulate", "double_lane_change", "--quiet", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("2300 samples") && stderr.contains("real time"),
        "{stderr}"
    );
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(
        text.starts_with("t [s],x [m],y [m],"),
        "header: {}",
        &text[..60]
    );
    let log = Log::read_csv(&out).unwrap();
    assert_eq!(log.len(), 2300);
    assert_eq!(log.channels().len(), ch::COUNT);
    assert!(
        log.channels().iter().all(|c| !c.description.is_empty()),
        "known channels get their descriptions"
    );
    let vx = log.column(ch::VX).unwrap();
    assert!((vx[0] - 22.222).abs() < 1e-9);
    // The same run through the library gives the same numbers (bit-exact CSV round trip).
    let m = vestim::sim::Manoeuvre::builtin("double_lane_change").unwrap();
    let direct =
        vestim::sim::simulate(&vestim::vehicle::VehicleParams::e30_325i(), &m, &mut |_| {})
            .unwrap();
    assert_eq!(direct, log.clone().with_descriptions_of(&direct));
}

/// Copies the channel descriptions of `other` (the CSV has names and units only).
trait WithDescriptions {
    fn with_descriptions_of(self, other: &Log) -> Log;
}

impl WithDescriptions for Log {
    fn with_descriptions_of(self, other: &Log) -> Log {
        let cols = (0..self.channels().len())
            .map(|i| self.column_at(i).to_vec())
            .collect();
        Log::from_columns(other.channels().to_vec(), cols).unwrap()
    }
}

#[test]
fn simulate_takes_files_and_robustness_options() {
    let m = scratch("my.toml");
    let o = vestim()
        .args(["manoeuvres", "--show", "cease"])
        .output()
        .unwrap();
    assert!(o.status.success());
    let text = String::from_utf8(o.stdout)
        .unwrap()
        .replace("duration = 32.0", "duration = 5.0");
    std::fs::write(&m, text).unwrap();
    let v = scratch("car.toml");
    let o = vestim()
        .args(["manoeuvres", "--show-vehicle"])
        .output()
        .unwrap();
    std::fs::write(&v, o.stdout).unwrap();
    let out = scratch("mine.csv");
    let o = vestim()
        .arg("simulate")
        .arg(&m)
        .arg("--vehicle")
        .arg(&v)
        .args([
            "--mass-scale",
            "1.2",
            "--cog-raise",
            "0.05",
            "--friction",
            "0.5",
            "-q",
            "-o",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let log = Log::read_csv(&out).unwrap();
    assert_eq!(log.len(), 500);
    let fz: f64 = [ch::FZ_FL, ch::FZ_FR, ch::FZ_RL, ch::FZ_RR]
        .iter()
        .map(|c| log.column(c).unwrap()[0])
        .sum();
    assert!(
        (fz / (1.2 * 1375.0 * 9.81) - 1.0).abs() < 1e-6,
        "mass scaled: {fz}"
    );
}

#[test]
fn helpful_errors() {
    let o = vestim()
        .args(["simulate", "no_such_thing"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("slalom") && e.contains("velocity_profile"),
        "{e}"
    );
    let bad = scratch("bad_car.toml");
    let o = vestim()
        .args(["manoeuvres", "--show-vehicle"])
        .output()
        .unwrap();
    let text = String::from_utf8(o.stdout)
        .unwrap()
        .replace("h_cog = 0.52", "h_cog = -0.52");
    std::fs::write(&bad, text).unwrap();
    let o = vestim()
        .args(["simulate", "cease", "--vehicle"])
        .arg(&bad)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("body.h_cog") && e.contains("bad_car.toml"),
        "{e}"
    );
}

#[test]
fn manoeuvres_and_channels_list_everything() {
    let o = vestim().arg("manoeuvres").output().unwrap();
    assert!(o.status.success());
    let text = String::from_utf8(o.stdout).unwrap();
    for name in vestim::sim::Manoeuvre::builtin_names() {
        assert!(
            text.lines().any(|l| l.starts_with(name)),
            "{name} missing:\n{text}"
        );
    }
    assert!(
        text.contains("2300")
            && text.contains("5500")
            && text.contains("4000")
            && text.contains("3200")
    );
    let o = vestim().arg("channels").output().unwrap();
    let text = String::from_utf8(o.stdout).unwrap();
    for c in ch::catalogue() {
        assert!(
            text.lines().any(|l| l.starts_with(&format!("{} ", c.name))),
            "{} missing",
            c.name
        );
    }
    let o = vestim().args(["channels", "--header"]).output().unwrap();
    let header = String::from_utf8(o.stdout).unwrap();
    assert_eq!(header.trim().split(',').count(), ch::COUNT);
    let o = vestim().args(["simulate", "--help"]).output().unwrap();
    let help = String::from_utf8(o.stdout).unwrap();
    assert!(
        help.contains("Examples:")
            && help.contains("--friction")
            && help.contains("--show-vehicle")
    );
}
