//! A SAXPY round trip (`shaders/roundtrip.wgsl`): upload, dispatch, read back. It shows that an
//! adapter really computes, before a long training run depends on it.

use super::{GpuContext, GpuError};
use wgpu::util::DeviceExt;

const WORKGROUP: u32 = 64;

/// Computes `a * x + y` on the GPU and returns the result.
pub fn saxpy(ctx: &GpuContext, a: f32, x: &[f32], y: &[f32]) -> Result<Vec<f32>, GpuError> {
    assert_eq!(x.len(), y.len(), "saxpy needs two vectors of one length");
    let n = x.len();
    if n == 0 {
        return Ok(Vec::new());
    }
    let device = ctx.device();
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("roundtrip.wgsl"),
        source: wgpu::ShaderSource::Wgsl(include_str!("../../shaders/roundtrip.wgsl").into()),
    });
    let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some("saxpy"),
        layout: None,
        module: &module,
        entry_point: Some("main"),
        compilation_options: Default::default(),
        cache: None,
    });
    let mut params = [0u8; 8];
    params[..4].copy_from_slice(&a.to_ne_bytes());
    params[4..].copy_from_slice(&(n as u32).to_ne_bytes());
    let uniform = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("saxpy params"),
        contents: &params,
        usage: wgpu::BufferUsages::UNIFORM,
    });
    let xb = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("saxpy x"),
        contents: bytemuck::cast_slice(x),
        usage: wgpu::BufferUsages::STORAGE,
    });
    let yb = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("saxpy y"),
        contents: bytemuck::cast_slice(y),
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
    });
    let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("saxpy bindings"),
        layout: &pipeline.get_bind_group_layout(0),
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: uniform.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: xb.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 2,
                resource: yb.as_entire_binding(),
            },
        ],
    });
    let groups = (n as u32).div_ceil(WORKGROUP);
    let mut encoder = device.create_command_encoder(&Default::default());
    {
        let mut pass = encoder.begin_compute_pass(&Default::default());
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &bind, &[]);
        pass.dispatch_workgroups(groups, 1, 1);
    }
    ctx.queue().submit([encoder.finish()]);
    ctx.read_f32(&yb, n)
}

/// Runs a SAXPY of `n` elements and checks every element against the CPU; `Ok(n)` if all match.
pub fn self_test(ctx: &GpuContext, n: usize) -> Result<usize, GpuError> {
    let x: Vec<f32> = (0..n).map(|i| (i % 97) as f32 * 0.25 - 3.0).collect();
    let y: Vec<f32> = (0..n).map(|i| (i % 13) as f32 - 6.0).collect();
    let a = 1.5f32;
    let got = saxpy(ctx, a, &x, &y)?;
    for (i, g) in got.iter().enumerate() {
        let want = a.mul_add(x[i], y[i]);
        // One rounding (fused) or two (separate multiply and add) are both IEEE-correct.
        let unfused = a * x[i] + y[i];
        if *g != want && *g != unfused {
            return Err(ctx.error(format!("self-test mismatch at {i}: GPU {g}, CPU {want}")));
        }
    }
    Ok(n)
}
