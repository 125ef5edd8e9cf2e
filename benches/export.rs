//! The exported C estimator: nanoseconds per sample of the whole integrated estimator (the
//! paper's 14 networks at their sizes, three-network ensembles, the built-in catalogue) in
//! `double` and `float`, compiled with the system's `cc -O2` and timed by a small C driver
//! over the double lane change, beside `vestim estimate`'s per-sample cost on the same log.
//! The size of the C export's constant tables is printed.
//!
//! The weights come from two BFGS iterations: the cost depends on the sizes only.

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use std::path::Path;
use std::process::Command;
use std::time::Duration;
use vestim::data::dataset::LabelledLog;
use vestim::engine::cpu::CpuEngine;
use vestim::estimators::integrated::IntegratedModel;
use vestim::estimators::spec::{catalogue, CatalogueConfig};
use vestim::estimators::train::{train_estimators, TrainConfig};
use vestim::export::{self, ExportModel, Format, Manifest};
use vestim::log::Log;
use vestim::sim::{simulate, Manoeuvre};
use vestim::vehicle::VehicleParams;

fn model() -> (IntegratedModel, Log) {
    let v = VehicleParams::e30_325i();
    let sim = |n: &str| simulate(&v, &Manoeuvre::builtin(n).unwrap(), &mut |_| {}).unwrap();
    let (a, b) = (sim("slalom"), sim("velocity_profile"));
    let logs = [
        LabelledLog {
            label: "slalom",
            log: &a,
        },
        LabelledLog {
            label: "velocity_profile",
            log: &b,
        },
    ];
    let cfg = TrainConfig {
        epochs: 2,
        ..TrainConfig::new(1)
    };
    let specs = catalogue(&CatalogueConfig::default());
    let m = train_estimators(&specs, &logs, &cfg, &mut CpuEngine::new(), &mut |_| {}).unwrap();
    (m, sim("double_lane_change"))
}

/// A C driver: the log's inputs as a constant table, `argv[1]` estimates cycling over them,
/// the elapsed monotonic nanoseconds printed.
fn driver(m: &Manifest, prefix: &str, real: &str, log: &Log) -> String {
    let cols: Vec<&[f64]> = m
        .inputs
        .iter()
        .map(|i| log.column(&i.name).unwrap())
        .collect();
    let mut c = format!(
        "#define _POSIX_C_SOURCE 199309L\n#include <stdio.h>\n#include <stdlib.h>\n#include <time.h>\n\
         #include \"{prefix}.h\"\n\nstatic const {real} samples[{}][{}] = {{\n",
        log.len(),
        m.inputs.len()
    );
    for r in 0..log.len() {
        let row: Vec<String> = cols.iter().map(|col| format!("{:e}", col[r])).collect();
        c.push_str(&format!("    {{{}}},\n", row.join(", ")));
    }
    c.push_str(&format!(
        "}};\n\nint main(int argc, char **argv)\n{{\n    long n = argc > 1 ? atol(argv[1]) : 1, k;\n\
         \x20   {prefix}_inputs in;\n    {prefix}_outputs out;\n    double sink = 0.0;\n    struct timespec a, b;\n\
         \x20   clock_gettime(CLOCK_MONOTONIC, &a);\n    for (k = 0; k < n; ++k) {{\n\
         \x20       const {real} *x = samples[k % {}];\n",
        log.len()
    ));
    for (k, i) in m.inputs.iter().enumerate() {
        c.push_str(&format!("        in.{} = x[{k}];\n", i.c_name));
    }
    c.push_str(&format!(
        "        {prefix}_estimate(&in, &out);\n        sink += out.{};\n    }}\n\
         \x20   clock_gettime(CLOCK_MONOTONIC, &b);\n\
         \x20   printf(\"%lld %g\\n\", (long long)(b.tv_sec - a.tv_sec) * 1000000000LL + (b.tv_nsec - a.tv_nsec), sink);\n\
         \x20   return 0;\n}}\n",
        m.outputs[0].c_name
    ));
    c
}

fn build(dir: &Path, m: &Manifest, prefix: &str, real: &str, log: &Log) -> std::path::PathBuf {
    std::fs::write(
        dir.join(format!("bench_{prefix}.c")),
        driver(m, prefix, real, log),
    )
    .unwrap();
    let exe = dir.join(format!("bench_{prefix}"));
    let out = Command::new("cc")
        .args(["-std=c99", "-O2", "-o"])
        .arg(&exe)
        .arg(format!("bench_{prefix}.c"))
        .arg(format!("{prefix}.c"))
        .arg("-lm")
        .current_dir(dir)
        .output()
        .expect("a C compiler (cc)");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    exe
}

fn time(exe: &Path, iters: u64) -> Duration {
    let out = Command::new(exe).arg(iters.to_string()).output().unwrap();
    let text = String::from_utf8(out.stdout).unwrap();
    let ns: u64 = text.split_whitespace().next().unwrap().parse().unwrap();
    Duration::from_nanos(ns)
}

fn bench(c: &mut Criterion) {
    let (model, dlc) = model();
    let dir = std::env::temp_dir().join(format!("vestim-bench-export-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let origin = Path::new("estimators.json");
    let done = export::export(
        &ExportModel::Integrated(model.clone()),
        origin,
        Format::C,
        &dir,
        "vestim",
    )
    .unwrap();
    let m = done.manifest;
    let [d, f] = m.c_table_bytes.unwrap();
    eprintln!(
        "exported C estimator: {} inputs, {} outputs, {} parameters; constant tables {d} bytes (double), {f} bytes (float)",
        m.inputs.len(),
        m.outputs.len(),
        m.parameters
    );
    let mut g = c.benchmark_group("export");
    g.sample_size(20).measurement_time(Duration::from_secs(4));
    g.throughput(Throughput::Elements(1));
    for (prefix, real) in [("vestim", "double"), ("vestim_f32", "float")] {
        let exe = build(&dir, &m, prefix, real, &dlc);
        g.bench_function(format!("C {real} per sample"), |b| {
            b.iter_custom(|iters| time(&exe, iters))
        });
    }
    g.throughput(Throughput::Elements(dlc.len() as u64));
    g.bench_function(
        format!("vestim estimate, {} samples (divide by them)", dlc.len()),
        |b| {
            b.iter(|| {
                model
                    .estimate(LabelledLog {
                        label: "dlc",
                        log: black_box(&dlc),
                    })
                    .unwrap()
            })
        },
    );
    g.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, bench);
criterion_main!(benches);
