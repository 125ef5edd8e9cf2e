//! Choosing where networks are trained: a GPU adapter, the software adapter, or the CPU engine.
//!
//! `auto` picks a hardware GPU if one exists, else Mesa's lavapipe, else the CPU engine, and
//! says why; `gpu` and `software` insist on that kind of adapter and fail clearly without one.

#[cfg(feature = "gpu")]
use crate::gpu::{GpuContext, GpuError, GpuInstance, Want};

/// What the user asked for (`--backend`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backend {
    /// Hardware GPU, else software adapter, else CPU.
    Auto,
    /// A hardware GPU or an error.
    Gpu,
    /// The software adapter (lavapipe) or an error.
    Software,
    /// The f64 CPU engine.
    Cpu,
}

/// Where work will run.
pub enum Target {
    /// A GPU context (hardware or software adapter).
    #[cfg(feature = "gpu")]
    Gpu(GpuContext),
    /// The CPU engine.
    Cpu,
}

/// The outcome of [`choose`]: where work runs and a sentence saying why.
pub struct Choice {
    /// Where work runs.
    pub target: Target,
    /// Why, for stderr: e.g. "no hardware GPU found; using software adapter llvmpipe".
    pub reason: String,
}

/// Why the requested backend is not available.
#[derive(Debug, thiserror::Error)]
pub enum BackendError {
    /// The adapter layer failed.
    #[cfg(feature = "gpu")]
    #[error(transparent)]
    Gpu(#[from] GpuError),
    /// This build has no GPU support.
    #[error("this vestim was built without the `gpu` feature, so `--backend {0}` is unavailable; rebuild with default features or use `--backend cpu`")]
    NotCompiled(&'static str),
}

/// Resolves `backend` to a place to run.
pub fn choose(backend: Backend) -> Result<Choice, BackendError> {
    match backend {
        Backend::Cpu => Ok(Choice {
            target: Target::Cpu,
            reason: "--backend cpu: using the f64 CPU engine".into(),
        }),
        #[cfg(feature = "gpu")]
        Backend::Gpu | Backend::Software => {
            let want = if backend == Backend::Gpu {
                Want::Hardware
            } else {
                Want::Software
            };
            let ctx = GpuInstance::new().open(want)?;
            let reason = format!(
                "--backend {}: using {} adapter {} ({})",
                if backend == Backend::Gpu {
                    "gpu"
                } else {
                    "software"
                },
                ctx.summary().class,
                ctx.summary().name,
                ctx.summary().backend
            );
            Ok(Choice {
                target: Target::Gpu(ctx),
                reason,
            })
        }
        #[cfg(not(feature = "gpu"))]
        Backend::Gpu => Err(BackendError::NotCompiled("gpu")),
        #[cfg(not(feature = "gpu"))]
        Backend::Software => Err(BackendError::NotCompiled("software")),
        #[cfg(feature = "gpu")]
        Backend::Auto => {
            let instance = GpuInstance::new();
            let adapters = instance.adapters();
            let has_hardware = GpuInstance::pick(&adapters, Want::Hardware).is_some();
            match instance.open(Want::PreferHardware) {
                Ok(ctx) => {
                    let why = if has_hardware {
                        "found a hardware GPU"
                    } else {
                        "no hardware GPU found, so the software adapter"
                    };
                    let reason = format!(
                        "--backend auto: {why}: {} ({}, {})",
                        ctx.summary().name,
                        ctx.summary().device_type,
                        ctx.summary().backend
                    );
                    Ok(Choice {
                        target: Target::Gpu(ctx),
                        reason,
                    })
                }
                Err(e) => Ok(Choice {
                    target: Target::Cpu,
                    reason: format!(
                        "--backend auto: no usable GPU adapter ({e}); using the f64 CPU engine"
                    ),
                }),
            }
        }
        #[cfg(not(feature = "gpu"))]
        Backend::Auto => Ok(Choice {
            target: Target::Cpu,
            reason: "--backend auto: built without GPU support; using the f64 CPU engine".into(),
        }),
    }
}
