//! Engine and driveline maths: the M20B25 full-load curve, the throttle map, idle governor and
//! rev limiter, gear ratios and the open differential.
//!
//! Engine torque at speed `w` and pedal `u` follows the affine throttle map used in
//! control-oriented engine models (Guzzella and Onder 2010, "Introduction to Modeling and
//! Control of Internal Combustion Engine Systems", §2.3):
//! `T(w, u) = T_drag(w) + u (T_full(w) - T_drag(w))` with the motoring torque
//! `T_drag(w) = -(c0 + c1 w)` and `T_full` interpolated linearly in the published curve.
//! An idle governor raises the effective pedal below idle speed; above the rev limit the fuel
//! is cut smoothly over 200 rpm. The open differential splits its input torque equally between
//! the rear wheels and turns at their mean speed (Gillespie 1992, §2).

use super::params::{DrivelineParams, EngineParams};

/// Width of the rev limiter's fuel-cut ramp \[rad/s\] (about 200 rpm).
const LIMITER_RAMP: f64 = 20.0;
/// Idle governor: effective pedal per unit of relative speed deficit.
const GOVERNOR_GAIN: f64 = 2.5;

/// The engine's torque characteristics, ready for fast lookup.
#[derive(Debug, Clone)]
pub struct Engine {
    speeds: Box<[f64]>,
    torques: Box<[f64]>,
    idle: f64,
    max: f64,
    drag0: f64,
    drag1: f64,
    /// Crankshaft-side inertia \[kg m^2\].
    pub inertia: f64,
}

impl Engine {
    /// Builds the lookup from validated parameters.
    pub fn new(p: &EngineParams) -> Self {
        Engine {
            speeds: p.full_load.iter().map(|q| q.0).collect(),
            torques: p.full_load.iter().map(|q| q.1).collect(),
            idle: p.idle_speed,
            max: p.max_speed,
            drag0: p.drag_torque,
            drag1: p.drag_torque_slope,
            inertia: p.inertia,
        }
    }

    /// Idle speed \[rad/s\].
    pub fn idle_speed(&self) -> f64 {
        self.idle
    }

    /// Rev-limiter speed \[rad/s\].
    pub fn max_speed(&self) -> f64 {
        self.max
    }

    /// Full-load torque at speed `w` \[N m\] (linear interpolation, held flat outside the curve).
    #[inline]
    pub fn full_load(&self, w: f64) -> f64 {
        let s = &self.speeds;
        let t = &self.torques;
        if w <= s[0] {
            return t[0];
        }
        let n = s.len();
        if w >= s[n - 1] {
            return t[n - 1];
        }
        // Few points: a linear scan is faster than bisection.
        let mut i = 1;
        while s[i] < w {
            i += 1;
        }
        let f = (w - s[i - 1]) / (s[i] - s[i - 1]);
        t[i - 1] + f * (t[i] - t[i - 1])
    }

    /// [`Engine::full_load`] with the search started at `*hint`, the curve interval of the
    /// previous call (updated): the same value, found in a step or two when the speed changes
    /// little between calls. (Always inlined: the simulation step calls it every millisecond
    /// and a call costs as much as the lookup.)
    #[inline(always)]
    pub fn full_load_near(&self, w: f64, hint: &mut usize) -> f64 {
        let s = &self.speeds;
        let t = &self.torques;
        let n = s.len();
        if w <= s[0] {
            return t[0];
        }
        if w >= s[n - 1] {
            return t[n - 1];
        }
        // The interval i with s[i - 1] < w <= s[i] (the one the scan from the start finds).
        let mut i = (*hint).clamp(1, n - 1);
        while i > 1 && s[i - 1] >= w {
            i -= 1;
        }
        while s[i] < w {
            i += 1;
        }
        *hint = i;
        let f = (w - s[i - 1]) / (s[i] - s[i - 1]);
        t[i - 1] + f * (t[i] - t[i - 1])
    }

    /// Motoring (closed-throttle) torque at speed `w`, negative \[N m\].
    #[inline]
    pub fn drag(&self, w: f64) -> f64 {
        -(self.drag0 + self.drag1 * w.max(0.0))
    }

    /// The pedal the engine actually gets: the driver's `pedal`, raised by the idle governor
    /// below idle speed and cut by the rev limiter.
    #[inline]
    pub fn effective_pedal(&self, w: f64, pedal: f64) -> f64 {
        let governor = (GOVERNOR_GAIN * (self.idle - w) / self.idle).clamp(0.0, 1.0);
        let u = pedal.clamp(0.0, 1.0).max(governor);
        let cut = ((self.max + LIMITER_RAMP - w) / LIMITER_RAMP).clamp(0.0, 1.0);
        u * cut
    }

    /// Engine brake torque at speed `w` and driver pedal `pedal` \[N m\].
    #[inline]
    pub fn torque(&self, w: f64, pedal: f64) -> f64 {
        let u = self.effective_pedal(w, pedal);
        let drag = self.drag(w);
        drag + u * (self.full_load(w) - drag)
    }

    /// [`Engine::torque`] with the full-load curve searched from `*hint`
    /// ([`Engine::full_load_near`]): the same value.
    #[inline(always)]
    pub fn torque_near(&self, w: f64, pedal: f64, hint: &mut usize) -> f64 {
        let u = self.effective_pedal(w, pedal);
        let drag = self.drag(w);
        drag + u * (self.full_load_near(w, hint) - drag)
    }
}

/// Overall ratio engine speed / wheel speed in `gear` (1-based; 0 = neutral gives 0).
#[inline]
pub fn total_ratio(d: &DrivelineParams, gear: u8) -> f64 {
    if gear == 0 || gear as usize > d.gears.len() {
        0.0
    } else {
        d.gears[gear as usize - 1] * d.final_drive
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::VehicleParams;

    const RPM: f64 = std::f64::consts::PI / 30.0;

    #[test]
    fn published_m20b25_anchors() {
        let p = VehicleParams::e30_325i();
        let e = Engine::new(&p.engine);
        // 226 N m at 4000 rpm, 126 kW at 5800 rpm.
        assert!((e.torque(4000.0 * RPM, 1.0) - 226.0).abs() < 1e-9);
        let power = |rpm: f64| e.torque(rpm * RPM, 1.0) * rpm * RPM;
        assert!(
            (power(5800.0) - 126_000.0).abs() < 200.0,
            "{}",
            power(5800.0)
        );
        // The torque peak is at 4000 rpm and the power peak at 5800 rpm.
        for rpm in (1000..6500).step_by(50).map(f64::from) {
            assert!(e.torque(rpm * RPM, 1.0) <= 226.0 + 1e-9);
            assert!(
                power(rpm) <= power(5800.0) + 1e-6,
                "power at {rpm} rpm exceeds the 5800 rpm peak"
            );
        }
    }

    #[test]
    fn throttle_map_governor_and_limiter() {
        let p = VehicleParams::e30_325i();
        let e = Engine::new(&p.engine);
        let w = 3000.0 * RPM;
        assert!(e.torque(w, 0.0) < 0.0, "closed throttle brakes above idle");
        let half = e.torque(w, 0.5);
        assert!(
            (half - 0.5 * (e.torque(w, 0.0) + e.torque(w, 1.0))).abs() < 1e-9,
            "affine in the pedal"
        );
        // Below idle the governor opens the throttle.
        assert!(e.torque(0.8 * e.idle_speed(), 0.0) > 0.0);
        // Past the limiter no fuel: only drag.
        let over = e.max_speed() + 2.0 * LIMITER_RAMP;
        assert_eq!(e.torque(over, 1.0), e.drag(over));
    }

    #[test]
    fn hinted_lookup_equals_the_scan() {
        let p = VehicleParams::e30_325i();
        let e = Engine::new(&p.engine);
        let mut hint = 0;
        // Up and down the curve, across and onto its points, with jumps.
        let mut speeds: Vec<f64> = (0..800).map(|k| f64::from(k) * 0.1).collect();
        speeds.extend((0..800).rev().map(|k| f64::from(k) * 0.1 + 0.05));
        speeds.extend(p.engine.full_load.iter().map(|q| q.0));
        speeds.extend([
            700.0,
            10.0,
            600.0 * RPM,
            3.0,
            70.0,
            7000.0 * RPM,
            1e9,
            -5.0,
            400.0,
        ]);
        for w in speeds {
            assert_eq!(e.full_load_near(w, &mut hint), e.full_load(w), "w {w}");
            assert_eq!(e.torque_near(w, 0.4, &mut hint), e.torque(w, 0.4), "w {w}");
        }
    }

    #[test]
    fn ratios() {
        let p = VehicleParams::e30_325i();
        assert_eq!(total_ratio(&p.driveline, 0), 0.0);
        assert!((total_ratio(&p.driveline, 1) - 3.83 * 3.73).abs() < 1e-12);
        assert_eq!(total_ratio(&p.driveline, 9), 0.0);
    }
}
