//! The peers' benchmark problem (`shared/peers/common.py`) as the benches load it: the exact
//! data and starting weights that numpy's `default_rng(0)` gives the peers, written by
//! `scripts/peers_problem.py` into `target/peers-problem/` (or `$VESTIM_PEERS_PROBLEM`).
//!
//! - Data: `N` samples, `x` uniform in `[-1, 1]^I`, `y = sin(2 x0) cos(x1) + 0.3 x0 x1`
//!   (`+ 0.2 x2^2` when `I = 3`), raw values (no normalisation).
//! - Starts: `W1, b1 ~ N(0, 1/sqrt(I))`, `w2, b2 ~ N(0, 1/sqrt(H))`, one fresh generator per
//!   network, in vestim's own parameter layout.
//! - Loss: the peers report `0.5 mean(r^2)`, vestim's engines `mean(r^2)`;
//!   [`peers_loss`] converts. Flops: `Layout::flops_per_sample_gradient` is the peers' count.
//!
//! [`PeersProblem::start`] checks each start against the loss the script recorded, so a stale
//! or foreign folder is refused rather than benchmarked.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use vestim::engine::{GradientEngine, Request, Samples, SamplesId};
use vestim::nn::Layout;

/// The peers' three single-network cases `(I, H, N)`.
pub const CASES: [(usize, usize, usize); 3] = [(2, 19, 10_000), (3, 53, 10_000), (2, 40, 10_000)];
/// The scan: `I = 2`, `H = 1..=60`, `N = 10000`.
pub const SCAN_INPUTS: usize = 2;
/// Samples of every case.
pub const SAMPLES: usize = 10_000;
/// Hidden sizes of the scan.
pub const SCAN_HIDDEN: std::ops::RangeInclusive<usize> = 1..=60;

/// The command that writes the folder.
pub const MAKE: &str = "python3 scripts/peers_problem.py --peers ../shared/peers (numpy needed; \
     /tmp/peers-venv/bin/python has it)";

/// A peers' problem folder that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ProblemError {
    /// A file is missing or unreadable.
    #[error("cannot read {path}: {source}; write the peers' problem with `{MAKE}`, or point VESTIM_PEERS_PROBLEM at its folder")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A file has the wrong size or content.
    #[error("{path}: {what}; rewrite the folder with `{MAKE}`")]
    Bad {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
}

/// The folder and its manifest.
#[derive(Debug, Clone)]
pub struct PeersProblem {
    dir: PathBuf,
    manifest: serde_json::Value,
}

/// vestim's loss (`mean(r^2)`) in the peers' units (`0.5 mean(r^2)`).
pub fn peers_loss(vestim_loss: f64) -> f64 {
    0.5 * vestim_loss
}

/// A loss in the peers' units as vestim's engines compute it.
pub fn vestim_loss(peers_loss: f64) -> f64 {
    2.0 * peers_loss
}

impl PeersProblem {
    /// The folder named by `VESTIM_PEERS_PROBLEM`, else `target/peers-problem` under the
    /// current folder, else under this package's root.
    pub fn open() -> Result<Self, ProblemError> {
        if let Some(dir) = std::env::var_os("VESTIM_PEERS_PROBLEM") {
            return Self::open_at(Path::new(&dir));
        }
        let here = Path::new("target/peers-problem");
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/peers-problem");
        if !here.join("manifest.json").exists() && root.join("manifest.json").exists() {
            return Self::open_at(&root);
        }
        Self::open_at(here)
    }

    /// The problem written into `dir`.
    pub fn open_at(dir: &Path) -> Result<Self, ProblemError> {
        let path = dir.join("manifest.json");
        let text = std::fs::read_to_string(&path).map_err(|source| ProblemError::Read {
            path: path.clone(),
            source,
        })?;
        let manifest = serde_json::from_str(&text).map_err(|e| ProblemError::Bad {
            path,
            what: format!("not a manifest ({e})"),
        })?;
        Ok(Self {
            dir: dir.to_path_buf(),
            manifest,
        })
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Whether the script compared its arrays with the peers' `common.py`.
    pub fn checked_against_peers(&self) -> bool {
        self.manifest["checked_against"].is_string()
    }

    fn read_f64(&self, name: &str, len: usize) -> Result<Vec<f64>, ProblemError> {
        let path = self.dir.join(name);
        let bytes = std::fs::read(&path).map_err(|source| ProblemError::Read {
            path: path.clone(),
            source,
        })?;
        if bytes.len() != 8 * len {
            return Err(ProblemError::Bad {
                path,
                what: format!("{} bytes, expected {len} f64 values", bytes.len()),
            });
        }
        Ok(bytes
            .chunks_exact(8)
            .map(|b| f64::from_le_bytes(b.try_into().expect("chunks of 8")))
            .collect())
    }

    /// The peers' `n` samples of `inputs` inputs.
    pub fn samples(&self, inputs: usize, n: usize) -> Result<Samples, ProblemError> {
        let name = format!("data_I{inputs}_N{n}");
        let x = self.read_f64(&format!("{name}_x.f64"), inputs * n)?;
        let y = self.read_f64(&format!("{name}_y.f64"), n)?;
        Samples::new(inputs, x, y).map_err(|e| ProblemError::Bad {
            path: self.dir.join(format!("{name}_x.f64")),
            what: e.to_string(),
        })
    }

    /// The peers' starting point of network `layout`.
    pub fn start(&self, layout: &Layout) -> Result<Vec<f64>, ProblemError> {
        self.read_f64(
            &format!("theta_I{}_H{}.f64", layout.inputs, layout.hidden),
            layout.len(),
        )
    }

    /// The start's loss in the peers' units on `data_I{I}_N{n}`, as the script computed it.
    pub fn initial_loss(&self, layout: &Layout, n: usize) -> Option<f64> {
        let (i, h) = (layout.inputs, layout.hidden);
        self.manifest["theta"][format!("theta_I{i}_H{h}")]["initial_loss"]
            [format!("data_I{i}_N{n}")]
        .as_f64()
    }

    /// Evaluates `start` on `samples` (resident in `engine` as `id`, `n` of them) and checks
    /// that the loss, in the peers' units, is the one the script recorded (relative 1e-12).
    pub fn check_start(
        &self,
        engine: &mut dyn GradientEngine,
        id: SamplesId,
        n: usize,
        layout: Layout,
        start: &[f64],
    ) -> Result<f64, ProblemError> {
        let path = self
            .dir
            .join(format!("theta_I{}_H{}.f64", layout.inputs, layout.hidden));
        let want = self
            .initial_loss(&layout, n)
            .ok_or_else(|| ProblemError::Bad {
                path: self.dir.join("manifest.json"),
                what: format!("no initial loss for {layout:?} on {n} samples"),
            })?;
        let got = engine
            .evaluate(&[Request {
                layout,
                samples: id,
                params: start,
                gradient: false,
            }])
            .map_err(|e| ProblemError::Bad {
                path: path.clone(),
                what: format!("engine {}: {e}", engine.name()),
            })?[0]
            .loss;
        let got = peers_loss(got);
        if (got - want).abs() > 1e-12 * want.abs() {
            return Err(ProblemError::Bad {
                path,
                what: format!(
                    "initial loss {got:.17e} (0.5 mean r^2) on the engine, {want:.17e} in the manifest"
                ),
            });
        }
        Ok(got)
    }
}
