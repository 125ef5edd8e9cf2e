//! The FMU validated by FMPy and simulated in FMPy with the test log as its input, against
//! `vestim estimate`.

use super::{assert_close, fixture, manifest, ok, parse_table, s, write_inputs, TOL_F64};
use crate::common::{python_with, scratch_dir};
use std::process::Command;

/// Validates the FMU, checks the declared units, simulates it over the log (one
/// communication step per sample) and prints the recorded outputs as CSV.
const SCRIPT: &str = r#"
import json, sys
import numpy as np
import fmpy
from fmpy.validation import validate_fmu

path, inputs_csv, manifest_path, times_csv = sys.argv[1:5]
manifest = json.load(open(manifest_path))
problems = validate_fmu(path)
assert problems == [], problems
md = fmpy.read_model_description(path)
assert md.fmiVersion == "2.0" and md.coSimulation is not None
units = {v.name: (v.unit or "") for v in md.modelVariables}
causality = {v.name: v.causality for v in md.modelVariables}
for s in manifest["inputs"]:
    assert units[s["name"]] == s["unit"] and causality[s["name"]] == "input", s
for s in manifest["outputs"]:
    assert units[s["name"]] == s["unit"] and causality[s["name"]] == "output", s
declared = {u.name for u in md.unitDefinitions}
assert {s["unit"] for s in manifest["inputs"] + manifest["outputs"]} <= declared
data = np.loadtxt(inputs_csv, delimiter=",", skiprows=1, dtype=np.float64, ndmin=2)
t = np.loadtxt(times_csv, dtype=np.float64)
dtype = [("time", np.float64)] + [(s["name"], np.float64) for s in manifest["inputs"]]
signals = np.zeros(len(t), dtype=dtype)
signals["time"] = t
for k, s in enumerate(manifest["inputs"]):
    signals[s["name"]] = data[:, k]
names = [s["name"] for s in manifest["outputs"]]
step = (t[-1] - t[0]) / (len(t) - 1)
result = fmpy.simulate_fmu(path, fmi_type="CoSimulation", start_time=t[0], stop_time=t[-1],
                           step_size=step, output_interval=step, input=signals, output=names)
print(",".join(["time"] + names))
for row in result:
    print(",".join(repr(float(row[n])) for n in ["time"] + names))
"#;

#[test]
fn the_fmu_passes_fmpy_validation_and_simulates_like_vestim_estimate() {
    let test = "the_fmu_passes_fmpy_validation_and_simulates_like_vestim_estimate";
    let Some(py) = python_with(test, &["fmpy", "numpy"]) else {
        return;
    };
    if !super::c::cc_or_skip(test) {
        return;
    }
    let fx = fixture();
    let dir = scratch_dir("export-fmu").join("fmu");
    ok(&[
        "export",
        "--model",
        s(&fx.model),
        "--format",
        "fmu",
        "--out",
        s(&dir),
    ]);
    let m = manifest(&dir);
    assert_eq!(m.files, vec!["vestim.fmu"]);
    let inputs = dir.join("inputs.csv");
    write_inputs(&m, &fx.log, &inputs);
    let t = fx.log.column("t").unwrap();
    let times = dir.join("times.csv");
    let text: String = t.iter().map(|v| format!("{v}\n")).collect();
    std::fs::write(&times, text).unwrap();
    let script = dir.join("run_fmu.py");
    std::fs::write(&script, SCRIPT).unwrap();
    let out = Command::new(&py)
        .arg(&script)
        .arg(dir.join("vestim.fmu"))
        .arg(&inputs)
        .arg(dir.join("export.json"))
        .arg(&times)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "FMPy:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let table = parse_table(&String::from_utf8(out.stdout).unwrap());
    let n = fx.log.len();
    // FMPy records the outputs at t0 after initialisation (inputs of t0), then after each
    // step from t_k to t_k+1 (inputs of t_k): row r + 1 holds the estimate of sample r.
    assert_eq!(table[0].1.len(), n, "one row per sample");
    for (k, time) in table[0].1.iter().enumerate() {
        assert!(
            (time - t[k]).abs() < 1e-9,
            "row {k}: time {time} vs {}",
            t[k]
        );
    }
    for o in &m.outputs {
        let got = &table.iter().find(|(c, _)| *c == o.name).unwrap().1;
        let want = fx.estimate.column(&o.name).unwrap();
        let peak = want.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(
            (got[0] - want[0]).abs() <= TOL_F64 * peak,
            "{} at t0",
            o.name
        );
        if super::flag_threshold(&o.name).is_some() {
            assert_eq!(got[1..], want[..n - 1], "{}", o.name);
        } else {
            assert_close(
                &format!("FMU: {}", o.name),
                &got[1..],
                &want[..n - 1],
                TOL_F64,
            );
        }
    }
}
