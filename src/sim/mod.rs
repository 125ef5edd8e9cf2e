//! Closed-loop simulation: a driver drives the vehicle model through a manoeuvre at the fixed
//! 1 ms step, and every 10th step is logged (the paper's 100 Hz), giving a [`Log`] with the
//! channels of [`crate::log::channels`].
//!
//! ```no_run
//! use vestim::sim::{simulate, simulate_with, Manoeuvre, SimOptions};
//! use vestim::vehicle::VehicleParams;
//! let car = VehicleParams::e30_325i();
//! let dlc = Manoeuvre::builtin("double_lane_change").unwrap();
//! let log = simulate(&car, &dlc, &mut |_| {}).unwrap();
//! assert_eq!(log.len(), 2300);
//! // Robustness: +20 % mass, CoG 5 cm higher, wet road, 10 % faster.
//! let heavy = car.scaled_load(1.2, 0.05);
//! let opts = SimOptions { friction_scale: 0.5, speed_scale: 1.1, ..SimOptions::default() };
//! let wet = simulate_with(&heavy, &dlc, &opts, &mut |_| {}).unwrap();
//! ```

pub mod driver;
pub mod manoeuvre;
pub mod path;
pub mod table;

pub use driver::{Driver, SegmentClock};
pub use manoeuvre::{
    Axis, DriverSettings, EndCondition, Lateral, Longitudinal, Manoeuvre, ManoeuvreError, PathSpec,
    Segment,
};
pub use path::{Iso3888, Lane, OffsetReading, Path};
pub use table::Table;

use crate::log::{channels, Log};
use crate::vehicle::{Inputs, Outputs, Vehicle, VehicleError, VehicleParams, DT};

/// Options that change a run without editing the manoeuvre (for robustness studies).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimOptions {
    /// Multiplies the manoeuvre's road friction (0.5 for a wet road).
    pub friction_scale: f64,
    /// Multiplies every target speed of the manoeuvre ([`Manoeuvre::with_speed_scale`]).
    pub speed_scale: f64,
    /// Log every n-th 1 ms step (10 gives the paper's 100 Hz).
    pub log_every: usize,
    /// Stop with [`SimError::LossOfControl`] when the car leaves these limits; `None` runs on
    /// whatever happens (the log then may show a rollover or a spin).
    pub control_limits: Option<ControlLimits>,
}

/// When a run counts as a car out of control: beyond these the model's assumptions (tires on
/// the road, small angles, a driver who holds the car) no longer describe it, and its log is
/// no longer a manoeuvre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlLimits {
    /// Largest body roll angle \[rad\] (a road car rolls below 0.15 rad on its bump stops).
    pub roll: f64,
    /// Largest body sideslip angle \[rad\] above [`ControlLimits::min_speed`] (a spin).
    pub sideslip: f64,
    /// Longest time \[s\] both wheels of one side may carry less than
    /// [`ControlLimits::lift_load`] (two-wheel lift: the onset of a rollover).
    pub lift_time: f64,
    /// Vertical load \[N\] below which a wheel counts as lifted.
    pub lift_load: f64,
    /// Speed above the driver's target \[m/s\] that counts as far from it (also at least
    /// [`ControlLimits::speed_share`] of the target).
    pub speed_excess: f64,
    /// Share of the target speed that counts as far from it.
    pub speed_share: f64,
    /// Longest time \[s\] the speed may stay that far above the target.
    pub speed_time: f64,
    /// Speed \[m/s\] below which the sideslip is not judged (it is undefined at rest).
    pub min_speed: f64,
}

impl Default for ControlLimits {
    fn default() -> Self {
        Self {
            roll: 0.3,
            sideslip: 0.35,
            lift_time: 0.2,
            lift_load: 50.0,
            speed_excess: 3.0,
            speed_share: 0.12,
            speed_time: 1.5,
            min_speed: 3.0,
        }
    }
}

/// Watches the logged samples for a car out of control.
struct ControlMonitor {
    limits: ControlLimits,
    idx: [usize; 7],
    lift_since: [Option<f64>; 2],
    fast_since: Option<f64>,
}

impl ControlMonitor {
    fn new(limits: ControlLimits) -> Self {
        let cat = channels::catalogue();
        let at = |n: &str| {
            cat.iter()
                .position(|c| c.name == n)
                .expect("a catalogue channel")
        };
        Self {
            limits,
            idx: [
                at(channels::ROLL),
                at(channels::BETA),
                at(channels::SPEED),
                at(channels::FZ_FL),
                at(channels::FZ_RL),
                at(channels::FZ_FR),
                at(channels::FZ_RR),
            ],
            lift_since: [None; 2],
            fast_since: None,
        }
    }

    /// The first limit the sample at `t` breaks, in words.
    fn check(&mut self, t: f64, row: &[f64], target: Option<f64>) -> Option<String> {
        let l = &self.limits;
        let [roll, beta, speed, fl, rl, fr, rr] = self.idx.map(|i| row[i]);
        if roll.abs() > l.roll {
            return Some(format!(
                "the body rolled {:.1} deg (limit {:.1} deg): the car is rolling over",
                roll.to_degrees(),
                l.roll.to_degrees()
            ));
        }
        if speed > l.min_speed && beta.abs() > l.sideslip {
            return Some(format!(
                "the body sideslip reached {:.1} deg (limit {:.1} deg): the car is spinning",
                beta.to_degrees(),
                l.sideslip.to_degrees()
            ));
        }
        for (k, (side, a, b)) in [("left", fl, rl), ("right", fr, rr)]
            .into_iter()
            .enumerate()
        {
            if a < l.lift_load && b < l.lift_load {
                let since = *self.lift_since[k].get_or_insert(t);
                if t - since > l.lift_time {
                    return Some(format!(
                        "both {side} wheels have been off the ground since t = {since:.2} s: the car is tipping onto its side"
                    ));
                }
            } else {
                self.lift_since[k] = None;
            }
        }
        match target {
            Some(v) if speed - v > l.speed_excess.max(l.speed_share * v) => {
                let since = *self.fast_since.get_or_insert(t);
                if t - since > l.speed_time {
                    return Some(format!(
                        "the speed is {:.1} km/h against the driver's target of {:.1} km/h (since t = {since:.2} s): the driver no longer controls the car",
                        speed * 3.6,
                        v * 3.6
                    ));
                }
            }
            _ => self.fast_since = None,
        }
        None
    }
}

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions {
            friction_scale: 1.0,
            speed_scale: 1.0,
            log_every: 10,
            control_limits: Some(ControlLimits::default()),
        }
    }
}

/// How far a run has got.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Simulated time so far \[s\].
    pub t: f64,
    /// Expected total \[s\] (the duration, or an estimate from the segments).
    pub duration: f64,
}

impl Progress {
    /// Fraction done, 0..1.
    pub fn fraction(&self) -> f64 {
        if self.duration > 0.0 {
            (self.t / self.duration).clamp(0.0, 1.0)
        } else {
            1.0
        }
    }
}

/// A run that could not be completed.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// Invalid vehicle parameters or road friction.
    #[error(transparent)]
    Vehicle(#[from] VehicleError),
    /// Invalid manoeuvre.
    #[error(transparent)]
    Manoeuvre(#[from] ManoeuvreError),
    /// Invalid options.
    #[error("invalid simulation option {what}: {message}")]
    Options {
        /// The option.
        what: &'static str,
        /// What is wrong.
        message: String,
    },
    /// A segment whose speed or distance condition was never met.
    #[error("segment {segment}{} did not reach its end condition within {timeout} s (at t = {t:.2} s, speed {speed:.2} m/s); check the speeds it asks for or raise `until.timeout`", name.as_ref().map(|n| format!(" ({n})")).unwrap_or_default())]
    SegmentTimeout {
        /// 1-based segment number.
        segment: usize,
        /// Its name.
        name: Option<String>,
        /// The timeout \[s\].
        timeout: f64,
        /// Simulated time \[s\].
        t: f64,
        /// Speed at the time \[m/s\].
        speed: f64,
    },
    /// The car left [`ControlLimits`]: it rolled over, spun or ran away from the driver.
    #[error("the car lost control at t = {t:.2} s: {what}. The log would not show a drivable manoeuvre; lower the speed or the centre of gravity, or raise the friction")]
    LossOfControl {
        /// Simulated time \[s\].
        t: f64,
        /// What happened.
        what: String,
    },
    /// The state became NaN or infinite (a bug or parameters far outside the model's range).
    #[error("the simulation diverged at t = {t:.3} s ({what} is not finite); check the vehicle parameters")]
    Diverged {
        /// Simulated time \[s\].
        t: f64,
        /// The first non-finite quantity.
        what: String,
    },
}

/// Simulates `manoeuvre` with the car `vehicle`; see [`simulate_with`].
pub fn simulate(
    vehicle: &VehicleParams,
    manoeuvre: &Manoeuvre,
    progress: &mut dyn FnMut(Progress),
) -> Result<Log, SimError> {
    simulate_with(vehicle, manoeuvre, &SimOptions::default(), progress)
}

/// Simulates `manoeuvre` with the car `vehicle` at 1 ms and logs every
/// `options.log_every`-th step; `progress` is called about once per simulated second.
/// The log has the 56 channels of [`channels::catalogue`], the first sample at t = 0.
pub fn simulate_with(
    vehicle: &VehicleParams,
    manoeuvre: &Manoeuvre,
    options: &SimOptions,
    progress: &mut dyn FnMut(Progress),
) -> Result<Log, SimError> {
    let mut run = Run::new(vehicle, manoeuvre, options)?;
    let log_every = options.log_every;
    // Samples are gathered row by row in a block small enough for the L1 cache, and each
    // full block is appended to the log column by column ([`Log::push_rows`]). (A row-major
    // buffer of the whole run, transposed at the end, is slower: a 60 s log is 2.7 MB, and the
    // pages of a second buffer of that size are faulted in afresh; see BENCHMARKS.md.)
    const BLOCK_ROWS: usize = 32;
    let mut log = Log::with_capacity(channels::catalogue(), run.expected_steps() / log_every + 1);
    let mut block = [[0.0; channels::COUNT]; BLOCK_ROWS];
    let mut filled = 0;
    let mut out = Outputs::default();
    let duration = run.expected_duration();
    let mut step = 0usize;
    let mut until_log = 0usize;
    let mut monitor = options.control_limits.map(ControlMonitor::new);
    while !run.finished() {
        let target = monitor.as_ref().and_then(|_| run.target_speed());
        let record = until_log == 0;
        run.step(record.then_some(&mut out))?;
        if record {
            let row = &mut block[filled];
            fill_row(&out, row);
            if !all_finite(row) {
                let i = row.iter().position(|v| !v.is_finite()).unwrap_or(0);
                return Err(SimError::Diverged {
                    t: out.t,
                    what: channels::catalogue()[i].name.clone(),
                });
            }
            if let Some(m) = monitor.as_mut() {
                if let Some(what) = m.check(out.t, row, target) {
                    return Err(SimError::LossOfControl { t: out.t, what });
                }
            }
            filled += 1;
            if filled == BLOCK_ROWS {
                log.push_rows(block.as_flattened());
                filled = 0;
            }
            until_log = log_every;
        }
        until_log -= 1;
        step += 1;
        if step.is_multiple_of(1000) {
            progress(Progress {
                t: run.time(),
                duration,
            });
        }
    }
    log.push_rows(block[..filled].as_flattened());
    progress(Progress {
        t: run.time(),
        duration: run.time(),
    });
    Ok(log)
}

/// True when every value is finite; branch-free over the row (`v * 0` is NaN exactly when
/// `v` is infinite or NaN), so it runs in vector registers.
#[allow(clippy::needless_range_loop)]
fn all_finite(row: &[f64; channels::COUNT]) -> bool {
    let mut acc = [0.0f64; 4];
    for (i, v) in row.iter().enumerate() {
        acc[i % 4] += v * 0.0;
    }
    acc.iter().all(|a| *a == 0.0)
}

/// A manoeuvre in progress: the car, the driver and the segment bookkeeping. Use it to step a
/// run yourself (e.g. to inspect the state at every millisecond); [`simulate_with`] wraps it.
#[derive(Debug, Clone)]
pub struct Run {
    vehicle: Vehicle,
    driver: Driver,
    manoeuvre: Manoeuvre,
    segment: usize,
    clock: SegmentClock,
    steps: usize,
    total_steps: Option<usize>,
    done: bool,
    inputs: Inputs,
    fresh_segment: bool,
}

impl Run {
    /// Sets up the car (at rest, or rolling straight at the manoeuvre's initial speed in the
    /// gear the driver picks), the driver and the first segment.
    pub fn new(
        vehicle: &VehicleParams,
        manoeuvre: &Manoeuvre,
        options: &SimOptions,
    ) -> Result<Run, SimError> {
        manoeuvre.validate()?;
        if !(options.friction_scale.is_finite() && options.friction_scale > 0.0) {
            return Err(SimError::Options {
                what: "friction_scale",
                message: format!("{} must be positive", options.friction_scale),
            });
        }
        if !(options.speed_scale.is_finite() && options.speed_scale > 0.0) {
            return Err(SimError::Options {
                what: "speed_scale",
                message: format!("{} must be positive", options.speed_scale),
            });
        }
        if options.log_every == 0 {
            return Err(SimError::Options {
                what: "log_every",
                message: "must be at least 1".into(),
            });
        }
        let m = if options.speed_scale != 1.0 {
            manoeuvre.with_speed_scale(options.speed_scale)
        } else {
            manoeuvre.clone()
        };
        m.validate()?;
        let mut car = Vehicle::new(vehicle, m.friction * options.friction_scale)?;
        let path = m.path.as_ref().map(|p| p.build(vehicle.width));
        let mut driver = Driver::new(&car, &m.driver, path);
        if m.initial_speed > 0.0 {
            let g = driver.cruising_gear(m.initial_speed);
            driver.set_gear(g);
            car.set_rolling(m.initial_speed, g);
        }
        driver.begin_segment(None, &m.segments[0]);
        let total_steps = m.duration.map(|d| (d / DT).round() as usize);
        Ok(Run {
            clock: SegmentClock {
                time: 0.0,
                distance: 0.0,
                entry_speed: m.initial_speed,
            },
            vehicle: car,
            driver,
            manoeuvre: m,
            segment: 0,
            steps: 0,
            total_steps,
            done: false,
            inputs: Inputs::default(),
            fresh_segment: true,
        })
    }

    /// The car.
    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }

    /// The driver.
    pub fn driver(&self) -> &Driver {
        &self.driver
    }

    /// The manoeuvre being run (after speed scaling).
    pub fn manoeuvre(&self) -> &Manoeuvre {
        &self.manoeuvre
    }

    /// Simulated time \[s\].
    pub fn time(&self) -> f64 {
        self.steps as f64 * DT
    }

    /// The speed the driver aims at now \[m/s\], or `None` where the pedals are scripted.
    pub fn target_speed(&self) -> Option<f64> {
        let seg = self.manoeuvre.segments.get(self.segment)?;
        let c = &self.clock;
        match &seg.longitudinal {
            Longitudinal::Cruise { speed } => Some(*speed),
            Longitudinal::Ramp { to, time } => {
                let f = (c.time / time).min(1.0);
                Some(c.entry_speed + (to - c.entry_speed) * f)
            }
            Longitudinal::Profile { by, table } => Some(table.value(match by {
                Axis::Time => c.time,
                Axis::Distance => c.distance,
            })),
            Longitudinal::AccPedal { .. } => None,
        }
    }

    /// Index of the current segment (0-based).
    pub fn segment(&self) -> usize {
        self.segment
    }

    /// True when the duration is reached or (without a duration) the last segment ended.
    pub fn finished(&self) -> bool {
        self.done || self.total_steps.is_some_and(|n| self.steps >= n)
    }

    /// The number of steps the run will take (estimated when it ends on conditions).
    pub fn expected_steps(&self) -> usize {
        (self.expected_duration() / DT).round() as usize
    }

    /// The run's duration, or an estimate from the segments' times (their timeouts when they
    /// end on speed or distance).
    pub fn expected_duration(&self) -> f64 {
        self.manoeuvre.duration.unwrap_or_else(|| {
            self.manoeuvre
                .segments
                .iter()
                .map(|s| s.until.time.unwrap_or(s.until.timeout.min(30.0)))
                .sum()
        })
    }

    /// Advances one 1 ms step (segment switching, driver, car). `out` receives the
    /// observables at the start of the step.
    pub fn step(&mut self, out: Option<&mut Outputs>) -> Result<(), SimError> {
        self.advance_segments()?;
        if self.finished() {
            return Ok(());
        }
        if self.fresh_segment || self.steps.is_multiple_of(driver::PERIOD_STEPS) {
            let seg = &self.manoeuvre.segments[self.segment];
            self.inputs = self.driver.control(&self.vehicle, seg, &self.clock);
            self.fresh_segment = false;
        }
        let before = self.vehicle.state().distance;
        self.vehicle.step(&self.inputs, out);
        let st = self.vehicle.state();
        self.clock.time += DT;
        self.clock.distance += st.distance - before;
        self.steps += 1;
        if self.steps.is_multiple_of(10) && !st.is_finite() {
            return Err(SimError::Diverged {
                t: self.time(),
                what: "the vehicle state".into(),
            });
        }
        Ok(())
    }

    fn advance_segments(&mut self) -> Result<(), SimError> {
        loop {
            let n = self.manoeuvre.segments.len();
            let seg = &self.manoeuvre.segments[self.segment];
            let u = &seg.until;
            let v = self.vehicle.state().vx;
            let c = &self.clock;
            let ended = u.time.is_some_and(|t| c.time >= t - 0.5 * DT)
                || u.distance.is_some_and(|d| c.distance >= d)
                || u.speed_above.is_some_and(|s| v >= s)
                || u.speed_below.is_some_and(|s| v <= s);
            if !ended {
                if u.time.is_none() && c.time > u.timeout {
                    return Err(SimError::SegmentTimeout {
                        segment: self.segment + 1,
                        name: seg.name.clone(),
                        timeout: u.timeout,
                        t: self.time(),
                        speed: v,
                    });
                }
                return Ok(());
            }
            if self.segment + 1 >= n {
                // Past the last segment: hold it until the duration, or stop.
                if self.total_steps.is_none() {
                    self.done = true;
                }
                return Ok(());
            }
            self.segment += 1;
            let (prev, next) = (
                &self.manoeuvre.segments[self.segment - 1],
                &self.manoeuvre.segments[self.segment],
            );
            self.driver.begin_segment(Some(prev), next);
            self.clock = SegmentClock {
                time: 0.0,
                distance: 0.0,
                entry_speed: v,
            };
            self.fresh_segment = true;
        }
    }
}

/// Writes one log row in catalogue order (the 28 vehicle channels, then fx, fy, fz, slip,
/// alpha, omega, r_eff for FL, FR, RL, RR).
pub fn fill_row(o: &Outputs, row: &mut [f64; channels::COUNT]) {
    let head = [
        o.t,
        o.x,
        o.y,
        o.z,
        o.distance,
        o.psi,
        o.yaw_rate,
        o.roll,
        o.pitch,
        o.roll_rate,
        o.pitch_rate,
        o.vx,
        o.vy,
        o.speed,
        o.ax,
        o.ay,
        o.az,
        o.ax_road,
        o.ay_road,
        o.beta,
        o.delta_sw,
        o.delta[0],
        o.delta[1],
        o.throttle,
        o.brake,
        o.gear,
        o.engine_speed,
        o.engine_torque,
    ];
    row[..head.len()].copy_from_slice(&head);
    let per_wheel = [o.fx, o.fy, o.fz, o.slip, o.alpha, o.omega, o.r_eff];
    for (q, values) in per_wheel.iter().enumerate() {
        row[head.len() + 4 * q..head.len() + 4 * q + 4].copy_from_slice(values);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::channels::{self as ch, Quantity, Wheel};

    #[test]
    fn all_finite_finds_every_non_finite_value() {
        let mut row = [1.0; ch::COUNT];
        row[7] = -3.5e300;
        assert!(all_finite(&row));
        for i in 0..ch::COUNT {
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let mut r = row;
                r[i] = bad;
                assert!(!all_finite(&r), "{i} {bad}");
            }
        }
    }

    #[test]
    fn row_order_matches_the_catalogue() {
        // Give every output a distinct value and look each channel up by name.
        let mut o = Outputs::default();
        let mut k = 0.0;
        let mut next = || {
            k += 1.0;
            k
        };
        o.t = next();
        o.ax = next();
        o.az = next();
        o.engine_torque = next();
        o.delta = [next(), next(), next(), next()];
        o.fz = [next(), next(), next(), next()];
        o.r_eff = [next(), next(), next(), next()];
        o.slip = [next(), next(), next(), next()];
        let mut row = [0.0; ch::COUNT];
        fill_row(&o, &mut row);
        let cat = ch::catalogue();
        let at = |name: &str| row[cat.iter().position(|c| c.name == name).unwrap()];
        assert_eq!(at(ch::T), o.t);
        assert_eq!(at(ch::AX), o.ax);
        assert_eq!(at(ch::AZ), o.az);
        assert_eq!(at(ch::ENGINE_TORQUE), o.engine_torque);
        assert_eq!(at(ch::DELTA_FR), o.delta[1]);
        for w in Wheel::ALL {
            assert_eq!(at(ch::wheel(Quantity::Fz, w)), o.fz[w.index()]);
            assert_eq!(at(ch::wheel(Quantity::REff, w)), o.r_eff[w.index()]);
            assert_eq!(at(ch::wheel(Quantity::Slip, w)), o.slip[w.index()]);
        }
    }
}
