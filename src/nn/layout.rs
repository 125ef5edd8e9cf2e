//! The one definition of a network's flat parameter vector.
//!
//! A one-hidden-layer perceptron with `I` inputs, `H` tanh hidden units and one linear output
//!
//! ```text
//! y = b2 + sum_h w2[h] * tanh(b1[h] + sum_i W1[h, i] * x[i])
//! ```
//!
//! stores its `P = H * (I + 2) + 1` parameters in one contiguous vector, in this order:
//!
//! | block | length | index of element                |
//! |-------|--------|---------------------------------|
//! | `W1`  | `H*I`  | `w1(h, i) = h * I + i` (row-major, one row per hidden unit) |
//! | `b1`  | `H`    | `b1(h) = H*I + h`               |
//! | `w2`  | `H`    | `w2(h) = H*I + H + h`           |
//! | `b2`  | `1`    | `b2 = H*I + 2H`                 |
//! | `wl`  | `I` (cascade only) | `wl(i) = H*I + 2H + 1 + i` |
//!
//! A **cascade** network ([`Arch::Cascade`], MATLAB's `cascadeforwardnet` with one hidden
//! layer) adds direct linear connections from the inputs to the output,
//!
//! ```text
//! y = b2 + sum_i wl[i] * x[i] + sum_h w2[h] * tanh(b1[h] + sum_i W1[h, i] * x[i])
//! ```
//!
//! trained jointly with the hidden layer; its `I` extra weights follow `b2`, so every offset of
//! the plain network is the same in both. Outside the training data the hidden units saturate
//! and a plain network's estimate goes flat; a cascade's continues along the plane `b2 + wl x`
//! plus the saturated units' constants.
//!
//! Every engine (CPU, GPU shaders), the optimiser and the model files use this layout; the
//! GPU engine passes [`Layout`]'s offsets to its kernels instead of repeating them.

use serde::{Deserialize, Serialize};

/// Largest number of inputs a network may have.
pub const MAX_INPUTS: usize = 8;
/// Largest number of hidden units a network may have.
pub const MAX_HIDDEN: usize = 1024;

/// Which connections a network has (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Arch {
    /// The paper's network: inputs -> tanh hidden layer -> linear output.
    #[default]
    Mlp,
    /// The same plus direct linear connections from the inputs to the output.
    Cascade,
}

impl Arch {
    /// Every architecture, in the order the CLI lists them.
    pub const ALL: [Arch; 2] = [Arch::Mlp, Arch::Cascade];

    /// Lower-case name ("mlp", "cascade").
    pub fn name(self) -> &'static str {
        match self {
            Arch::Mlp => "mlp",
            Arch::Cascade => "cascade",
        }
    }

    /// The architecture named `name` (as [`Arch::name`] writes it).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|a| a.name() == name)
    }

    /// Whether this is the plain network (for serde's `skip_serializing_if`).
    pub fn is_mlp(&self) -> bool {
        *self == Arch::Mlp
    }
}

impl std::fmt::Display for Arch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Shape of a one-hidden-layer network, and the offsets of its parameter blocks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Layout {
    /// Number of inputs `I`.
    pub inputs: usize,
    /// Number of hidden units `H`.
    pub hidden: usize,
    /// Plain or cascade (absent in files written before cascades existed: plain).
    #[serde(default, skip_serializing_if = "Arch::is_mlp")]
    pub arch: Arch,
}

/// A shape that no network may have.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LayoutError {
    /// Inputs outside `1..=MAX_INPUTS`.
    #[error("a network needs 1 to {MAX_INPUTS} inputs, got {0}")]
    Inputs(usize),
    /// Hidden units outside `1..=MAX_HIDDEN`.
    #[error("a network needs 1 to {MAX_HIDDEN} hidden units, got {0}")]
    Hidden(usize),
}

impl Layout {
    /// A validated layout of the plain network ([`Arch::Mlp`]).
    pub fn new(inputs: usize, hidden: usize) -> Result<Self, LayoutError> {
        Self::with_arch(inputs, hidden, Arch::Mlp)
    }

    /// A validated layout of either architecture.
    pub fn with_arch(inputs: usize, hidden: usize, arch: Arch) -> Result<Self, LayoutError> {
        if inputs == 0 || inputs > MAX_INPUTS {
            return Err(LayoutError::Inputs(inputs));
        }
        if hidden == 0 || hidden > MAX_HIDDEN {
            return Err(LayoutError::Hidden(hidden));
        }
        Ok(Self {
            inputs,
            hidden,
            arch,
        })
    }

    /// Total number of parameters: `P = H (I + 2) + 1`, plus `I` for a cascade.
    pub const fn len(&self) -> usize {
        self.hidden * (self.inputs + 2) + 1 + self.skips()
    }

    /// Number of direct input-to-output weights: `I` for a cascade, 0 for the plain network.
    pub const fn skips(&self) -> usize {
        match self.arch {
            Arch::Mlp => 0,
            Arch::Cascade => self.inputs,
        }
    }

    /// Offset of the direct input-to-output weights `wl` (a cascade's; for a plain network
    /// it is `len()`, an empty block).
    pub const fn skip(&self) -> usize {
        self.hidden * self.inputs + 2 * self.hidden + 1
    }

    /// Never true: a network has at least one parameter (kept for clippy's `len` convention).
    pub const fn is_empty(&self) -> bool {
        false
    }

    /// Offset of the first-layer weight matrix `W1` (always 0).
    pub const fn w1(&self) -> usize {
        0
    }

    /// Index of `W1[h, i]`.
    pub const fn w1_at(&self, h: usize, i: usize) -> usize {
        h * self.inputs + i
    }

    /// Offset of the hidden biases `b1`.
    pub const fn b1(&self) -> usize {
        self.hidden * self.inputs
    }

    /// Offset of the output weights `w2`.
    pub const fn w2(&self) -> usize {
        self.hidden * self.inputs + self.hidden
    }

    /// Index of the output bias `b2`.
    pub const fn b2(&self) -> usize {
        self.hidden * self.inputs + 2 * self.hidden
    }

    /// Floating-point operations of one sample's loss and gradient, the figure used for GFLOP/s:
    /// the peers' count (`shared/peers/common.py`, `flops_per_sample`), so that GFLOP/s compare
    /// with theirs: `4HI + 9H + 5` adds and multiplies plus `H` tanh counted as one flop each,
    /// `4HI + 10H + 5` in all. Forward `2HI + 2H + 3 + H` (first layer, output layer, residual,
    /// square and sum, tanh), backward `2HI + 7H + 2` (output weights and bias, `dz` of each
    /// unit, first layer and its biases, the residual's scale). Until issue 19 vestim counted
    /// `4HI + 9H`, 5-7 % less on the peers' cases. A cascade adds `4I`: `2I` for the direct
    /// terms of the output and `2I` for their gradient.
    pub const fn flops_per_sample_gradient(&self) -> usize {
        4 * self.hidden * self.inputs + 10 * self.hidden + 5 + 4 * self.skips()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_tile_the_vector_without_gaps() {
        for inputs in 1..=MAX_INPUTS {
            for hidden in [1, 2, 19, 60, 256] {
                let l = Layout::new(inputs, hidden).unwrap();
                assert_eq!(l.w1(), 0);
                assert_eq!(l.w1_at(hidden - 1, inputs - 1) + 1, l.b1());
                assert_eq!(l.b1() + hidden, l.w2());
                assert_eq!(l.w2() + hidden, l.b2());
                assert_eq!(l.b2() + 1, l.len());
                let c = Layout::with_arch(inputs, hidden, Arch::Cascade).unwrap();
                assert_eq!(
                    (c.w1(), c.b1(), c.w2(), c.b2()),
                    (l.w1(), l.b1(), l.w2(), l.b2())
                );
                assert_eq!(c.skip(), c.b2() + 1);
                assert_eq!(c.skip() + inputs, c.len());
                assert_eq!(c.len(), l.len() + inputs);
            }
        }
    }

    #[test]
    fn arch_names_round_trip_and_old_files_read_as_plain() {
        for a in Arch::ALL {
            assert_eq!(Arch::from_name(a.name()), Some(a));
        }
        assert_eq!(Arch::from_name("rnn"), None);
        let old: Layout = serde_json::from_str(r#"{"inputs": 2, "hidden": 3}"#).unwrap();
        assert_eq!(old, Layout::new(2, 3).unwrap());
        let plain = serde_json::to_string(&Layout::new(2, 3).unwrap()).unwrap();
        assert_eq!(plain, r#"{"inputs":2,"hidden":3}"#);
        let c = Layout::with_arch(2, 3, Arch::Cascade).unwrap();
        let back: Layout = serde_json::from_str(&serde_json::to_string(&c).unwrap()).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn flop_count_is_the_peers() {
        // shared/peers/common.py, flops_per_sample: 347 for I=2, H=19; 1171 for I=3, H=53.
        assert_eq!(Layout::new(2, 19).unwrap().flops_per_sample_gradient(), 347);
        assert_eq!(
            Layout::new(3, 53).unwrap().flops_per_sample_gradient(),
            1171
        );
        assert_eq!(Layout::new(2, 1).unwrap().flops_per_sample_gradient(), 23);
        let c = Layout::with_arch(2, 19, Arch::Cascade).unwrap();
        assert_eq!(c.flops_per_sample_gradient(), 347 + 8);
    }

    #[test]
    fn impossible_shapes_are_refused() {
        assert_eq!(Layout::new(0, 3), Err(LayoutError::Inputs(0)));
        assert_eq!(
            Layout::new(MAX_INPUTS + 1, 3),
            Err(LayoutError::Inputs(MAX_INPUTS + 1))
        );
        assert_eq!(Layout::new(2, 0), Err(LayoutError::Hidden(0)));
    }
}
