//! The ONNX export checked by `onnx.checker` (full check) and run in onnxruntime on the test
//! log, in `double` and `float`, against `vestim estimate` and `vestim predict`.

use super::{
    compare_outputs, fixture, manifest, ok, parse_table, s, write_inputs, TOL_F32, TOL_F64,
};
use crate::common::{python_with, scratch_dir};
use std::path::Path;
use std::process::Command;
use vestim::log::Log;

/// Checks the model, checks names and units against the manifest, runs it on the inputs CSV
/// and prints the outputs as CSV (17 significant digits).
const SCRIPT: &str = r#"
import json, sys
import numpy as np
import onnx
import onnxruntime as ort

path, inputs_csv, manifest_path, dtype = sys.argv[1:5]
manifest = json.load(open(manifest_path))
model = onnx.load(path)
onnx.checker.check_model(model, full_check=True)
meta = {p.key: p.value for p in model.metadata_props}
for s in manifest["inputs"] + manifest["outputs"]:
    assert meta["unit:" + s["name"]] == s["unit"], s
state = manifest.get("state_size", 0)
extra_in, extra_out = (["state"], ["state_next"]) if state else ([], [])
assert [i.name for i in model.graph.input] == [s["name"] for s in manifest["inputs"]] + extra_in
assert [o.name for o in model.graph.output] == [s["name"] for s in manifest["outputs"]] + extra_out
assert model.opset_import[0].version == manifest["onnx_opset"]
session = ort.InferenceSession(path, providers=["CPUExecutionProvider"])
data = np.loadtxt(inputs_csv, delimiter=",", skiprows=1, dtype=np.float64, ndmin=2)
names = [s["name"] for s in manifest["outputs"]]
if state:
    # One stream, one sample per call in time order, the state fed back.
    st = np.zeros((1, state), dtype=dtype)
    rows = []
    for r in range(data.shape[0]):
        feed = {s["name"]: data[r:r + 1, k].astype(dtype) for k, s in enumerate(manifest["inputs"])}
        feed["state"] = st
        *o, st = session.run(names + ["state_next"], feed)
        rows.append([v[0] for v in o])
    outs = [np.array(c) for c in zip(*rows)]
else:
    feed = {s["name"]: data[:, k].astype(dtype) for k, s in enumerate(manifest["inputs"])}
    outs = session.run(names, feed)
print(",".join(names))
for row in zip(*outs):
    print(",".join(repr(float(v)) for v in row))
"#;

fn run(py: &Path, dir: &Path, file: &str, dtype: &str, log: &Log) -> Vec<(String, Vec<f64>)> {
    let m = manifest(dir);
    let script = dir.join("run_onnx.py");
    std::fs::write(&script, SCRIPT).unwrap();
    let inputs = dir.join("inputs.csv");
    write_inputs(&m, log, &inputs);
    let out = Command::new(py)
        .arg(&script)
        .arg(dir.join(file))
        .arg(&inputs)
        .arg(dir.join("export.json"))
        .arg(dtype)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "onnxruntime on {file}:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    parse_table(&String::from_utf8(out.stdout).unwrap())
}

#[test]
fn the_onnx_export_runs_in_onnxruntime_and_equals_vestim_estimate() {
    let test = "the_onnx_export_runs_in_onnxruntime_and_equals_vestim_estimate";
    let Some(py) = python_with(test, &["onnx", "onnxruntime", "numpy"]) else {
        return;
    };
    let fx = fixture();
    let dir = scratch_dir("export-onnx").join("onnx");
    ok(&[
        "export",
        "--model",
        s(&fx.model),
        "--format",
        "onnx",
        "--out",
        s(&dir),
    ]);
    let m = manifest(&dir);
    let double = run(&py, &dir, "vestim.onnx", "float64", &fx.log);
    compare_outputs(
        "ONNX double",
        &m,
        &double,
        &fx.estimate,
        &fx.log,
        TOL_F64,
        0.0,
    );
    let float = run(&py, &dir, "vestim_f32.onnx", "float32", &fx.log_f32);
    let (want, log) = (&fx.estimate_f32, &fx.log_f32);
    compare_outputs("ONNX float", &m, &float, want, log, TOL_F32, 1e-6);
}

#[test]
fn the_onnx_export_of_one_network_equals_vestim_predict() {
    let test = "the_onnx_export_of_one_network_equals_vestim_predict";
    let Some(py) = python_with(test, &["onnx", "onnxruntime", "numpy"]) else {
        return;
    };
    let fx = fixture();
    let dir = scratch_dir("export-onnx-net").join("onnx");
    ok(&[
        "export",
        "--model",
        s(&fx.network),
        "--format",
        "onnx",
        "--out",
        s(&dir),
    ]);
    let m = manifest(&dir);
    let double = run(&py, &dir, "vestim.onnx", "float64", &fx.log);
    compare_outputs(
        "ONNX network double",
        &m,
        &double,
        &fx.predict,
        &fx.log,
        TOL_F64,
        0.0,
    );
    let float = run(&py, &dir, "vestim_f32.onnx", "float32", &fx.log_f32);
    let (want, log) = (&fx.predict_f32, &fx.log_f32);
    compare_outputs("ONNX network float", &m, &float, want, log, TOL_F32, 0.0);
}
