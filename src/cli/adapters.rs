//! `vestim adapters`: what compute adapters exist and which one a backend choice picks.

use crate::cli::output::outln;
use crate::cli::BackendArg;
use anyhow::{Context, Result};
use vestim::engine::select::{self as backend, Target};

/// Arguments of `vestim adapters`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Also run a short upload-dispatch-readback self-test on the chosen adapter.
    #[arg(long)]
    pub check: bool,
    /// Print the adapter list as JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: &Args, backend: BackendArg) -> Result<()> {
    list(args)?;
    let choice = backend::choose(backend.into()).context("choosing a compute backend")?;
    outln!("{}", choice.reason);
    match choice.target {
        #[cfg(feature = "gpu")]
        Target::Gpu(ctx) => {
            if args.check {
                let n = vestim::gpu::roundtrip::self_test(&ctx, 100_003)
                    .context("the adapter self-test failed")?;
                outln!(
                    "self-test: SAXPY on {n} floats matches the CPU on {}",
                    ctx.summary().name
                );
            }
        }
        Target::Cpu(_) => {
            if args.check {
                outln!("self-test: nothing to check on the CPU engine");
            }
        }
    }
    Ok(())
}

#[cfg(feature = "gpu")]
fn list(args: &Args) -> Result<()> {
    use vestim::gpu::{GpuInstance, Want};
    let adapters = GpuInstance::new().adapters();
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&adapters)?);
        return Ok(());
    }
    if adapters.is_empty() {
        outln!("no Vulkan adapters found (install mesa-vulkan-drivers and libvulkan1 for the software one)");
    }
    let auto = GpuInstance::pick(&adapters, Want::PreferHardware).map(|a| a.index);
    for a in &adapters {
        let mark = if Some(a.index) == auto {
            "  <- auto"
        } else {
            ""
        };
        outln!("[{}] {}{mark}", a.index, a.name);
        outln!(
            "    backend {}, type {} ({}), driver {} {}",
            a.backend,
            a.device_type,
            a.class,
            a.driver,
            a.driver_info
        );
        outln!(
            "    subgroup size {}..{}; storage buffers/stage {}; max binding {} MiB; max buffer {} MiB",
            a.subgroup_min_size,
            a.subgroup_max_size,
            a.limits.max_storage_buffers_per_shader_stage,
            a.limits.max_storage_buffer_binding_size >> 20,
            a.limits.max_buffer_size >> 20,
        );
        outln!(
            "    workgroup memory {} B; invocations/workgroup {}; workgroups/dimension {}",
            a.limits.max_compute_workgroup_storage_size,
            a.limits.max_compute_invocations_per_workgroup,
            a.limits.max_compute_workgroups_per_dimension,
        );
    }
    Ok(())
}

#[cfg(not(feature = "gpu"))]
fn list(args: &Args) -> Result<()> {
    if args.json {
        outln!("[]");
    } else {
        outln!("this vestim was built without the `gpu` feature: no adapters to list");
    }
    Ok(())
}
