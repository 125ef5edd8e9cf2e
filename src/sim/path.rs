//! Reference paths for the path-following driver: a centre line sampled every 0.25 m with
//! arc length, heading and curvature, built from a few generators (straight, sinusoidal
//! slalom, ISO 3888-1 double lane change, circle, interpolated offsets).
//!
//! Paths that are a function `y(x)` are sampled in `x` with their analytic first and second
//! derivatives: heading `atan(y')`, curvature `y'' / (1 + y'^2)^(3/2)`. Beyond its last point
//! a path continues straight along its final heading.

use super::table::Table;
use crate::vehicle::fastmath;

/// Spacing of the sampled centre line \[m\].
pub const PATH_STEP: f64 = 0.25;

/// One sample of a centre line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathPoint {
    /// Arc length from the start \[m\].
    pub s: f64,
    /// Ground-frame position \[m\].
    pub x: f64,
    /// Ground-frame position \[m\].
    pub y: f64,
    /// Heading of the tangent \[rad\].
    pub heading: f64,
    /// Signed curvature, positive turning left \[1/m\].
    pub curvature: f64,
}

/// A sampled centre line.
#[derive(Debug, Clone, PartialEq)]
pub struct Path {
    points: Vec<PathPoint>,
}

/// One lane section of a lane-change course: the car must stay between its boundaries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lane {
    /// Start of the section along x \[m\].
    pub x_start: f64,
    /// End of the section along x \[m\].
    pub x_end: f64,
    /// Lateral position of the lane's centre line \[m\].
    pub y_centre: f64,
    /// Lane width between the cones \[m\].
    pub width: f64,
}

/// How the 3.5 m lateral offset of ISO 3888-1 is read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OffsetReading {
    /// The offset is between the same-side boundaries (right-hand cones) of sections 1 and 3,
    /// so the centre lines are `3.5 + (w3 - w1) / 2` apart (vestim's default reading).
    Edges,
    /// The offset is between the centre lines.
    Centres,
}

/// The ISO 3888-1 double lane change (section lengths 15/30/25/25/15 m, lane widths
/// 1.1 W + 0.25, 1.2 W + 0.25, 1.3 W + 0.25 for a vehicle width W, offset 3.5 m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Iso3888 {
    /// x where section 1 begins \[m\].
    pub start: f64,
    /// Vehicle width W \[m\].
    pub vehicle_width: f64,
    /// Lateral offset \[m\] (3.5 in the standard).
    pub offset: f64,
    /// How `offset` is measured.
    pub reading: OffsetReading,
    /// Length of each centre-line transition (quintic smootherstep) \[m\]; the transitions are
    /// centred on the 30 m and 25 m transition sections and reach into the lanes.
    pub transition: f64,
}

impl Iso3888 {
    /// The three lanes the car must stay inside.
    pub fn lanes(&self) -> [Lane; 3] {
        let w = self.vehicle_width;
        let (w1, w3, w5) = (1.1 * w + 0.25, 1.2 * w + 0.25, 1.3 * w + 0.25);
        let y3 = self.lane_offset();
        let x0 = self.start;
        [
            Lane {
                x_start: x0,
                x_end: x0 + 15.0,
                y_centre: 0.0,
                width: w1,
            },
            Lane {
                x_start: x0 + 45.0,
                x_end: x0 + 70.0,
                y_centre: y3,
                width: w3,
            },
            Lane {
                x_start: x0 + 95.0,
                x_end: x0 + 110.0,
                y_centre: 0.0,
                width: w5,
            },
        ]
    }

    /// Lateral distance between the centre lines of sections 1 and 3 \[m\].
    pub fn lane_offset(&self) -> f64 {
        let w = self.vehicle_width;
        match self.reading {
            OffsetReading::Edges => self.offset + 0.5 * ((1.2 * w + 0.25) - (1.1 * w + 0.25)),
            OffsetReading::Centres => self.offset,
        }
    }

    /// The centre line `y(x)` with its first two derivatives.
    fn eval(&self, x: f64) -> (f64, f64, f64) {
        let y3 = self.lane_offset();
        let l = self.transition;
        let c1 = self.start + 30.0;
        let c2 = self.start + 82.5;
        let (a, da, dda) = smootherstep((x - (c1 - 0.5 * l)) / l);
        let (b, db, ddb) = smootherstep((x - (c2 - 0.5 * l)) / l);
        (y3 * (a - b), y3 * (da - db) / l, y3 * (dda - ddb) / (l * l))
    }
}

/// The quintic `10 u^3 - 15 u^4 + 6 u^5` clamped to [0, 1], with its derivatives: zero slope
/// and curvature at both ends.
fn smootherstep(u: f64) -> (f64, f64, f64) {
    if u <= 0.0 {
        (0.0, 0.0, 0.0)
    } else if u >= 1.0 {
        (1.0, 0.0, 0.0)
    } else {
        let u2 = u * u;
        (
            u2 * u * (10.0 - 15.0 * u + 6.0 * u2),
            30.0 * u2 * (1.0 - 2.0 * u + u2),
            60.0 * u * (1.0 - 3.0 * u + 2.0 * u2),
        )
    }
}

impl Path {
    /// A straight line from the origin along +x.
    pub fn straight(length: f64) -> Path {
        Path::from_function(0.0, length.max(PATH_STEP), |_| (0.0, 0.0, 0.0))
    }

    /// A sinusoidal slalom course `y = A(x) sin(2 pi (x - start) / wavelength)` for
    /// `start <= x <= start + length`, straight before and after; `amplitude` is a table of
    /// A \[m\] against `x - start` \[m\] (a constant is a one-point table).
    pub fn sine(start: f64, length: f64, wavelength: f64, amplitude: &Table) -> Path {
        let k = 2.0 * std::f64::consts::PI / wavelength;
        let end = start + length;
        Path::from_function(0.0, end + 300.0, move |x| {
            if x <= start || x >= end {
                return (0.0, 0.0, 0.0);
            }
            let u = x - start;
            let a = amplitude.value(u);
            let da = amplitude.slope(u);
            let (sn, cs) = (k * u).sin_cos();
            (
                a * sn,
                da * sn + a * k * cs,
                2.0 * da * k * cs - a * k * k * sn,
            )
        })
    }

    /// The ISO 3888-1 course, with `before` metres of straight ahead of section 1 and 300 m
    /// after the last lane.
    pub fn iso3888_1(course: &Iso3888) -> Path {
        let c = *course;
        Path::from_function(0.0, c.start + 110.0 + 300.0, move |x| c.eval(x))
    }

    /// A circle of `radius` starting at the origin heading +x, turning left (`left`) or right,
    /// `turns` times around.
    pub fn circle(radius: f64, left: bool, turns: f64) -> Path {
        let sign = if left { 1.0 } else { -1.0 };
        let length = 2.0 * std::f64::consts::PI * radius * turns;
        let n = (length / PATH_STEP).ceil() as usize + 1;
        // Sine and cosine by angle addition: the angle of sample `BLOCK b + j` is the block's
        // angle plus `j` steps, both from the C library's `sin_cos` (one call per block and
        // one per step in a block, not one per sample: a long circle has tens of thousands of
        // samples), combined with a few ulp of rounding.
        const BLOCK: usize = 64;
        let dth = PATH_STEP / radius;
        let within: Vec<(f64, f64)> = (0..BLOCK).map(|j| (j as f64 * dth).sin_cos()).collect();
        let mut points = Vec::with_capacity(n);
        for b in 0..n.div_ceil(BLOCK) {
            let (sb, cb) = ((b * BLOCK) as f64 * dth).sin_cos();
            for (j, &(sj, cj)) in within.iter().enumerate().take(n - b * BLOCK) {
                let s = (b * BLOCK + j) as f64 * PATH_STEP;
                let (sn, cs) = (sb * cj + cb * sj, cb * cj - sb * sj);
                points.push(PathPoint {
                    s,
                    x: radius * sn,
                    y: sign * radius * (1.0 - cs),
                    heading: sign * (s / radius),
                    curvature: sign / radius,
                });
            }
        }
        Path { points }
    }

    /// A smooth path through lateral offsets `y` at positions `x` (monotone cubic Hermite
    /// interpolation, Fritsch and Carlson 1980), straight beyond the last point.
    pub fn offsets(points: &Table) -> Path {
        let end = points.x_max();
        let t = points.clone();
        Path::from_function(0.0, end + 300.0, move |x| t.cubic(x))
    }

    /// Samples `y(x) = f(x).0` (with `f(x).1 = y'`, `f(x).2 = y''`) from `x0` to `x1` at
    /// equal arc-length steps (arc length integrated on a grid 32 times finer, samples
    /// interpolated between grid points).
    fn from_function<F: Fn(f64) -> (f64, f64, f64)>(x0: f64, x1: f64, f: F) -> Path {
        let fine = PATH_STEP / 32.0;
        let n = ((x1 - x0) / fine).ceil() as usize + 1;
        let sample = |x: f64, s: f64| {
            let (y, dy, ddy) = f(x);
            let q = 1.0 + dy * dy;
            PathPoint {
                s,
                x,
                y,
                heading: dy.atan(),
                curvature: ddy / (q * q.sqrt()),
            }
        };
        let mut prev = sample(x0, 0.0);
        let mut points = Vec::with_capacity(n / 32 + 2);
        points.push(prev);
        let mut next = PATH_STEP;
        for i in 1..n {
            let mut p = sample(x0 + i as f64 * fine, 0.0);
            p.s = prev.s + ((p.x - prev.x).powi(2) + (p.y - prev.y).powi(2)).sqrt();
            while p.s >= next {
                let w = (next - prev.s) / (p.s - prev.s);
                let lerp = |a: f64, b: f64| a + w * (b - a);
                points.push(PathPoint {
                    s: next,
                    x: lerp(prev.x, p.x),
                    y: lerp(prev.y, p.y),
                    heading: lerp(prev.heading, p.heading),
                    curvature: lerp(prev.curvature, p.curvature),
                });
                next += PATH_STEP;
            }
            prev = p;
        }
        Path { points }
    }

    /// The samples.
    pub fn points(&self) -> &[PathPoint] {
        &self.points
    }

    /// Total arc length \[m\].
    pub fn length(&self) -> f64 {
        self.points.last().map_or(0.0, |p| p.s)
    }

    /// The path point at arc length `s` (linear interpolation; straight extrapolation past the
    /// end, clamped before the start).
    pub fn at(&self, s: f64) -> PathPoint {
        let pts = &self.points;
        let last = pts[pts.len() - 1];
        if s >= last.s {
            let d = s - last.s;
            return PathPoint {
                s,
                x: last.x + d * last.heading.cos(),
                y: last.y + d * last.heading.sin(),
                heading: last.heading,
                curvature: 0.0,
            };
        }
        if s <= 0.0 {
            return pts[0];
        }
        // Samples are (nearly) equally spaced in s.
        let mut i = ((s / PATH_STEP) as usize).min(pts.len() - 2);
        while i > 0 && pts[i].s > s {
            i -= 1;
        }
        while i + 2 < pts.len() && pts[i + 1].s < s {
            i += 1;
        }
        let (a, b) = (pts[i], pts[i + 1]);
        let w = ((s - a.s) / (b.s - a.s)).clamp(0.0, 1.0);
        PathPoint {
            s,
            x: a.x + w * (b.x - a.x),
            y: a.y + w * (b.y - a.y),
            heading: a.heading + w * (b.heading - a.heading),
            curvature: a.curvature + w * (b.curvature - a.curvature),
        }
    }

    /// Index of the sample nearest to `(x, y)`, searching forward and backward from `hint`
    /// (the previous answer): O(1) per call while the car moves along the path.
    pub fn nearest(&self, x: f64, y: f64, hint: usize) -> usize {
        let pts = &self.points;
        let d2 = |i: usize| (pts[i].x - x).powi(2) + (pts[i].y - y).powi(2);
        let mut i = hint.min(pts.len() - 1);
        let mut best = d2(i);
        loop {
            let mut moved = false;
            if i + 1 < pts.len() && d2(i + 1) < best {
                i += 1;
                best = d2(i);
                moved = true;
            } else if i > 0 && d2(i - 1) < best {
                i -= 1;
                best = d2(i);
                moved = true;
            }
            if !moved {
                return i;
            }
        }
    }

    /// Arc length of the projection of `(x, y)` onto the path near sample `i`, and the signed
    /// lateral offset of the point from the path (positive to the left of the path).
    pub fn project(&self, x: f64, y: f64, i: usize) -> (f64, f64) {
        let p = self.points[i];
        let (sn, cs) = fastmath::sin_cos(p.heading);
        let dx = x - p.x;
        let dy = y - p.y;
        (p.s + dx * cs + dy * sn, -dx * sn + dy * cs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn circle_has_constant_curvature_and_closes() {
        let p = Path::circle(50.0, true, 1.0);
        assert!(p
            .points()
            .iter()
            .all(|q| (q.curvature - 0.02).abs() < 1e-12));
        let end = p.at(2.0 * std::f64::consts::PI * 50.0);
        assert!(end.x.abs() < 1e-6 && end.y.abs() < 0.01, "{end:?}");
        let q = p.at(25.0 * std::f64::consts::PI); // a quarter turn
        assert!((q.x - 50.0).abs() < 1e-3 && (q.y - 50.0).abs() < 1e-3);
    }

    #[test]
    fn circle_samples_match_the_direct_formula_over_many_turns() {
        // Right-hand, 8 turns of 100 m: 20 108 samples, 315 blocks of the angle addition.
        let r = 100.0;
        let p = Path::circle(r, false, 8.0);
        assert_eq!(p.points().len(), 20_108);
        for (i, q) in p.points().iter().enumerate() {
            let th = q.s / r;
            assert_eq!(q.s, i as f64 * PATH_STEP);
            assert_eq!(q.heading, -th);
            assert!((q.x - r * th.sin()).abs() < 1e-11, "x at {i}");
            assert!((q.y + r * (1.0 - th.cos())).abs() < 1e-11, "y at {i}");
        }
    }

    #[test]
    fn arc_length_heading_and_curvature_are_consistent() {
        // Amplitude ramped in and out so that the course has no kinks.
        let amp = Table::new(vec![(0.0, 0.0), (20.0, 1.0), (80.0, 1.0), (100.0, 0.0)]).unwrap();
        let p = Path::sine(10.0, 100.0, 36.0, &amp);
        let pts = p.points();
        // Away from the amplitude knots (where the curvature jumps), the samples must agree with
        // each other: spacing, heading from the chord, curvature from heading changes.
        let near_knot = |x: f64| {
            [10.0, 30.0, 90.0, 110.0]
                .iter()
                .any(|k| (x - k).abs() < 0.75)
        };
        for w in pts.windows(3).skip(1) {
            if near_knot(w[1].x) {
                continue;
            }
            let ds = w[2].s - w[0].s;
            let chord = ((w[2].x - w[0].x).powi(2) + (w[2].y - w[0].y).powi(2)).sqrt();
            assert!(
                (chord - ds).abs() < 2e-5,
                "chord {chord} vs ds {ds} at x {}",
                w[1].x
            );
            assert!((ds - 2.0 * PATH_STEP).abs() < 1e-9);
            let heading = (w[2].y - w[0].y).atan2(w[2].x - w[0].x);
            assert!(
                (heading - w[1].heading).abs() < 1e-4,
                "heading {heading} vs {}",
                w[1].heading
            );
            let k = (w[2].heading - w[0].heading) / ds;
            assert!(
                (k - w[1].curvature).abs() < 1e-3,
                "k {k} vs {}",
                w[1].curvature
            );
        }
    }

    #[test]
    fn iso3888_lanes_follow_the_standard() {
        let c = Iso3888 {
            start: 100.0,
            vehicle_width: 1.645,
            offset: 3.5,
            reading: OffsetReading::Edges,
            transition: 41.0,
        };
        let l = c.lanes();
        assert!(
            (l[0].width - 2.0595).abs() < 1e-9
                && (l[1].width - 2.224).abs() < 1e-9
                && (l[2].width - 2.3885).abs() < 1e-9
        );
        assert_eq!(
            (l[0].x_end - l[0].x_start, l[1].x_start - l[0].x_end),
            (15.0, 30.0)
        );
        assert_eq!(
            (
                l[1].x_end - l[1].x_start,
                l[2].x_start - l[1].x_end,
                l[2].x_end - l[2].x_start
            ),
            (25.0, 25.0, 15.0)
        );
        // Same-side cone lines 3.5 m apart.
        let right1 = l[0].y_centre - 0.5 * l[0].width;
        let right3 = l[1].y_centre - 0.5 * l[1].width;
        assert!((right3 - right1 - 3.5).abs() < 1e-12);
        // The centre line stays inside every lane with the car's half width to spare.
        let p = Path::iso3888_1(&c);
        for lane in l {
            for q in p
                .points()
                .iter()
                .filter(|q| q.x >= lane.x_start && q.x <= lane.x_end)
            {
                assert!(
                    (q.y - lane.y_centre).abs() + 0.5 * 1.645 < 0.5 * lane.width,
                    "x {} y {}",
                    q.x,
                    q.y
                );
            }
        }
        let c2 = Iso3888 {
            reading: OffsetReading::Centres,
            ..c
        };
        assert_eq!(c2.lane_offset(), 3.5);
    }

    #[test]
    fn nearest_and_project_find_the_foot_point() {
        let p = Path::circle(30.0, false, 0.75);
        let q = p.at(40.0);
        // A point 1 m to the left of the path at s = 40.
        let (x, y) = (q.x - q.heading.sin(), q.y + q.heading.cos());
        let i = p.nearest(x, y, 0);
        let (s, lat) = p.project(x, y, i);
        assert!(
            (s - 40.0).abs() < 0.02 && (lat - 1.0).abs() < 0.01,
            "{s} {lat}"
        );
        // Straight continuation past the end.
        let end = p.at(p.length() + 10.0);
        assert!(end.curvature == 0.0 && end.x.is_finite());
    }

    #[test]
    fn offsets_pass_through_their_points() {
        let t = Table::new(vec![(0.0, 0.0), (20.0, 1.0), (40.0, 1.0), (60.0, -2.0)]).unwrap();
        let p = Path::offsets(&t);
        for &(x, y) in t.points() {
            let i = p.nearest(x, y, 0);
            let (_, lat) = p.project(x, y, i);
            assert!(lat.abs() < 1e-3, "{x} {y} {lat}");
        }
    }
}
