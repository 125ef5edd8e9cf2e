// Loss, gradient and prediction of many one-hidden-layer MLPs in one dispatch.
//
// The host side and the reasoning behind this mapping are in src/gpu/engine.rs. In short:
//
// * A workgroup evaluates one network on one chunk of WG * 4 * G consecutive samples.
//   Workgroup `w` of a dispatch finds its network by a binary search over the networks'
//   first workgroups in the table `nets` (every invocation does the same search: uniform).
// * Samples run across invocations: invocation `lane` owns the 4 * G samples
//   `(4 g + r) * WG + lane` of its chunk (r < 4, g < G), held in registers as G groups of four
//   (the lanes of a vec4): inputs x[g] and residuals e[g]. Every index into these arrays is a
//   constant once small loops are unrolled; where a loop body is too large for drivers to
//   unroll (the backward pass), the groups are written out one by one. An indexed access
//   would move them to memory (llvmpipe pays a loop of per-lane branches for each).
// * The forward pass needs no communication between invocations: each invocation computes its
//   samples' outputs over all H hidden units, loading each parameter once for all its samples,
//   at the same address in every invocation (a broadcast).
// * The gradient is a sum over samples. Each invocation accumulates its own samples'
//   contributions in registers, four hidden units at a time (the lanes of a vec4), and
//   recomputes the pre-activations for that (H * chunk activations do not fit in 16 KB of
//   workgroup memory). After a block of B units the workgroup adds the WG per-invocation sums
//   of each component in a fixed order (chains of 8, then a pairwise tree) and writes one
//   partial sum per chunk. No atomics: `mlp_reduce.wgsl` adds the chunks' partials pairwise in
//   a fixed order.
// * Every multiply-add of the forward pass is an explicit fma(), so the compiler cannot choose
//   differently in different entry points: the loss of `loss` is bit-identical to the loss of
//   `grad`.
// * tanh's argument is clamped to [-9, 9] (tanh(9) rounds to 1 in f32) and the residual to
//   +-1e15, so exp() never overflows and no inf or NaN can appear.
//
// Sums are raw: partial[0] = sum e^2, partial[1 + p] = sum de^2/dp / 2 with e = net(x) - y;
// the host scales them by 1/N and 2/N in f64.
//
// Parameter layout (src/nn/layout.rs): W1[h, i] at h * I + i, b1[h] at H * I + h,
// w2[h] at H * I + H + h, b2 at H * I + 2H, and for a cascade (`Net.skip = I`) the direct
// weights wl[i] at H * I + 2H + 1 + i. Component c of a network's partials is the loss for
// c = 0 and the gradient of parameter c - 1 otherwise.

// Inputs of every network in this dispatch (1..=8); the pipeline is specialised per I.
override I: u32 = 2u;
// Invocations per workgroup: a multiple of 8 and of the adapter's subgroup size.
override WG: u32 = 64u;
// Groups of four samples per invocation (2, 4 or 8: fewer registers for large I).
override G: u32 = 4u;
// Hidden units per backward block, a multiple of 4 with B * (I + 2) <= C_MAX.
override B: u32 = 8u;

const I_MAX: u32 = 8u;
const G_MAX: u32 = 8u;
// Components reduced per backward block (B * (I + 2) <= C_MAX <= WG).
const C_MAX: u32 = 40u;
// Hidden units summed into one partial output before it is added to the total (two-level sum).
const FB: u32 = 16u;
// Clamp of tanh's argument and of the residual.
const TANH_CLAMP: f32 = 9.0;
const E_CLAMP: f32 = 1e15;

// `struct Net` and `struct Dispatch` come from shaders/layout.wgsl, which the host prepends.

@group(0) @binding(0) var<uniform> disp: Dispatch;
@group(0) @binding(1) var<storage, read> nets: array<Net>;
@group(0) @binding(2) var<storage, read> params: array<f32>;
@group(0) @binding(3) var<storage, read> data: array<f32>;
// Partial sums (grad, loss) or predictions (predict).
@group(0) @binding(4) var<storage, read_write> partials: array<f32>;

// Per-invocation sums of up to C_MAX components, one padded row per component, so that the
// column read of one component by one invocation is free of bank conflicts.
var<workgroup> red: array<f32, (WG + 1u) * C_MAX>;

// Inputs of four samples, one vec4 per input.
alias Inputs = array<vec4<f32>, I_MAX>;

fn tanh4(a: vec4<f32>) -> vec4<f32> {
    let z = exp(2.0 * clamp(a, vec4(-TANH_CLAMP), vec4(TANH_CLAMP)));
    return 1.0 - 2.0 / (z + 1.0);
}

// The network of workgroup `w`: the last one whose first workgroup is <= w.
fn find_net(w: u32) -> u32 {
    var lo = disp.net_begin;
    var hi = disp.net_end;
    loop {
        if (hi - lo <= 1u) {
            break;
        }
        let mid = (lo + hi) / 2u;
        if (nets[mid].first_wg <= w) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    return lo;
}

// Workgroup index within the dispatch (2-D when there are more than 65535 workgroups).
fn flat_workgroup(wid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return wid.y * nwg.x + wid.x;
}

// Sample indices of the four lanes of the group starting at sample s0 (stride WG).
fn lanes(s0: u32) -> vec4<u32> {
    return vec4(s0, s0 + WG, s0 + 2u * WG, s0 + 3u * WG);
}

// Inputs of the four samples `lanes(s0)`; indices past the end are clamped to the last sample
// so every load stays in bounds (their residual is set to 0).
fn load_x(net: Net, s0: u32) -> Inputs {
    let s = min(lanes(s0), vec4(net.n - 1u));
    var x: Inputs;
    for (var i = 0u; i < I; i++) {
        let b = net.samples + i * net.n;
        x[i] = vec4(data[b + s.x], data[b + s.y], data[b + s.z], data[b + s.w]);
    }
    return x;
}

// Pre-activation b1 + W1[h, :] x of one hidden unit for four samples.
fn pre(w: array<f32, I_MAX>, b1: f32, x: Inputs) -> vec4<f32> {
    var a = vec4(b1);
    for (var i = 0u; i < I; i++) {
        a = fma(vec4(w[i]), x[i], a);
    }
    return a;
}

// Outputs b2 + sum_h w2[h] tanh(b1[h] + W1[h, :] x) (+ sum_i wl[i] x_i for a cascade) of the
// G groups of four samples in `x`.
// Hidden units are summed in blocks of FB and the block sums are added to the total, which
// keeps the f32 rounding of the output sum about FB times smaller than a running sum.
fn net_out(net: Net, x: array<Inputs, G_MAX>) -> array<vec4<f32>, G_MAX> {
    let h_n = net.hidden;
    let p = net.params;
    let ob1 = p + h_n * I;
    let ow2 = ob1 + h_n;
    var total: array<vec4<f32>, G_MAX>;
    for (var h0 = 0u; h0 < h_n; h0 += FB) {
        let h1 = min(h0 + FB, h_n);
        var s: array<vec4<f32>, G_MAX>;
        for (var h = h0; h < h1; h++) {
            var w: array<f32, I_MAX>;
            for (var i = 0u; i < I; i++) {
                w[i] = params[p + h * I + i];
            }
            let b1 = params[ob1 + h];
            let w2 = vec4(params[ow2 + h]);
            for (var g = 0u; g < G; g++) {
                s[g] = fma(w2, tanh4(pre(w, b1, x[g])), s[g]);
            }
        }
        for (var g = 0u; g < G; g++) {
            total[g] += s[g];
        }
    }
    let b2 = params[ow2 + h_n];
    for (var g = 0u; g < G; g++) {
        total[g] += b2;
    }
    // A cascade's direct terms sum_i wl[i] x_i, input by input.
    if (net.skip != 0u) {
        let owl = ow2 + h_n + 1u;
        for (var i = 0u; i < I; i++) {
            let wl = vec4(params[owl + i]);
            for (var g = 0u; g < G; g++) {
                total[g] = fma(wl, x[g][i], total[g]);
            }
        }
    }
    return total;
}

// Residuals out - y of the four samples `lanes(s0)`; 0 for slots past the end of the set.
fn residuals(net: Net, s0: u32, out: vec4<f32>) -> vec4<f32> {
    let s = lanes(s0);
    let c = min(s, vec4(net.n - 1u));
    let b = net.samples + I * net.n;
    let y = vec4(data[b + c.x], data[b + c.y], data[b + c.z], data[b + c.w]);
    let e = clamp(out - y, vec4(-E_CLAMP), vec4(E_CLAMP));
    return select(vec4(0.0), e, s < vec4(net.n));
}

// Adds the squares of four residuals to `acc`, one lane after the other.
fn add_squares(e: vec4<f32>, acc: f32) -> f32 {
    return fma(e.w, e.w, fma(e.z, e.z, fma(e.y, e.y, fma(e.x, e.x, acc))));
}

// The forward sweep of a workgroup's chunk for invocation `lane`: the inputs and residuals of
// its G groups of four samples and the sum of its squared residuals. `grad` and `loss` both
// call it, so their losses are the same.
struct Forward {
    x: array<Inputs, G_MAX>,
    e: array<vec4<f32>, G_MAX>,
    loss: f32,
}

// First sample of group g of invocation `lane` in the chunk starting at `first`.
fn group_start(first: u32, lane: u32, g: u32) -> u32 {
    return first + g * 4u * WG + lane;
}

fn forward(net: Net, first: u32, lane: u32) -> Forward {
    var f: Forward;
    for (var g = 0u; g < G; g++) {
        f.x[g] = load_x(net, group_start(first, lane, g));
    }
    let out = net_out(net, f.x);
    for (var g = 0u; g < G; g++) {
        f.e[g] = residuals(net, group_start(first, lane, g), out[g]);
        f.loss = add_squares(f.e[g], f.loss);
    }
    return f;
}

// Sum over the WG invocations of component `c` in `red`, in a fixed order: WG / 8 chains of 8
// consecutive invocations, then a pairwise tree over the chains.
fn column_sum(c: u32) -> f32 {
    let base = c * (WG + 1u);
    let chains = WG / 8u;
    var s: array<f32, 32>;
    for (var k = 0u; k < chains; k++) {
        var v = red[base + 8u * k];
        for (var j = 1u; j < 8u; j++) {
            v += red[base + 8u * k + j];
        }
        s[k] = v;
    }
    for (var stride = 1u; stride < chains; stride *= 2u) {
        for (var k = 0u; k + stride < chains; k += 2u * stride) {
            s[k] += s[k + stride];
        }
    }
    return s[0];
}

// Parameters of four consecutive hidden units (units past H repeat the last one; their sums
// are computed but never written).
struct Quad {
    w1: array<vec4<f32>, I_MAX>,  // w1[i][j] = W1[h + j, i]
    b1: vec4<f32>,
    w2: vec4<f32>,
}

// Gradient sums of four hidden units over the invocation's samples.
struct QuadSums {
    w1: array<vec4<f32>, I_MAX>,
    b1: vec4<f32>,
    w2: vec4<f32>,
}

fn load_quad(net: Net, h: u32) -> Quad {
    let hs = min(vec4(h, h + 1u, h + 2u, h + 3u), vec4(net.hidden - 1u));
    let ob1 = net.params + net.hidden * I;
    let ow2 = ob1 + net.hidden;
    var q: Quad;
    for (var i = 0u; i < I; i++) {
        let p = net.params + i;
        q.w1[i] = vec4(params[p + hs.x * I], params[p + hs.y * I], params[p + hs.z * I], params[p + hs.w * I]);
    }
    q.b1 = vec4(params[ob1 + hs.x], params[ob1 + hs.y], params[ob1 + hs.z], params[ob1 + hs.w]);
    q.w2 = vec4(params[ow2 + hs.x], params[ow2 + hs.y], params[ow2 + hs.z], params[ow2 + hs.w]);
    return q;
}

// Adds sample r of a group (inputs x[i][r], residual e) to the sums of four hidden units:
// t = tanh(b1 + W1 x), dL/dw2 += e t, d = e w2 (1 - t^2), dL/db1 += d, dL/dW1[., i] += d x_i
// (all halved: the host multiplies by 2 / N). `r` is a constant at every call, so after
// inlining every index below is a constant.
fn accumulate(acc: ptr<function, QuadSums>, q: Quad, x: Inputs, r: u32, e: f32) {
    var a = q.b1;
    for (var i = 0u; i < I; i++) {
        a = fma(q.w1[i], vec4(x[i][r]), a);
    }
    let t = tanh4(a);
    (*acc).w2 = fma(vec4(e), t, (*acc).w2);
    let d = (e * q.w2) * fma(-t, t, vec4(1.0));
    (*acc).b1 += d;
    for (var i = 0u; i < I; i++) {
        (*acc).w1[i] = fma(d, vec4(x[i][r]), (*acc).w1[i]);
    }
}

// The four samples of one group.
fn accumulate_group(acc: ptr<function, QuadSums>, q: Quad, x: Inputs, e: vec4<f32>) {
    accumulate(acc, q, x, 0u, e.x);
    accumulate(acc, q, x, 1u, e.y);
    accumulate(acc, q, x, 2u, e.z);
    accumulate(acc, q, x, 3u, e.w);
}

// Loss and gradient: one partial sum per chunk of every component.
@compute @workgroup_size(WG)
fn grad(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lane: u32,
) {
    let w = flat_workgroup(wid, nwg);
    if (w >= disp.wg_count) {
        return;
    }
    let net = nets[find_net(w)];
    let chunk = w - net.first_wg;
    let out = net.partials + chunk * net.comps;
    let f = forward(net, chunk * (WG * 4u * G), lane);

    // The loss and the gradient of b2 (the sum of the residuals).
    red[lane] = f.loss;
    var gb2 = 0.0;
    for (var g = 0u; g < G; g++) {
        gb2 += (f.e[g].x + f.e[g].y) + (f.e[g].z + f.e[g].w);
    }
    red[(WG + 1u) + lane] = gb2;
    // A cascade's direct weights: sum e x_i, in rows 2 .. 2 + I (loops over the constants I
    // and G, so that every index is a constant once unrolled).
    if (net.skip != 0u) {
        for (var i = 0u; i < I; i++) {
            var gl = 0.0;
            for (var g = 0u; g < G; g++) {
                gl = fma(f.e[g].w, f.x[g][i].w, fma(f.e[g].z, f.x[g][i].z,
                    fma(f.e[g].y, f.x[g][i].y, fma(f.e[g].x, f.x[g][i].x, gl))));
            }
            red[(2u + i) * (WG + 1u) + lane] = gl;
        }
    }
    workgroupBarrier();
    let ob2 = net.hidden * I + 2u * net.hidden;
    if (lane == 0u) {
        partials[out] = column_sum(0u);
    } else if (lane == 1u) {
        partials[out + 1u + ob2] = column_sum(1u);
    } else if (lane < 2u + net.skip) {
        partials[out + 2u + ob2 + (lane - 2u)] = column_sum(lane);
    }
    workgroupBarrier();

    // Backward sweep over blocks of B hidden units, four units at a time.
    let h_n = net.hidden;
    for (var h0 = 0u; h0 < h_n; h0 += B) {
        let units = min(B, h_n - h0);
        for (var q0 = 0u; q0 < units; q0 += 4u) {
            let q = load_quad(net, h0 + q0);
            // One call per group with a constant index: a loop here is too large for some
            // drivers to unroll, and an indexed f.x[g] would leave the registers.
            var acc: QuadSums;
            accumulate_group(&acc, q, f.x[0], f.e[0]);
            accumulate_group(&acc, q, f.x[1], f.e[1]);
            if (G > 2u) {
                accumulate_group(&acc, q, f.x[2], f.e[2]);
                accumulate_group(&acc, q, f.x[3], f.e[3]);
            }
            if (G > 4u) {
                accumulate_group(&acc, q, f.x[4], f.e[4]);
                accumulate_group(&acc, q, f.x[5], f.e[5]);
                accumulate_group(&acc, q, f.x[6], f.e[6]);
                accumulate_group(&acc, q, f.x[7], f.e[7]);
            }
            // Row of component k of unit q0 + j: (q0 + j) * (I + 2) + k.
            for (var j = 0u; j < 4u; j++) {
                let c = (q0 + j) * (I + 2u);
                for (var i = 0u; i < I; i++) {
                    red[(c + i) * (WG + 1u) + lane] = acc.w1[i][j];
                }
                red[(c + I) * (WG + 1u) + lane] = acc.b1[j];
                red[(c + I + 1u) * (WG + 1u) + lane] = acc.w2[j];
            }
        }
        workgroupBarrier();
        if (lane < units * (I + 2u)) {
            let u = lane / (I + 2u);
            let k = lane % (I + 2u);
            let h = h0 + u;
            var p: u32;
            if (k < I) {
                p = h * I + k;
            } else if (k == I) {
                p = h_n * I + h;
            } else {
                p = h_n * I + h_n + h;
            }
            partials[out + 1u + p] = column_sum(lane);
        }
        workgroupBarrier();
    }
}

// Loss only (line-search trials): the same forward sweep and the same reduction of the loss
// as `grad`, so both give bit-identical losses.
@compute @workgroup_size(WG)
fn loss(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lane: u32,
) {
    let w = flat_workgroup(wid, nwg);
    if (w >= disp.wg_count) {
        return;
    }
    let net = nets[find_net(w)];
    let chunk = w - net.first_wg;
    red[lane] = forward(net, chunk * (WG * 4u * G), lane).loss;
    workgroupBarrier();
    if (lane == 0u) {
        partials[net.partials + chunk * net.comps] = column_sum(0u);
    }
}

// Writes the outputs of the four samples `lanes(s0)` that exist.
fn store_outputs(net: Net, s0: u32, y: vec4<f32>) {
    let s = lanes(s0);
    for (var r = 0u; r < 4u; r++) {
        if (s[r] < net.n) {
            partials[net.out + s[r]] = y[r];
        }
    }
}

// Inference: the network's output for every sample (no targets; `data` holds inputs only,
// x_i at samples + i * n), written to partials[out + s].
@compute @workgroup_size(WG)
fn predict(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lane: u32,
) {
    let w = flat_workgroup(wid, nwg);
    if (w >= disp.wg_count) {
        return;
    }
    let net = nets[find_net(w)];
    let first = (w - net.first_wg) * (WG * 4u * G);
    var x: array<Inputs, G_MAX>;
    for (var g = 0u; g < G; g++) {
        x[g] = load_x(net, group_start(first, lane, g));
    }
    let y = net_out(net, x);
    for (var g = 0u; g < G; g++) {
        store_outputs(net, group_start(first, lane, g), y[g]);
    }
}
