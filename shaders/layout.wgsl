// The host-shader interface of the training and reduction kernels, written once: the host
// prepends this file to shaders/mlp_train.wgsl and shaders/mlp_reduce.wgsl when it builds their
// modules (src/engine/gpu/kernels.rs), and src/engine/gpu.rs asserts at compile time that its
// `NetEntry` and `DispatchEntry` have as many u32 fields as `Net` and `Dispatch` here.

// One network of the batch (mirrored by `NetEntry` in src/engine/gpu.rs, whose size a
// compile-time assertion checks against the fields below).
struct Net {
    params: u32,    // offset of its parameters in `params`
    hidden: u32,    // H
    samples: u32,   // offset of its sample set in `data`: x_i at samples + i * n, y at samples + I * n
    n: u32,         // number of samples N
    first_wg: u32,  // first workgroup of this network within the dispatch
    partials: u32,  // offset of its partial sums in `partials` (chunk-major, `comps` per chunk)
    comps: u32,     // values per chunk: 1 + P with the gradient, 1 for the loss only
    out: u32,       // offset of its reduced sums (reduce pass) or of its predictions (predict)
    chunks: u32,    // number of chunks (workgroups) of this network
    skip: u32,      // direct input-to-output weights after b2: I for a cascade, 0 for a plain MLP
}

// Which networks and how many workgroups one dispatch covers.
struct Dispatch {
    net_begin: u32,
    net_end: u32,
    wg_count: u32,
    pad: u32,
}

