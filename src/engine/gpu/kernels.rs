//! The compute pipelines of the GPU engine: the shapes they are specialised to, their bind-group
//! layouts, and their creation (once per engine, per input count on first use).
//!
//! `shaders/mlp_train.wgsl` has three entry points (`grad`, `loss`, `predict`) that share one
//! forward pass; `shaders/mlp_reduce.wgsl` adds the per-chunk partial sums. Every pipeline is
//! specialised through WGSL `override` constants: the input count `I` (so the inner loops over
//! inputs have a constant trip count and the driver can unroll them into registers), the
//! workgroup size `WG`, the sample groups per invocation `G` and the backward block `B`.

use crate::gpu::context::{AdapterClass, AdapterSummary};
use crate::nn::layout::MAX_INPUTS;

/// Samples in one group: the four lanes of a vec4.
pub const GROUP: u32 = 4;
/// Gradient components one backward block reduces (`C_MAX` in the shader).
pub const BLOCK_COMPONENTS: u32 = 40;

/// How the kernels are shaped on one adapter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Geometry {
    /// Invocations per workgroup (`WG`): a multiple of 8 (the reduction's chains) and of the
    /// adapter's largest subgroup, at least 64, at most 256.
    pub workgroup: u32,
    /// Groups of four samples per invocation (`G`) for networks with `I` inputs, at `[I - 1]`.
    pub groups: [u32; MAX_INPUTS],
}

impl Geometry {
    /// The shape for an adapter: `WG` from its subgroup size (never assumed: lavapipe has 8,
    /// NVIDIA 32, AMD 32 or 64).
    ///
    /// Workgroup memory holds only the reduction rows, `(WG + 1) * C_MAX` f32: 10.2 KiB with
    /// `WG = 64`, within the 16352 bytes of `Limits::downlevel_defaults()`.
    pub fn for_adapter(summary: &AdapterSummary) -> Result<Self, String> {
        let sub = summary
            .subgroup_max_size
            .max(summary.subgroup_min_size)
            .max(1);
        let mut workgroup = 64u32;
        while !workgroup.is_multiple_of(sub) || !workgroup.is_multiple_of(8) {
            workgroup += 8;
        }
        let limits = &summary.limits;
        if workgroup > 256 || workgroup > limits.max_compute_invocations_per_workgroup {
            return Err(format!(
                "the adapter's subgroup size {sub} needs workgroups of {workgroup} invocations, \
                 more than the kernels support (256) or the adapter allows ({})",
                limits.max_compute_invocations_per_workgroup
            ));
        }
        let memory = limits.max_compute_workgroup_storage_size;
        let needed = (workgroup + 1) * BLOCK_COMPONENTS * 4;
        if needed > memory {
            return Err(format!(
                "workgroups of {workgroup} invocations need {needed} bytes of workgroup memory, \
                 the adapter has {memory}"
            ));
        }
        // Samples per invocation: each one holds 4 G samples' inputs in registers (16 G I
        // floats with the residuals) and pays the workgroup reduction once per 4 G samples.
        // A real GPU has few registers per invocation and wants many workgroups in flight:
        // G = 4, or 2 above four inputs. A software adapter runs a workgroup as one thread
        // with spare registers and a costly reduction: twice as many samples.
        let wide = summary.class != AdapterClass::Hardware;
        let groups = std::array::from_fn(|k| match (k + 1, wide) {
            (1..=2, true) => 8,
            (1..=4, _) => 4,
            (_, true) => 4,
            _ => 2,
        });
        Ok(Self { workgroup, groups })
    }

    /// Groups of four samples each invocation holds in registers (`G`) for `inputs` inputs.
    pub fn groups(&self, inputs: usize) -> u32 {
        self.groups[inputs - 1]
    }

    /// Samples per chunk (one workgroup's share of a sample set) for networks with `inputs`
    /// inputs: `WG * 4 * G`.
    pub fn chunk(&self, inputs: usize) -> u32 {
        self.workgroup * GROUP * self.groups(inputs)
    }

    /// Hidden units per backward block for `inputs` inputs: a multiple of 4 (the kernel
    /// handles four units per vec4) with `B (I + 2) <= C_MAX`.
    pub fn block(inputs: usize) -> u32 {
        (BLOCK_COMPONENTS / (4 * (inputs as u32 + 2))).max(1) * 4
    }
}

/// The entry points of `shaders/mlp_train.wgsl`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Entry {
    /// Loss and gradient partial sums.
    Grad,
    /// Loss partial sums only.
    Loss,
    /// Outputs per sample.
    Predict,
}

impl Entry {
    fn name(self) -> &'static str {
        match self {
            Entry::Grad => "grad",
            Entry::Loss => "loss",
            Entry::Predict => "predict",
        }
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// Shader modules, layouts and pipelines, built once per engine.
pub struct Kernels {
    /// The shape every pipeline is specialised to.
    pub geometry: Geometry,
    train_module: wgpu::ShaderModule,
    /// Layout of `mlp_train.wgsl`'s bindings: dispatch uniform, table, params, data, partials.
    pub train_layout: wgpu::BindGroupLayout,
    train_pipeline_layout: wgpu::PipelineLayout,
    /// Layout of `mlp_reduce.wgsl`'s bindings: dispatch uniform, table, partials, sums.
    pub reduce_layout: wgpu::BindGroupLayout,
    /// The reduction pipeline.
    pub reduce: wgpu::ComputePipeline,
    /// `per_inputs[I - 1][entry]`, compiled on first use.
    per_inputs: Vec<[Option<wgpu::ComputePipeline>; 3]>,
}

/// The structs the host shares with both shaders (`Net`, `Dispatch`), written once.
pub const LAYOUT_WGSL: &str = include_str!("../../../shaders/layout.wgsl");

/// Size of the dispatch uniform (`Dispatch` in the shaders), checked against them.
pub const DISPATCH_BYTES: u64 = 4 * u32_fields(LAYOUT_WGSL, "struct Dispatch {") as u64;

/// The number of `: u32` fields of the WGSL struct that starts with `header` in `src` (0 if
/// there is none): evaluated at compile time, so that the host's mirror of a shader struct is
/// checked against the shader's own declaration.
pub const fn u32_fields(src: &str, header: &str) -> usize {
    let (s, h) = (src.as_bytes(), header.as_bytes());
    let mut at = 0;
    'search: while at + h.len() <= s.len() {
        let mut k = 0;
        while k < h.len() {
            if s[at + k] != h[k] {
                at += 1;
                continue 'search;
            }
            k += 1;
        }
        // Count ": u32" up to the closing brace.
        let mut i = at + h.len();
        let mut count = 0;
        let pat = b": u32";
        while i < s.len() && s[i] != b'}' {
            if i + pat.len() <= s.len() {
                let mut j = 0;
                while j < pat.len() && s[i + j] == pat[j] {
                    j += 1;
                }
                if j == pat.len() {
                    count += 1;
                }
            }
            i += 1;
        }
        return count;
    }
    0
}

fn layout_entry(binding: u32, ty: wgpu::BufferBindingType) -> wgpu::BindGroupLayoutEntry {
    let uniform = matches!(ty, wgpu::BufferBindingType::Uniform);
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty,
            has_dynamic_offset: uniform,
            min_binding_size: if uniform {
                wgpu::BufferSize::new(DISPATCH_BYTES)
            } else {
                None
            },
        },
        count: None,
    }
}

fn storage(read_only: bool) -> wgpu::BufferBindingType {
    wgpu::BufferBindingType::Storage { read_only }
}

impl Kernels {
    /// Compiles both shader modules and the reduction pipeline; the per-input pipelines follow
    /// on first use ([`Kernels::train`]).
    pub fn new(device: &wgpu::Device, geometry: Geometry) -> Self {
        let train_module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("mlp_train.wgsl"),
            source: wgpu::ShaderSource::Wgsl(
                concat!(
                    include_str!("../../../shaders/layout.wgsl"),
                    include_str!("../../../shaders/mlp_train.wgsl")
                )
                .into(),
            ),
        });
        let reduce_module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("mlp_reduce.wgsl"),
            source: wgpu::ShaderSource::Wgsl(
                concat!(
                    include_str!("../../../shaders/layout.wgsl"),
                    include_str!("../../../shaders/mlp_reduce.wgsl")
                )
                .into(),
            ),
        });
        let uniform = wgpu::BufferBindingType::Uniform;
        let train_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("mlp train bindings"),
            entries: &[
                layout_entry(0, uniform),
                layout_entry(1, storage(true)),
                layout_entry(2, storage(true)),
                layout_entry(3, storage(true)),
                layout_entry(4, storage(false)),
            ],
        });
        let reduce_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("mlp reduce bindings"),
            entries: &[
                layout_entry(0, uniform),
                layout_entry(1, storage(true)),
                layout_entry(2, storage(true)),
                layout_entry(3, storage(false)),
            ],
        });
        let train_pipeline_layout =
            device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("mlp train"),
                bind_group_layouts: &[Some(&train_layout)],
                immediate_size: 0,
            });
        let reduce_pipeline_layout =
            device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("mlp reduce"),
                bind_group_layouts: &[Some(&reduce_layout)],
                immediate_size: 0,
            });
        let reduce = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("mlp reduce"),
            layout: Some(&reduce_pipeline_layout),
            module: &reduce_module,
            entry_point: Some("reduce"),
            compilation_options: wgpu::PipelineCompilationOptions {
                constants: &[],
                zero_initialize_workgroup_memory: false,
            },
            cache: None,
        });
        Self {
            geometry,
            train_module,
            train_layout,
            train_pipeline_layout,
            reduce_layout,
            reduce,
            per_inputs: (0..MAX_INPUTS).map(|_| [None, None, None]).collect(),
        }
    }

    /// The pipeline of `entry` for networks with `inputs` inputs (1..=8), compiled on first
    /// use (a lavapipe compile takes seconds, so unused ones are never built).
    pub fn train(
        &mut self,
        device: &wgpu::Device,
        inputs: usize,
        entry: Entry,
    ) -> &wgpu::ComputePipeline {
        let g = self.geometry;
        let slot = &mut self.per_inputs[inputs - 1][entry.index()];
        slot.get_or_insert_with(|| {
            let constants = [
                ("I", inputs as f64),
                ("WG", f64::from(g.workgroup)),
                ("G", f64::from(g.groups(inputs))),
                ("B", f64::from(Geometry::block(inputs))),
            ];
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(&format!("mlp {} I={inputs}", entry.name())),
                layout: Some(&self.train_pipeline_layout),
                module: &self.train_module,
                entry_point: Some(entry.name()),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants: &constants,
                    // Every workgroup variable is written before it is read.
                    zero_initialize_workgroup_memory: false,
                },
                cache: None,
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shared_structs_are_counted_from_the_wgsl() {
        assert_eq!(u32_fields(LAYOUT_WGSL, "struct Net {"), 10);
        assert_eq!(u32_fields(LAYOUT_WGSL, "struct Dispatch {"), 4);
        assert_eq!(u32_fields(LAYOUT_WGSL, "struct Nothing {"), 0);
        assert_eq!(
            u32_fields("struct A { a: u32, b: f32, c: u32 }", "struct A {"),
            2
        );
    }
    use crate::gpu::context::{AdapterClass, ComputeLimits};

    fn summary(sub: u32, memory: u32) -> AdapterSummary {
        AdapterSummary {
            index: 0,
            name: "test".into(),
            backend: "Vulkan".into(),
            device_type: "Cpu".into(),
            class: AdapterClass::Software,
            driver: String::new(),
            driver_info: String::new(),
            subgroup_min_size: sub,
            subgroup_max_size: sub,
            limits: ComputeLimits {
                max_storage_buffers_per_shader_stage: 4,
                max_storage_buffer_binding_size: 128 << 20,
                max_buffer_size: 256 << 20,
                max_compute_workgroup_storage_size: memory,
                max_compute_invocations_per_workgroup: 256,
                max_compute_workgroups_per_dimension: 65535,
            },
        }
    }

    #[test]
    fn downlevel_limits_fit_for_every_subgroup_size_seen() {
        for sub in [1, 4, 8, 16, 32, 64] {
            let g = Geometry::for_adapter(&summary(sub, 16352)).unwrap();
            assert_eq!(g.workgroup % sub, 0);
            assert_eq!(g.workgroup % 8, 0);
            assert!((g.workgroup + 1) * BLOCK_COMPONENTS * 4 <= 16352);
            for inputs in 1..=MAX_INPUTS {
                assert!([2, 4, 8].contains(&g.groups(inputs)));
                assert_eq!(g.chunk(inputs), g.workgroup * GROUP * g.groups(inputs));
            }
        }
    }

    #[test]
    fn hardware_gets_more_workgroups_and_software_more_samples_per_invocation() {
        let software = Geometry::for_adapter(&summary(8, 16352)).unwrap();
        let mut hw = summary(32, 16352);
        hw.class = AdapterClass::Hardware;
        let hardware = Geometry::for_adapter(&hw).unwrap();
        for inputs in 1..=MAX_INPUTS {
            assert!(hardware.groups(inputs) <= software.groups(inputs));
            // Registers for inputs stay bounded on hardware: 16 G I / 4 floats per group.
            assert!(hardware.groups(inputs) * inputs as u32 <= 16);
        }
    }

    #[test]
    fn too_little_workgroup_memory_is_refused_with_the_reason() {
        let e = Geometry::for_adapter(&summary(32, 8192)).unwrap_err();
        assert!(e.contains("workgroup memory"), "{e}");
        let e = Geometry::for_adapter(&summary(512, 65536)).unwrap_err();
        assert!(e.contains("subgroup size 512"), "{e}");
    }

    #[test]
    fn backward_blocks_fit_the_reduction_rows() {
        for inputs in 1..=MAX_INPUTS {
            let b = Geometry::block(inputs);
            assert!(b >= 4 && b.is_multiple_of(4));
            assert!(b * (inputs as u32 + 2) <= BLOCK_COMPONENTS);
            // The reduction needs one invocation per component.
            assert!(b * (inputs as u32 + 2) <= 64);
        }
    }
}
