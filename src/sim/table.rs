//! One-dimensional lookup tables: the LINTABLE of the paper's driver primitives (linear
//! interpolation, end values held), plus monotone cubic interpolation for smooth paths.

/// A table of `(x, y)` points with strictly increasing `x`.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    pts: Vec<(f64, f64)>,
}

impl Table {
    /// A table from points; `x` must be finite and strictly increasing, `y` finite, and there
    /// must be at least one point. The error says which point is wrong.
    pub fn new(pts: Vec<(f64, f64)>) -> Result<Table, String> {
        if pts.is_empty() {
            return Err("the table is empty; give at least one [x, y] point".into());
        }
        for (i, &(x, y)) in pts.iter().enumerate() {
            if !x.is_finite() || !y.is_finite() {
                return Err(format!("point {} ([{x}, {y}]) is not finite", i + 1));
            }
            if i > 0 && x <= pts[i - 1].0 {
                return Err(format!(
                    "point {} has x = {x}, not greater than the previous x = {}; x must increase",
                    i + 1,
                    pts[i - 1].0
                ));
            }
        }
        Ok(Table { pts })
    }

    /// A constant.
    pub fn constant(y: f64) -> Table {
        Table {
            pts: vec![(0.0, y)],
        }
    }

    /// The points.
    pub fn points(&self) -> &[(f64, f64)] {
        &self.pts
    }

    /// The largest x.
    pub fn x_max(&self) -> f64 {
        self.pts[self.pts.len() - 1].0
    }

    /// Multiplies every y by `f`.
    pub fn scale_y(&mut self, f: f64) {
        for p in &mut self.pts {
            p.1 *= f;
        }
    }

    #[inline]
    fn segment(&self, x: f64) -> Option<usize> {
        let p = &self.pts;
        if p.len() < 2 || x <= p[0].0 || x >= p[p.len() - 1].0 {
            return None;
        }
        // First index with p[i].0 > x, minus one.
        Some(p.partition_point(|q| q.0 <= x) - 1)
    }

    /// Linear interpolation; the first and last values are held outside the table.
    #[inline]
    pub fn value(&self, x: f64) -> f64 {
        let p = &self.pts;
        match self.segment(x) {
            Some(i) => {
                let (a, b) = (p[i], p[i + 1]);
                a.1 + (b.1 - a.1) * (x - a.0) / (b.0 - a.0)
            }
            None if x <= p[0].0 => p[0].1,
            None => p[p.len() - 1].1,
        }
    }

    /// Slope of the linear interpolation (zero outside the table).
    #[inline]
    pub fn slope(&self, x: f64) -> f64 {
        match self.segment(x) {
            Some(i) => {
                let (a, b) = (self.pts[i], self.pts[i + 1]);
                (b.1 - a.1) / (b.0 - a.0)
            }
            None => 0.0,
        }
    }

    /// Monotone cubic Hermite interpolation (Fritsch and Carlson 1980) with its first and
    /// second derivatives; constant outside the table.
    pub fn cubic(&self, x: f64) -> (f64, f64, f64) {
        let p = &self.pts;
        let Some(i) = self.segment(x) else {
            return (self.value(x), 0.0, 0.0);
        };
        let secant = |j: usize| (p[j + 1].1 - p[j].1) / (p[j + 1].0 - p[j].0);
        let tangent = |j: usize| -> f64 {
            if j == 0 || j == p.len() - 1 {
                return 0.0; // flat ends: the path joins straight lines smoothly
            }
            let (d0, d1) = (secant(j - 1), secant(j));
            if d0 * d1 <= 0.0 {
                0.0
            } else {
                let (h0, h1) = (p[j].0 - p[j - 1].0, p[j + 1].0 - p[j].0);
                let (w1, w2) = (2.0 * h1 + h0, h1 + 2.0 * h0);
                (w1 + w2) / (w1 / d0 + w2 / d1)
            }
        };
        let (x0, y0) = p[i];
        let (x1, y1) = p[i + 1];
        let h = x1 - x0;
        let (m0, m1) = (tangent(i), tangent(i + 1));
        let t = (x - x0) / h;
        let (t2, t3) = (t * t, t * t * t);
        let y = (2.0 * t3 - 3.0 * t2 + 1.0) * y0
            + (t3 - 2.0 * t2 + t) * h * m0
            + (-2.0 * t3 + 3.0 * t2) * y1
            + (t3 - t2) * h * m1;
        let dy = ((6.0 * t2 - 6.0 * t) * y0
            + (3.0 * t2 - 4.0 * t + 1.0) * h * m0
            + (-6.0 * t2 + 6.0 * t) * y1
            + (3.0 * t2 - 2.0 * t) * h * m1)
            / h;
        let ddy = ((12.0 * t - 6.0) * y0
            + (6.0 * t - 4.0) * h * m0
            + (-12.0 * t + 6.0) * y1
            + (6.0 * t - 2.0) * h * m1)
            / (h * h);
        (y, dy, ddy)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linear_interpolation_holds_the_ends() {
        let t = Table::new(vec![(0.0, 0.0), (2.0, 4.0), (3.0, 1.0)]).unwrap();
        assert_eq!(t.value(-1.0), 0.0);
        assert_eq!(t.value(1.0), 2.0);
        assert_eq!(t.value(2.5), 2.5);
        assert_eq!(t.value(10.0), 1.0);
        assert_eq!(t.slope(1.0), 2.0);
        assert_eq!(t.slope(2.5), -3.0);
        assert_eq!(Table::constant(3.0).value(100.0), 3.0);
    }

    #[test]
    fn bad_tables_are_refused_with_the_point() {
        assert!(Table::new(vec![]).is_err());
        let e = Table::new(vec![(0.0, 1.0), (0.0, 2.0)]).unwrap_err();
        assert!(e.contains("point 2"), "{e}");
        assert!(Table::new(vec![(0.0, f64::NAN)]).is_err());
    }

    #[test]
    fn cubic_is_monotone_and_its_derivatives_match_finite_differences() {
        let t = Table::new(vec![
            (0.0, 0.0),
            (1.0, 0.1),
            (2.0, 3.0),
            (4.0, 3.0),
            (5.0, -1.0),
        ])
        .unwrap();
        let h = 1e-6;
        let mut x = 0.01;
        while x < 4.99 {
            let (y, dy, ddy) = t.cubic(x);
            let (yp, dyp, _) = t.cubic(x + h);
            let (ym, dym, _) = t.cubic(x - h);
            assert!(((yp - ym) / (2.0 * h) - dy).abs() < 1e-5, "dy at {x}");
            assert!(((dyp - dym) / (2.0 * h) - ddy).abs() < 1e-3, "ddy at {x}");
            if (2.0..4.0).contains(&x) {
                assert!((y - 3.0).abs() < 1e-12, "flat between equal points");
            }
            x += 0.0371;
        }
        for &(x, y) in t.points() {
            assert!((t.cubic(x).0 - y).abs() < 1e-12);
        }
    }
}
