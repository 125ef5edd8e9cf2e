//! `vestim diagnose` on one log through the real binary: a fault from the command line is
//! detected and isolated, the output folder is built aside and swapped in whole, and a folder
//! that holds an input or someone else's files is refused before any work.
//!
//! The model and calibration are the diagnosis tests' cheap ones (`crate::diagnose::pipeline`),
//! written as files, so the command does not calibrate on the built-in manoeuvres here.

use crate::common::cli::{fails, ok, snapshot};
use crate::common::scratch_dir;
use std::path::{Path, PathBuf};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The model, its network-set calibration and a log as files in `dir`.
fn inputs(dir: &Path) -> (PathBuf, PathBuf, PathBuf) {
    let setup = crate::diagnose::pipeline::setup();
    let model = dir.join("yaw.json");
    std::fs::write(&model, setup.model.to_json()).unwrap();
    let cal = dir.join("calibration.json");
    std::fs::write(&cal, serde_json::to_string(&setup.network).unwrap()).unwrap();
    // The log the library's test injects a gyro bias on (a training manoeuvre: the cheap
    // calibration is not tuned for driving beyond its fit logs).
    let (_, signals) = &setup.logs[1];
    let data = dir.join("log.csv");
    signals.to_log().write_csv(&data).unwrap();
    (model, cal, data)
}

#[test]
fn a_gyro_bias_from_the_command_line_is_found_and_the_folder_is_written_whole() {
    let dir = scratch_dir("diag-cli");
    let (model, cal, data) = inputs(&dir);
    let out = dir.join("diag");
    let run = |size: &str, out: &Path| {
        vec![
            "diagnose".to_string(),
            "--model".into(),
            s(&model).into(),
            "--calibration".into(),
            s(&cal).into(),
            "--data".into(),
            s(&data).into(),
            "--sensor".into(),
            "gyro".into(),
            "--kind".into(),
            "bias".into(),
            "--size".into(),
            size.into(),
            "--onset".into(),
            "20".into(),
            "--noise".into(),
            "--out".into(),
            s(out).into(),
        ]
    };
    let args = run("8 deg/s", &out);
    let argv: Vec<&str> = args.iter().map(String::as_str).collect();
    ok(&argv);
    let alarms = std::fs::read_to_string(out.join("alarms.csv")).unwrap();
    assert_eq!(alarms.lines().count(), 2, "one alarm:\n{alarms}");
    let first = alarms.lines().nth(1).expect("an alarm");
    assert!(first.contains(",yaw_rate,bias,"), "{alarms}");
    let t: f64 = first.split(',').next().unwrap().parse().unwrap();
    assert!(
        (20.0..21.0).contains(&t),
        "alarm at {t} s for an onset at 20 s"
    );
    for f in [
        "residuals.csv",
        "signals.csv",
        "alarms.json",
        "calibration.json",
        "diagnosis.png",
        "diagnosis.svg",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    // A rerun replaces the folder whole: a file of the last run's does not survive.
    std::fs::write(out.join("stale.txt"), "old").unwrap();
    ok(&argv);
    assert!(!out.join("stale.txt").exists());
    // The calibration the folder holds can be reused into the same folder.
    let again = out.join("calibration.json");
    let before_cal = std::fs::read(&again).unwrap();
    let mut reuse = argv.clone();
    let at = reuse.iter().position(|a| *a == "--calibration").unwrap();
    reuse[at + 1] = s(&again);
    ok(&reuse);
    assert_eq!(std::fs::read(&again).unwrap(), before_cal);
    // --spike-rate belongs to spikes.
    let mut spikes = argv.clone();
    spikes.extend(["--spike-rate", "2"]);
    fails(&spikes, &["--spike-rate", "--kind spikes"]);
    // An older calibration format is refused.
    let mut old: serde_json::Value = serde_json::from_slice(&before_cal).unwrap();
    old.as_object_mut().unwrap().remove("version");
    let old_cal = dir.join("old-calibration.json");
    std::fs::write(&old_cal, old.to_string()).unwrap();
    let mut older = argv.clone();
    older[at + 1] = s(&old_cal);
    fails(&older, &["calibration format 0", "drop --calibration"]);
    // A failing run leaves the folder as it was, and no staging folder beside it.
    let before = snapshot(&out);
    let bad = run("10", &out);
    let bad: Vec<&str> = bad.iter().map(String::as_str).collect();
    let err = fails(&bad, &["no unit"]);
    // The cause is quoted in the message: printed once, not again as "caused by".
    assert_eq!(err.matches("no unit").count(), 1, "{err}");
    assert_eq!(snapshot(&out), before);
    let left: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn an_output_folder_over_an_input_or_foreign_files_is_refused() {
    let dir = scratch_dir("diag-cli-refuse");
    let (model, cal, data) = inputs(&dir);
    let before = snapshot(&dir);
    // --out is the folder that holds the log, the model and the calibration.
    let base = [
        "diagnose",
        "--model",
        s(&model),
        "--calibration",
        s(&cal),
        "--data",
        s(&data),
        "--out",
    ];
    let mut args = base.to_vec();
    args.push(s(&dir));
    fails(&args, &["--out", "--model", "would replace"]);
    assert_eq!(snapshot(&dir), before);
    // A folder of the user's own files.
    let mine = dir.join("mine");
    std::fs::create_dir_all(&mine).unwrap();
    std::fs::write(mine.join("notes.txt"), "keep").unwrap();
    let mut args = base.to_vec();
    args.push(s(&mine));
    fails(&args, &["mine"]);
    assert_eq!(
        std::fs::read_to_string(mine.join("notes.txt")).unwrap(),
        "keep"
    );
    // A calibration made for another yaw-rate estimator (one weight changed).
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&model).unwrap()).unwrap();
    let yaw = v["estimators"]
        .as_array_mut()
        .unwrap()
        .iter_mut()
        .find(|e| e["spec"]["name"] == "yaw_rate")
        .unwrap();
    let b2 = &mut yaw["networks"][0]["weights"]["b2"];
    *b2 = serde_json::json!(b2.as_f64().unwrap() + 1e-3);
    let other = dir.join("other").join("yaw.json");
    std::fs::create_dir_all(other.parent().unwrap()).unwrap();
    std::fs::write(&other, v.to_string()).unwrap();
    let out = dir.join("d-other");
    fails(
        &[
            "diagnose",
            "--model",
            s(&other),
            "--calibration",
            s(&cal),
            "--data",
            s(&data),
            "--out",
            s(&out),
        ],
        &["another yaw-rate estimator", "drop --calibration"],
    );
    assert!(!out.exists());
}
