//! `vestim export` checked by the runtimes that will run the exports: the C compiled with the
//! system's `cc`, the ONNX graphs in onnxruntime, the FMU in FMPy, each on a simulated log
//! and compared with `vestim estimate` (and `vestim predict`) on the same log: `double`
//! within 1e-12 of each output's peak, `float` within 1e-5.
//!
//! One small model is trained once for all of these tests (a few BFGS iterations, an
//! ensemble of two restarts) through the real binary.

mod bad_input;
mod c;
mod fmu;
mod onnx;

pub use crate::common::cli::{ok, vestim};
use crate::common::scratch_dir;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use vestim::data::dataset::LabelledLog;
use vestim::estimators::integrated::{FzSource, IntegratedModel};
use vestim::export::{plan::Plan, Manifest};
use vestim::log::Log;
use vestim::sim::{simulate, Manoeuvre};
use vestim::vehicle::VehicleParams;

/// Tolerance of a `double` export, relative to each output's peak.
pub const TOL_F64: f64 = 1e-12;
/// Tolerance of a `float` export.
pub const TOL_F32: f64 = 1e-5;

pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The trained models, the test log and vestim's own estimates on it.
pub struct Fixture {
    /// The integrated estimator (`train-estimators`).
    pub model: PathBuf,
    /// A single network (`train`): fz_fl from ax, ay.
    pub network: PathBuf,
    /// The test log (the double lane change) as CSV.
    pub log_csv: PathBuf,
    /// The test log.
    pub log: Log,
    /// `vestim estimate --model model --data log_csv`.
    pub estimate: Log,
    /// `vestim predict --model network --data log_csv`.
    pub predict: Log,
    /// The test log with every value rounded to single precision: what a `float` export
    /// reads (a float input cannot hold more).
    pub log_f32: Log,
    /// `vestim estimate` on `log_f32`.
    pub estimate_f32: Log,
    /// `vestim predict` on `log_f32`.
    pub predict_f32: Log,
}

/// Trains the models once (about a second of training on two cores).
pub fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let dir = scratch_dir("export-fixture");
        let v = VehicleParams::e30_325i();
        let sim = |n: &str| simulate(&v, &Manoeuvre::builtin(n).unwrap(), &mut |_| {}).unwrap();
        let slalom = dir.join("slalom.csv");
        sim("slalom").slice(0..1200).write_csv(&slalom).unwrap();
        let vprof = dir.join("vprof.csv");
        sim("velocity_profile")
            .slice(0..2500)
            .write_csv(&vprof)
            .unwrap();
        let log = sim("double_lane_change");
        let log_csv = dir.join("dlc.csv");
        log.write_csv(&log_csv).unwrap();
        let model = dir.join("estimators.json");
        ok(&[
            "--backend",
            "cpu",
            "train-estimators",
            "--data",
            s(&slalom),
            "--data",
            s(&vprof),
            "--epochs",
            "8",
            "--restarts",
            "2",
            "--beta-hidden",
            "6",
            // Plain, cascade, grey-box and physics-only estimators side by side, so that
            // every export is checked on each (a cascade's unclamped direct terms, a
            // grey-box's structure, the yaw rate's with the front Fz estimates, a structure
            // without networks, the vertical forces' low-passed inputs with the state they
            // carry between samples).
            "--arch",
            "mlp,fz=cascade,fz_fl=physics+lp,fz_fr=greybox+lp,slip=cascade,fy=greybox,yaw_rate=greybox+fz,beta=physics",
            "--out",
            s(&model),
        ]);
        let network = dir.join("fz_fl.json");
        ok(&[
            "--backend",
            "cpu",
            "train",
            "--data",
            s(&slalom),
            "--inputs",
            "ax,ay",
            "--target",
            "fz_fl",
            "--hidden",
            "7",
            "--epochs",
            "10",
            "--arch",
            "cascade",
            "--quiet",
            "--out",
            s(&network),
        ]);
        let log_f32 = {
            let cols = (0..log.channels().len())
                .map(|i| {
                    log.column_at(i)
                        .iter()
                        .map(|&v| f64::from(v as f32))
                        .collect()
                })
                .collect();
            Log::from_columns(log.channels().to_vec(), cols).unwrap()
        };
        let log_f32_csv = dir.join("dlc-f32.csv");
        log_f32.write_csv(&log_f32_csv).unwrap();
        let run = |cmd: &str, model: &Path, data: &Path, out: &str| {
            let out = dir.join(out);
            ok(&[
                cmd,
                "--model",
                s(model),
                "--data",
                s(data),
                "--out",
                s(&out),
            ]);
            Log::read_csv(&out).unwrap()
        };
        let estimate = run("estimate", &model, &log_csv, "estimate.csv");
        let predict = run("predict", &network, &log_csv, "predict.csv");
        let estimate_f32 = run("estimate", &model, &log_f32_csv, "estimate-f32.csv");
        let predict_f32 = run("predict", &network, &log_f32_csv, "predict-f32.csv");
        Fixture {
            estimate,
            predict,
            log_f32,
            estimate_f32,
            predict_f32,
            model,
            network,
            log_csv,
            log,
        }
    })
}

/// Reads an export's manifest.
pub fn manifest(dir: &Path) -> Manifest {
    serde_json::from_str(&std::fs::read_to_string(dir.join("export.json")).unwrap()).unwrap()
}

/// The manifest's inputs as columns of the test log, written as CSV (header of names).
pub fn write_inputs(m: &Manifest, log: &Log, path: &Path) {
    let cols: Vec<&[f64]> = m
        .inputs
        .iter()
        .map(|i| log.column(&i.name).unwrap())
        .collect();
    let mut text = m
        .inputs
        .iter()
        .map(|i| i.name.as_str())
        .collect::<Vec<_>>()
        .join(",");
    text.push('\n');
    for r in 0..log.len() {
        let row: Vec<String> = cols.iter().map(|c| format!("{}", c[r])).collect();
        text.push_str(&row.join(","));
        text.push('\n');
    }
    std::fs::write(path, text).unwrap();
}

/// Parses CSV text of numbers with a header of names into named columns.
pub fn parse_table(text: &str) -> Vec<(String, Vec<f64>)> {
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .expect("a header")
        .split(',')
        .map(|s| s.trim().to_string())
        .collect();
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); header.len()];
    for line in lines.filter(|l| !l.trim().is_empty()) {
        for (k, v) in line.split(',').enumerate() {
            cols[k].push(v.trim().parse().unwrap_or_else(|e| panic!("{v:?}: {e}")));
        }
    }
    header.into_iter().zip(cols).collect()
}

/// Asserts that `got` equals `want` within `tol` of the peak of `want`, for an output
/// that varies (a constant would make the comparison say little).
pub fn assert_close(what: &str, got: &[f64], want: &[f64], tol: f64) {
    assert_eq!(got.len(), want.len(), "{what}: lengths");
    let peak = want.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let (lo, hi) = want
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    assert!(hi > lo, "{what}: vestim's output is constant ({lo})");
    let (worst, at) = got
        .iter()
        .zip(want)
        .enumerate()
        .map(|(k, (g, w))| ((g - w).abs(), k))
        .fold((0.0, 0), |a, b| if b.0 > a.0 { b } else { a });
    assert!(
        worst <= tol * peak,
        "{what}: worst error {worst:e} at row {at} ({} vs {}) exceeds {tol:e} x peak {peak:e}",
        got[at],
        want[at]
    );
}

/// Compares every output of an export (columns by name) with vestim's estimate on the log
/// `input`; `flag_slack`
/// lets a 0/1 flag differ where its input lies within that relative distance of the
/// threshold (single precision rounds the input).
pub fn compare_outputs(
    what: &str,
    m: &Manifest,
    got: &[(String, Vec<f64>)],
    want: &Log,
    input: &Log,
    tol: f64,
    flag_slack: f64,
) {
    for o in &m.outputs {
        let g = &got
            .iter()
            .find(|(n, _)| *n == o.name)
            .unwrap_or_else(|| panic!("{what}: no output {}", o.name))
            .1;
        let w = want.column(&o.name).unwrap();
        if let Some((channel, threshold)) = flag_threshold(&o.name) {
            let x = input.column(&channel).unwrap();
            for r in 0..w.len() {
                let near = (x[r].abs() - threshold).abs() <= flag_slack * threshold;
                assert!(
                    g[r] == w[r] || near,
                    "{what}: flag {} row {r}: {} vs {}",
                    o.name,
                    g[r],
                    w[r]
                );
            }
        } else {
            assert_close(&format!("{what}: {}", o.name), g, w, tol);
        }
    }
}

/// The channel and threshold of a validity flag of the fixture's model, if `name` is one.
pub fn flag_threshold(name: &str) -> Option<(String, f64)> {
    let model = IntegratedModel::from_json(
        &std::fs::read_to_string(&fixture().model).unwrap(),
        "m.json",
    )
    .unwrap();
    let plan = Plan::from_integrated(&model, "vestim").unwrap();
    let o = plan.outputs.iter().find(|o| o.signal.name == name)?;
    match o.kind {
        vestim::export::plan::OutputKind::Flag { input, threshold } => {
            Some((plan.inputs[input].name.clone(), threshold))
        }
        _ => None,
    }
}

/// The comparisons measure something: on the test log the clamping, the Fz-to-slip wiring
/// and the ensemble each change the estimate by far more than the tolerances, so an export
/// that left one out would fail.
#[test]
fn the_test_log_exercises_clamping_wiring_and_ensembles() {
    let fx = fixture();
    let model =
        IntegratedModel::from_json(&std::fs::read_to_string(&fx.model).unwrap(), "m.json").unwrap();
    let plan = Plan::from_integrated(&model, "vestim").unwrap();
    let cols: Vec<&[f64]> = plan
        .inputs
        .iter()
        .map(|i| fx.log.column(&i.name).unwrap())
        .collect();
    // Sample by sample in time order, the state carried (Plan::step); with `fresh`, each
    // sample from the state before the first (what an export that dropped the state would do).
    let run = |p: &Plan, fresh: bool| -> Vec<Vec<f64>> {
        let mut state = vec![0.0; p.state_size()];
        (0..fx.log.len())
            .map(|r| {
                let x: Vec<f64> = cols.iter().map(|c| c[r]).collect();
                if fresh {
                    p.evaluate(&x)
                } else {
                    p.step(&mut state, &x).unwrap()
                }
            })
            .collect()
    };
    let change = |a: Vec<Vec<f64>>| -> f64 {
        let mut worst = 0.0f64;
        for (k, o) in plan.outputs.iter().enumerate() {
            let want = fx.estimate.column(&o.signal.name).unwrap();
            let peak = want.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for (r, w) in want.iter().enumerate() {
                let d = (a[r][k] - w).abs() / peak;
                // A NaN anywhere is the worst change (f64::max would skip it).
                worst = if d.is_nan() {
                    f64::INFINITY
                } else {
                    worst.max(d)
                };
            }
        }
        worst
    };
    let biggest_change = |p: &Plan| change(run(p, false));
    // The turning flag switches on the test log.
    let turning = fx.estimate.column("turning").unwrap();
    assert!(turning.contains(&0.0) && turning.contains(&1.0));
    // The plan itself matches the estimate.
    assert!(biggest_change(&plan) <= TOL_F64);
    // An export that dropped the low-passes' state would fail: two estimators read them.
    assert!(plan.is_dynamic() && plan.state_size() == 2 + 2 * 2);
    assert!(change(run(&plan, true)) > 100.0 * TOL_F32);
    // An export that left out a cascade's direct terms would fail.
    let mut no_direct = plan.clone();
    let mut cascades = 0;
    for n in no_direct
        .estimators
        .iter_mut()
        .flat_map(|e| e.nets.iter_mut())
    {
        let l = n.layout;
        cascades += usize::from(l.skips() > 0);
        n.params[l.skip()..].iter_mut().for_each(|v| *v = 0.0);
    }
    assert!(cascades >= 8, "the fixture holds cascades ({cascades})");
    assert!(biggest_change(&no_direct) > 100.0 * TOL_F32);
    // ... and so would one that left out a grey-box estimator's physical structure.
    let mut no_physics = plan.clone();
    let greyboxes = no_physics
        .estimators
        .iter_mut()
        .filter_map(|e| e.physics.take())
        .count();
    assert_eq!(greyboxes, 8, "the fixture holds grey-box estimators");
    assert_eq!(
        plan.estimators.iter().filter(|e| e.nets.is_empty()).count(),
        2,
        "the fixture holds the structure alone (beta, fz_fl)"
    );
    assert!(biggest_change(&no_physics) > 100.0 * TOL_F32);
    let mut unclamped = plan.clone();
    unclamped
        .estimators
        .iter_mut()
        .for_each(|e| e.clamp = false);
    assert!(biggest_change(&unclamped) > 100.0 * TOL_F32);
    let mut first_only = plan.clone();
    first_only
        .estimators
        .iter_mut()
        .for_each(|e| e.nets.truncate(1));
    assert!(biggest_change(&first_only) > 100.0 * TOL_F32);
    // Logged instead of estimated Fz into the slip networks.
    let log = LabelledLog {
        label: "dlc",
        log: &fx.log,
    };
    let logged = model.run(log, FzSource::Logged).unwrap();
    let chained = model.run(log, FzSource::Estimated).unwrap();
    let (a, b) = (
        logged.get("slip_fl").unwrap(),
        chained.get("slip_fl").unwrap(),
    );
    let peak = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let change = a
        .iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    assert!(change > 100.0 * TOL_F32 * peak, "{change} vs {peak}");
}
