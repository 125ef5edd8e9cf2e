//! `vestim adapters` and backend selection, through the real binary.

#[cfg(feature = "gpu")]
use crate::common;
use crate::common::cli::vestim;

#[test]
fn help_lists_the_subcommands_and_the_backend_option() {
    let out = vestim(&["--help"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("adapters"), "{text}");
    assert!(text.contains("--backend"), "{text}");
}

#[test]
fn version_prints_the_crate_version() {
    let out = vestim(&["--version"]);
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains(env!("CARGO_PKG_VERSION")));
}

#[test]
fn cpu_backend_needs_no_adapter() {
    let out = vestim(&["--backend", "cpu", "adapters"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("CPU engine"));
}

#[test]
fn an_unknown_backend_is_refused_with_the_valid_choices() {
    let out = vestim(&["--backend", "tpu", "adapters"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("software") && err.contains("cpu"), "{err}");
}

#[cfg(feature = "gpu")]
#[test]
fn software_backend_picks_lavapipe_and_passes_the_self_test() {
    let out = vestim(&["--backend", "software", "adapters", "--check"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !common::adapter_required(),
            "software adapter required but: {err}"
        );
        eprintln!("SKIPPED software_backend_picks_lavapipe: {err}");
        return;
    }
    assert!(
        stdout.contains("--backend software: using software adapter"),
        "{stdout}"
    );
    assert!(stdout.contains("self-test: SAXPY"), "{stdout}");
}

#[cfg(feature = "gpu")]
#[test]
fn gpu_backend_fails_clearly_when_there_is_no_hardware_gpu() {
    let has_hardware = vestim::gpu::GpuInstance::new()
        .adapters()
        .iter()
        .any(|a| a.class == vestim::gpu::AdapterClass::Hardware);
    let out = vestim(&["--backend", "gpu", "adapters"]);
    if has_hardware {
        assert!(out.status.success());
    } else {
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("no hardware GPU adapter found"), "{err}");
        assert!(err.contains("--backend software"), "{err}");
    }
}
