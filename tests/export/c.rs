//! The C export compiled with the system's `cc` (`-std=c99 -Wall -Wextra -Werror -pedantic`)
//! and run on the test log by a small driver, in `double` and `float`, against `vestim
//! estimate` and `vestim predict`.

use super::{
    compare_outputs, fixture, manifest, ok, parse_table, s, write_inputs, TOL_F32, TOL_F64,
};
use crate::common::{runtime_required, scratch_dir};
use std::path::Path;
use std::process::{Command, Stdio};
use vestim::export::Manifest;
use vestim::log::Log;

const FLAGS: [&str; 6] = [
    "-std=c99",
    "-Wall",
    "-Wextra",
    "-Werror",
    "-pedantic",
    "-O2",
];

/// Whether `cc` runs; skips (or fails under CI) otherwise.
pub fn cc_or_skip(test: &str) -> bool {
    let ok = Command::new("cc")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        if runtime_required() {
            panic!("{test}: required under CI: no C compiler (`cc`)");
        }
        eprintln!("SKIPPED {test}: no C compiler (`cc`)");
    }
    ok
}

/// A driver that reads the inputs CSV on stdin and prints every output with 17 digits.
fn driver(m: &Manifest, prefix: &str, real: &str) -> String {
    let ni = m.inputs.len();
    let scan = vec!["%lf"; ni].join(",");
    let args: Vec<String> = (0..ni).map(|k| format!("&v[{k}]")).collect();
    let header: Vec<&str> = m.outputs.iter().map(|o| o.name.as_str()).collect();
    let mut c = format!(
        "#include <stdio.h>\n#include \"{prefix}.h\"\n\nint main(void)\n{{\n\
         \x20   char header[4096];\n    double v[{ni}];\n    {prefix}_inputs in;\n    {prefix}_outputs out;\n\
         \x20   {}if (fgets(header, sizeof header, stdin) == NULL) {{\n        return 1;\n    }}\n\
         \x20   printf(\"{}\\n\");\n    while (scanf(\"{scan}\", {}) == {ni}) {{\n",
        if m.state_size > 0 {
            format!("{prefix}_state st;\n    {prefix}_reset(&st);\n    ")
        } else {
            String::new()
        },
        header.join(","),
        args.join(", ")
    );
    for (k, i) in m.inputs.iter().enumerate() {
        c.push_str(&format!("        in.{} = ({real})v[{k}];\n", i.c_name));
    }
    let state = if m.state_size > 0 { "&st, " } else { "" };
    c.push_str(&format!(
        "        if ({prefix}_estimate({state}&in, &out) != 0) {{\n            return 2;\n        }}\n"
    ));
    let fmt = vec!["%.17g"; m.outputs.len()].join(",");
    let outs: Vec<String> = m
        .outputs
        .iter()
        .map(|o| format!("(double)out.{}", o.c_name))
        .collect();
    c.push_str(&format!(
        "        printf(\"{fmt}\\n\", {});\n    }}\n    return 0;\n}}\n",
        outs.join(", ")
    ));
    c
}

fn cc(dir: &Path, args: &[&str]) {
    let out = Command::new("cc")
        .args(FLAGS)
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "cc {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Builds the driver for `prefix` in `dir` and runs it on the test log.
fn run(dir: &Path, m: &Manifest, prefix: &str, real: &str, log: &Log) -> Vec<(String, Vec<f64>)> {
    std::fs::write(
        dir.join(format!("drive_{prefix}.c")),
        driver(m, prefix, real),
    )
    .unwrap();
    // The export alone, then the driver linked with it.
    cc(
        dir,
        &["-c", &format!("{prefix}.c"), "-o", &format!("{prefix}.o")],
    );
    let exe = format!("drive_{prefix}");
    cc(
        dir,
        &[
            &format!("drive_{prefix}.c"),
            &format!("{prefix}.c"),
            "-o",
            &exe,
            "-lm",
        ],
    );
    let inputs = dir.join("inputs.csv");
    write_inputs(m, log, &inputs);
    let child = Command::new(dir.join(&exe))
        .stdin(Stdio::from(std::fs::File::open(&inputs).unwrap()))
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "{exe} exited with {}", out.status);
    let table = parse_table(&String::from_utf8(out.stdout).unwrap());
    assert_eq!(table[0].1.len(), log.len());
    table
}

/// `vestim export --format c` of `model` into a new scratch folder named after `scratch`.
fn export_model(model: &Path, scratch: &str) -> std::path::PathBuf {
    let dir = scratch_dir(scratch).join("c");
    ok(&[
        "export",
        "--model",
        s(model),
        "--format",
        "c",
        "--out",
        s(&dir),
    ]);
    dir
}

/// Static constant tables and functions only: no heap, no mutable global, only <math.h>.
fn assert_self_contained(source: &str, prefix: &str) {
    for line in source.lines() {
        if line.starts_with("static ") && !line.starts_with("static const ") {
            assert!(line.contains('('), "a file-scope variable: {line}");
        }
        if line.starts_with("#include") {
            assert!(
                line == format!("#include \"{prefix}.h\"")
                    || line == "#include <math.h>"
                    || line == "#include <stdint.h>",
                "{line}"
            );
        }
        for word in ["malloc", "calloc", "realloc", "free("] {
            assert!(!line.contains(word), "{line}");
        }
    }
}

#[test]
fn the_c_export_equals_vestim_estimate_in_double_and_float() {
    if !cc_or_skip("the_c_export_equals_vestim_estimate_in_double_and_float") {
        return;
    }
    let fx = fixture();
    let dir = export_model(&fx.model, "export-c");
    let m = manifest(&dir);
    assert_eq!(m.outputs.len(), 16, "14 estimators and 2 flags");
    for prefix in ["vestim", "vestim_f32"] {
        let source = std::fs::read_to_string(dir.join(format!("{prefix}.c"))).unwrap();
        assert_self_contained(&source, prefix);
    }
    let header = std::fs::read_to_string(dir.join("vestim.h")).unwrap();
    assert!(header.contains("double ax; /**< ax [m/s^2]"), "{header}");
    assert!(header.contains("double fz_fl_est; /**< fz_fl_est [N]"));
    let double = run(&dir, &m, "vestim", "double", &fx.log);
    compare_outputs("C double", &m, &double, &fx.estimate, &fx.log, TOL_F64, 0.0);
    let float = run(&dir, &m, "vestim_f32", "float", &fx.log_f32);
    compare_outputs(
        "C float",
        &m,
        &float,
        &fx.estimate_f32,
        &fx.log_f32,
        TOL_F32,
        1e-6,
    );
}

#[test]
fn the_c_export_of_one_network_equals_vestim_predict() {
    if !cc_or_skip("the_c_export_of_one_network_equals_vestim_predict") {
        return;
    }
    let fx = fixture();
    let dir = scratch_dir("export-c-net").join("fz");
    ok(&[
        "export",
        "--model",
        s(&fx.network),
        "--format",
        "c",
        "--name",
        "fz",
        "--out",
        s(&dir),
    ]);
    let m = manifest(&dir);
    assert_eq!(m.model_kind, "network");
    assert_eq!(m.outputs[0].name, "fz_fl_est");
    let double = run(&dir, &m, "fz", "double", &fx.log);
    compare_outputs(
        "C network double",
        &m,
        &double,
        &fx.predict,
        &fx.log,
        TOL_F64,
        0.0,
    );
    let float = run(&dir, &m, "fz_f32", "float", &fx.log_f32);
    let (want, log) = (&fx.predict_f32, &fx.log_f32);
    compare_outputs("C network float", &m, &float, want, log, TOL_F32, 0.0);
}

#[test]
fn the_c_export_refuses_a_time_step_its_filters_cannot_take_and_keeps_its_state() {
    let test = "the_c_export_refuses_a_time_step_its_filters_cannot_take_and_keeps_its_state";
    if !cc_or_skip(test) {
        return;
    }
    let fx = fixture();
    let dir = export_model(&fx.model, "export-c-time");
    let m = manifest(&dir);
    assert!(
        m.state_size > 0,
        "the fixture's Fz low-passes carry a state"
    );
    // From rest at t = 1; t = 0.5 goes back and t = 2 steps too far (-1, state kept); t = 1.01
    // then steps from the state of t = 1, as a second sample does from a fresh start.
    let driver = "#include <stdio.h>\n#include <string.h>\n#include \"vestim.h\"\n\n\
        int main(void)\n{\n    vestim_state st, fresh;\n    vestim_inputs in;\n    vestim_outputs a, b;\n\
        \x20   memset(&in, 0, sizeof in);\n    in.ax = 2.0;\n    vestim_reset(&st);\n\
        \x20   in.t = 1.0;\n    if (vestim_estimate(&st, &in, &a) != 0) return 1;\n\
        \x20   fresh = st;\n    in.t = 0.5;\n    if (vestim_estimate(&st, &in, &a) != -1) return 2;\n\
        \x20   in.t = 2.0;\n    if (vestim_estimate(&st, &in, &a) != -1) return 3;\n\
        \x20   if (memcmp(&st, &fresh, sizeof st) != 0) return 4;\n\
        \x20   in.t = 1.01;\n    in.ax = 3.0;\n    if (vestim_estimate(&st, &in, &a) != 0) return 5;\n\
        \x20   if (vestim_estimate(&fresh, &in, &b) != 0) return 6;\n\
        \x20   if (a.fz_fl_est != b.fz_fl_est) return 7;\n    printf(\"ok\\n\");\n    return 0;\n}\n";
    std::fs::write(dir.join("time.c"), driver).unwrap();
    cc(&dir, &["time.c", "vestim.c", "-o", "time", "-lm"]);
    let out = Command::new(dir.join("time")).output().unwrap();
    assert!(
        out.status.success(),
        "the driver exited with {}",
        out.status
    );
}
