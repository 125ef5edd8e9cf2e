//! Helpers shared by the integration tests.
#![allow(dead_code)]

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
