//! `vestim adapters`: what compute adapters exist and which one a backend choice picks.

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
    println!("{}", choice.reason);
    match choice.target {
        #[cfg(feature = "gpu")]
        Target::Gpu(ctx) => {
            if args.check {
                let n = vestim::gpu::roundtrip::self_test(&ctx, 100_003)
                    .context("the adapter self-test failed")?;
                println!(
                    "self-test: SAXPY on {n} floats matches the CPU on {}",
                    ctx.summary().name
                );
            }
        }
        Target::Cpu => {
            if args.check {
                println!("self-test: nothing to check on the CPU engine");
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
        println!("{}", serde_json::to_string_pretty(&adapters)?);
        return Ok(());
    }
    if adapters.is_empty() {
        println!("no Vulkan adapters found (install mesa-vulkan-drivers and libvulkan1 for the software one)");
    }
    let auto = GpuInstance::pick(&adapters, Want::PreferHardware).map(|a| a.index);
    for a in &adapters {
        let mark = if Some(a.index) == auto {
            "  <- auto"
        } else {
            ""
        };
        println!("[{}] {}{mark}", a.index, a.name);
        println!(
            "    backend {}, type {} ({}), driver {} {}",
            a.backend, a.device_type, a.class, a.driver, a.driver_info
        );
        println!(
            "    subgroup size {}..{}; storage buffers/stage {}; max binding {} MiB; max buffer {} MiB",
            a.subgroup_min_size,
            a.subgroup_max_size,
            a.limits.max_storage_buffers_per_shader_stage,
            a.limits.max_storage_buffer_binding_size >> 20,
            a.limits.max_buffer_size >> 20,
        );
        println!(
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
        println!("[]");
    } else {
        println!("this vestim was built without the `gpu` feature: no adapters to list");
    }
    Ok(())
}
