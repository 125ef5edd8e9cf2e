//! Adapter discovery and the device context.
//!
//! The steps, in order (the same for every GPU job in vestim):
//! 1. [`GpuInstance::new`] creates a wgpu instance (Vulkan backend; the `WGPU_*` environment
//!    variables still apply, e.g. `WGPU_ADAPTER_NAME`).
//! 2. [`GpuInstance::adapters`] lists every adapter with the facts that matter for compute.
//! 3. [`GpuInstance::open`] picks one by [`Want`] and requests a device and queue with the
//!    adapter's own limits (kernels are written to fit `Limits::downlevel_defaults()` so they
//!    run anywhere, but large sample sets profit from larger buffers where the adapter has them).
//! 4. The returned [`GpuContext`] is built once and shared by every engine and kernel.

use std::sync::{Arc, Mutex};

/// What kind of adapter it is, for the `auto` choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, serde::Serialize)]
pub enum AdapterClass {
    /// A real GPU: discrete, integrated or virtualised.
    Hardware,
    /// A software implementation running on the CPU (Mesa lavapipe / llvmpipe).
    Software,
    /// wgpu could not tell.
    Unknown,
}

impl std::fmt::Display for AdapterClass {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            AdapterClass::Hardware => "hardware",
            AdapterClass::Software => "software",
            AdapterClass::Unknown => "unknown",
        })
    }
}

/// The limits of an adapter that decide how compute kernels may be shaped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct ComputeLimits {
    /// Storage buffers one shader stage may bind (downlevel default: 4).
    pub max_storage_buffers_per_shader_stage: u32,
    /// Largest storage-buffer binding, bytes.
    pub max_storage_buffer_binding_size: u64,
    /// Largest buffer, bytes.
    pub max_buffer_size: u64,
    /// Workgroup (shared) memory, bytes (downlevel default: 16352).
    pub max_compute_workgroup_storage_size: u32,
    /// Invocations in one workgroup (downlevel default: 256).
    pub max_compute_invocations_per_workgroup: u32,
    /// Workgroups per dispatch dimension (downlevel default: 65535).
    pub max_compute_workgroups_per_dimension: u32,
}

impl From<&wgpu::Limits> for ComputeLimits {
    fn from(l: &wgpu::Limits) -> Self {
        Self {
            max_storage_buffers_per_shader_stage: l.max_storage_buffers_per_shader_stage,
            max_storage_buffer_binding_size: l.max_storage_buffer_binding_size,
            max_buffer_size: l.max_buffer_size,
            max_compute_workgroup_storage_size: l.max_compute_workgroup_storage_size,
            max_compute_invocations_per_workgroup: l.max_compute_invocations_per_workgroup,
            max_compute_workgroups_per_dimension: l.max_compute_workgroups_per_dimension,
        }
    }
}

/// One adapter as `vestim adapters` shows it.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct AdapterSummary {
    /// Position in the enumeration order.
    pub index: usize,
    /// Device name, e.g. "llvmpipe (LLVM 15.0.6, 256 bits)".
    pub name: String,
    /// Graphics API, e.g. "Vulkan".
    pub backend: String,
    /// wgpu's device type ("DiscreteGpu", "Cpu", ...).
    pub device_type: String,
    /// Hardware, software or unknown.
    pub class: AdapterClass,
    /// Driver name.
    pub driver: String,
    /// Driver version string.
    pub driver_info: String,
    /// Smallest subgroup size the adapter may use (8 on lavapipe, 32 on NVIDIA).
    pub subgroup_min_size: u32,
    /// Largest subgroup size.
    pub subgroup_max_size: u32,
    /// The limits that matter for compute.
    pub limits: ComputeLimits,
}

/// Which adapter to open.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Want {
    /// A hardware GPU; an error if there is none.
    Hardware,
    /// The software adapter; an error if there is none.
    Software,
    /// A hardware GPU if there is one, else the software adapter.
    PreferHardware,
}

/// Why no GPU context could be had.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// No adapter of the wanted kind.
    #[error("no {wanted} adapter found (adapters seen: {seen}). {hint}")]
    NoAdapter {
        /// What was asked for.
        wanted: &'static str,
        /// The adapters that were found, for the message.
        seen: String,
        /// How to get one.
        hint: &'static str,
    },
    /// The adapter refused to create a device.
    #[error("adapter {adapter:?} refused to create a device: {reason}")]
    RequestDevice {
        /// Adapter name.
        adapter: String,
        /// wgpu's reason.
        reason: String,
    },
    /// The device was lost or a GPU operation failed.
    #[error("GPU operation failed on {adapter:?}: {reason}")]
    Device {
        /// Adapter name.
        adapter: String,
        /// What failed.
        reason: String,
    },
}

const HINT_SOFTWARE: &str = "Install Mesa's software Vulkan driver (Debian/Ubuntu: `apt-get install mesa-vulkan-drivers libvulkan1`) or use `--backend cpu`";
const HINT_HARDWARE: &str = "Use `--backend software` for the lavapipe adapter, `--backend cpu` for the CPU engine, or `--backend auto` to pick whatever exists";

/// The wgpu instance: the entry point for listing and opening adapters.
pub struct GpuInstance {
    instance: wgpu::Instance,
}

impl Default for GpuInstance {
    fn default() -> Self {
        Self::new()
    }
}

impl GpuInstance {
    /// Creates the instance (Vulkan only; `WGPU_BACKEND` and friends are honoured).
    pub fn new() -> Self {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
        desc.backends &= wgpu::Backends::VULKAN;
        if desc.backends.is_empty() {
            desc.backends = wgpu::Backends::VULKAN;
        }
        Self {
            instance: wgpu::Instance::new(desc),
        }
    }

    fn raw_adapters(&self) -> Vec<wgpu::Adapter> {
        pollster::block_on(self.instance.enumerate_adapters(wgpu::Backends::all()))
    }

    /// Every adapter this instance sees, in enumeration order.
    pub fn adapters(&self) -> Vec<AdapterSummary> {
        self.raw_adapters()
            .iter()
            .enumerate()
            .map(|(i, a)| summarize(i, a))
            .collect()
    }

    /// The adapter `want` would pick among `adapters`, if any: the first hardware adapter
    /// (discrete before integrated before virtual), else the first software one.
    pub fn pick(adapters: &[AdapterSummary], want: Want) -> Option<&AdapterSummary> {
        let rank = |a: &AdapterSummary| match a.device_type.as_str() {
            "DiscreteGpu" => 0,
            "IntegratedGpu" => 1,
            "VirtualGpu" => 2,
            _ => 3,
        };
        let hardware = adapters
            .iter()
            .filter(|a| a.class == AdapterClass::Hardware)
            .min_by_key(|a| (rank(a), a.index));
        let software = adapters.iter().find(|a| a.class == AdapterClass::Software);
        match want {
            Want::Hardware => hardware,
            Want::Software => software,
            Want::PreferHardware => hardware.or(software),
        }
    }

    /// Opens a device on the adapter `want` picks.
    pub fn open(&self, want: Want) -> Result<GpuContext, GpuError> {
        let raw = self.raw_adapters();
        let summaries: Vec<AdapterSummary> = raw
            .iter()
            .enumerate()
            .map(|(i, a)| summarize(i, a))
            .collect();
        let Some(chosen) = Self::pick(&summaries, want) else {
            let seen = if summaries.is_empty() {
                "none".to_string()
            } else {
                summaries
                    .iter()
                    .map(|a| format!("{} [{}]", a.name, a.class))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            let (wanted, hint) = match want {
                Want::Hardware => ("hardware GPU", HINT_HARDWARE),
                Want::Software => ("software (lavapipe)", HINT_SOFTWARE),
                Want::PreferHardware => ("GPU or software", HINT_SOFTWARE),
            };
            return Err(GpuError::NoAdapter { wanted, seen, hint });
        };
        let summary = chosen.clone();
        let adapter = raw
            .into_iter()
            .nth(summary.index)
            .expect("index from enumeration");
        GpuContext::from_adapter(adapter, summary)
    }
}

fn summarize(index: usize, adapter: &wgpu::Adapter) -> AdapterSummary {
    let info = adapter.get_info();
    let class = match info.device_type {
        wgpu::DeviceType::DiscreteGpu
        | wgpu::DeviceType::IntegratedGpu
        | wgpu::DeviceType::VirtualGpu => AdapterClass::Hardware,
        wgpu::DeviceType::Cpu => AdapterClass::Software,
        wgpu::DeviceType::Other => AdapterClass::Unknown,
    };
    AdapterSummary {
        index,
        name: info.name.clone(),
        backend: format!("{:?}", info.backend),
        device_type: format!("{:?}", info.device_type),
        class,
        driver: info.driver.clone(),
        driver_info: info.driver_info.clone(),
        subgroup_min_size: info.subgroup_min_size,
        subgroup_max_size: info.subgroup_max_size,
        limits: ComputeLimits::from(&adapter.limits()),
    }
}

/// A device and queue on one adapter, built once and shared.
pub struct GpuContext {
    device: wgpu::Device,
    queue: wgpu::Queue,
    summary: AdapterSummary,
    lost: Arc<Mutex<Option<String>>>,
}

impl GpuContext {
    fn from_adapter(adapter: wgpu::Adapter, summary: AdapterSummary) -> Result<Self, GpuError> {
        let desc = wgpu::DeviceDescriptor {
            label: Some("vestim"),
            required_features: wgpu::Features::empty(),
            required_limits: adapter.limits(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&desc)).map_err(|e| {
            GpuError::RequestDevice {
                adapter: summary.name.clone(),
                reason: e.to_string(),
            }
        })?;
        // Remember a device loss so that later calls report it instead of hanging or panicking.
        let lost = Arc::new(Mutex::new(None));
        let sink = Arc::clone(&lost);
        device.set_device_lost_callback(move |reason, message| {
            if let Ok(mut slot) = sink.lock() {
                *slot = Some(format!("device lost ({reason:?}): {message}"));
            }
        });
        Ok(Self {
            device,
            queue,
            summary,
            lost,
        })
    }

    /// The device.
    pub fn device(&self) -> &wgpu::Device {
        &self.device
    }

    /// The queue.
    pub fn queue(&self) -> &wgpu::Queue {
        &self.queue
    }

    /// The adapter this context runs on.
    pub fn summary(&self) -> &AdapterSummary {
        &self.summary
    }

    /// An error if the device has been lost since it was created.
    pub fn check_alive(&self) -> Result<(), GpuError> {
        match self.lost.lock().ok().and_then(|s| s.clone()) {
            Some(reason) => Err(self.error(reason)),
            None => Ok(()),
        }
    }

    /// A [`GpuError::Device`] for this adapter.
    pub fn error(&self, reason: impl Into<String>) -> GpuError {
        GpuError::Device {
            adapter: self.summary.name.clone(),
            reason: reason.into(),
        }
    }

    /// Blocks until all submitted work is done.
    pub fn wait(&self) -> Result<(), GpuError> {
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map(|_| ())
            .map_err(|e| self.error(format!("waiting for the GPU: {e}")))?;
        self.check_alive()
    }

    /// Copies `count` f32 values from the start of `buffer` (which needs `COPY_SRC`) back to the
    /// host through a temporary staging buffer. Engines that read back every round keep their
    /// own pooled staging buffers instead.
    pub fn read_f32(&self, buffer: &wgpu::Buffer, count: usize) -> Result<Vec<f32>, GpuError> {
        let bytes = (count * std::mem::size_of::<f32>()) as u64;
        let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("vestim staging read"),
            size: bytes.max(4),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut encoder = self.device.create_command_encoder(&Default::default());
        encoder.copy_buffer_to_buffer(buffer, 0, &staging, 0, bytes);
        self.queue.submit([encoder.finish()]);
        self.map_and_read(&staging, count)
    }

    /// Maps an already filled `MAP_READ` buffer, copies `count` f32 out and unmaps it.
    pub fn map_and_read(&self, staging: &wgpu::Buffer, count: usize) -> Result<Vec<f32>, GpuError> {
        let bytes = (count * std::mem::size_of::<f32>()) as u64;
        let slice = staging.slice(..bytes.max(4));
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.wait()?;
        rx.recv()
            .map_err(|_| self.error("the map callback never ran"))?
            .map_err(|e| self.error(format!("mapping a read-back buffer: {e}")))?;
        let out = {
            let view = slice
                .get_mapped_range()
                .map_err(|e| self.error(format!("reading a mapped buffer: {e}")))?;
            bytemuck::cast_slice::<u8, f32>(&view[..(bytes as usize)]).to_vec()
        };
        staging.unmap();
        Ok(out)
    }
}
