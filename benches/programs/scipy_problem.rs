//! Exports the peers' benchmark problem (their data and starting point, shared/peers/common.py,
//! loaded from `target/peers-problem/`: see `benches/common/peers_problem.rs`) for
//! `scripts/scipy_compare.py` and trains vestim's BFGS on exactly the same problem, timing it.
//!
//! ```text
//! python3 scripts/peers_problem.py --peers ../shared/peers      # once: writes the problem
//! cargo run --release --no-default-features --example scipy_problem -- \
//!     --inputs 2 --hidden 19 --out out/scipy [--goal 3.15e-7] [--epochs 1000] [--repeat 5]
//! ```
//!
//! Losses, in and out, are in the peers' units, `0.5 mean(r^2)` (vestim's engine computes
//! `mean(r^2)`: the goal is doubled on the way in, the losses halved on the way out);
//! `--min-grad` is vestim's own rule, on the 2-norm of the gradient of `mean(r^2)`.
//!
//! Writes `problem.json` (inputs, hidden, x sample-major, y, start) and `vestim.json` (final
//! loss, iterations, loss-and-gradient evaluations, best wall time over `--repeat` runs, stop
//! reason, loss history) into `--out`.

#[path = "../common/peers_problem.rs"]
mod peers_problem;

use peers_problem::{peers_loss, vestim_loss, PeersProblem};

use clap::Parser;
use std::path::PathBuf;
use std::time::Instant;
use vestim::engine::cpu::CpuEngine;
use vestim::engine::GradientEngine;
use vestim::nn::Layout;
use vestim::optim::train::{train, TrainJob, TrainSettings};

#[derive(Parser)]
struct Args {
    #[arg(long, default_value_t = 2)]
    inputs: usize,
    #[arg(long, default_value_t = 19)]
    hidden: usize,
    #[arg(long, default_value_t = 10_000)]
    samples: usize,
    /// Stop when the loss (0.5 mean r^2, the peers' units) reaches this value (0: never).
    #[arg(long, default_value_t = 0.0)]
    goal: f64,
    #[arg(long, default_value_t = 1000)]
    epochs: usize,
    /// Gradient 2-norm tolerance.
    #[arg(long, default_value_t = 1e-6)]
    min_grad: f64,
    /// Rescale H0 to (y's / y'y) I before the first BFGS update (Nocedal and Wright eq. 6.20).
    #[arg(long)]
    initial_scaling: bool,
    /// Runs to time (the best is reported; all give identical results).
    #[arg(long, default_value_t = 3)]
    repeat: usize,
    #[arg(long)]
    out: PathBuf,
}

fn main() -> anyhow::Result<()> {
    let a = Args::parse();
    let layout = Layout::new(a.inputs, a.hidden)?;
    let peers = PeersProblem::open()?;
    let samples = peers.samples(a.inputs, a.samples)?;
    let start = peers.start(&layout)?;
    let mut engine = CpuEngine::new();
    let id = engine.add_samples(&samples)?;
    let initial = peers.check_start(&mut engine, id, a.samples, layout, &start)?;
    std::fs::create_dir_all(&a.out)?;
    let problem = serde_json::json!({
        "inputs": a.inputs, "hidden": a.hidden, "source": peers.dir(),
        "checked_against_peers": peers.checked_against_peers(),
        "x": samples.x(), "y": samples.y(), "start": start, "initial_loss": initial,
        "loss": "0.5 mean((y_hat - y)^2)",
        "layout": "W1 (H x I, row-major), b1 (H), w2 (H), b2 (1)",
    });
    vestim::fsio::atomic_write_bytes(&a.out.join("problem.json"), problem.to_string().as_bytes())?;

    let settings = TrainSettings::default()
        .with_epochs(a.epochs)
        .with_goal(vestim_loss(a.goal))?
        .with_min_grad(a.min_grad)?
        .with_initial_scaling(a.initial_scaling);
    let job = TrainJob {
        layout,
        params: start,
        train: id,
        validation: None,
    };
    let mut best = f64::INFINITY;
    let mut result = None;
    for _ in 0..a.repeat.max(1) {
        let t0 = Instant::now();
        let r = train(&mut engine, vec![job.clone()], &settings, &mut |_| {})?.remove(0);
        best = best.min(t0.elapsed().as_secs_f64());
        result = Some(r);
    }
    let r = result.expect("at least one run");
    let loss: Vec<f64> = r.loss.iter().map(|&l| peers_loss(l)).collect();
    let report = serde_json::json!({
        "engine": engine.name(),
        "loss_units": "0.5 mean r^2",
        "final_loss": loss[r.epochs],
        "iterations": r.epochs,
        "evaluations": r.evaluations,
        "gradient_norm": r.gradient_norm,
        "seconds": best,
        "stop": r.stop.to_string(),
        "resets": r.stats.resets,
        "skipped_updates": r.stats.skipped_updates,
        "line_search_warnings": r.stats.line_search_warnings,
        "loss": loss,
    });
    vestim::fsio::atomic_write_bytes(&a.out.join("vestim.json"), report.to_string().as_bytes())?;
    println!(
        "vestim: loss {:.4e} (0.5 mean r^2) after {} iterations, {} evaluations, {:.4} s ({}), engine {}; {:?}",
        loss[r.epochs],
        r.epochs,
        r.evaluations,
        best,
        r.stop,
        engine.name(),
        r.stats
    );
    Ok(())
}
