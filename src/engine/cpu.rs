//! The f64 CPU reference engine: multi-threaded, vectorised and deterministic.
//!
//! Every sample set is packed once ([`GradientEngine::add_samples`]) into input-major columns,
//! padded with zero-weight samples to a multiple of [`kernel::BLOCK_SAMPLES`]. A batch is cut
//! into tasks of one network and one fixed chunk of [`CHUNK_SAMPLES`] samples; rayon runs the
//! tasks on its threads, each task returns raw partial sums, and the partials of a network are
//! added in chunk order. The chunking does not depend on the number of threads, so results are
//! bit-identical run to run and from 1 to any number of threads. The paths share their lane
//! arithmetic and differ only in the activation: the portable and AVX2 `tanh` are within
//! 4.5e-16 of `f64::tanh`, the AVX-512 one within 3.5e-15, so the paths agree to a few 1e-15
//! (see [`kernel`]).
//!
//! A loss-only request ([`Request::gradient`] `false`) runs the forward pass alone and computes
//! nothing for the gradient; the activation dominates both passes, so on AVX-512 it issues
//! `I + 19` vector instructions per eight (sample, hidden unit) pairs against the gradient's
//! `2 I + 23` (see [`kernel`]).

pub mod kernel;

use super::{
    validate_requests, EngineError, Evaluation, GradientEngine, Request, Samples, SamplesId,
};
use crate::nn::Layout;
use kernel::{Chunk, Portable, BLOCK_SAMPLES, V};
use rayon::prelude::*;
use std::cell::RefCell;

/// Samples per task: the unit of parallel work and of the fixed-order reduction.
pub const CHUNK_SAMPLES: usize = 1024;

/// Instruction-set path of the inner loops.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Isa {
    /// AVX-512F and DQ (8 f64 lanes per register, and `tanh` with `vrcp14pd`/`vscalefpd`).
    Avx512,
    /// AVX2 with FMA (4 lanes per register).
    Avx2,
    /// Whatever the compilation target offers (SSE2 on x86-64, NEON on aarch64).
    Portable,
}

impl Isa {
    /// The fastest path this CPU supports ([`crate::simd::detected`]).
    pub fn detect() -> Self {
        let f = crate::simd::detected();
        if f.avx512 {
            Isa::Avx512
        } else if f.avx2_fma {
            Isa::Avx2
        } else {
            Isa::Portable
        }
    }

    /// Whether this CPU can run the path.
    pub fn is_supported(self) -> bool {
        let f = crate::simd::detected();
        match self {
            Isa::Portable => true,
            Isa::Avx512 => f.avx512,
            Isa::Avx2 => f.avx2_fma,
        }
    }

    /// Lower-case name ("avx512", "avx2", "portable").
    pub fn name(self) -> &'static str {
        match self {
            Isa::Avx512 => "avx512",
            Isa::Avx2 => "avx2",
            Isa::Portable => "portable",
        }
    }
}

/// A sample set in the engine's own layout.
#[derive(Debug, Clone)]
struct Packed {
    inputs: usize,
    /// Real samples.
    n: usize,
    /// `inputs` columns of `padded` values each, then nothing else.
    x: Vec<f64>,
    y: Vec<f64>,
    w: Vec<f64>,
    padded: usize,
}

impl Packed {
    fn new(s: &Samples) -> Self {
        let n = s.len();
        let padded = n.div_ceil(BLOCK_SAMPLES) * BLOCK_SAMPLES;
        let inputs = s.inputs();
        let mut x = vec![0.0; inputs * padded];
        for (k, row) in s.x().chunks_exact(inputs).enumerate() {
            for (i, &v) in row.iter().enumerate() {
                x[i * padded + k] = v;
            }
        }
        let mut y = vec![0.0; padded];
        y[..n].copy_from_slice(s.y());
        let mut w = vec![0.0; padded];
        w[..n].fill(1.0);
        Self {
            inputs,
            n,
            x,
            y,
            w,
            padded,
        }
    }

    fn chunks(&self) -> usize {
        self.padded.div_ceil(CHUNK_SAMPLES)
    }

    fn chunk<const I: usize>(&self, c: usize) -> Chunk<'_, I> {
        let lo = c * CHUNK_SAMPLES;
        let hi = (lo + CHUNK_SAMPLES).min(self.padded);
        let x = std::array::from_fn(|i| &self.x[i * self.padded + lo..i * self.padded + hi]);
        Chunk {
            x,
            y: &self.y[lo..hi],
            w: &self.w[lo..hi],
        }
    }
}

/// The f64 CPU reference engine (see the module docs).
///
/// ```
/// use vestim::engine::{cpu::CpuEngine, GradientEngine, Request, Samples};
/// use vestim::nn::Layout;
/// let mut engine = CpuEngine::new();
/// let samples = Samples::new(1, vec![-1.0, 0.0, 1.0], vec![0.5, 0.0, -0.5]).unwrap();
/// let id = engine.add_samples(&samples).unwrap();
/// let layout = Layout::new(1, 2).unwrap();
/// let params = vec![0.1; layout.len()];
/// let out = engine
///     .evaluate(&[Request { layout, samples: id, params: &params, gradient: true }])
///     .unwrap();
/// assert_eq!(out[0].gradient.len(), layout.len());
/// ```
pub struct CpuEngine {
    sets: Vec<Packed>,
    pool: Option<rayon::ThreadPool>,
    isa: Isa,
}

impl std::fmt::Debug for CpuEngine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CpuEngine")
            .field("sets", &self.sets.len())
            .field("threads", &self.threads())
            .field("isa", &self.isa)
            .finish()
    }
}

impl Default for CpuEngine {
    fn default() -> Self {
        Self::new()
    }
}

impl CpuEngine {
    /// An engine on rayon's global thread pool, using the fastest instruction set available.
    pub fn new() -> Self {
        Self {
            sets: Vec::new(),
            pool: None,
            isa: Isa::detect(),
        }
    }

    /// An engine with its own pool of `threads` threads (results do not depend on it).
    pub fn with_threads(threads: usize) -> Result<Self, EngineError> {
        if threads == 0 {
            return Err(EngineError::Other(
                "the CPU engine needs at least one thread".into(),
            ));
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| EngineError::Other(format!("cannot start {threads} CPU threads: {e}")))?;
        Ok(Self {
            sets: Vec::new(),
            pool: Some(pool),
            isa: Isa::detect(),
        })
    }

    /// Selects the instruction-set path (for tests and benchmarks; results are identical).
    pub fn set_isa(&mut self, isa: Isa) -> Result<(), EngineError> {
        if !isa.is_supported() {
            return Err(EngineError::Other(format!(
                "this CPU cannot run the {} path; use Isa::detect()",
                isa.name()
            )));
        }
        self.isa = isa;
        Ok(())
    }

    /// The instruction-set path in use.
    pub fn isa(&self) -> Isa {
        self.isa
    }

    /// Threads that evaluate a batch.
    pub fn threads(&self) -> usize {
        self.pool
            .as_ref()
            .map_or_else(rayon::current_num_threads, |p| p.current_num_threads())
    }

    fn run_batch(&self, requests: &[Request<'_>]) -> Vec<Evaluation> {
        let tasks: Vec<(usize, usize)> = requests
            .iter()
            .enumerate()
            .flat_map(|(k, r)| (0..self.sets[r.samples.0].chunks()).map(move |c| (k, c)))
            .collect();
        let partials: Vec<Partial> = tasks
            .par_iter()
            .map(|&(k, c)| {
                let r = &requests[k];
                chunk_partial(self.isa, r, &self.sets[r.samples.0], c)
            })
            .collect();
        let mut out = Vec::with_capacity(requests.len());
        let mut it = partials.into_iter();
        for r in requests {
            let set = &self.sets[r.samples.0];
            let mut loss = 0.0;
            let mut sums = if r.gradient {
                vec![0.0; r.layout.len()]
            } else {
                Vec::new()
            };
            for _ in 0..set.chunks() {
                let p = it.next().expect("one partial per task");
                loss += p.loss;
                for (s, g) in sums.iter_mut().zip(&p.grad) {
                    *s += g;
                }
            }
            let inv_n = 1.0 / set.n as f64;
            if r.gradient {
                finish_gradient(&r.layout, r.params, 2.0 * inv_n, &mut sums);
            }
            out.push(Evaluation {
                loss: loss * inv_n,
                gradient: sums,
            });
        }
        out
    }
}

/// Turns the raw sums of [`kernel::gradient_chunk`] into `dL/dp` (the formulas in the
/// [`kernel`] docs).
fn finish_gradient(layout: &Layout, params: &[f64], scale: f64, sums: &mut [f64]) {
    let (ni, nh) = (layout.inputs, layout.hidden);
    let rsum = sums[layout.b2()];
    for h in 0..nh {
        let f = 4.0 * scale * params[layout.w2() + h];
        for i in 0..ni {
            sums[layout.w1_at(h, i)] *= f;
        }
        sums[layout.b1() + h] *= f;
        let w2 = layout.w2() + h;
        sums[w2] = scale * (-2.0f64).mul_add(sums[w2], rsum);
    }
    sums[layout.b2()] *= scale;
}

struct Partial {
    loss: f64,
    grad: Vec<f64>,
}

thread_local! {
    static SCRATCH: RefCell<Vec<V>> = const { RefCell::new(Vec::new()) };
}

fn chunk_partial(isa: Isa, r: &Request<'_>, set: &Packed, c: usize) -> Partial {
    let mut grad = if r.gradient {
        vec![0.0; r.layout.len()]
    } else {
        Vec::new()
    };
    let loss = SCRATCH.with(|s| {
        let mut scratch = s.borrow_mut();
        match r.layout.inputs {
            1 => dispatch::<1>(isa, r, set, c, &mut scratch, &mut grad),
            2 => dispatch::<2>(isa, r, set, c, &mut scratch, &mut grad),
            3 => dispatch::<3>(isa, r, set, c, &mut scratch, &mut grad),
            4 => dispatch::<4>(isa, r, set, c, &mut scratch, &mut grad),
            5 => dispatch::<5>(isa, r, set, c, &mut scratch, &mut grad),
            6 => dispatch::<6>(isa, r, set, c, &mut scratch, &mut grad),
            7 => dispatch::<7>(isa, r, set, c, &mut scratch, &mut grad),
            8 => dispatch::<8>(isa, r, set, c, &mut scratch, &mut grad),
            n => unreachable!("Layout guarantees 1..=8 inputs, got {n}"),
        }
    });
    Partial { loss, grad }
}

fn dispatch<const I: usize>(
    isa: Isa,
    r: &Request<'_>,
    set: &Packed,
    c: usize,
    scratch: &mut Vec<V>,
    grad: &mut [f64],
) -> f64 {
    let chunk = set.chunk::<I>(c);
    let (h, p, g) = (r.layout.hidden, r.params, r.gradient);
    #[cfg(target_arch = "x86_64")]
    match isa {
        Isa::Avx512 => {
            if let Some(t) = crate::simd::Avx512::detect() {
                return x86::avx512::<I>(t, g, h, p, &chunk, scratch, grad);
            }
        }
        Isa::Avx2 => {
            if let Some(t) = crate::simd::Avx2Fma::detect() {
                return x86::avx2::<I>(t, g, h, p, &chunk, scratch, grad);
            }
        }
        Isa::Portable => {}
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = isa;
    chunk_sums::<I, _>(Portable, g, h, p, &chunk, scratch, grad)
}

/// The raw sums of one chunk with the activation `act`: [`kernel::gradient_chunk`] when
/// `gradient`, else [`kernel::loss_chunk`] (which leaves `grad` alone).
#[inline(always)]
fn chunk_sums<const I: usize, A: kernel::Activation>(
    act: A,
    gradient: bool,
    h: usize,
    p: &[f64],
    c: &Chunk<'_, I>,
    scratch: &mut Vec<V>,
    grad: &mut [f64],
) -> f64 {
    if gradient {
        kernel::gradient_chunk::<I, A>(act, h, p, c, scratch, grad)
    } else {
        kernel::loss_chunk::<I, A>(act, h, p, c)
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    //! [`super::chunk_sums`] compiled once more with wider vector instructions enabled, each
    //! copy behind a safe function that takes the token proving those instructions exist.
    use super::chunk_sums;
    use super::kernel::{Chunk, V};
    use crate::simd::{Avx2Fma, Avx512};

    /// The sums compiled for AVX-512, with the AVX-512 activation.
    pub fn avx512<const I: usize>(
        t: Avx512,
        gradient: bool,
        h: usize,
        p: &[f64],
        c: &Chunk<'_, I>,
        s: &mut Vec<V>,
        g: &mut [f64],
    ) -> f64 {
        #[target_feature(enable = "avx512f,avx512dq")]
        unsafe fn run<const I: usize>(
            t: Avx512,
            gradient: bool,
            h: usize,
            p: &[f64],
            c: &Chunk<'_, I>,
            s: &mut Vec<V>,
            g: &mut [f64],
        ) -> f64 {
            chunk_sums::<I, _>(t, gradient, h, p, c, s, g)
        }
        // SAFETY: the token proves AVX-512F and DQ.
        unsafe { run::<I>(t, gradient, h, p, c, s, g) }
    }

    /// The sums compiled for AVX2 and FMA, with the AVX2 activation.
    pub fn avx2<const I: usize>(
        t: Avx2Fma,
        gradient: bool,
        h: usize,
        p: &[f64],
        c: &Chunk<'_, I>,
        s: &mut Vec<V>,
        g: &mut [f64],
    ) -> f64 {
        #[target_feature(enable = "avx2,fma")]
        unsafe fn run<const I: usize>(
            t: Avx2Fma,
            gradient: bool,
            h: usize,
            p: &[f64],
            c: &Chunk<'_, I>,
            s: &mut Vec<V>,
            g: &mut [f64],
        ) -> f64 {
            chunk_sums::<I, _>(t, gradient, h, p, c, s, g)
        }
        // SAFETY: the token proves AVX2 and FMA.
        unsafe { run::<I>(t, gradient, h, p, c, s, g) }
    }
}

impl GradientEngine for CpuEngine {
    fn name(&self) -> String {
        let t = self.threads();
        format!(
            "cpu ({t} thread{}, {})",
            if t == 1 { "" } else { "s" },
            self.isa.name()
        )
    }

    fn add_samples(&mut self, samples: &Samples) -> Result<SamplesId, EngineError> {
        self.sets.push(Packed::new(samples));
        Ok(SamplesId(self.sets.len() - 1))
    }

    fn evaluate(&mut self, requests: &[Request<'_>]) -> Result<Vec<Evaluation>, EngineError> {
        validate_requests(requests, |id| self.sets.get(id.0).map(|s| s.inputs))?;
        Ok(match &self.pool {
            Some(pool) => pool.install(|| self.run_batch(requests)),
            None => self.run_batch(requests),
        })
    }
}
