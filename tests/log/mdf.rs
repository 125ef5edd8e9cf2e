//! MDF 4 logs checked against asammdf: files asammdf writes (several channel groups and
//! rates, linear, rational and value-to-text conversions, deflate and transposed-deflate
//! blocks) read by vestim as asammdf reads them; vestim's own .mf4 read back by asammdf; a
//! simulated log turned into a logger-style MDF by asammdf trains and estimates through a
//! channel map as the CSV does; bad files and maps refused with clear errors.
//!
//! The files are generated at test time by scripts/mdf_fixtures.py (asammdf from
//! scripts/requirements-test.txt); without it the tests skip, under CI they fail.

use crate::common::cli::{ok, vestim};
use crate::common::{python_with, scratch_dir};
use std::path::{Path, PathBuf};
use std::process::Command;
use vestim::log::mdf::read_signals;
use vestim::log::{read_any, read_any_report, Log};

const SCRIPT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/mdf_fixtures.py");

fn script(py: &Path, args: &[&str]) {
    let o = Command::new(py).arg(SCRIPT).args(args).output().unwrap();
    assert!(
        o.status.success(),
        "mdf_fixtures.py {args:?}:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

struct Dumped {
    group: usize,
    name: String,
    unit: String,
    comment: String,
    timestamps: Vec<u64>,
    /// Converted samples, or the raw codes of a value-to-text channel.
    values: Vec<u64>,
    text: bool,
}

/// asammdf's reading of every data channel of `file`.
fn asammdf_reading(py: &Path, file: &Path) -> Vec<Dumped> {
    let json = file.with_extension("json");
    script(py, &["dump", s(file), s(&json)]);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap();
    let bits = |a: &serde_json::Value| -> Vec<u64> {
        a.as_array()
            .map(|a| a.iter().map(|x| x.as_u64().unwrap()).collect())
            .unwrap_or_default()
    };
    v["channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| Dumped {
            group: c["group"].as_u64().unwrap() as usize,
            name: c["name"].as_str().unwrap().into(),
            unit: c["unit"].as_str().unwrap().into(),
            comment: c["comment"].as_str().unwrap_or("").into(),
            timestamps: bits(&c["timestamps"]),
            values: if c["text"].as_bool().unwrap() {
                bits(&c["raw"])
            } else {
                bits(&c["samples"])
            },
            text: c["text"].as_bool().unwrap(),
        })
        .collect()
}

fn to_bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn asammdf_logger_files_read_as_asammdf_reads_them() {
    let Some(py) = python_with(
        "asammdf_logger_files_read_as_asammdf_reads_them",
        &["asammdf", "numpy"],
    ) else {
        return;
    };
    let dir = scratch_dir("mdf-asammdf-read");
    script(&py, &["logger", s(&dir)]);
    for tag in ["plain", "deflate", "transposed"] {
        let file = dir.join(format!("logger-{tag}.mf4"));
        let want = asammdf_reading(&py, &file);
        let all = read_signals(&file, None).unwrap();
        let got = &all.signals;
        assert_eq!(got.len(), want.len(), "{tag}: channel count");
        assert_eq!(want.len(), 8, "three groups: 4 + 2 + 2 data channels");
        for w in &want {
            let g = got
                .iter()
                .find(|g| g.name == w.name)
                .unwrap_or_else(|| panic!("{tag}: {} missing", w.name));
            assert_eq!(g.group, w.group, "{tag} {}", w.name);
            assert_eq!(g.unit, w.unit, "{tag} {}", w.name);
            assert_eq!(g.comment, w.comment, "{tag} {}", w.name);
            assert_eq!(g.text_table, w.text, "{tag} {}", w.name);
            assert_eq!(
                to_bits(all.time(g)),
                w.timestamps,
                "{tag} {}: time stamps",
                w.name
            );
            assert_eq!(
                to_bits(all.values(g)),
                w.values,
                "{tag} {}: samples bit for bit",
                w.name
            );
        }
        // The conversions were applied (not raw counts): AccLon = 0.01 * raw - 2 is near 0.1 g.
        let lon = got.iter().find(|g| g.name == "AccLon").unwrap();
        assert!(
            all.values(lon).iter().all(|v| v.abs() < 0.11),
            "{:?}",
            &all.values(lon)[..3]
        );
        let temp = got.iter().find(|g| g.name == "TyreTempRaw").unwrap();
        assert_eq!(
            all.values(temp)[..3],
            [0.25, 0.75, 1.25],
            "rational (2x + 1) / 4"
        );
    }
}

const LOGGER_MAP: &str = r#"
[resample]
rate_hz = 100

[channels]
VehSpd = { vestim = "vx", unit = "km/h" }
YawRate = { vestim = "yaw_rate", unit = "deg/s" }
AccLat = { vestim = "ay", unit = "g" }
AccLon = { vestim = "ax", unit = "g" }
SteerWhlAng = { vestim = "delta_sw", unit = "deg" }
WhlSpdFL = { vestim = "omega_fl", unit = "rpm" }
Gear = { vestim = "gear", unit = "-" }
"#;

#[test]
fn a_mapped_multi_rate_mdf_comes_in_si_on_the_100_hz_grid() {
    let Some(py) = python_with(
        "a_mapped_multi_rate_mdf_comes_in_si_on_the_100_hz_grid",
        &["asammdf", "numpy"],
    ) else {
        return;
    };
    let dir = scratch_dir("mdf-mapped");
    script(&py, &["logger", s(&dir)]);
    let map = dir.join("map.toml");
    std::fs::write(&map, LOGGER_MAP).unwrap();
    let file = dir.join("logger-transposed.mf4");
    let raw = read_signals(&file, None).unwrap();
    let sig = |n: &str| raw.values(raw.signals.iter().find(|g| g.name == n).unwrap());
    let (log, report) = read_any_report(&file, Some(&map)).unwrap();
    // The 10 Hz group ends at 3.9 s: the grid covers 0..3.9 s at 100 Hz.
    assert_eq!(log.len(), 391);
    let t = log.column("t").unwrap();
    assert_eq!(t[0], 0.0);
    assert!((t[390] - 3.9).abs() < 1e-12);
    let unit = |n: &str| log.channels()[log.index_of(n).unwrap()].unit.clone();
    assert_eq!(unit("vx"), "m/s");
    assert_eq!(unit("yaw_rate"), "rad/s");
    assert_eq!(unit("omega_fl"), "rad/s");
    // 100 Hz channels sit on the grid: converted sample by sample.
    let vx = log.column("vx").unwrap();
    for (k, v) in vx.iter().enumerate() {
        assert_eq!(*v, (1.0 / 3.6) * sig("VehSpd")[k], "vx {k}");
    }
    let ay = log.column("ay").unwrap();
    assert_eq!(ay[7], 9.80665 * sig("AccLat")[7]);
    // 50 Hz channels interpolated linearly between their samples.
    let d = log.column("delta_sw").unwrap();
    let deg = std::f64::consts::PI / 180.0;
    let s50 = sig("SteerWhlAng");
    assert!((d[10] - deg * s50[5]).abs() < 1e-12);
    assert!((d[11] - deg * 0.5 * (s50[5] + s50[6])).abs() < 1e-12);
    let rpm = 2.0 * std::f64::consts::PI / 60.0;
    assert!((log.column("omega_fl").unwrap()[0] - 640.0 * rpm).abs() < 1e-12);
    // The gear's text table is left as codes, and the report says so and how it resampled.
    assert_eq!(log.column("gear").unwrap()[0], 1.0);
    let notes = report.notes.join("\n");
    assert!(
        notes.contains("value-to-text") && notes.contains("resampled 7 channels onto 100 Hz"),
        "{notes}"
    );
    assert!(notes.contains("SteerWhlAng 50.0000 Hz"), "{notes}");
}

#[test]
fn vestim_mdf_is_read_by_asammdf_with_the_same_values_names_and_units() {
    let Some(py) = python_with(
        "vestim_mdf_is_read_by_asammdf_with_the_same_values_names_and_units",
        &["asammdf", "numpy"],
    ) else {
        return;
    };
    let dir = scratch_dir("mdf-vestim-write");
    let mf4 = dir.join("dlc.mf4");
    let csv = dir.join("dlc.csv");
    ok(&[
        "simulate",
        "double_lane_change",
        "--quiet",
        "--out",
        s(&mf4),
    ]);
    ok(&[
        "simulate",
        "double_lane_change",
        "--quiet",
        "--out",
        s(&csv),
    ]);
    let log = Log::read_csv(&csv).unwrap();
    let want = asammdf_reading(&py, &mf4);
    assert_eq!(
        want.len(),
        log.channels().len() - 1,
        "every channel but the time master"
    );
    let t = to_bits(log.column("t").unwrap());
    for w in &want {
        let i = log
            .index_of(&w.name)
            .unwrap_or_else(|| panic!("{} is not a log channel", w.name));
        let c = &log.channels()[i];
        assert_eq!(w.unit, c.unit, "{}", w.name);
        assert_eq!(w.comment, c.description, "{}", w.name);
        assert_eq!(
            w.values,
            to_bits(log.column_at(i)),
            "{}: bit for bit",
            w.name
        );
        assert_eq!(w.timestamps, t, "{}: time", w.name);
    }
    // And vestim reads its own file back to the same log.
    assert!(
        read_any(&mf4, None).unwrap() == log,
        "the .mf4 reads back as the CSV log"
    );
}

/// Logger names and units for a simulated log: what `from-csv` writes and the map that reads
/// it back.
const SIM_MAP: &str = r#"
[channels]
VehSpd = { vestim = "vx", unit = "km/h" }
YawRate = { vestim = "yaw_rate", unit = "deg/s" }
AccLat = { vestim = "ay", unit = "g" }
AccLon = { vestim = "ax", unit = "g" }
SteerWhlAng = { vestim = "delta_sw", unit = "deg" }
"WhlSpd.FL" = { vestim = "omega_fl", unit = "rpm" }
"WhlSpd.FR" = { vestim = "omega_fr", unit = "rpm" }
"WhlSpd.RL" = { vestim = "omega_rl", unit = "rpm" }
"WhlSpd.RR" = { vestim = "omega_rr", unit = "rpm" }
"#;

fn sim_map_with_targets() -> String {
    let mut m = SIM_MAP.to_owned();
    for w in ["fl", "fr", "rl", "rr"] {
        m.push_str(&format!(
            "TireFz_{w} = {{ vestim = \"fz_{w}\", unit = \"kN\" }}\n"
        ));
        m.push_str(&format!(
            "TireFy_{w} = {{ vestim = \"fy_{w}\", unit = \"kN\" }}\n"
        ));
        m.push_str(&format!(
            "Slip_{w} = {{ vestim = \"slip_{w}\", unit = \"%\" }}\n"
        ));
    }
    m.push_str("Beta = { vestim = \"beta\", unit = \"deg\" }\n");
    m
}

#[test]
fn a_logger_style_mdf_trains_and_estimates_through_a_map_as_the_csv_does() {
    let Some(py) = python_with(
        "a_logger_style_mdf_trains_and_estimates_through_a_map_as_the_csv_does",
        &["asammdf", "numpy"],
    ) else {
        return;
    };
    let dir = scratch_dir("mdf-e2e");
    let v = vestim::vehicle::VehicleParams::e30_325i();
    let sim = |n: &str| {
        vestim::sim::simulate(
            &v,
            &vestim::sim::Manoeuvre::builtin(n).unwrap(),
            &mut |_| {},
        )
        .unwrap()
    };
    let map = dir.join("car.toml");
    std::fs::write(&map, sim_map_with_targets()).unwrap();
    let mut files = Vec::new();
    for (name, log) in [
        ("slalom", sim("slalom").slice(0..1000)),
        ("dlc", sim("double_lane_change").slice(0..1200)),
    ] {
        let csv = dir.join(format!("{name}.csv"));
        log.write_csv(&csv).unwrap();
        let mf4 = dir.join(format!("{name}.mf4"));
        script(
            &py,
            &["from-csv", s(&csv), s(&map), s(&mf4), "--compression", "2"],
        );
        files.push((csv, mf4));
    }
    // The mapped MDF gives the CSV's channels to rounding (km/h -> m/s and back).
    let csv_log = Log::read_csv(&files[0].0).unwrap();
    let mdf_log = read_any(&files[0].1, Some(&map)).unwrap();
    assert_eq!(mdf_log.len(), csv_log.len());
    for c in mdf_log.channels() {
        let a = mdf_log.column(&c.name).unwrap();
        let b = csv_log.column(&c.name).unwrap();
        let scale = b.iter().fold(1e-9f64, |m, x| m.max(x.abs()));
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() <= 1e-12 * scale, "{}: {x} vs {y}", c.name);
        }
    }
    let train = |data: &Path, map: Option<&Path>, out: &Path| {
        let mut args = vec![
            "--backend",
            "cpu",
            "train-estimators",
            "--data",
            s(data),
            "--epochs",
            "15",
            "--restarts",
            "1",
            "--beta-hidden",
            "4",
            "--out",
            s(out),
        ];
        if let Some(m) = map {
            args.extend(["--map", s(m)]);
        }
        ok(&args);
    };
    let (m_csv, m_mdf) = (dir.join("csv.json"), dir.join("mdf.json"));
    train(&files[0].0, None, &m_csv);
    train(&files[0].1, Some(&map), &m_mdf);
    let est = |model: &Path, data: &Path, map: Option<&Path>, out: &Path| -> Log {
        let mut args = vec![
            "estimate",
            "--model",
            s(model),
            "--data",
            s(data),
            "--out",
            s(out),
        ];
        if let Some(m) = map {
            args.extend(["--map", s(m)]);
        }
        ok(&args);
        Log::read_csv(out).unwrap()
    };
    let a = est(&m_csv, &files[1].0, None, &dir.join("a.csv"));
    let b = est(&m_mdf, &files[1].1, Some(&map), &dir.join("b.csv"));
    let truth = Log::read_csv(&files[1].0).unwrap();
    assert_eq!(a.names(), b.names());
    let mut compared = 0;
    for c in a.channels().iter().filter(|c| c.name.ends_with("_est")) {
        let target = c.name.trim_end_matches("_est");
        let y = truth.column(target).unwrap();
        let rmse = |e: &[f64]| {
            (e.iter().zip(y).map(|(e, y)| (e - y).powi(2)).sum::<f64>() / y.len() as f64).sqrt()
        };
        let (ra, rb) = (
            rmse(a.column(&c.name).unwrap()),
            rmse(b.column(&c.name).unwrap()),
        );
        assert!(
            (ra - rb).abs() <= 1e-6 * ra.max(1e-12),
            "{target}: RMSE {ra} (CSV) vs {rb} (MDF + map)"
        );
        compared += 1;
    }
    assert_eq!(compared, 14);
    // The figures are not a constant's: the Fz networks beat predicting the mean.
    let y = truth.column("fz_fl").unwrap();
    let mean = y.iter().sum::<f64>() / y.len() as f64;
    let std = (y.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / y.len() as f64).sqrt();
    let e = b.column("fz_fl_est").unwrap();
    let rmse = (e.iter().zip(y).map(|(e, y)| (e - y).powi(2)).sum::<f64>() / y.len() as f64).sqrt();
    assert!(rmse < 0.5 * std, "fz_fl RMSE {rmse} vs std {std}");

    // The unit hole is closed: the same CSV with vx in km/h is refused, not estimated.
    let text = std::fs::read_to_string(&files[1].0).unwrap();
    let header = text.lines().next().unwrap();
    let kmh: Vec<String> = header
        .split(',')
        .map(|c| c.replace("vx [m/s]", "vx [km/h]"))
        .collect();
    let bad = dir.join("kmh.csv");
    std::fs::write(&bad, text.replacen(header, &kmh.join(","), 1)).unwrap();
    let out = dir.join("never.csv");
    let o = vestim(&[
        "estimate",
        "--model",
        s(&m_csv),
        "--data",
        s(&bad),
        "--out",
        s(&out),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && !out.exists(), "{err}");
    assert!(
        err.contains("`vx` is in [km/h]") && err.contains("[m/s]") && err.contains("--map"),
        "{err}"
    );
    // Through a map that says so it is converted.
    let vxmap = dir.join("vx.toml");
    std::fs::write(&vxmap, "[channels]\nt = { vestim = \"t\", unit = \"s\" }\nvx = { vestim = \"vx\", unit = \"km/h\" }\n").unwrap();
    let mapped = read_any(&bad, Some(&vxmap)).unwrap();
    assert_eq!(
        mapped.column("vx").unwrap()[0],
        truth.column("vx").unwrap()[0] / 3.6
    );
}

fn expect_error(args: &[&str], out: &Path, needles: &[&str]) {
    let o = vestim(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "vestim {args:?} succeeded");
    assert!(!err.contains("panicked"), "{err}");
    assert!(!out.exists(), "{} written", out.display());
    for n in needles {
        assert!(err.contains(n), "`{n}` not in: {err}");
    }
}

#[test]
fn bad_mdf_files_and_maps_are_clear_errors_and_nothing_is_written() {
    let Some(py) = python_with(
        "bad_mdf_files_and_maps_are_clear_errors_and_nothing_is_written",
        &["asammdf", "numpy"],
    ) else {
        return;
    };
    let dir = scratch_dir("mdf-bad");
    script(&py, &["logger", s(&dir)]);
    script(&py, &["bad", s(&dir)]);
    let map = dir.join("map.toml");
    std::fs::write(&map, LOGGER_MAP).unwrap();
    let out = dir.join("model.json");
    let train = |data: &Path, map: &Path| -> Vec<String> {
        [
            "train",
            "--data",
            s(data),
            "--map",
            s(map),
            "--inputs",
            "ay,vx",
            "--target",
            "yaw_rate",
            "--hidden",
            "2",
            "--epochs",
            "3",
            "--out",
            s(&out),
        ]
        .iter()
        .map(|x| x.to_string())
        .collect()
    };
    let run = |args: Vec<String>, needles: &[&str]| {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        expect_error(&a, &out, needles);
    };
    // The good file trains (so the refusals below are the files' fault).
    let good = dir.join("logger-deflate.mf4");
    {
        let a = train(&good, &map);
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        ok(&a);
        std::fs::remove_file(&out).unwrap();
    }
    // Truncated and corrupted files.
    let bytes = std::fs::read(&good).unwrap();
    for cut in [100, 2000, bytes.len() / 2, bytes.len() - 100] {
        let f = dir.join(format!("cut-{cut}.mf4"));
        std::fs::write(&f, &bytes[..cut]).unwrap();
        run(train(&f, &map), &[&format!("cut-{cut}.mf4")]);
    }
    let mut corrupted = bytes.clone();
    for k in (400..corrupted.len()).step_by(97) {
        corrupted[k] ^= 0x5a;
    }
    let f = dir.join("corrupted.mf4");
    std::fs::write(&f, &corrupted).unwrap();
    run(train(&f, &map), &["corrupted.mf4"]);
    // MDF 3.
    run(
        train(&dir.join("mdf3.mdf"), &map),
        &["MDF version 3.30", "vestim reads MDF 4", "convert"],
    );
    // A text channel, mapped.
    let tmap = dir.join("text.toml");
    std::fs::write(&tmap, "[channels]\nVehSpd = { vestim = \"vx\", unit = \"km/h\" }\nRoadState = { vestim = \"gear\", unit = \"-\" }\n").unwrap();
    let a: Vec<String> = [
        "train",
        "--data",
        s(&dir.join("text.mf4")),
        "--map",
        s(&tmap),
        "--inputs",
        "gear",
        "--target",
        "vx",
        "--hidden",
        "2",
        "--out",
        s(&out),
    ]
    .iter()
    .map(|x| x.to_string())
    .collect();
    run(a, &["`RoadState`", "text"]);
    // A map naming a channel twice, a unit of the wrong kind, a file unit the map contradicts.
    let twice = dir.join("twice.toml");
    std::fs::write(&twice, "[channels]\nVehSpd = { vestim = \"vx\", unit = \"km/h\" }\nWhlSpdFL = { vestim = \"vx\", unit = \"rpm\" }\n").unwrap();
    run(train(&good, &twice), &["twice.toml", "`vx` is named twice"]);
    let dup = dir.join("dup.toml");
    std::fs::write(&dup, "[channels]\nVehSpd = { vestim = \"vx\", unit = \"km/h\" }\nVehSpd = { vestim = \"ay\", unit = \"g\" }\n").unwrap();
    run(train(&good, &dup), &["dup.toml", "duplicate"]);
    let kind = dir.join("kind.toml");
    std::fs::write(
        &kind,
        "[channels]\nVehSpd = { vestim = \"vx\", unit = \"deg\" }\n",
    )
    .unwrap();
    run(
        train(&good, &kind),
        &["kind.toml", "[deg] is a unit of angle", "speed"],
    );
    let lie = dir.join("lie.toml");
    std::fs::write(
        &lie,
        LOGGER_MAP.replace("unit = \"km/h\"", "unit = \"mph\""),
    )
    .unwrap();
    run(
        train(&good, &lie),
        &["`VehSpd` is in [km/h] but [mph] is expected"],
    );
    // A channel the map names that the file lacks.
    let missing = dir.join("missing.toml");
    std::fs::write(
        &missing,
        format!("{LOGGER_MAP}Nope = {{ vestim = \"vy\", unit = \"m/s\" }}\n"),
    )
    .unwrap();
    run(
        train(&good, &missing),
        &["no channel `Nope`", "vestim's `vy`", "VehSpd (group 0)"],
    );
}

#[test]
fn map_template_and_help_teach_the_map() {
    let o = ok(&["channels", "--map-template"]);
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        text.contains("[resample]") && text.contains("vx ") && text.contains("km/h"),
        "{text}"
    );
    let dir = scratch_dir("mdf-template");
    let p: PathBuf = dir.join("t.toml");
    std::fs::write(&p, &text).unwrap();
    vestim::log::ChannelMap::load(&p).unwrap();
    for cmd in [
        "train",
        "predict",
        "train-estimators",
        "evaluate",
        "estimate",
        "scan",
    ] {
        let o = ok(&[cmd, "--help"]);
        assert!(
            String::from_utf8_lossy(&o.stdout).contains("--map <FILE>"),
            "{cmd}"
        );
    }
}
