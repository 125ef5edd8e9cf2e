//! The wgpu side of vestim: one context (instance, adapter, device, queue) built once, and the
//! compute work that runs on it.
//!
//! Only the Vulkan backend is compiled in: it covers NVIDIA, AMD and Intel GPUs on Linux and
//! Windows and Mesa's software rasteriser lavapipe (`llvmpipe`), which keeps every GPU test
//! runnable on a headless machine.

pub mod context;
pub mod engine;
pub mod kernels;
pub mod roundtrip;

pub use context::{
    AdapterClass, AdapterSummary, ComputeLimits, GpuContext, GpuError, GpuInstance, Want,
};
pub use engine::GpuEngine;
