//! The one engine selector: where networks are trained and run, for every command.
//!
//! `auto` means the fastest engine: a hardware GPU if one exists (wrapped so that a device
//! failure mid-run moves the work to the CPU engine), else the f64 CPU engine. Mesa's lavapipe
//! is a CPU emulation of a GPU, several times slower than the CPU engine on the same cores, so
//! `auto` never takes it; `software` asks for it (CI and the GPU tests use it to run the WGSL
//! kernels on any machine). `gpu` and `software` insist on that kind of adapter and fail
//! clearly without one, and a device failure under them is an error, not a silent switch.

use crate::engine::cpu::{CpuEngine, Precision};
#[cfg(feature = "gpu")]
use crate::engine::FallbackEngine;
#[cfg(feature = "gpu")]
use crate::engine::GpuEngine;
use crate::engine::{EngineError, GradientEngine};
#[cfg(feature = "gpu")]
use crate::gpu::{GpuContext, GpuError, GpuInstance, Want};

/// What the user asked for (`--backend`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backend {
    /// The fastest engine: a hardware GPU, else the CPU engine.
    Auto,
    /// A hardware GPU or an error.
    Gpu,
    /// The software adapter (lavapipe) or an error.
    Software,
    /// The f64 CPU engine.
    Cpu,
    /// The CPU engine in f32 (twice the lanes; sums over chunks and the optimiser in f64).
    CpuF32,
}

/// Where work will run.
pub enum Target {
    /// A GPU context (hardware or software adapter).
    #[cfg(feature = "gpu")]
    Gpu(GpuContext),
    /// The CPU engine, in this precision.
    Cpu(Precision),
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
    /// The gradient engine could not start on the chosen device.
    #[error("cannot start the gradient engine: {0}")]
    Engine(#[from] EngineError),
    /// This build has no GPU support.
    #[error("this vestim was built without the `gpu` feature, so `--backend {0}` is unavailable; rebuild with default features or use `--backend cpu`")]
    NotCompiled(&'static str),
}

/// Resolves `backend` to a place to run.
pub fn choose(backend: Backend) -> Result<Choice, BackendError> {
    match backend {
        Backend::Cpu => Ok(Choice {
            target: Target::Cpu(Precision::F64),
            reason: "--backend cpu: using the f64 CPU engine".into(),
        }),
        Backend::CpuF32 => Ok(Choice {
            target: Target::Cpu(Precision::F32),
            reason: "--backend cpu-f32: using the f32 CPU engine".into(),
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
            if GpuInstance::pick(&adapters, Want::Hardware).is_none() {
                return Ok(Choice {
                    target: Target::Cpu(Precision::F64),
                    reason: "--backend auto: no hardware GPU found, so the f64 CPU engine (faster \
                             than the software adapter; `--backend software` asks for that)"
                        .into(),
                });
            }
            match instance.open(Want::Hardware) {
                Ok(ctx) => {
                    let reason = format!(
                        "--backend auto: found a hardware GPU: {} ({}, {})",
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
                    target: Target::Cpu(Precision::F64),
                    reason: format!(
                        "--backend auto: the hardware GPU cannot be opened ({e}); using the f64 CPU engine"
                    ),
                }),
            }
        }
        #[cfg(not(feature = "gpu"))]
        Backend::Auto => Ok(Choice {
            target: Target::Cpu(Precision::F64),
            reason: "--backend auto: built without GPU support; using the f64 CPU engine".into(),
        }),
    }
}

/// A gradient engine ready to train on, from [`open_engine`].
pub struct OpenedEngine {
    /// The engine.
    pub engine: Box<dyn GradientEngine>,
    /// Which engine and why, for stderr: [`choose`]'s reason and the engine's name.
    pub reason: String,
}

/// Opens the gradient engine for `backend`: the place [`choose`] picks, then
/// - `cpu` (or `auto` without a usable GPU): the f64 CPU engine;
/// - `gpu`, `software`: the GPU engine; a device failure later is the caller's error
///   ([`EngineError::Device`] says to re-run with `--backend cpu`);
/// - `auto` with a GPU: the GPU engine inside a [`FallbackEngine`](crate::engine::FallbackEngine), which on a device failure
///   (lost device, out of memory, validation) switches to the CPU engine, replays the sample
///   sets and evaluates the failed round again, so a training run continues from the last
///   completed round. `on_fallback` receives the one-line notice of that switch (the CLI
///   prints it). If the GPU engine cannot even start, `auto` takes the CPU engine and says why.
#[cfg_attr(not(feature = "gpu"), allow(unused_variables))]
pub fn open_engine(
    backend: Backend,
    on_fallback: impl FnMut(&str) + 'static,
) -> Result<OpenedEngine, BackendError> {
    let choice = choose(backend)?;
    match choice.target {
        Target::Cpu(precision) => {
            let engine = CpuEngine::new().with_precision(precision)?;
            Ok(OpenedEngine {
                reason: format!("{}: {}", choice.reason, engine.name()),
                engine: Box::new(engine),
            })
        }
        #[cfg(feature = "gpu")]
        Target::Gpu(ctx) => match GpuEngine::new(std::sync::Arc::new(ctx)) {
            Ok(gpu) if backend == Backend::Auto => {
                let engine = FallbackEngine::new(Box::new(gpu), || {
                    Ok(Box::new(CpuEngine::new()) as Box<dyn GradientEngine>)
                })
                .on_switch(on_fallback);
                Ok(OpenedEngine {
                    reason: format!("{}; {}", choice.reason, engine.name()),
                    engine: Box::new(engine),
                })
            }
            Ok(gpu) => Ok(OpenedEngine {
                reason: format!("{}; {}", choice.reason, gpu.name()),
                engine: Box::new(gpu),
            }),
            Err(e) if backend == Backend::Auto => {
                let engine = CpuEngine::new();
                Ok(OpenedEngine {
                    reason: format!(
                        "{}, but its GPU engine cannot start ({e}); using {}",
                        choice.reason,
                        engine.name()
                    ),
                    engine: Box::new(engine),
                })
            }
            Err(e) => Err(BackendError::Engine(e)),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::{Request, Samples};
    use crate::nn::Layout;

    fn round(engine: &mut dyn GradientEngine) -> (f64, Vec<f64>) {
        let x: Vec<f64> = (0..40).map(|k| (k as f64 * 0.31).sin()).collect();
        let y: Vec<f64> = (0..20).map(|k| (k as f64 * 0.17).cos()).collect();
        let id = engine.add_samples(&Samples::new(2, x, y).unwrap()).unwrap();
        let layout = Layout::new(2, 4).unwrap();
        let params: Vec<f64> = (0..layout.len()).map(|k| 0.05 * k as f64 - 0.3).collect();
        let mut ev = engine
            .evaluate(&[Request {
                layout,
                samples: id,
                params: &params,
                gradient: true,
            }])
            .unwrap();
        let e = ev.pop().unwrap();
        (e.loss, e.gradient)
    }

    #[test]
    fn cpu_opens_the_cpu_engine() {
        let opened = open_engine(Backend::Cpu, |_| {}).unwrap();
        assert!(opened.reason.contains("--backend cpu"), "{}", opened.reason);
        assert_eq!(opened.engine.name(), CpuEngine::new().name());
    }

    #[cfg(feature = "gpu")]
    #[test]
    fn auto_never_takes_the_software_adapter() {
        let adapters = GpuInstance::new().adapters();
        let opened = open_engine(Backend::Auto, |_| {}).unwrap();
        if GpuInstance::pick(&adapters, Want::Hardware).is_none() {
            assert_eq!(
                opened.engine.name(),
                CpuEngine::new().name(),
                "{}",
                opened.reason
            );
            assert!(
                opened.reason.contains("no hardware GPU"),
                "{}",
                opened.reason
            );
        } else {
            assert!(
                opened.reason.contains("found a hardware GPU"),
                "{}",
                opened.reason
            );
        }
    }

    #[test]
    fn auto_opens_an_engine_that_agrees_with_the_cpu_engine() {
        let mut opened = open_engine(Backend::Auto, |_| {}).unwrap();
        assert!(
            opened.reason.contains("--backend auto"),
            "{}",
            opened.reason
        );
        let (loss, g) = round(opened.engine.as_mut());
        let (want_loss, want_g) = round(&mut CpuEngine::new());
        assert!((loss - want_loss).abs() <= 1e-4 * want_loss);
        let scale = want_g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (a, b) in g.iter().zip(&want_g) {
            assert!((a - b).abs() <= 1e-4 * scale, "{a} vs {b}");
        }
    }
}
