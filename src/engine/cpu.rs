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
use kernel::{Chunk, Portable, Real, Scratch, BLOCK_SAMPLES, LANES, LANES_F32};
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

/// A sample set in the engine's own layout, with elements of type `T`.
#[derive(Debug, Clone)]
struct Packed<T> {
    inputs: usize,
    /// Real samples.
    n: usize,
    /// `inputs` columns of `padded` values each, then nothing else.
    x: Vec<T>,
    y: Vec<T>,
    w: Vec<T>,
    padded: usize,
}

impl<T: Real> Packed<T> {
    fn new(s: &Samples) -> Self {
        let n = s.len();
        let padded = n.div_ceil(BLOCK_SAMPLES) * BLOCK_SAMPLES;
        let inputs = s.inputs();
        let mut x = vec![T::ZERO; inputs * padded];
        for (k, row) in s.x().chunks_exact(inputs).enumerate() {
            for (i, &v) in row.iter().enumerate() {
                x[i * padded + k] = T::from_f64(v);
            }
        }
        let mut y = vec![T::ZERO; padded];
        for (d, &v) in y.iter_mut().zip(s.y()) {
            *d = T::from_f64(v);
        }
        let mut w = vec![T::ZERO; padded];
        w[..n].fill(T::from_f64(1.0));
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

    fn chunk<const I: usize>(&self, c: usize) -> Chunk<'_, T, I> {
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

/// A packed set in the engine's precision.
#[derive(Debug, Clone)]
enum Set {
    F64(Packed<f64>),
    F32(Packed<f32>),
}

impl Set {
    fn inputs(&self) -> usize {
        match self {
            Set::F64(p) => p.inputs,
            Set::F32(p) => p.inputs,
        }
    }
    fn n(&self) -> usize {
        match self {
            Set::F64(p) => p.n,
            Set::F32(p) => p.n,
        }
    }
    fn chunks(&self) -> usize {
        match self {
            Set::F64(p) => p.chunks(),
            Set::F32(p) => p.chunks(),
        }
    }
}

/// The element type of the CPU engine's arithmetic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Precision {
    /// f64 throughout: the reference engine.
    #[default]
    F64,
    /// Samples, parameters and the kernels' per-lane sums in f32 (twice the lanes per
    /// register); each chunk's lane sums, the sum over chunks, the gradient's final factors and
    /// the optimiser in f64, as in the GPU engine.
    F32,
}

impl Precision {
    /// "f64" or "f32".
    pub fn name(self) -> &'static str {
        match self {
            Precision::F64 => "f64",
            Precision::F32 => "f32",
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
    sets: Vec<Set>,
    pool: Option<rayon::ThreadPool>,
    isa: Isa,
    precision: Precision,
}

impl std::fmt::Debug for CpuEngine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CpuEngine")
            .field("sets", &self.sets.len())
            .field("threads", &self.threads())
            .field("isa", &self.isa)
            .field("precision", &self.precision)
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
            precision: Precision::F64,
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
            precision: Precision::F64,
        })
    }

    /// The same engine computing in `precision` (for an engine without sample sets yet).
    pub fn with_precision(mut self, precision: Precision) -> Result<Self, EngineError> {
        if !self.sets.is_empty() {
            return Err(EngineError::Other(
                "the CPU engine's precision is chosen before any sample set is added".into(),
            ));
        }
        self.precision = precision;
        Ok(self)
    }

    /// The element type of the arithmetic.
    pub fn precision(&self) -> Precision {
        self.precision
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

    /// Evaluates a batch: its (request, chunk) tasks on the current rayon pool, or one after
    /// another on the calling thread when `parallel` is false (a one-thread engine: handing the
    /// batch to a pool of one thread and waiting for it costs a wake-up per call). The partials
    /// are summed in task order either way, so the results do not depend on it.
    fn run_batch(&self, requests: &[Request<'_>], parallel: bool) -> Vec<Evaluation> {
        let tasks: Vec<(usize, usize)> = requests
            .iter()
            .enumerate()
            .flat_map(|(k, r)| (0..self.sets[r.samples.0].chunks()).map(move |c| (k, c)))
            .collect();
        // The f32 kernels read f32 parameters: rounded once per request, not per chunk.
        let params32: Vec<Vec<f32>> = match self.precision {
            Precision::F64 => Vec::new(),
            Precision::F32 => requests
                .iter()
                .map(|r| r.params.iter().map(|&p| p as f32).collect())
                .collect(),
        };
        let task = |&(k, c): &(usize, usize)| {
            let r = &requests[k];
            let p32 = params32.get(k).map_or(&[][..], |p| &p[..]);
            chunk_partial(self.isa, r, &self.sets[r.samples.0], p32, c)
        };
        let partials: Vec<Partial> = if parallel {
            tasks.par_iter().map(task).collect()
        } else {
            tasks.iter().map(task).collect()
        };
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
            let inv_n = 1.0 / set.n() as f64;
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
    for s in &mut sums[layout.skip()..layout.skip() + layout.skips()] {
        *s *= scale;
    }
}

struct Partial {
    loss: f64,
    grad: Vec<f64>,
}

thread_local! {
    static SCRATCH: RefCell<Scratch<f64, LANES>> = const { RefCell::new(Vec::new()) };
    static SCRATCH_F32: RefCell<Scratch<f32, LANES_F32>> = const { RefCell::new(Vec::new()) };
}

fn chunk_partial(isa: Isa, r: &Request<'_>, set: &Set, p32: &[f32], c: usize) -> Partial {
    let mut grad = if r.gradient {
        vec![0.0; r.layout.len()]
    } else {
        Vec::new()
    };
    let (h, g) = (r.layout.hidden, r.gradient);
    let loss = match set {
        Set::F64(s) => SCRATCH.with(|sc| {
            by_inputs::<f64, LANES>(isa, g, h, r.params, s, c, &mut sc.borrow_mut(), &mut grad)
        }),
        Set::F32(s) => SCRATCH_F32.with(|sc| {
            by_inputs::<f32, LANES_F32>(isa, g, h, p32, s, c, &mut sc.borrow_mut(), &mut grad)
        }),
    };
    Partial { loss, grad }
}

/// The kernels for inputs `1..=8` (a const parameter, so that the loops over inputs unroll).
#[allow(clippy::too_many_arguments)]
fn by_inputs<T: Kernels<L>, const L: usize>(
    isa: Isa,
    gradient: bool,
    hidden: usize,
    params: &[T],
    set: &Packed<T>,
    c: usize,
    scratch: &mut Scratch<T, L>,
    grad: &mut [f64],
) -> f64 {
    macro_rules! with_inputs {
        ($($i:literal)*) => {
            match set.inputs {
                $($i => T::chunk_sums::<$i>(isa, gradient, hidden, params, &set.chunk::<$i>(c), scratch, grad),)*
                n => unreachable!("Layout guarantees 1..=8 inputs, got {n}"),
            }
        };
    }
    with_inputs!(1 2 3 4 5 6 7 8)
}

/// An element type with the kernels compiled for every instruction-set path: `f64` with
/// [`LANES`] lanes and `f32` with [`LANES_F32`].
trait Kernels<const L: usize>: Real {
    /// The raw sums of one chunk on the `isa` path: [`kernel::gradient_chunk`] when
    /// `gradient`, else [`kernel::loss_chunk`] (which leaves `grad` alone).
    fn chunk_sums<const I: usize>(
        isa: Isa,
        gradient: bool,
        h: usize,
        p: &[Self],
        c: &Chunk<'_, Self, I>,
        scratch: &mut Scratch<Self, L>,
        grad: &mut [f64],
    ) -> f64;
}

macro_rules! impl_kernels {
    ($t:ty, $l:expr) => {
        impl Kernels<$l> for $t {
            fn chunk_sums<const I: usize>(
                isa: Isa,
                gradient: bool,
                h: usize,
                p: &[$t],
                c: &Chunk<'_, $t, I>,
                scratch: &mut Scratch<$t, $l>,
                grad: &mut [f64],
            ) -> f64 {
                #[cfg(target_arch = "x86_64")]
                match isa {
                    Isa::Avx512 => {
                        if let Some(t) = crate::simd::Avx512::detect() {
                            return x86::avx512::<$t, $l, I>(t, gradient, h, p, c, scratch, grad);
                        }
                    }
                    Isa::Avx2 => {
                        if let Some(t) = crate::simd::Avx2Fma::detect() {
                            return x86::avx2::<$t, $l, I>(t, gradient, h, p, c, scratch, grad);
                        }
                    }
                    Isa::Portable => {}
                }
                #[cfg(not(target_arch = "x86_64"))]
                let _ = isa;
                chunk_sums::<$t, $l, I, _>(Portable, gradient, h, p, c, scratch, grad)
            }
        }
    };
}
impl_kernels!(f64, LANES);
impl_kernels!(f32, LANES_F32);

/// The raw sums of one chunk with the activation `act`: [`kernel::gradient_chunk`] when
/// `gradient`, else [`kernel::loss_chunk`] (which leaves `grad` alone).
#[inline(always)]
fn chunk_sums<T: Real, const L: usize, const I: usize, A: kernel::Activation<T, L>>(
    act: A,
    gradient: bool,
    h: usize,
    p: &[T],
    c: &Chunk<'_, T, I>,
    scratch: &mut Scratch<T, L>,
    grad: &mut [f64],
) -> f64 {
    if gradient {
        kernel::gradient_chunk::<T, L, I, A>(act, h, p, c, scratch, grad)
    } else {
        kernel::loss_chunk::<T, L, I, A>(act, h, p, c)
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    //! [`super::chunk_sums`] compiled once more with wider vector instructions enabled, each
    //! copy behind a safe function that takes the token proving those instructions exist.
    use super::chunk_sums;
    use super::kernel::{Activation, Chunk, Real, Scratch};
    use crate::simd::{Avx2Fma, Avx512};

    /// A safe function `$name` running [`chunk_sums`] compiled with `$features` and the
    /// activation of `$token`, whose existence proves those features.
    macro_rules! wide {
        ($(#[$doc:meta])* $name:ident, $token:ty, $features:literal) => {
            $(#[$doc])*
            pub fn $name<T: Real, const L: usize, const I: usize>(
                t: $token,
                gradient: bool,
                h: usize,
                p: &[T],
                c: &Chunk<'_, T, I>,
                s: &mut Scratch<T, L>,
                g: &mut [f64],
            ) -> f64
            where
                $token: Activation<T, L>,
            {
                #[target_feature(enable = $features)]
                unsafe fn run<T: Real, const L: usize, const I: usize>(
                    t: $token,
                    gradient: bool,
                    h: usize,
                    p: &[T],
                    c: &Chunk<'_, T, I>,
                    s: &mut Scratch<T, L>,
                    g: &mut [f64],
                ) -> f64
                where
                    $token: Activation<T, L>,
                {
                    chunk_sums::<T, L, I, _>(t, gradient, h, p, c, s, g)
                }
                // SAFETY: only feature detection makes the token, and it detects `$features`.
                unsafe { run::<T, L, I>(t, gradient, h, p, c, s, g) }
            }
        };
    }

    wide!(
        /// The sums compiled for AVX-512 (and AVX2 and FMA), with the AVX-512 activation.
        avx512,
        Avx512,
        "avx512f,avx512dq,avx2,fma"
    );
    wide!(
        /// The sums compiled for AVX2 and FMA, with the AVX2 activation.
        avx2,
        Avx2Fma,
        "avx2,fma"
    );
}

impl GradientEngine for CpuEngine {
    fn name(&self) -> String {
        let t = self.threads();
        let precision = match self.precision {
            Precision::F64 => String::new(),
            p => format!(" {}", p.name()),
        };
        format!(
            "cpu{precision} ({t} thread{}, {})",
            if t == 1 { "" } else { "s" },
            self.isa.name()
        )
    }

    fn add_samples(&mut self, samples: &Samples) -> Result<SamplesId, EngineError> {
        self.sets.push(match self.precision {
            Precision::F64 => Set::F64(Packed::new(samples)),
            Precision::F32 => Set::F32(Packed::new(samples)),
        });
        Ok(SamplesId(self.sets.len() - 1))
    }

    fn evaluate(&mut self, requests: &[Request<'_>]) -> Result<Vec<Evaluation>, EngineError> {
        validate_requests(requests, |id| self.sets.get(id.0).map(Set::inputs))?;
        Ok(match &self.pool {
            Some(pool) if pool.current_num_threads() == 1 => self.run_batch(requests, false),
            Some(pool) => pool.install(|| self.run_batch(requests, true)),
            None => self.run_batch(requests, true),
        })
    }
}
