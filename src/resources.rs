//! How much memory a job needs, checked before it is allocated: a batch of networks too large
//! for the machine is refused with the figures and a way out, instead of aborting in the
//! allocator (or being killed by the kernel) after files were written.

/// Bytes of host memory that BFGS keeps per network of `params` parameters: the inverse
/// Hessian approximation (`params^2` f64) and a few dozen parameter-sized vectors (weights,
/// gradients, directions, line-search points, best weights).
pub fn bfgs_network_bytes(params: usize) -> u64 {
    let p = params as u64;
    p.saturating_mul(p)
        .saturating_add(32u64.saturating_mul(p))
        .saturating_mul(8)
}

/// Parameters of a one-hidden-layer network with `inputs` inputs and `hidden` units:
/// `H (I + 2) + 1`.
pub fn mlp_params(inputs: usize, hidden: usize) -> usize {
    hidden
        .saturating_mul(inputs.saturating_add(2))
        .saturating_add(1)
}

/// The memory the system can still give (Linux `MemAvailable`), or `None` where it is not
/// known.
pub fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib.saturating_mul(1024))
}

/// A job larger than the memory available.
#[derive(Debug, thiserror::Error)]
#[error("{what} needs about {} of memory but {} is available; {hint}", gib(*.need), gib(*.available))]
pub struct MemoryError {
    /// What needs the memory, in the user's terms.
    pub what: String,
    /// Bytes needed.
    pub need: u64,
    /// Bytes available.
    pub available: u64,
    /// How to make the job fit.
    pub hint: String,
}

fn gib(bytes: u64) -> String {
    let g = bytes as f64 / (1u64 << 30) as f64;
    if g >= 1000.0 {
        format!("{:.0} GiB", g)
    } else if g >= 0.1 {
        format!("{g:.1} GiB")
    } else {
        format!("{:.0} MiB", bytes as f64 / (1u64 << 20) as f64)
    }
}

/// Refuses a job that needs more than `available` (by default what the system has left).
pub fn check(
    need: u64,
    available: Option<u64>,
    what: impl Into<String>,
    hint: impl Into<String>,
) -> Result<(), MemoryError> {
    let Some(available) = available.or_else(available_memory) else {
        return Ok(());
    };
    if need > available {
        return Err(MemoryError {
            what: what.into(),
            need,
            available,
            hint: hint.into(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_huge_batch_is_refused_with_its_figures() {
        let need = bfgs_network_bytes(mlp_params(4, 60)).saturating_mul(4_294_967_295);
        let e = check(need, Some(8 << 30), "the batch", "use --chunk").unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("8.0 GiB is available"), "{msg}");
        assert!(check(1 << 20, Some(8 << 30), "x", "y").is_ok());
        assert_eq!(bfgs_network_bytes(usize::MAX), u64::MAX);
    }
}
