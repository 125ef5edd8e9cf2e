//! Helpers shared by the integration tests.
#![allow(dead_code)]

pub mod cli;
pub mod problem;
pub mod strategies;

/// Whether a missing GPU adapter must fail the test run instead of skipping (set in CI).
pub fn adapter_required() -> bool {
    std::env::var("VESTIM_REQUIRE_ADAPTER").is_ok_and(|v| v == "1")
}

/// A GPU context on the best adapter (hardware, else lavapipe). Without one the test is skipped
/// with a printed reason, unless `VESTIM_REQUIRE_ADAPTER=1`, where it fails.
#[cfg(feature = "gpu")]
pub fn gpu_or_skip(test: &str) -> Option<vestim::gpu::GpuContext> {
    use vestim::gpu::{GpuInstance, Want};
    match GpuInstance::new().open(Want::PreferHardware) {
        Ok(ctx) => Some(ctx),
        Err(e) if adapter_required() => {
            panic!("{test}: VESTIM_REQUIRE_ADAPTER=1 but no adapter could be opened: {e}")
        }
        Err(e) => {
            eprintln!("SKIPPED {test}: no GPU adapter ({e})");
            None
        }
    }
}

/// Path of the real `vestim` binary built for these tests.
pub fn vestim_bin() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_BIN_EXE_vestim"))
}

/// A fresh scratch folder for one test.
pub fn scratch_dir(test: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("vestim-test-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create scratch dir");
    dir
}

/// Whether a missing external runtime (a Python package, a C compiler, a scheduler) must fail
/// the test instead of skipping it: under CI (`CI=true`) or `VESTIM_REQUIRE_ADAPTER=1`.
pub fn runtime_required() -> bool {
    adapter_required() || std::env::var("CI").is_ok_and(|v| v == "true" || v == "1")
}

/// The Python interpreter of the test runtimes' virtual environment: `VESTIM_PYTHON` (which
/// `.ci/run` sets after installing `scripts/requirements-test.txt`), else `python3`.
pub fn python() -> std::path::PathBuf {
    std::env::var_os("VESTIM_PYTHON")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| "python3".into())
}

/// The Python interpreter if it can import every one of `modules`. Otherwise the test is
/// skipped with a printed reason, or fails under CI (see [`runtime_required`]).
pub fn python_with(test: &str, modules: &[&str]) -> Option<std::path::PathBuf> {
    let py = python();
    let script = modules
        .iter()
        .map(|m| format!("import {m}"))
        .collect::<Vec<_>>()
        .join("; ");
    let ok = std::process::Command::new(&py)
        .args(["-c", &script])
        .output()
        .is_ok_and(|o| o.status.success());
    if ok {
        return Some(py);
    }
    let why = format!(
        "{} cannot import {} (pip install -r scripts/requirements-test.txt, or set VESTIM_PYTHON)",
        py.display(),
        modules.join(", ")
    );
    if runtime_required() {
        panic!("{test}: required under CI: {why}");
    }
    eprintln!("SKIPPED {test}: {why}");
    None
}
