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
//!
//! Every engine (CPU, GPU shaders), the optimiser and the model files use this layout; the
//! GPU engine passes [`Layout`]'s offsets to its kernels instead of repeating them.

use serde::{Deserialize, Serialize};

/// Largest number of inputs a network may have.
pub const MAX_INPUTS: usize = 8;
/// Largest number of hidden units a network may have.
pub const MAX_HIDDEN: usize = 1024;

/// Shape of a one-hidden-layer network, and the offsets of its parameter blocks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Layout {
    /// Number of inputs `I`.
    pub inputs: usize,
    /// Number of hidden units `H`.
    pub hidden: usize,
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
    /// A validated layout.
    pub fn new(inputs: usize, hidden: usize) -> Result<Self, LayoutError> {
        if inputs == 0 || inputs > MAX_INPUTS {
            return Err(LayoutError::Inputs(inputs));
        }
        if hidden == 0 || hidden > MAX_HIDDEN {
            return Err(LayoutError::Hidden(hidden));
        }
        Ok(Self { inputs, hidden })
    }

    /// Total number of parameters `P = H (I + 2) + 1`.
    pub const fn len(&self) -> usize {
        self.hidden * (self.inputs + 2) + 1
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
    /// `4HI + 9H`, 5-7 % less on the peers' cases.
    pub const fn flops_per_sample_gradient(&self) -> usize {
        4 * self.hidden * self.inputs + 10 * self.hidden + 5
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
            }
        }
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
