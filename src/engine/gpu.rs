//! The GPU gradient engine: loss and gradient of a whole batch of networks (mixed hidden sizes,
//! mixed sample sets) in one submit per round, in f32 on any wgpu adapter.
//!
//! # What runs where, step by step
//!
//! 1. [`GpuEngine::new`] takes the shared [`GpuContext`], picks the kernel [`Geometry`] from
//!    the adapter (workgroup size from its subgroup size, never assumed; sample groups from
//!    its workgroup memory) and compiles the shader modules (`shaders/mlp_train.wgsl`,
//!    `shaders/mlp_reduce.wgsl`). Pipelines are specialised per input count `I` on first use
//!    and kept.
//! 2. [`GradientEngine::add_samples`] converts a sample set to f32, stores it feature-major
//!    (`x_0[0..N], ..., x_{I-1}[0..N], y[0..N]`, so that neighbouring invocations read
//!    neighbouring words) and appends it to one resident `data` buffer. It is uploaded once.
//! 3. [`GradientEngine::evaluate`] builds a *plan*: the requests sorted by kind (gradient
//!    first) and input count, one table row per network (`NetEntry`: parameter offset, H,
//!    sample-set offset, N, first workgroup, partial-sum offset, components, output offset)
//!    and one dispatch per (kind, I). The table and the dispatch uniforms are rewritten only
//!    when they differ from the last round (a training round usually repeats the previous
//!    one's shapes); the trial parameters are written every round.
//! 4. One command buffer: the `grad`/`loss` dispatches write one partial sum per chunk of
//!    `WG * 4 * G` samples and component; the `reduce` dispatch adds them per network; one
//!    copy moves the sums to a pooled staging buffer. One submit, one map, one read: only
//!    the losses and gradients come back (`1 + P` floats per gradient request, 1 per loss
//!    request). The host scales them by `1/N` and `2/N` in f64.
//! 5. Every round runs inside wgpu error scopes (validation, out of memory, internal) and
//!    checks the context's device-lost flag; any failure becomes [`EngineError::Device`] and
//!    the engine refuses further work (the fallback wrapper then switches to the CPU).
//!
//! # Why samples across invocations, not hidden units
//!
//! A round is `sum over networks of N * H * (4I + 9)` flops with `I <= 8`, `H` from 1 to a few
//! hundred and `N` in the thousands to millions. Two mappings were considered:
//!
//! * *Hidden units across invocations* (invocation `h` owns unit `h` of one network): the
//!   gradient of unit `h` accumulates in that invocation's registers with no reduction, but
//!   the output `sum_h w2[h] t_h` of every sample is a reduction across invocations (workgroup
//!   memory and a barrier per tile of samples), and a 64-wide workgroup idles most lanes
//!   for small H: in the H = 1..60 scan half the lanes would idle, for H = 1 all but one.
//! * *Samples across invocations* (chosen): every invocation owns whole samples, so the forward
//!   pass needs no communication at all and the lanes are busy whatever H is. All invocations
//!   read the same parameter at the same time (a broadcast load, cached), once for all 16 of
//!   their samples. The price is the reduction of the gradient over samples, which either
//!   mapping pays: each invocation first sums its own 16 samples in registers, and the
//!   workgroup adds the 64 invocations' sums once per block of `B` hidden units per chunk of
//!   1024 samples.
//!
//! Step by step, one workgroup of `grad` (one network, one chunk of `WG * 4 * G` samples):
//! 1. every invocation loads the inputs of its `4 G` samples into registers (`G` groups of a
//!    `vec4` per input, indexed only by constants after unrolling, so that they stay there);
//! 2. the forward pass runs over all hidden units, loading each unit's `I + 2` parameters once
//!    for all `4 G` samples; it leaves the residuals `e = net(x) - y` in registers too;
//! 3. the workgroup reduces the loss `sum e^2` and the b2 gradient `sum e` (component rows in
//!    workgroup memory, one barrier, then one invocation per component adds the 64 values of
//!    its row in a fixed order) and writes them as the chunk's partial sums;
//! 4. the backward pass takes the hidden units four at a time as the lanes of a `vec4`,
//!    recomputes their pre-activations for the invocation's samples (H * chunk activations
//!    do not fit in 16 KB of workgroup memory, so they are recomputed, not stored) and
//!    accumulates the `4 (I + 2)` gradient sums in registers; after `B` units the workgroup
//!    reduces them as in step 3.
//!
//! `loss` runs steps 1 to 3 with the same code (so its loss is bit-identical to `grad`'s),
//! `predict` steps 1 and 2 and writes the outputs. With `WG = 64` and `B = 4 floor(10 / (I + 2))`
//! the kernels use 10.2 KB of workgroup memory, 4 storage buffers (table, parameters, samples,
//! partial sums) and 1 uniform, within `Limits::downlevel_defaults()`. `G` is chosen per
//! adapter ([`Geometry::for_adapter`]): on a hardware GPU 4 (2 above four inputs, to bound the
//! registers), so that even a 60-network round has hundreds of workgroups in flight; on a
//! software adapter up to 8, since there a workgroup is one CPU thread with registers to spare
//! and the reduction is what costs.
//!
//! On lavapipe (Mesa 22.3) every indexed load or store inside a loop costs a loop of per-lane
//! branches, about 13 cycles per lane and value, while arithmetic is cheap; keeping the
//! samples in registers (steps 1, 2 and 4) halved the round time there. Real GPUs gain from the
//! same choice: the only per-sample memory traffic is one coalesced load of each input and
//! target.
//!
//! # Numerics
//!
//! Every sum has a fixed order (no atomics), so a round is bit-identical run to run, and a
//! network's result does not depend on the other networks in its batch. The f32 rounding is
//! kept small by summing in levels: hidden units in blocks of 16 for the output; 16 samples per
//! invocation, chains of 8 invocations and a pairwise tree for a chunk; a pairwise cascade over
//! chunks. tanh arguments are clamped to [-9, 9] and residuals to ±1e15, so no inf or NaN can
//! appear. Against an f64 reference the relative error `|g - g_f64|_inf / |g_f64|_inf` is
//! below 1e-6 at random parameters (tests/gpu_engine.rs asserts < 1e-4).

use std::sync::Arc;

use bytemuck::{Pod, Zeroable};

pub mod kernels;

use crate::engine::{
    validate_requests, EngineError, Evaluation, GradientEngine, Request, Samples, SamplesId,
};
use crate::gpu::context::GpuContext;
use crate::nn::Layout;
use kernels::{Entry, Geometry, Kernels, DISPATCH_BYTES};

/// One row of the network table (`struct Net` in the shaders).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable)]
struct NetEntry {
    params: u32,
    hidden: u32,
    samples: u32,
    n: u32,
    first_wg: u32,
    partials: u32,
    comps: u32,
    out: u32,
    chunks: u32,
    skip: u32,
}

// The host's mirrors of the shaders' structs have exactly their fields (shaders/layout.wgsl).
const _: () = assert!(
    std::mem::size_of::<NetEntry>()
        == 4 * kernels::u32_fields(kernels::LAYOUT_WGSL, "struct Net {")
);
const _: () = assert!(std::mem::size_of::<DispatchEntry>() as u64 == DISPATCH_BYTES);
const _: () = assert!(DISPATCH_BYTES == 16);

/// The uniform of one dispatch (`struct Dispatch` in the shaders).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable)]
struct DispatchEntry {
    net_begin: u32,
    net_end: u32,
    wg_count: u32,
    pad: u32,
}

/// What one dispatch of a round runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Step {
    /// `grad` (true) or `loss` (false) for networks with `inputs` inputs.
    Train { gradient: bool, inputs: usize },
    /// The reduction of the partial sums.
    Reduce,
}

/// A sample set resident in `data`.
#[derive(Debug, Clone, Copy)]
struct SampleSet {
    inputs: usize,
    n: usize,
    /// Offset in f32 words.
    offset: usize,
}

/// A device buffer that only grows; `generation` changes whenever it is replaced, so bind
/// groups built on it know when to rebuild.
struct GrowBuffer {
    buffer: wgpu::Buffer,
    usage: wgpu::BufferUsages,
    label: &'static str,
    generation: u64,
}

impl GrowBuffer {
    const MIN_BYTES: u64 = 256;

    fn new(device: &wgpu::Device, label: &'static str, usage: wgpu::BufferUsages) -> Self {
        Self {
            buffer: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: Self::MIN_BYTES,
                usage,
                mapped_at_creation: false,
            }),
            usage,
            label,
            generation: 0,
        }
    }

    fn size(&self) -> u64 {
        self.buffer.size()
    }

    /// Makes room for `bytes` (at most `limit`), doubling; keeps the old contents when `keep`
    /// is set (through a copy recorded in `encoder`). Returns whether the buffer was replaced.
    fn ensure(
        &mut self,
        device: &wgpu::Device,
        encoder: Option<&mut wgpu::CommandEncoder>,
        bytes: u64,
        limit: u64,
        keep: u64,
    ) -> bool {
        if bytes <= self.size() {
            return false;
        }
        let size = bytes
            .max(self.size().saturating_mul(2))
            .min(limit)
            .max(bytes)
            .next_multiple_of(4);
        let buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(self.label),
            size,
            usage: self.usage,
            mapped_at_creation: false,
        });
        if let (Some(enc), true) = (encoder, keep > 0) {
            enc.copy_buffer_to_buffer(&self.buffer, 0, &buffer, 0, keep);
        }
        self.buffer = buffer;
        self.generation += 1;
        true
    }
}

/// A bind group together with the buffer generations it was built on.
struct CachedBindGroup {
    key: Vec<u64>,
    group: wgpu::BindGroup,
}

/// The GPU gradient engine. See the module documentation for the design.
///
/// It shares its [`GpuContext`] through an [`Arc`] (`GpuEngine::new(Arc::new(ctx))`), so the
/// same device can serve other kernels too.
pub struct GpuEngine {
    ctx: Arc<GpuContext>,
    kernels: Kernels,
    sets: Vec<SampleSet>,
    /// f32 words of `data` in use.
    data_words: usize,
    data: GrowBuffer,
    table: GrowBuffer,
    params: GrowBuffer,
    partials: GrowBuffer,
    sums: GrowBuffer,
    uniforms: GrowBuffer,
    inputs: GrowBuffer,
    staging: GrowBuffer,
    train_bind: Option<CachedBindGroup>,
    reduce_bind: Option<CachedBindGroup>,
    predict_bind: Option<CachedBindGroup>,
    /// What the table and uniform buffers hold now (rewritten only on change).
    table_now: Vec<NetEntry>,
    uniforms_now: Vec<u8>,
    /// Host scratch for the f32 parameters of a round.
    params_host: Vec<f32>,
    /// Largest storage binding, bytes.
    binding_limit: u64,
    /// Largest buffer of partial sums, bytes (at most `binding_limit`).
    partials_limit: u64,
    /// Distance of the dispatch uniforms in their buffer, bytes.
    uniform_stride: u64,
    max_groups_per_dim: u32,
    /// Set after a device failure: the engine does no more work.
    failed: Option<String>,
}

/// Largest magnitude a parameter may have: beyond it the f32 sums could overflow.
const MAX_PARAM: f64 = 1e18;

fn device_error(e: impl std::fmt::Display) -> EngineError {
    EngineError::Device(e.to_string())
}

impl GpuEngine {
    /// An engine on `ctx`: picks the kernel geometry for the adapter and compiles the shaders.
    ///
    /// Fails with [`EngineError::Device`] if the adapter cannot run the kernels (too little
    /// workgroup memory, a shader the driver rejects, a lost device).
    pub fn new(ctx: Arc<GpuContext>) -> Result<Self, EngineError> {
        ctx.check_alive().map_err(device_error)?;
        let geometry = Geometry::for_adapter(ctx.summary())
            .map_err(|e| device_error(ctx.error(format!("cannot run the MLP kernels: {e}"))))?;
        let device = ctx.device().clone();
        let scopes = ErrorScopes::push(&device);
        let limits = device.limits();
        let storage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST;
        let copy_src = wgpu::BufferUsages::COPY_SRC;
        let binding_limit = limits
            .max_storage_buffer_binding_size
            .min(limits.max_buffer_size)
            / 4
            * 4;
        let engine = Self {
            kernels: Kernels::new(&device, geometry),
            sets: Vec::new(),
            data_words: 0,
            data: GrowBuffer::new(&device, "mlp samples", storage | copy_src),
            table: GrowBuffer::new(&device, "mlp table", storage),
            params: GrowBuffer::new(&device, "mlp params", storage),
            partials: GrowBuffer::new(&device, "mlp partials", storage | copy_src),
            sums: GrowBuffer::new(&device, "mlp sums", storage | copy_src),
            uniforms: GrowBuffer::new(
                &device,
                "mlp dispatches",
                wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            ),
            inputs: GrowBuffer::new(&device, "mlp predict inputs", storage),
            staging: GrowBuffer::new(
                &device,
                "mlp staging",
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            ),
            train_bind: None,
            reduce_bind: None,
            predict_bind: None,
            table_now: Vec::new(),
            uniforms_now: Vec::new(),
            params_host: Vec::new(),
            binding_limit,
            partials_limit: binding_limit,
            uniform_stride: u64::from(limits.min_uniform_buffer_offset_alignment)
                .max(DISPATCH_BYTES),
            max_groups_per_dim: limits.max_compute_workgroups_per_dimension.max(1),
            failed: None,
            ctx,
        };
        if let Some(e) = scopes.pop(&engine.ctx) {
            return Err(EngineError::Device(e));
        }
        Ok(engine)
    }

    /// Caps the buffer of per-chunk partial sums at `bytes` (default and maximum: the adapter's
    /// largest storage binding). A round whose partial sums do not fit runs in several passes
    /// that reuse the buffer, still in one submit; a single network whose partial sums exceed
    /// the cap is refused with [`EngineError::Device`].
    pub fn with_partial_sums_limit(mut self, bytes: u64) -> Self {
        self.partials_limit = bytes.clamp(4, self.binding_limit) / 4 * 4;
        self
    }

    /// The context this engine runs on.
    pub fn context(&self) -> &Arc<GpuContext> {
        &self.ctx
    }

    /// Samples per chunk for networks with `inputs` inputs: one workgroup's share of a sample
    /// set, and the granularity of the partial sums.
    pub fn chunk(&self, inputs: usize) -> usize {
        self.kernels.geometry.chunk(inputs) as usize
    }

    /// Invocations per workgroup the kernels were specialised to.
    pub fn workgroup_size(&self) -> u32 {
        self.kernels.geometry.workgroup
    }

    /// Outputs of one network for many samples (batched inference, e.g. `vestim predict`).
    ///
    /// `x` holds the inputs sample-major (`x[n * I + i]`, as in [`Samples::x`]); the result has
    /// one output per sample. The kernel is the training kernels' forward pass, so the outputs
    /// are the ones the loss was computed from (in f32).
    fn device_predict(
        &mut self,
        layout: Layout,
        params: &[f64],
        x: &[f64],
    ) -> Result<Vec<f64>, EngineError> {
        let inputs = layout.inputs;
        if params.len() != layout.len() {
            return Err(EngineError::ParamLength {
                request: 0,
                layout,
                expected: layout.len(),
                got: params.len(),
            });
        }
        if !x.len().is_multiple_of(inputs) {
            return Err(EngineError::Other(format!(
                "prediction inputs: {} values do not make whole samples of {inputs} inputs",
                x.len()
            )));
        }
        let n_total = x.len() / inputs;
        let mut p32 = Vec::with_capacity(params.len());
        convert_params(0, params, &mut p32)?;
        let mut x32 = Vec::with_capacity(x.len());
        for (k, &v) in x.iter().enumerate() {
            x32.push(to_f32(v).ok_or_else(|| {
                EngineError::Other(format!(
                    "prediction input {} of sample {} is {v}, not a finite f32 value",
                    k % inputs,
                    k / inputs
                ))
            })?);
        }
        // Batches that fit one storage binding of inputs and one of outputs.
        let per_batch = (self.binding_limit / 4 / inputs as u64).min(u64::from(u32::MAX / 2));
        let chunk = self.chunk(inputs);
        let per_batch = (per_batch as usize / chunk).max(1) * chunk;
        let mut out = Vec::with_capacity(n_total);
        let mut soa = Vec::new();
        for first in (0..n_total).step_by(per_batch.max(1)) {
            let n = per_batch.min(n_total - first);
            soa.clear();
            soa.resize(n * inputs, 0.0);
            for s in 0..n {
                for i in 0..inputs {
                    soa[i * n + s] = x32[(first + s) * inputs + i];
                }
            }
            let got = self.guarded(|e| e.predict_batch(layout, &p32, &soa, n))?;
            out.extend(got.into_iter().map(f64::from));
        }
        Ok(out)
    }

    /// Runs `f` inside error scopes; any device failure marks the engine failed.
    fn guarded<T>(
        &mut self,
        f: impl FnOnce(&mut Self) -> Result<T, EngineError>,
    ) -> Result<T, EngineError> {
        if let Some(reason) = &self.failed {
            return Err(EngineError::Device(format!(
                "{reason} (an earlier failure; this GPU engine does no more work)"
            )));
        }
        if let Err(e) = self.ctx.check_alive() {
            return Err(self.fail(e.to_string()));
        }
        let device = self.ctx.device().clone();
        let scopes = ErrorScopes::push(&device);
        let result = f(self);
        let scoped = scopes.pop(&self.ctx);
        let alive = self.ctx.check_alive().err().map(|e| e.to_string());
        match (result, scoped.or(alive)) {
            (_, Some(reason)) => Err(self.fail(reason)),
            (Err(EngineError::Device(reason)), None) => Err(self.fail(reason)),
            (r, None) => r,
        }
    }

    fn fail(&mut self, reason: String) -> EngineError {
        self.failed = Some(reason.clone());
        EngineError::Device(reason)
    }

    fn predict_batch(
        &mut self,
        layout: Layout,
        p32: &[f32],
        soa: &[f32],
        n: usize,
    ) -> Result<Vec<f32>, EngineError> {
        let device = self.ctx.device().clone();
        let chunks = n.div_ceil(self.chunk(layout.inputs)) as u32;
        let entry = NetEntry {
            params: 0,
            hidden: layout.hidden as u32,
            samples: 0,
            n: n as u32,
            first_wg: 0,
            partials: 0,
            comps: 0,
            out: 0,
            chunks,
            skip: layout.skips() as u32,
        };
        let dispatch = DispatchEntry {
            net_begin: 0,
            net_end: 1,
            wg_count: chunks,
            pad: 0,
        };
        let limit = self.binding_limit;
        self.params
            .ensure(&device, None, bytes_of_f32(p32.len()), limit, 0);
        self.inputs
            .ensure(&device, None, bytes_of_f32(soa.len()), limit, 0);
        self.partials
            .ensure(&device, None, bytes_of_f32(n), limit, 0);
        self.write_table(&[entry]);
        self.write_uniforms(&[dispatch]);
        let queue = self.ctx.queue();
        queue.write_buffer(&self.params.buffer, 0, bytemuck::cast_slice(p32));
        queue.write_buffer(&self.inputs.buffer, 0, bytemuck::cast_slice(soa));
        let bind = self.bind_predict();
        let pipeline = self
            .kernels
            .train(&device, layout.inputs, Entry::Predict)
            .clone();
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("mlp predict"),
        });
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            pass.set_pipeline(&pipeline);
            pass.set_bind_group(0, &bind, &[0]);
            let (gx, gy) = self.grid(chunks);
            pass.dispatch_workgroups(gx, gy, 1);
        }
        self.read_back(encoder, &self.partials.buffer.clone(), n)
    }

    /// A 2-D grid of at least `count` workgroups within the per-dimension limit.
    fn grid(&self, count: u32) -> (u32, u32) {
        let x = count.clamp(1, self.max_groups_per_dim);
        (x, count.div_ceil(x).max(1))
    }

    fn write_table(&mut self, table: &[NetEntry]) {
        let device = self.ctx.device().clone();
        let bytes = std::mem::size_of_val(table) as u64;
        let grew = self
            .table
            .ensure(&device, None, bytes, self.binding_limit, 0);
        if grew || self.table_now != table {
            self.ctx
                .queue()
                .write_buffer(&self.table.buffer, 0, bytemuck::cast_slice(table));
            self.table_now.clear();
            self.table_now.extend_from_slice(table);
        }
    }

    fn write_uniforms(&mut self, dispatches: &[DispatchEntry]) {
        let device = self.ctx.device().clone();
        let stride = self.uniform_stride as usize;
        let mut bytes = vec![0u8; stride * dispatches.len()];
        for (k, d) in dispatches.iter().enumerate() {
            bytes[k * stride..k * stride + DISPATCH_BYTES as usize]
                .copy_from_slice(bytemuck::bytes_of(d));
        }
        let grew = self
            .uniforms
            .ensure(&device, None, bytes.len() as u64, u64::MAX, 0);
        if grew || self.uniforms_now != bytes {
            self.ctx
                .queue()
                .write_buffer(&self.uniforms.buffer, 0, &bytes);
            self.uniforms_now = bytes;
        }
    }

    fn uniform_binding(&self) -> wgpu::BindingResource<'_> {
        wgpu::BindingResource::Buffer(wgpu::BufferBinding {
            buffer: &self.uniforms.buffer,
            offset: 0,
            size: wgpu::BufferSize::new(DISPATCH_BYTES),
        })
    }

    fn bind_group(
        &self,
        layout: &wgpu::BindGroupLayout,
        label: &str,
        storage: &[&GrowBuffer],
    ) -> wgpu::BindGroup {
        let mut entries = vec![wgpu::BindGroupEntry {
            binding: 0,
            resource: self.uniform_binding(),
        }];
        for (k, b) in storage.iter().enumerate() {
            entries.push(wgpu::BindGroupEntry {
                binding: k as u32 + 1,
                resource: b.buffer.as_entire_binding(),
            });
        }
        self.ctx
            .device()
            .create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some(label),
                layout,
                entries: &entries,
            })
    }

    fn bind_train(&mut self) -> wgpu::BindGroup {
        let key = generations(&[
            &self.uniforms,
            &self.table,
            &self.params,
            &self.data,
            &self.partials,
        ]);
        if let Some(c) = self.train_bind.as_ref().filter(|c| c.key == key) {
            return c.group.clone();
        }
        let group = self.bind_group(
            &self.kernels.train_layout,
            "mlp train",
            &[&self.table, &self.params, &self.data, &self.partials],
        );
        self.train_bind = Some(CachedBindGroup {
            key,
            group: group.clone(),
        });
        group
    }

    fn bind_reduce(&mut self) -> wgpu::BindGroup {
        let key = generations(&[&self.uniforms, &self.table, &self.partials, &self.sums]);
        if let Some(c) = self.reduce_bind.as_ref().filter(|c| c.key == key) {
            return c.group.clone();
        }
        let group = self.bind_group(
            &self.kernels.reduce_layout,
            "mlp reduce",
            &[&self.table, &self.partials, &self.sums],
        );
        self.reduce_bind = Some(CachedBindGroup {
            key,
            group: group.clone(),
        });
        group
    }

    fn bind_predict(&mut self) -> wgpu::BindGroup {
        let key = generations(&[
            &self.uniforms,
            &self.table,
            &self.params,
            &self.inputs,
            &self.partials,
        ]);
        if let Some(c) = self.predict_bind.as_ref().filter(|c| c.key == key) {
            return c.group.clone();
        }
        let group = self.bind_group(
            &self.kernels.train_layout,
            "mlp predict",
            &[&self.table, &self.params, &self.inputs, &self.partials],
        );
        self.predict_bind = Some(CachedBindGroup {
            key,
            group: group.clone(),
        });
        group
    }

    /// Records the copy of `count` f32 from `source` into the pooled staging buffer, submits
    /// `encoder` (the round's only submit) and reads the values.
    fn read_back(
        &mut self,
        mut encoder: wgpu::CommandEncoder,
        source: &wgpu::Buffer,
        count: usize,
    ) -> Result<Vec<f32>, EngineError> {
        let device = self.ctx.device().clone();
        let bytes = bytes_of_f32(count).max(4);
        self.staging.ensure(&device, None, bytes, u64::MAX, 0);
        encoder.copy_buffer_to_buffer(source, 0, &self.staging.buffer, 0, bytes);
        self.ctx.queue().submit([encoder.finish()]);
        self.ctx
            .map_and_read(&self.staging.buffer, count)
            .map_err(device_error)
    }
}

/// The plan of one round: the table, the dispatches and where each request's sums land.
struct Plan {
    table: Vec<NetEntry>,
    dispatches: Vec<DispatchEntry>,
    steps: Vec<Step>,
    /// Table row of each request, in request order.
    row_of: Vec<usize>,
    /// Words of `partials` the largest pass needs.
    partial_words: u64,
    /// Words of `sums`.
    sum_words: u64,
    /// Words of `params`.
    param_words: u64,
}

impl Plan {
    /// Orders the requests (gradient first, then by input count; stable), assigns each a table
    /// row, its workgroups, its partial sums and its output sums, and groups the rows into
    /// dispatches. When the partial sums of all rows would not fit one storage binding
    /// (`budget` words), the rows are split into passes that reuse the partials buffer: each
    /// pass's train dispatches are followed by its reduce dispatch.
    fn build(
        requests: &[Request<'_>],
        sets: &[SampleSet],
        chunk: impl Fn(usize) -> u64,
        budget: u64,
        binding_words: u64,
    ) -> Result<Self, EngineError> {
        let mut order: Vec<usize> = (0..requests.len()).collect();
        order.sort_by_key(|&k| (!requests[k].gradient, requests[k].layout.inputs));
        let mut plan = Plan {
            table: Vec::with_capacity(requests.len()),
            dispatches: Vec::new(),
            steps: Vec::new(),
            row_of: vec![0; requests.len()],
            partial_words: 0,
            sum_words: 0,
            param_words: 0,
        };
        let mut pass_begin = 0usize;
        let mut pass_words = 0u64;
        // The train dispatch being filled: (step, first row, workgroups).
        let mut open: Option<(Step, usize, u64)> = None;
        let too_big = |what: &str, words: u64, limit: u64| {
            EngineError::Device(format!(
                "{what} need {:.1} MiB of GPU memory in one buffer, more than the engine may \
                 use ({:.1} MiB); use fewer samples per set or `--backend cpu`",
                (words * 4) as f64 / 1048576.0,
                (limit * 4) as f64 / 1048576.0
            ))
        };
        for &k in &order {
            let r = &requests[k];
            let set = sets[r.samples.0];
            let chunks = (set.n as u64).div_ceil(chunk(r.layout.inputs));
            let comps = if r.gradient {
                r.layout.len() as u64 + 1
            } else {
                1
            };
            let words = chunks * comps;
            if words > budget {
                return Err(too_big(
                    &format!("request {k}'s partial sums"),
                    words,
                    budget,
                ));
            }
            let step = Step::Train {
                gradient: r.gradient,
                inputs: r.layout.inputs,
            };
            let row = plan.table.len();
            if pass_words + words > budget {
                plan.close_dispatch(open.take(), row);
                plan.close_pass(pass_begin, row);
                pass_begin = row;
                pass_words = 0;
            }
            match open {
                Some((s, _, _)) if s == step => {}
                _ => {
                    plan.close_dispatch(open.take(), row);
                    open = Some((step, row, 0));
                }
            }
            let (_, _, wgs) = open.as_mut().expect("opened above");
            let first_wg = *wgs;
            *wgs += chunks;
            if *wgs > u64::from(u32::MAX) {
                return Err(EngineError::Device(format!(
                    "the batch needs {wgs} workgroups in one dispatch, more than 2^32; split it"
                )));
            }
            plan.table.push(NetEntry {
                params: plan.param_words as u32,
                hidden: r.layout.hidden as u32,
                samples: set.offset as u32,
                n: set.n as u32,
                first_wg: first_wg as u32,
                partials: pass_words as u32,
                comps: comps as u32,
                out: plan.sum_words as u32,
                chunks: chunks as u32,
                skip: r.layout.skips() as u32,
            });
            plan.row_of[k] = row;
            pass_words += words;
            plan.partial_words = plan.partial_words.max(pass_words);
            plan.sum_words += comps;
            plan.param_words += r.layout.len() as u64;
        }
        let rows = plan.table.len();
        plan.close_dispatch(open.take(), rows);
        plan.close_pass(pass_begin, rows);
        if plan.sum_words > binding_words {
            return Err(too_big("the batch's sums", plan.sum_words, binding_words));
        }
        if plan.param_words > binding_words {
            return Err(too_big(
                "the batch's parameters",
                plan.param_words,
                binding_words,
            ));
        }
        Ok(plan)
    }

    fn close_dispatch(&mut self, open: Option<(Step, usize, u64)>, end: usize) {
        if let Some((step, begin, wgs)) = open {
            self.steps.push(step);
            self.dispatches.push(DispatchEntry {
                net_begin: begin as u32,
                net_end: end as u32,
                wg_count: wgs as u32,
                pad: 0,
            });
        }
    }

    fn close_pass(&mut self, begin: usize, end: usize) {
        if end > begin {
            self.steps.push(Step::Reduce);
            self.dispatches.push(DispatchEntry {
                net_begin: begin as u32,
                net_end: end as u32,
                wg_count: (end - begin) as u32,
                pad: 0,
            });
        }
    }
}

impl GradientEngine for GpuEngine {
    fn predict(
        &mut self,
        layout: Layout,
        params: &[f64],
        x: &[f64],
    ) -> Result<Vec<f64>, EngineError> {
        self.device_predict(layout, params, x)
    }

    fn name(&self) -> String {
        let s = self.ctx.summary();
        format!(
            "gpu: {} ({}, workgroup {}, subgroup {}..{})",
            s.name,
            s.class,
            self.kernels.geometry.workgroup,
            s.subgroup_min_size,
            s.subgroup_max_size
        )
    }

    fn add_samples(&mut self, samples: &Samples) -> Result<SamplesId, EngineError> {
        let inputs = samples.inputs();
        let n = samples.len();
        let words = (inputs + 1) * n;
        let mut soa = vec![0f32; words];
        for s in 0..n {
            for (i, &v) in samples.x_row(s).iter().enumerate() {
                soa[i * n + s] = to_f32(v).ok_or_else(|| {
                    EngineError::Other(format!(
                        "sample {s}: input {i} = {v} is beyond the f32 range the GPU engine \
                         stores samples in; scale the data (e.g. normalise to [-1, 1])"
                    ))
                })?;
            }
            let y = samples.y()[s];
            soa[inputs * n + s] = to_f32(y).ok_or_else(|| {
                EngineError::Other(format!(
                    "sample {s}: target {y} is beyond the f32 range the GPU engine stores \
                     samples in; scale the data (e.g. normalise to [-1, 1])"
                ))
            })?;
        }
        let offset = self.data_words;
        let end = bytes_of_f32(offset + words);
        if end > self.binding_limit {
            return Err(EngineError::Device(format!(
                "the sample sets need {} MiB in one storage binding, more than this adapter \
                 allows ({} MiB); use fewer samples or `--backend cpu`",
                end >> 20,
                self.binding_limit >> 20
            )));
        }
        self.guarded(|e| {
            let device = e.ctx.device().clone();
            let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("mlp samples upload"),
            });
            let keep = bytes_of_f32(e.data_words);
            e.data
                .ensure(&device, Some(&mut encoder), end, e.binding_limit, keep);
            // The copy of the old contents (recorded above if the buffer grew) and this write
            // touch disjoint bytes, so their order does not matter.
            e.ctx.queue().write_buffer(
                &e.data.buffer,
                bytes_of_f32(offset),
                bytemuck::cast_slice(&soa),
            );
            e.ctx.queue().submit([encoder.finish()]);
            e.ctx.wait().map_err(device_error)
        })?;
        self.data_words += words;
        self.sets.push(SampleSet { inputs, n, offset });
        Ok(SamplesId(self.sets.len() - 1))
    }

    fn evaluate(&mut self, requests: &[Request<'_>]) -> Result<Vec<Evaluation>, EngineError> {
        validate_requests(requests, |id| self.sets.get(id.0).map(|s| s.inputs))?;
        if requests.is_empty() {
            return Ok(Vec::new());
        }
        let geometry = self.kernels.geometry;
        let plan = Plan::build(
            requests,
            &self.sets,
            |inputs| u64::from(geometry.chunk(inputs)),
            self.partials_limit / 4,
            self.binding_limit / 4,
        )?;
        // Trial parameters, in table order.
        let mut p32 = std::mem::take(&mut self.params_host);
        p32.clear();
        p32.reserve(plan.param_words as usize);
        let mut rows: Vec<usize> = (0..requests.len()).collect();
        rows.sort_by_key(|&k| plan.row_of[k]);
        for &k in &rows {
            convert_params(k, requests[k].params, &mut p32)?;
        }
        let sums = self.guarded(|e| e.run_plan(&plan, &p32));
        self.params_host = p32;
        let sums = sums?;
        Ok(requests
            .iter()
            .enumerate()
            .map(|(k, r)| {
                let row = &plan.table[plan.row_of[k]];
                let s = &sums[row.out as usize..(row.out + row.comps) as usize];
                let n = row.n as f64;
                Evaluation {
                    loss: f64::from(s[0]) / n,
                    gradient: if r.gradient {
                        s[1..].iter().map(|&v| 2.0 * f64::from(v) / n).collect()
                    } else {
                        Vec::new()
                    },
                }
            })
            .collect())
    }
}

impl GpuEngine {
    /// Writes what changed, records every dispatch of the plan in one compute pass, submits once
    /// and reads the sums.
    fn run_plan(&mut self, plan: &Plan, p32: &[f32]) -> Result<Vec<f32>, EngineError> {
        let device = self.ctx.device().clone();
        let limit = self.binding_limit;
        self.params
            .ensure(&device, None, bytes_of_f32(p32.len()), limit, 0);
        self.partials.ensure(
            &device,
            None,
            bytes_of_f32(plan.partial_words as usize),
            limit,
            0,
        );
        self.sums.ensure(
            &device,
            None,
            bytes_of_f32(plan.sum_words as usize),
            limit,
            0,
        );
        self.write_table(&plan.table);
        self.write_uniforms(&plan.dispatches);
        self.ctx
            .queue()
            .write_buffer(&self.params.buffer, 0, bytemuck::cast_slice(p32));
        let train = self.bind_train();
        let reduce = self.bind_reduce();
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("mlp round"),
        });
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("mlp round"),
                timestamp_writes: None,
            });
            for (k, (step, d)) in plan.steps.iter().zip(&plan.dispatches).enumerate() {
                let offset = (k as u64 * self.uniform_stride) as u32;
                match *step {
                    Step::Train { gradient, inputs } => {
                        let entry = if gradient { Entry::Grad } else { Entry::Loss };
                        pass.set_pipeline(self.kernels.train(&device, inputs, entry));
                        pass.set_bind_group(0, &train, &[offset]);
                    }
                    Step::Reduce => {
                        pass.set_pipeline(&self.kernels.reduce);
                        pass.set_bind_group(0, &reduce, &[offset]);
                    }
                }
                let (gx, gy) = self.grid(d.wg_count);
                pass.dispatch_workgroups(gx, gy, 1);
            }
        }
        let sums = self.sums.buffer.clone();
        self.read_back(encoder, &sums, plan.sum_words as usize)
    }
}

/// `v` as f32 if it is finite there.
fn to_f32(v: f64) -> Option<f32> {
    let f = v as f32;
    f.is_finite().then_some(f)
}

/// The generations of `buffers`, the key of a bind group built on them.
fn generations(buffers: &[&GrowBuffer]) -> Vec<u64> {
    buffers.iter().map(|b| b.generation).collect()
}

fn bytes_of_f32(words: usize) -> u64 {
    (words * std::mem::size_of::<f32>()) as u64
}

/// Appends `params` as f32, refusing values the f32 kernels cannot use.
fn convert_params(request: usize, params: &[f64], out: &mut Vec<f32>) -> Result<(), EngineError> {
    for (p, &v) in params.iter().enumerate() {
        if !v.is_finite() || v.abs() > MAX_PARAM {
            return Err(EngineError::Other(format!(
                "request {request}: parameter {p} is {v}; the GPU engine computes in f32 and \
                 needs finite parameters of magnitude at most {MAX_PARAM:e} (the network has \
                 diverged)"
            )));
        }
        out.push(v as f32);
    }
    Ok(())
}

/// The three wgpu error scopes (validation, out of memory, internal) around one operation.
struct ErrorScopes {
    internal: wgpu::ErrorScopeGuard,
    validation: wgpu::ErrorScopeGuard,
    memory: wgpu::ErrorScopeGuard,
}

impl ErrorScopes {
    fn push(device: &wgpu::Device) -> Self {
        let memory = device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let validation = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let internal = device.push_error_scope(wgpu::ErrorFilter::Internal);
        Self {
            internal,
            validation,
            memory,
        }
    }

    /// Pops the scopes (innermost first); the first error, described for a user, if any.
    fn pop(self, ctx: &GpuContext) -> Option<String> {
        let internal = pollster::block_on(self.internal.pop());
        let validation = pollster::block_on(self.validation.pop());
        let memory = pollster::block_on(self.memory.pop());
        let adapter = &ctx.summary().name;
        if let Some(e) = memory {
            return Some(format!("{adapter:?} ran out of GPU memory ({e})"));
        }
        if let Some(e) = validation {
            return Some(format!("wgpu validation failed on {adapter:?}: {e}"));
        }
        internal.map(|e| format!("internal GPU error on {adapter:?}: {e}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(n: usize, offset: usize) -> SampleSet {
        SampleSet {
            inputs: 2,
            n,
            offset,
        }
    }

    #[test]
    fn the_plan_groups_by_kind_and_inputs_and_tiles_workgroups() {
        let l2 = Layout::new(2, 3).unwrap();
        let l3 = Layout::new(3, 5).unwrap();
        let p2 = vec![0.0; l2.len()];
        let p3 = vec![0.0; l3.len()];
        let sets = [set(2500, 0), set(1, 7500), set(1024, 7503)];
        let req = |layout, params, s, gradient| Request {
            layout,
            samples: SamplesId(s),
            params,
            gradient,
        };
        let requests = [
            req(l3, &p3[..], 2, true),
            req(l2, &p2[..], 0, false),
            req(l2, &p2[..], 1, true),
            req(l2, &p2[..], 0, true),
        ];
        let plan = Plan::build(&requests, &sets, |_| 1024, 1 << 20, 1 << 20).unwrap();
        // Gradient requests first (I = 2 before I = 3), loss-only last.
        assert_eq!(plan.row_of, vec![2, 3, 0, 1]);
        assert_eq!(
            plan.steps,
            vec![
                Step::Train {
                    gradient: true,
                    inputs: 2
                },
                Step::Train {
                    gradient: true,
                    inputs: 3
                },
                Step::Train {
                    gradient: false,
                    inputs: 2
                },
                Step::Reduce
            ]
        );
        // Workgroups: 1 chunk (N = 1) + 3 chunks (N = 2500) in the first dispatch.
        assert_eq!(plan.table[0].first_wg, 0);
        assert_eq!(plan.table[1].first_wg, 1);
        assert_eq!(plan.dispatches[0].wg_count, 4);
        assert_eq!(plan.dispatches[1].wg_count, 1);
        assert_eq!(plan.dispatches[2].wg_count, 3);
        // Partial sums and sums tile their buffers without gaps.
        let mut words = 0;
        let mut sums = 0;
        for row in &plan.table {
            assert_eq!(row.partials, words);
            assert_eq!(row.out, sums);
            words += row.n.div_ceil(1024) * row.comps;
            sums += row.comps;
        }
        assert_eq!(u64::from(sums), plan.sum_words);
        assert_eq!(plan.table[3].comps, 1);
        assert_eq!(plan.table[0].comps as usize, l2.len() + 1);
    }

    #[test]
    fn a_small_partials_budget_splits_the_round_into_passes() {
        let l = Layout::new(2, 3).unwrap(); // 13 parameters, 14 components
        let p = vec![0.0; l.len()];
        let sets = [set(3000, 0)]; // 3 chunks: 42 words per request
        let requests: Vec<_> = (0..5)
            .map(|_| Request {
                layout: l,
                samples: SamplesId(0),
                params: &p[..],
                gradient: true,
            })
            .collect();
        let plan = Plan::build(&requests, &sets, |_| 1024, 100, 1 << 20).unwrap();
        // Two requests per pass: train, reduce, train, reduce, train, reduce.
        assert_eq!(plan.steps.len(), 6);
        assert_eq!(plan.partial_words, 84);
        assert_eq!(plan.table[2].partials, 0);
        assert_eq!(plan.table[2].first_wg, 0);
        assert_eq!(plan.dispatches[3].net_begin, 2);
        let e = Plan::build(&requests, &sets, |_| 1024, 40, 1 << 20)
            .err()
            .unwrap();
        assert!(matches!(e, EngineError::Device(_)), "{e}");
    }

    #[test]
    fn parameters_beyond_the_f32_kernels_are_refused() {
        let mut out = Vec::new();
        assert!(convert_params(3, &[1.0, f64::NAN], &mut out).is_err());
        let e = convert_params(3, &[1e19], &mut out)
            .unwrap_err()
            .to_string();
        assert!(e.contains("request 3") && e.contains("parameter 0"), "{e}");
        out.clear();
        convert_params(0, &[1.5, -2.0], &mut out).unwrap();
        assert_eq!(out, vec![1.5f32, -2.0]);
    }
}
