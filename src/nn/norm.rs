//! Normalisation of inputs and output to `[-1, 1]`, MATLAB's `mapminmax` convention
//! (Neural Network Toolbox, `mapminmax` with `ymin = -1`, `ymax = 1`):
//!
//! ```text
//! u = (ymax - ymin) (v - xmin) / (xmax - xmin) + ymin = 2 (v - xmin) / (xmax - xmin) - 1
//! ```
//!
//! fitted on the training data and stored with the model, so that a saved network is applied
//! to raw values. A constant column (`xmin == xmax`) would divide by zero: it gets a gain of 1
//! and its constant maps to the middle of the range, 0 (any other value `v` maps to
//! `v - xmin`), so the network sees a harmless constant input.

use serde::{Deserialize, Serialize};

/// Data that cannot be normalised.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NormError {
    /// No values to fit.
    #[error("cannot fit a normalisation to {what}: it has no values")]
    Empty {
        /// The column.
        what: String,
    },
    /// A NaN or infinite value.
    #[error(
        "cannot fit a normalisation to {what}: value {index} is {value}; drop or fix that row"
    )]
    NonFinite {
        /// The column.
        what: String,
        /// Position of the value in the column.
        index: usize,
        /// The value.
        value: f64,
    },
    /// A range with `min > max` or non-finite bounds (from a damaged model file).
    #[error("normalisation range [{min}, {max}] of {what} is not a finite range with min <= max")]
    BadRange {
        /// The column.
        what: String,
        /// Stored minimum.
        min: f64,
        /// Stored maximum.
        max: f64,
    },
    /// Inputs whose count does not match.
    #[error("the normalisation has {expected} inputs, the data has {got}")]
    Width {
        /// Inputs of the normalisation.
        expected: usize,
        /// Inputs found (or values left over).
        got: usize,
    },
}

/// The range of one column and the affine map that takes it to `[-1, 1]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MinMax {
    /// Smallest value of the column in the fitting data.
    pub min: f64,
    /// Largest value of the column in the fitting data.
    pub max: f64,
}

impl MinMax {
    /// The range of `values`; `what` names the column in errors.
    pub fn fit(values: impl IntoIterator<Item = f64>, what: &str) -> Result<Self, NormError> {
        let mut min = f64::INFINITY;
        let mut max = f64::NEG_INFINITY;
        let mut count = 0usize;
        for (index, value) in values.into_iter().enumerate() {
            if !value.is_finite() {
                return Err(NormError::NonFinite {
                    what: what.to_string(),
                    index,
                    value,
                });
            }
            min = min.min(value);
            max = max.max(value);
            count += 1;
        }
        if count == 0 {
            return Err(NormError::Empty {
                what: what.to_string(),
            });
        }
        Ok(Self { min, max })
    }

    /// Checks a range read from a file; `what` names it in errors.
    pub fn validate(&self, what: &str) -> Result<(), NormError> {
        if !(self.min.is_finite() && self.max.is_finite() && self.min <= self.max) {
            return Err(NormError::BadRange {
                what: what.to_string(),
                min: self.min,
                max: self.max,
            });
        }
        Ok(())
    }

    /// Whether the column was constant (the guarded case).
    pub fn is_constant(&self) -> bool {
        self.max - self.min <= 0.0
    }

    /// `du/dv`: `2 / (max - min)`, or 1 for a constant column.
    pub fn gain(&self) -> f64 {
        let range = self.max - self.min;
        if range > 0.0 {
            2.0 / range
        } else {
            1.0
        }
    }

    /// The value `u` in `[-1, 1]` (for data inside the fitted range) of a raw value `v`.
    pub fn apply(&self, v: f64) -> f64 {
        if self.is_constant() {
            v - self.min
        } else {
            (v - self.min) * self.gain() - 1.0
        }
    }

    /// The raw value of a normalised value `u` (inverse of [`apply`](Self::apply)).
    pub fn reverse(&self, u: f64) -> f64 {
        if self.is_constant() {
            u + self.min
        } else {
            (u + 1.0) / self.gain() + self.min
        }
    }
}

/// The normalisation of a network's inputs and output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Normalization {
    /// One range per input, in input order.
    pub inputs: Vec<MinMax>,
    /// The output's range.
    pub output: MinMax,
}

impl Normalization {
    /// Fits the ranges of sample-major inputs `x` (`inputs` values per sample) and targets `y`.
    pub fn fit(inputs: usize, x: &[f64], y: &[f64]) -> Result<Self, NormError> {
        if inputs == 0 || x.len() != inputs * y.len() {
            return Err(NormError::Width {
                expected: inputs,
                got: x.len().checked_div(y.len()).unwrap_or(0),
            });
        }
        let ranges = (0..inputs)
            .map(|i| {
                MinMax::fit(
                    x.iter().skip(i).step_by(inputs).copied(),
                    &format!("input {i}"),
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            inputs: ranges,
            output: MinMax::fit(y.iter().copied(), "the output")?,
        })
    }

    /// Normalised copy of sample-major raw inputs.
    pub fn apply_inputs(&self, x: &[f64]) -> Result<Vec<f64>, NormError> {
        let ni = self.inputs.len();
        if ni == 0 || !x.len().is_multiple_of(ni) {
            return Err(NormError::Width {
                expected: ni,
                got: x.len() % ni.max(1),
            });
        }
        Ok(x.chunks_exact(ni)
            .flat_map(|row| row.iter().zip(&self.inputs).map(|(&v, m)| m.apply(v)))
            .collect())
    }

    /// Normalised copy of raw targets.
    pub fn apply_output(&self, y: &[f64]) -> Vec<f64> {
        y.iter().map(|&v| self.output.apply(v)).collect()
    }

    /// Raw outputs from normalised network outputs.
    pub fn reverse_output(&self, u: &[f64]) -> Vec<f64> {
        u.iter().map(|&v| self.output.reverse(v)).collect()
    }

    /// Factor from a mean squared error on normalised outputs to one in the output's unit
    /// squared: `1 / gain^2`.
    pub fn mse_scale(&self) -> f64 {
        1.0 / self.output.gain().powi(2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maps_the_range_onto_minus_one_one_and_back() {
        let m = MinMax::fit([3.0, -1.0, 7.0, 2.0], "c").unwrap();
        assert_eq!((m.min, m.max), (-1.0, 7.0));
        assert_eq!(m.apply(-1.0), -1.0);
        assert_eq!(m.apply(7.0), 1.0);
        assert_eq!(m.apply(3.0), 0.0);
        for v in [-1.0, 0.3, 2.0, 6.9, 12.0] {
            assert!((m.reverse(m.apply(v)) - v).abs() < 1e-14);
        }
    }

    #[test]
    fn constant_columns_map_to_zero_without_dividing_by_zero() {
        let m = MinMax::fit([4.0; 5], "c").unwrap();
        assert!(m.is_constant());
        assert_eq!(m.apply(4.0), 0.0);
        assert_eq!(m.reverse(0.0), 4.0);
        assert!(m.apply(5.0).is_finite());
    }

    #[test]
    fn bad_data_is_refused_with_its_position() {
        assert!(matches!(MinMax::fit([], "c"), Err(NormError::Empty { .. })));
        let e = MinMax::fit([1.0, f64::NAN], "ax").unwrap_err();
        assert!(
            matches!(&e, NormError::NonFinite { what, index: 1, value } if what == "ax" && value.is_nan())
        );
        assert!(e.to_string().contains("value 1 is NaN"), "{e}");
        assert!(MinMax { min: 2.0, max: 1.0 }.validate("x").is_err());
        assert!(MinMax {
            min: f64::NAN,
            max: 1.0
        }
        .validate("x")
        .is_err());
    }

    #[test]
    fn fits_every_input_column_and_the_output() {
        let x = [0.0, 10.0, 1.0, 20.0, 2.0, 30.0];
        let y = [5.0, 6.0, 7.0];
        let n = Normalization::fit(2, &x, &y).unwrap();
        assert_eq!(
            n.inputs[1],
            MinMax {
                min: 10.0,
                max: 30.0
            }
        );
        assert_eq!(
            n.apply_inputs(&x).unwrap(),
            vec![-1.0, -1.0, 0.0, 0.0, 1.0, 1.0]
        );
        assert_eq!(n.apply_output(&y), vec![-1.0, 0.0, 1.0]);
        assert_eq!(n.reverse_output(&[-1.0, 1.0]), vec![5.0, 7.0]);
        assert_eq!(n.mse_scale(), 1.0);
        assert!(Normalization::fit(2, &x[..5], &y).is_err());
    }
}
