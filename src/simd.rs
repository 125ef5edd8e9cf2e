//! Run-time CPU feature detection, written once, and tokens that prove it.
//!
//! vestim's hot loops (the CPU engine's kernels, batched inference, the simulator's step) each
//! have a portable copy and copies compiled for wider vector instructions. A copy compiled for
//! AVX2 or AVX-512 must only run on a processor that has those instructions, so the choice is
//! made here, once per process ([`detected`]), and a wide copy is reached only through a token:
//! [`Avx2Fma`] and [`Avx512`] values exist only when [`Avx2Fma::detect`] or [`Avx512::detect`]
//! found the features. Safe code that holds no token cannot call a wide kernel, so an unsound
//! call is impossible from safe code.

use std::sync::OnceLock;

/// The wide instruction sets this processor offers, as detected at run time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Features {
    /// AVX2 and FMA (four f64 lanes per register and fused multiply-add).
    pub avx2_fma: bool,
    /// AVX-512F and AVX-512DQ (eight f64 lanes, `vrcp14pd`, `vscalefpd`), on a processor that
    /// also has AVX2 and FMA (every AVX-512 processor does; the kernels' AVX-512 copies use
    /// AVX2 code for f32).
    pub avx512: bool,
}

/// The features of this processor, detected on the first call and cached.
pub fn detected() -> Features {
    static FEATURES: OnceLock<Features> = OnceLock::new();
    *FEATURES.get_or_init(detect_now)
}

#[cfg(target_arch = "x86_64")]
fn detect_now() -> Features {
    Features {
        avx2_fma: std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma"),
        avx512: std::is_x86_feature_detected!("avx512f")
            && std::is_x86_feature_detected!("avx512dq")
            && std::is_x86_feature_detected!("avx2")
            && std::is_x86_feature_detected!("fma"),
    }
}

#[cfg(not(target_arch = "x86_64"))]
fn detect_now() -> Features {
    Features::default()
}

/// Proof that this processor runs AVX2 and FMA instructions; only [`Avx2Fma::detect`] makes one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Avx2Fma {
    _detected: (),
}

impl Avx2Fma {
    /// A token if the processor has AVX2 and FMA.
    pub fn detect() -> Option<Self> {
        detected().avx2_fma.then_some(Self { _detected: () })
    }
}

/// Proof that this processor runs AVX-512F and AVX-512DQ instructions, and AVX2 and FMA; only
/// [`Avx512::detect`] makes one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Avx512 {
    _detected: (),
}

impl Avx512 {
    /// A token if the processor has AVX-512F and AVX-512DQ (and AVX2 and FMA).
    pub fn detect() -> Option<Self> {
        detected().avx512.then_some(Self { _detected: () })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_exist_exactly_when_the_features_do() {
        let f = detected();
        assert_eq!(Avx2Fma::detect().is_some(), f.avx2_fma);
        assert_eq!(Avx512::detect().is_some(), f.avx512);
        assert_eq!(detected(), f, "detection is cached and stable");
        #[cfg(target_arch = "x86_64")]
        assert_eq!(
            f.avx2_fma,
            std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
        );
    }
}
