//! The driver model: turns a segment's instructions and what the driver observes (speed,
//! position, heading, wheel and engine speeds) into pedal, steering, gear and clutch inputs.
//!
//! - Speed control (CRUISE, ramps, profiles): a PI controller on the speed error with the
//!   reference's slope as feed-forward gives a desired acceleration; an inverse model of the
//!   car (effective mass including the wheel and engine inertias, drag, rolling resistance,
//!   the engine's full-load and drag torque at the current speed and gear, the brake torque
//!   capacity) turns it into a throttle or brake position.
//! - Path following: single-point preview (pure pursuit towards the path point one preview
//!   distance `max(preview_min, preview_time * v)` ahead, MacAdam 1981 "Application of an
//!   optimal preview control for simulation of closed-loop automobile driving", IEEE SMC 11),
//!   with the steady-state understeer of the linear single-track model as feed-forward
//!   (`delta = (l + K v^2) kappa`, Gillespie 1992 §6) and an integral term on the CoG's
//!   lateral offset.
//! - Automatic shift rules: upshift above an engine speed that rises with the throttle,
//!   downshift below a lower one; each shift opens the clutch for 0.15 s with the throttle
//!   lifted and re-engages it over 0.15 s. Starting off, the clutch slips with the engine held
//!   near `launch_rpm` at full throttle; near standstill the clutch is pressed.
//! - Skill (optional, on by default): the throttle is lifted when a driven wheel spins faster
//!   than `slip_limit` allows and the brake is eased when a wheel starts to lock, as a skilled
//!   driver (or the ABS of a 1988 325i) would.
//!
//! The steering wheel moves at most `steer_rate` and stops at full lock. The driver samples
//! the car and updates its inputs at 100 Hz ([`PERIOD`]); the car runs at 1 ms.

use super::manoeuvre::{Axis, DriverSettings, Lateral, Longitudinal, Segment};
use super::path::Path;
use crate::vehicle::drivetrain::total_ratio;
use crate::vehicle::fastmath;
use crate::vehicle::{Inputs, Vehicle, VehicleParams, DT};

/// The driver looks and acts every this many 1 ms steps (100 Hz, a human's or an ECU's
/// rate; the inputs are held in between).
pub const PERIOD_STEPS: usize = 10;
/// The driver's sampling period \[s\].
pub const PERIOD: f64 = PERIOD_STEPS as f64 * DT;

const RPM: f64 = std::f64::consts::PI / 30.0;
/// Clutch open (throttle lifted) during a shift \[s\].
const SHIFT_OPEN: f64 = 0.15;
/// Clutch re-engagement after a shift \[s\].
const SHIFT_ENGAGE: f64 = 0.15;
/// Shortest time between two shifts \[s\].
const SHIFT_HOLD: f64 = 1.0;

/// Where the current segment started and what has happened since.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SegmentClock {
    /// Seconds since the segment started.
    pub time: f64,
    /// Metres travelled since the segment started.
    pub distance: f64,
    /// Speed when the segment started \[m/s\].
    pub entry_speed: f64,
}

/// The driver's knowledge of its car (computed once from the parameters).
#[derive(Debug, Clone)]
struct CarModel {
    mass: f64,
    wheel_inertia: f64,
    engine_inertia: f64,
    radius: f64,
    efficiency: f64,
    drag: f64,
    rolling: f64,
    brake_max: f64,
    wheelbase: f64,
    understeer: f64,
    steer_ratio: f64,
    max_steer_wheel: f64,
    idle: f64,
    gears: usize,
}

/// The driver model (see the module documentation).
#[derive(Debug, Clone)]
pub struct Driver {
    settings: DriverSettings,
    car: CarModel,
    params: VehicleParams,
    path: Option<Path>,
    gear: u8,
    shift_t: f64,
    shifting: bool,
    since_shift: f64,
    speed_int: f64,
    lat_int: f64,
    near: usize,
    steer: f64,
    tc: f64,
    abs: f64,
    rear_load: f64,
}

impl Driver {
    /// A driver for the car `vehicle` with these settings and (optional) reference path.
    pub fn new(vehicle: &Vehicle, settings: &DriverSettings, path: Option<Path>) -> Driver {
        let p = vehicle.params();
        let understeer = vehicle.linear_understeer_gradient();
        let car = CarModel {
            mass: p.mass,
            wheel_inertia: 2.0 * (p.front.wheel_inertia + p.rear.wheel_inertia),
            engine_inertia: p.engine.inertia,
            radius: vehicle.static_rolling_radius(2),
            efficiency: p.driveline.efficiency,
            drag: 0.5 * p.aero.air_density * p.aero.drag_coefficient * p.aero.frontal_area,
            rolling: p.tire.rolling_resistance * p.mass * p.g,
            brake_max: p.brakes.max_torque,
            wheelbase: p.wheelbase,
            understeer,
            steer_ratio: p.steering.ratio,
            max_steer_wheel: p.steering.ratio * p.steering.max_road_wheel_angle,
            idle: p.engine.idle_speed,
            gears: p.driveline.gears.len(),
        };
        Driver {
            settings: settings.clone(),
            car,
            params: p.clone(),
            path,
            gear: 1,
            shift_t: 0.0,
            shifting: false,
            since_shift: SHIFT_HOLD,
            speed_int: 0.0,
            lat_int: 0.0,
            near: 0,
            steer: 0.0,
            tc: 1.0,
            abs: 1.0,
            rear_load: p.static_wheel_loads()[2] + p.static_wheel_loads()[3],
        }
    }

    /// The gear a driver picks for cruising at `speed`: the highest gear that keeps the
    /// engine above 2000 rpm (first gear at standstill).
    pub fn cruising_gear(&self, speed: f64) -> u8 {
        let w = speed / self.car.radius;
        let mut g = 1u8;
        for k in 1..=self.car.gears as u8 {
            if total_ratio(&self.params.driveline, k) * w >= 2000.0 * RPM {
                g = k;
            }
        }
        g
    }

    /// Sets the gear (for initial conditions).
    pub fn set_gear(&mut self, gear: u8) {
        self.gear = gear.clamp(1, self.car.gears as u8);
    }

    /// The selected gear.
    pub fn gear(&self) -> u8 {
        self.gear
    }

    /// The reference path, if any.
    pub fn path(&self) -> Option<&Path> {
        self.path.as_ref()
    }

    /// Called when a new segment starts: resets the integrators of controllers whose kind
    /// changed.
    pub fn begin_segment(&mut self, previous: Option<&Segment>, next: &Segment) {
        let speed_kind = |s: &Segment| !matches!(s.longitudinal, Longitudinal::AccPedal { .. });
        if previous.is_none_or(|p| speed_kind(p) != speed_kind(next)) {
            self.speed_int = 0.0;
        }
        let path_kind = |s: &Segment| matches!(s.lateral, Lateral::Path);
        if previous.is_none_or(|p| path_kind(p) != path_kind(next)) {
            self.lat_int = 0.0;
        }
    }

    /// The inputs for the next step.
    pub fn control(&mut self, vehicle: &Vehicle, seg: &Segment, clock: &SegmentClock) -> Inputs {
        let st = vehicle.state();
        let v = st.vx;
        let dt = PERIOD;

        // ---- Steering ---------------------------------------------------------------------
        let axis = |by: Axis| match by {
            Axis::Time => clock.time,
            Axis::Distance => clock.distance,
        };
        let target = match &seg.lateral {
            Lateral::Straight => 0.0,
            Lateral::Fixed { angle } => *angle,
            Lateral::LinTable { by, table } => table.value(axis(*by)),
            Lateral::Path => self.follow_path(vehicle),
        };
        let max_step = self.settings.steer_rate * dt;
        self.steer += (target - self.steer).clamp(-max_step, max_step);
        self.steer = self
            .steer
            .clamp(-self.car.max_steer_wheel, self.car.max_steer_wheel);

        // ---- Pedals -----------------------------------------------------------------------
        let (mut throttle, mut brake) = match &seg.longitudinal {
            Longitudinal::AccPedal {
                by,
                throttle,
                brake,
            } => {
                let x = axis(*by);
                (throttle.value(x), brake.value(x))
            }
            Longitudinal::Cruise { speed } => self.speed_control(vehicle, *speed, 0.0),
            Longitudinal::Ramp { to, time } => {
                let f = (clock.time / time).min(1.0);
                let v_ref = clock.entry_speed + (to - clock.entry_speed) * f;
                let a_ref = if f < 1.0 {
                    (to - clock.entry_speed) / time
                } else {
                    0.0
                };
                self.speed_control(vehicle, v_ref, a_ref)
            }
            Longitudinal::Profile { by, table } => {
                let x = axis(*by);
                let a_ref = match by {
                    Axis::Time => table.slope(x),
                    Axis::Distance => table.slope(x) * v.max(0.0),
                };
                self.speed_control(vehicle, table.value(x), a_ref)
            }
        };

        // ---- Skill: traction and threshold braking -------------------------------------------
        let slip_lim = self.settings.slip_limit;
        let r_e = |i: usize| vehicle.static_rolling_radius(i);
        if self.settings.traction_control {
            let spin = (2..4)
                .map(|i| st.omega[i] * r_e(i) - v)
                .fold(f64::MIN, f64::max);
            let excess = spin - (slip_lim * v.abs() + 0.3);
            let target = (1.0 - excess / 1.0).clamp(0.0, 1.0);
            self.tc += (target - self.tc) * (dt / 0.05).min(1.0);
            throttle *= self.tc;
        }
        if self.settings.threshold_braking && v > 1.0 {
            let lock = (0..4)
                .map(|i| v - st.omega[i] * r_e(i))
                .fold(f64::MIN, f64::max);
            let excess = lock - (slip_lim * v + 0.3);
            let target = (1.0 - excess / 1.0).clamp(0.2, 1.0);
            self.abs += (target - self.abs) * (dt / 0.02).min(1.0);
            brake *= self.abs;
        } else {
            self.abs = 1.0;
        }
        throttle = throttle.clamp(0.0, 1.0);
        brake = brake.clamp(0.0, 1.0);

        // ---- Gear and clutch --------------------------------------------------------------
        let (gear, clutch, throttle) = self.transmission(vehicle, throttle, brake);
        Inputs {
            steering_wheel: self.steer,
            throttle,
            brake,
            gear,
            clutch,
        }
    }

    /// Desired acceleration to pedals through the inverse car model.
    fn speed_control(&mut self, vehicle: &Vehicle, v_ref: f64, a_ref: f64) -> (f64, f64) {
        let st = vehicle.state();
        let v = st.vx;
        let c = &self.car;
        let s = &self.settings;
        if v_ref <= 0.05 && v < 0.5 {
            // Standing (or coming to a stop): hold the car on the brake.
            self.speed_int = 0.0;
            return (0.0, 0.3);
        }
        let e = v_ref - v;
        let mut a_cmd = a_ref + s.speed_gain * e + s.speed_integral * self.speed_int;
        let saturated = a_cmd < -s.max_decel;
        a_cmd = a_cmd.max(-s.max_decel);
        let it = total_ratio(&self.params.driveline, self.gear);
        let r = c.radius;
        let m_eff = c.mass + c.wheel_inertia / (r * r) + c.engine_inertia * (it / r).powi(2);
        let f_need = m_eff * a_cmd + c.drag * v * v.abs() + c.rolling;
        let engine = vehicle.engine();
        let we = st.engine_speed.max(c.idle);
        let (t_full, t_drag) = (engine.full_load(we), engine.drag(we));
        let coupled = st.clutch_locked && !self.shifting;
        let f_engine_off = if coupled {
            c.efficiency * it * t_drag / r
        } else {
            0.0
        };
        let (throttle, brake) = if f_need >= f_engine_off {
            let t_need = f_need * r / (c.efficiency * it.max(1e-9));
            (((t_need - t_drag) / (t_full - t_drag)).clamp(0.0, 1.0), 0.0)
        } else {
            (
                0.0,
                ((f_engine_off - f_need) * r / c.brake_max).clamp(0.0, 1.0),
            )
        };
        if !saturated && throttle < 1.0 && brake < 1.0 {
            self.speed_int = (self.speed_int + PERIOD * e).clamp(-20.0, 20.0);
        }
        (throttle, brake)
    }

    /// Steering-wheel angle that keeps the CoG on the path: the previewed path curvature as
    /// feed-forward plus PID on the CoG's lateral offset `d` in lateral-acceleration units,
    /// `a = v^2 kappa(s + v T) - wn^2 d - 2 zeta wn d' - 0.1 wn^3 int d`, turned into a
    /// road-wheel angle with the steady-state single-track gain `delta = (l + K v^2) a / v^2`.
    /// For the kinematic car (`d' = v sin(course error)`) this places the closed-loop poles
    /// of the offset at `wn`, `zeta`.
    fn follow_path(&mut self, vehicle: &Vehicle) -> f64 {
        let Some(path) = self.path.as_ref() else {
            return 0.0;
        };
        let st = vehicle.state();
        let v = st.vx.max(0.0);
        self.near = path.nearest(st.x, st.y, self.near);
        let (s, d) = path.project(st.x, st.y, self.near);
        let here = path.at(s);
        let ahead = path.at(s + v * self.settings.preview_time);
        // atan2(vy, vx) = atan(vy / vx) for vx > 0; the polynomial functions of
        // `vehicle::fastmath` (errors below 1e-12) as in the step.
        let course = st.psi + fastmath::atan(st.vy / st.vx.max(1.0));
        let err = fastmath::reduce(course - here.heading);
        let d_rate = v * fastmath::sin(err);
        let (wn, zeta) = (self.settings.path_bandwidth, self.settings.path_damping);
        self.lat_int = (self.lat_int + PERIOD * d).clamp(-10.0, 10.0);
        let v_eff = v.max(3.0);
        let a = v_eff * v_eff * ahead.curvature
            - wn * wn * d
            - 2.0 * zeta * wn * d_rate
            - 0.1 * wn * wn * wn * self.lat_int;
        let c = &self.car;
        let delta = (c.wheelbase + c.understeer * v * v) * a / (v_eff * v_eff);
        delta * c.steer_ratio
    }

    /// Shift rules and clutch; returns (gear, clutch, throttle after shift lifts).
    fn transmission(&mut self, vehicle: &Vehicle, throttle: f64, brake: f64) -> (u8, f64, f64) {
        let st = vehicle.state();
        let c = &self.car;
        let dt = PERIOD;
        self.since_shift += dt;
        if self.shifting {
            self.shift_t += dt;
            if self.shift_t < SHIFT_OPEN {
                return (self.gear, 0.0, 0.0);
            }
            if self.shift_t < SHIFT_OPEN + SHIFT_ENGAGE && !st.clutch_locked {
                let f = (self.shift_t - SHIFT_OPEN) / SHIFT_ENGAGE;
                return (self.gear, 0.3 + 0.7 * f, throttle);
            }
            self.shifting = false;
        }
        let we = st.engine_speed;
        let wheel = 0.5 * (st.omega[2] + st.omega[3]);
        let ratio = |g: u8| total_ratio(&self.params.driveline, g);
        // Shift decisions use the engine speed the road speed implies (a spinning wheel does
        // not make a driver change up).
        let road = st.vx.max(0.0) / c.radius;
        let we_road = ratio(self.gear) * road;
        let up = (2200.0 + throttle * (self.settings.upshift_rpm - 2200.0)) * RPM;
        let down = if brake > 0.05 {
            1500.0 * RPM
        } else {
            (1200.0 + throttle * 2000.0) * RPM
        };
        let can_shift = self.since_shift >= SHIFT_HOLD && st.clutch_locked;
        let mut new_gear = self.gear;
        // No upshift while braking or coasting (unless the engine overspeeds).
        let next_ok = ratio(self.gear + 1) * road > down + 300.0 * RPM;
        let wants_up = we_road > up
            && next_ok
            && ((throttle > 0.05 && brake < 0.05) || we > 0.95 * self.params.engine.max_speed);
        if can_shift && (self.gear as usize) < c.gears && wants_up {
            new_gear = self.gear + 1;
        } else if can_shift && self.gear > 1 {
            let lower = ratio(self.gear - 1) * road;
            let kickdown = throttle > 0.9 && lower < 5500.0 * RPM;
            if (we_road < down || kickdown) && lower < up - 500.0 * RPM {
                new_gear = self.gear - 1;
            }
        }
        if !st.clutch_locked && wheel * ratio(1) < 1.5 * c.idle && self.gear > 1 {
            // Rolling slowly with the clutch open: select first for the next start.
            new_gear = 1;
        }
        if new_gear != self.gear {
            let opened = st.clutch_locked;
            self.gear = new_gear;
            self.since_shift = 0.0;
            if opened {
                self.shifting = true;
                self.shift_t = 0.0;
                return (self.gear, 0.0, 0.0);
            }
        }
        // Clutch.
        let wc = ratio(self.gear) * wheel;
        if st.clutch_locked {
            if wc < 1.1 * c.idle && throttle < 0.05 {
                return (self.gear, 0.0, throttle); // about to stall: clutch down
            }
            return (self.gear, 1.0, throttle);
        }
        if throttle < 0.02 {
            return (self.gear, 0.0, throttle);
        }
        // Slipping start: hold the engine near the launch speed.
        let engine = vehicle.engine();
        let target = c.idle + throttle * (self.settings.launch_rpm * RPM - c.idle);
        let torque = engine.torque(we, throttle) + engine.inertia * 20.0 * (we - target);
        // A driver who knows the car feeds in no more torque than the rear tires can take on a
        // dry road (rear load with some transfer), and less when they spin.
        let traction = 1.15 * self.rear_load * c.radius / (c.efficiency * ratio(self.gear));
        let torque = torque.min(self.tc * traction);
        let clutch = (torque / self.params.driveline.clutch_capacity).clamp(0.0, 1.0);
        (self.gear, clutch, throttle)
    }
}
