//! vestim's side of the ratio table against the peers (`scripts/peer_ratios.py`, issue 19), on
//! the peers' exact problem (their data and starting weights, loaded from `target/peers-problem/`:
//! see `benches/common/peers_problem.rs`). Prints one JSON object; losses are in the peers' units
//! (`0.5 mean r^2`), GFLOP/s by the peers' flop count.
//!
//! ```text
//! cargo build --release --no-default-features --example peer_bench
//! peer_bench gradient [--threads 1,2] [--rounds 7] [--min-time 0.2]
//! peer_bench single --goal 2,19,1.2e-5 --goal 3,53,... [--repeat 3] [--epochs 20000]
//! peer_bench scan [--epochs 500] [--min-grad 0] [--threads 2] [--repeat 1]
//! ```
//!
//! - `gradient`: one loss-and-gradient (and one loss-only) evaluation of each of the peers'
//!   three cases from their start, on an engine of 1 and of 2 threads; like the peers'
//!   `common.time_per_call`: 3 warm-up calls, `k` calls per round with a round of at least
//!   `--min-time` seconds, the median over `--rounds` rounds, and the process CPU time per call.
//! - `single`: BFGS from the peers' start of network `I,H` until the loss (peers' units) is at
//!   most the goal (`min_grad` 0), the median wall time of `--repeat` runs.
//! - `scan`: the 60 networks `I = 2, H = 1..60` trained together for `--epochs` iterations
//!   (`--min-grad 0`: none stops on its gradient), wall and CPU time of each of `--repeat` runs,
//!   each network's final loss, iterations and evaluations.

#[path = "../common/peers_problem.rs"]
mod peers_problem;

use anyhow::{bail, Context};
use clap::{Parser, Subcommand};
use peers_problem::{peers_loss, vestim_loss, PeersProblem, CASES, SAMPLES, SCAN_HIDDEN};
use serde_json::{json, Value};
use std::path::PathBuf;
use std::time::Instant;
use vestim::engine::cpu::{CpuEngine, Precision};
use vestim::engine::{GradientEngine, Request};
use vestim::nn::Layout;
use vestim::optim::train::{train, TrainJob, TrainSettings};

#[derive(Parser)]
struct Args {
    #[command(subcommand)]
    part: Part,
    /// Also write the JSON here.
    #[arg(long, global = true)]
    json: Option<PathBuf>,
    /// The CPU engine's precision: f64 (the reference) or f32 (sums over chunks and BFGS in
    /// f64). Starting points are checked on an f64 engine either way.
    #[arg(long, global = true, default_value = "f64", value_parser = ["f64", "f32"])]
    precision: String,
}

#[derive(Subcommand)]
enum Part {
    /// Loss and gradient (and loss only) per call on the three cases.
    Gradient {
        #[arg(long, default_value = "1,2", value_delimiter = ',')]
        threads: Vec<usize>,
        #[arg(long, default_value_t = 7)]
        rounds: usize,
        #[arg(long, default_value_t = 0.2)]
        min_time: f64,
    },
    /// One network to a loss goal.
    Single {
        /// `I,H,LOSS` (loss in the peers' units); repeatable.
        #[arg(long, required = true)]
        goal: Vec<String>,
        #[arg(long, default_value_t = 3)]
        repeat: usize,
        #[arg(long, default_value_t = 20_000)]
        epochs: usize,
        /// Engine threads (0: rayon's default, one per core).
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
    /// The 60-network scan.
    Scan {
        #[arg(long, default_value_t = 500)]
        epochs: usize,
        #[arg(long, default_value_t = 0.0)]
        min_grad: f64,
        #[arg(long, default_value_t = 0)]
        threads: usize,
        #[arg(long, default_value_t = 1)]
        repeat: usize,
    },
}

/// User plus system CPU seconds of this process so far (Linux `/proc/self/stat`; 0 elsewhere).
fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    let rest = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11).and_then(|v| v.parse().ok()).unwrap_or(0.0)
        + f.get(12).and_then(|v| v.parse().ok()).unwrap_or(0.0);
    ticks / 100.0
}

fn engine(threads: usize, precision: Precision) -> anyhow::Result<CpuEngine> {
    let e = if threads == 0 {
        CpuEngine::new()
    } else {
        CpuEngine::with_threads(threads)?
    };
    Ok(e.with_precision(precision)?)
}

/// Checks the peers' start of `layout` on an f64 engine (the recorded initial loss is f64's)
/// and returns the initial loss in the peers' units.
fn check(peers: &PeersProblem, layout: Layout, n: usize, p: &[f64]) -> anyhow::Result<f64> {
    let mut e = CpuEngine::new();
    let id = e.add_samples(&peers.samples(layout.inputs, n)?)?;
    Ok(peers.check_start(&mut e, id, n, layout, p)?)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// `common.time_per_call`: median seconds per call (and CPU seconds per call over all rounds).
fn time_per_call(rounds: usize, min_time: f64, mut f: impl FnMut()) -> Value {
    for _ in 0..3 {
        f();
    }
    let mut k: usize = 1;
    loop {
        let t0 = Instant::now();
        for _ in 0..k {
            f();
        }
        let dt = t0.elapsed().as_secs_f64();
        if dt >= min_time {
            break;
        }
        k = (k * 2).max((k as f64 * min_time / dt.max(1e-9) * 1.2) as usize);
    }
    let c0 = cpu_seconds();
    let mut per: Vec<f64> = (0..rounds.max(1))
        .map(|_| {
            let t0 = Instant::now();
            for _ in 0..k {
                f();
            }
            t0.elapsed().as_secs_f64() / k as f64
        })
        .collect();
    let cpu = (cpu_seconds() - c0) / (k * rounds.max(1)) as f64;
    let (min, max) = (
        per.iter().copied().fold(f64::INFINITY, f64::min),
        per.iter().copied().fold(0.0, f64::max),
    );
    json!({"median": median(&mut per), "min": min, "max": max, "cpu_per_call": cpu,
           "calls_per_round": k, "rounds": rounds.max(1)})
}

fn gradient(
    peers: &PeersProblem,
    precision: Precision,
    threads: &[usize],
    rounds: usize,
    min_time: f64,
) -> anyhow::Result<Value> {
    let mut cases = serde_json::Map::new();
    for &t in threads {
        let mut e = engine(t, precision)?;
        for (i, h, n) in CASES {
            let layout = Layout::new(i, h)?;
            let id = e.add_samples(&peers.samples(i, n)?)?;
            let p = peers.start(&layout)?;
            let l0 = check(peers, layout, n, &p)?;
            let flops = (layout.flops_per_sample_gradient() * n) as f64;
            for grad in [true, false] {
                let req = [Request {
                    layout,
                    samples: id,
                    params: &p,
                    gradient: grad,
                }];
                let mut r = time_per_call(rounds, min_time, || {
                    std::hint::black_box(e.evaluate(&req).expect("evaluation"));
                });
                let med = r["median"].as_f64().unwrap_or(f64::NAN);
                if grad {
                    r["gflops"] = json!(flops / med / 1e9);
                }
                r["initial_loss"] = json!(l0);
                let kind = if grad { "loss_grad" } else { "loss_only" };
                cases.insert(format!("I={i},H={h},N={n}|{kind}|t{t}"), r);
            }
        }
        eprintln!("  vestim gradient, {t} thread(s): done");
    }
    Ok(json!({"engine": engine(0, precision)?.name(), "cases": cases}))
}

fn single(
    peers: &PeersProblem,
    precision: Precision,
    goals: &[String],
    repeat: usize,
    epochs: usize,
    threads: usize,
) -> anyhow::Result<Value> {
    let mut e = engine(threads, precision)?;
    let mut out = serde_json::Map::new();
    for g in goals {
        let parts: Vec<&str> = g.split(',').collect();
        let [i, h, goal] = parts[..] else {
            bail!("--goal {g:?}: expected I,H,LOSS");
        };
        let (i, h): (usize, usize) = (
            i.parse().with_context(|| format!("--goal {g:?}: inputs"))?,
            h.parse().with_context(|| format!("--goal {g:?}: hidden"))?,
        );
        let goal: f64 = goal
            .parse()
            .with_context(|| format!("--goal {g:?}: loss"))?;
        let layout = Layout::new(i, h)?;
        let id = e.add_samples(&peers.samples(i, SAMPLES)?)?;
        let p = peers.start(&layout)?;
        check(peers, layout, SAMPLES, &p)?;
        let settings = TrainSettings::default()
            .with_epochs(epochs)
            .with_goal(vestim_loss(goal))?
            .with_min_grad(0.0)?;
        let job = TrainJob {
            layout,
            params: p,
            train: id,
            validation: None,
        };
        let mut walls = Vec::new();
        let mut last = None;
        for _ in 0..repeat.max(1) {
            let t0 = Instant::now();
            let r = train(&mut e, vec![job.clone()], &settings, &mut |_| {})?.remove(0);
            walls.push(t0.elapsed().as_secs_f64());
            last = Some(r);
        }
        let r = last.expect("one run");
        let w = median(&mut walls.clone());
        out.insert(
            format!("I={i},H={h},N={SAMPLES}"),
            json!({"goal": goal, "final_loss": peers_loss(r.loss[r.epochs]), "reached": peers_loss(r.loss[r.epochs]) <= goal,
                   "iterations": r.epochs, "evaluations": r.evaluations, "stop": r.stop.to_string(),
                   "walls": walls, "median_wall": w}),
        );
        eprintln!("  vestim single I={i} H={h}: {w:.3} s");
    }
    Ok(json!({"engine": e.name(), "cases": out}))
}

fn scan(
    peers: &PeersProblem,
    precision: Precision,
    epochs: usize,
    min_grad: f64,
    threads: usize,
    repeat: usize,
) -> anyhow::Result<Value> {
    let mut e = engine(threads, precision)?;
    let id = e.add_samples(&peers.samples(2, SAMPLES)?)?;
    let mut jobs = Vec::new();
    for h in SCAN_HIDDEN {
        let layout = Layout::new(2, h)?;
        let params = peers.start(&layout)?;
        check(peers, layout, SAMPLES, &params)?;
        jobs.push(TrainJob {
            layout,
            params,
            train: id,
            validation: None,
        });
    }
    let settings = TrainSettings::default()
        .with_epochs(epochs)
        .with_min_grad(min_grad)?;
    let (mut walls, mut cpus, mut last) = (Vec::new(), Vec::new(), None);
    for _ in 0..repeat.max(1) {
        let (c0, t0) = (cpu_seconds(), Instant::now());
        let r = train(&mut e, jobs.clone(), &settings, &mut |_| {})?;
        walls.push(t0.elapsed().as_secs_f64());
        cpus.push(cpu_seconds() - c0);
        last = Some(r);
        eprintln!(
            "  vestim scan: {:.2} s wall",
            walls.last().copied().unwrap_or(0.0)
        );
    }
    let results = last.expect("one run");
    let flops: f64 = results
        .iter()
        .zip(&jobs)
        .map(|(r, j)| (r.evaluations * j.layout.flops_per_sample_gradient() * SAMPLES) as f64)
        .sum();
    let per_h: serde_json::Map<String, Value> = results
        .iter()
        .zip(&jobs)
        .map(|(r, j)| {
            (
                j.layout.hidden.to_string(),
                json!({"loss": peers_loss(r.loss[r.epochs]), "nit": r.epochs, "nfev": r.evaluations,
                       "stop": r.stop.to_string()}),
            )
        })
        .collect();
    let w = median(&mut walls.clone());
    Ok(
        json!({"engine": e.name(), "epochs": epochs, "min_grad": min_grad, "walls": walls,
              "cpu": cpus, "median_wall": w, "flops": flops, "gflops": flops / w / 1e9,
              "rounds": results.iter().map(|r| r.evaluations).max().unwrap_or(0),
              "per_H": per_h}),
    )
}

fn main() -> anyhow::Result<()> {
    let a = Args::parse();
    let peers = PeersProblem::open()?;
    let precision = if a.precision == "f32" {
        Precision::F32
    } else {
        Precision::F64
    };
    let mut out = match &a.part {
        Part::Gradient {
            threads,
            rounds,
            min_time,
        } => gradient(&peers, precision, threads, *rounds, *min_time)?,
        Part::Single {
            goal,
            repeat,
            epochs,
            threads,
        } => single(&peers, precision, goal, *repeat, *epochs, *threads)?,
        Part::Scan {
            epochs,
            min_grad,
            threads,
            repeat,
        } => scan(&peers, precision, *epochs, *min_grad, *threads, *repeat)?,
    };
    out["problem"] = json!({"dir": peers.dir(), "checked_against_peers": peers.checked_against_peers(),
                            "loss": "0.5 mean r^2", "flops": "4IH + 9H + 5 + H tanh"});
    let text = serde_json::to_string_pretty(&out)?;
    if let Some(p) = &a.json {
        vestim::fsio::atomic_write_bytes(p, text.as_bytes())?;
    }
    println!("{text}");
    Ok(())
}
