//! The GPU path really runs: upload, dispatch, read back, compare with the CPU.
#![cfg(feature = "gpu")]

use crate::common;

#[test]
fn saxpy_round_trip_matches_the_cpu() {
    let Some(ctx) = common::gpu_or_skip("saxpy_round_trip_matches_the_cpu") else {
        return;
    };
    // Not a multiple of the 64-wide workgroup, so the bounds guard is exercised too.
    let n = vestim::gpu::roundtrip::self_test(&ctx, 10_007).expect("round trip");
    assert_eq!(n, 10_007);
}

#[test]
fn an_empty_vector_needs_no_dispatch() {
    let Some(ctx) = common::gpu_or_skip("an_empty_vector_needs_no_dispatch") else {
        return;
    };
    assert!(vestim::gpu::roundtrip::saxpy(&ctx, 2.0, &[], &[])
        .unwrap()
        .is_empty());
}

#[test]
fn the_context_reports_a_subgroup_size_from_the_adapter() {
    let Some(ctx) = common::gpu_or_skip("the_context_reports_a_subgroup_size") else {
        return;
    };
    let s = ctx.summary();
    assert!(s.subgroup_min_size >= 1 && s.subgroup_min_size <= s.subgroup_max_size);
    assert!(s.limits.max_storage_buffers_per_shader_stage >= 4);
}
