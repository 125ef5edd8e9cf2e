// The smallest useful compute kernel: y[i] = a * x[i] + y[i] (SAXPY).
// It proves that upload, dispatch and read-back work on an adapter: `vestim adapters --check`
// and the GPU round-trip test run it and compare against the same sum on the CPU.

struct Params {
    a: f32,
    n: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> x: array<f32>;
@group(0) @binding(2) var<storage, read_write> y: array<f32>;

// 64 invocations per workgroup: a multiple of every subgroup size seen (8 on lavapipe, 32, 64).
@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i < params.n) {
        y[i] = params.a * x[i] + y[i];
    }
}
