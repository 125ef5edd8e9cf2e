// Second pass of the loss/gradient evaluation: adds the per-chunk partial sums written by
// `grad` and `loss` (shaders/mlp_train.wgsl) into one sum per network and component.
//
// One workgroup per network; its invocations take the components in turn (lane, lane + 64, ...)
// and each adds its component's partials over the network's chunks pairwise, in a fixed order
// (a cascade: the partial sums of 1, 2, 4, ... chunks live on a small stack, like the carries
// of a binary counter). The rounding error grows with log2(chunks), not with chunks, and the
// result does not depend on timing: there are no atomics.

// `struct Net` and `struct Dispatch` come from shaders/layout.wgsl, which the host prepends.

@group(0) @binding(0) var<uniform> disp: Dispatch;
@group(0) @binding(1) var<storage, read> nets: array<Net>;
@group(0) @binding(2) var<storage, read> partials: array<f32>;
@group(0) @binding(3) var<storage, read_write> sums: array<f32>;

@compute @workgroup_size(64)
fn reduce(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lane: u32,
) {
    let k = disp.net_begin + wid.y * nwg.x + wid.x;
    if (k >= disp.net_end) {
        return;
    }
    let net = nets[k];
    let chunks = net.chunks;
    for (var c = lane; c < net.comps; c += 64u) {
        // stack[d] holds the sum of 2^(levels below) chunks; `count` counts chunks pushed.
        var stack: array<f32, 33>;
        var depth = 0u;
        for (var j = 0u; j < chunks; j++) {
            var v = partials[net.partials + j * net.comps + c];
            // Merge equal-sized partial sums: one merge per trailing one bit of j.
            var carry = j;
            while ((carry & 1u) == 1u) {
                depth -= 1u;
                v = stack[depth] + v;
                carry = carry >> 1u;
            }
            stack[depth] = v;
            depth += 1u;
        }
        // Remaining sums from the smallest (top) to the largest (bottom).
        var total = stack[depth - 1u];
        for (var d = depth - 1u; d > 0u; d--) {
            total = stack[d - 1u] + total;
        }
        sums[net.out + c] = total;
    }
}
