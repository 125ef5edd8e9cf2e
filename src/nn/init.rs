//! Seeded initial weights.
//!
//! - [`nguyen_widrow`]: Nguyen and Widrow, "Improving the learning speed of 2-layer neural
//!   networks by choosing initial values of the adaptive weights", IJCNN 1990, in the form of
//!   MATLAB's `initnw` (the paper's toolbox): for inputs normalised to `[-1, 1]` each hidden
//!   unit gets a random direction of length `0.7 H^(1/I)`, scaled to tansig's active input range
//!   `[-2, 2]`, and biases spread evenly over `[-m, m]` so the units' active regions tile the
//!   input box; the linear output layer gets uniform `[-1, 1]` weights (`initnw` falls back to
//!   `rands` for purelin layers).
//! - [`uniform`]: every parameter uniform in `[-scale, scale]`.

use super::layout::Layout;
use crate::rng::Rng;

/// How initial weights are drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Init {
    /// Nguyen-Widrow for the hidden layer, uniform `[-1, 1]` for the output layer.
    NguyenWidrow,
    /// Every parameter uniform in `[-scale, scale]`.
    Uniform {
        /// Half-width of the interval.
        scale: f64,
    },
}

impl Init {
    /// Draws a parameter vector for `layout` from `rng`.
    pub fn draw(&self, layout: &Layout, rng: &mut Rng) -> Vec<f64> {
        match *self {
            Init::NguyenWidrow => nguyen_widrow(layout, rng),
            Init::Uniform { scale } => uniform(layout, rng, scale),
        }
    }
}

/// Nguyen-Widrow initial parameters for inputs in `[-1, 1]` (see the module docs).
pub fn nguyen_widrow(layout: &Layout, rng: &mut Rng) -> Vec<f64> {
    let (ni, nh) = (layout.inputs, layout.hidden);
    let mut p = vec![0.0; layout.len()];
    // initnw: wMag = 0.7 S^(1/R), times 2 for tansig's active range [-2, 2].
    let magnitude = 0.7 * (nh as f64).powf(1.0 / ni as f64);
    let active = 2.0;
    for h in 0..nh {
        // A random direction: uniform [-1, 1] components, normalised (redrawn if degenerate).
        let mut dir = vec![0.0; ni];
        let norm = loop {
            for d in dir.iter_mut() {
                *d = rng.uniform(-1.0, 1.0);
            }
            let norm = dir.iter().map(|d| d * d).sum::<f64>().sqrt();
            if norm > 1e-6 {
                break norm;
            }
        };
        for (i, d) in dir.iter().enumerate() {
            p[layout.w1_at(h, i)] = active * magnitude * d / norm;
        }
        // Biases: wMag * linspace(-1, 1, H) .* sign(w(:, 1)), 0 for a single unit.
        let spread = if nh == 1 {
            0.0
        } else {
            -1.0 + 2.0 * h as f64 / (nh - 1) as f64
        };
        let sign = if dir[0] < 0.0 { -1.0 } else { 1.0 };
        p[layout.b1() + h] = active * magnitude * spread * sign;
    }
    for h in 0..nh {
        p[layout.w2() + h] = rng.uniform(-1.0, 1.0);
    }
    p[layout.b2()] = rng.uniform(-1.0, 1.0);
    // A cascade's direct weights: uniform [-1, 1] as the output layer's (`rands`, as
    // cascadeforwardnet's purelin input-to-output weights), drawn last so that a plain
    // network's draw is unchanged.
    for i in 0..layout.skips() {
        p[layout.skip() + i] = rng.uniform(-1.0, 1.0);
    }
    p
}

/// Every parameter uniform in `[-scale, scale]`.
pub fn uniform(layout: &Layout, rng: &mut Rng, scale: f64) -> Vec<f64> {
    (0..layout.len())
        .map(|_| rng.uniform(-scale, scale))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nguyen_widrow_rows_have_the_prescribed_length_and_biases_tile_the_range() {
        for (ni, nh) in [(1, 1), (2, 19), (3, 53), (8, 7)] {
            let l = Layout::new(ni, nh).unwrap();
            let p = nguyen_widrow(&l, &mut Rng::seed_from_u64(3));
            let m = 2.0 * 0.7 * (nh as f64).powf(1.0 / ni as f64);
            for h in 0..nh {
                let len = (0..ni)
                    .map(|i| p[l.w1_at(h, i)].powi(2))
                    .sum::<f64>()
                    .sqrt();
                assert!((len - m).abs() < 1e-12 * m, "row {h}: {len} vs {m}");
                let b = p[l.b1() + h].abs();
                let expected = if nh == 1 {
                    0.0
                } else {
                    m * (-1.0 + 2.0 * h as f64 / (nh - 1) as f64).abs()
                };
                assert!((b - expected).abs() < 1e-12 * m.max(1.0));
            }
            assert!(p[l.w2()..].iter().all(|v| (-1.0..1.0).contains(v)));
        }
    }

    #[test]
    fn draws_are_seeded() {
        let l = Layout::new(2, 10).unwrap();
        for init in [Init::NguyenWidrow, Init::Uniform { scale: 0.5 }] {
            let a = init.draw(&l, &mut Rng::seed_from_u64(1));
            let b = init.draw(&l, &mut Rng::seed_from_u64(1));
            let c = init.draw(&l, &mut Rng::seed_from_u64(2));
            assert_eq!(a, b);
            assert_ne!(a, c);
            assert_eq!(a.len(), l.len());
        }
        let u = uniform(&l, &mut Rng::seed_from_u64(4), 0.5);
        assert!(u.iter().all(|v| v.abs() <= 0.5));
    }
}
