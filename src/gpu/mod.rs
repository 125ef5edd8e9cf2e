//! The wgpu device side of vestim: one context (instance, adapter, device, queue) built once,
//! adapter listing and choice, and an upload/dispatch/readback self-test. The GPU gradient
//! engine that runs on the context sits beside the CPU engine, in `crate::engine::gpu`.
//!
//! Only the Vulkan backend is compiled in: it covers NVIDIA, AMD and Intel GPUs on Linux and
//! Windows and Mesa's software rasteriser lavapipe (`llvmpipe`), which keeps every GPU test
//! runnable on a headless machine.

pub mod context;
pub mod roundtrip;

pub use context::{
    AdapterClass, AdapterSummary, ComputeLimits, GpuContext, GpuError, GpuInstance, Want,
};
