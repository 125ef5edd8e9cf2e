//! Physical checks of the full-vehicle model against closed-form vehicle dynamics:
//! statics, the paper's eq. 1 (quasi-static load transfer), ISO 4138 steady-state circular
//! driving against the linear single-track model, straight-line performance and coast-down.
//!
//! The reference formulas are written out here from the parameters, independently of the
//! model's code.

use vestim::log::{channels as ch, Log};
use vestim::sim::{simulate, Manoeuvre};
use vestim::vehicle::{Inputs, Outputs, Vehicle, VehicleParams};

fn car() -> VehicleParams {
    VehicleParams::e30_325i()
}

fn run(toml: &str) -> Log {
    let m = Manoeuvre::from_toml_str(toml, "test manoeuvre").unwrap();
    simulate(&car(), &m, &mut |_| {}).unwrap()
}

/// Mean of a channel over the samples with `t0 <= t < t1`.
fn mean(log: &Log, name: &str, t0: f64, t1: f64) -> f64 {
    let t = log.column(ch::T).unwrap();
    let c = log.column(name).unwrap();
    let v: Vec<f64> = t
        .iter()
        .zip(c)
        .filter(|(t, _)| **t >= t0 && **t < t1)
        .map(|(_, c)| *c)
        .collect();
    assert!(!v.is_empty(), "no samples of {name} in [{t0}, {t1})");
    v.iter().sum::<f64>() / v.len() as f64
}

/// Paper eq. 1 generalised to the four wheels: the axle load from longitudinal transfer,
/// split left/right by lateral transfer proportional to the axle load.
fn eq1(p: &VehicleParams, ax: f64, ay: f64) -> [f64; 4] {
    let (m, l, h, g) = (p.mass, p.wheelbase, p.h_cog, p.g);
    let front = m * (p.lr / l * g - h / l * ax);
    let rear = m * (p.lf / l * g + h / l * ax);
    let df = front * h * ay / (p.track_front * g);
    let dr = rear * h * ay / (p.track_rear * g);
    [
        0.5 * front - df,
        0.5 * front + df,
        0.5 * rear - dr,
        0.5 * rear + dr,
    ]
}

#[test]
fn standstill_loads_are_the_static_axle_split_and_sum_to_mg() {
    let p = car();
    let mut v = Vehicle::new(&p, 1.0).unwrap();
    // Disturb the body and let it settle: the equilibrium is found, not imposed.
    {
        let s = v.state_mut();
        s.z = 0.03;
        s.roll = 0.02;
        s.pitch = -0.01;
        s.zu = [0.004, -0.002, 0.001, 0.003];
    }
    let hold = Inputs {
        brake: 0.3,
        ..Inputs::default()
    };
    let mut o = Outputs::default();
    for _ in 0..8000 {
        v.step(&hold, Some(&mut o));
    }
    let mg = p.mass * p.g;
    let front = mg * p.lr / p.wheelbase / 2.0;
    let rear = mg * p.lf / p.wheelbase / 2.0;
    let expect = [front, front, rear, rear];
    let sum: f64 = o.fz.iter().sum();
    assert!((sum - mg).abs() < 1e-6 * mg, "sum Fz {sum} vs m g {mg}");
    for (i, (fz, e)) in o.fz.iter().zip(expect).enumerate() {
        assert!((fz - e).abs() < 1e-6 * mg, "wheel {i}: {fz} vs {e}");
    }
    assert!(
        (o.az - p.g).abs() < 1e-4 && o.ax.abs() < 1e-4 && o.ay.abs() < 1e-4,
        "accelerometer at rest: {} {} {}",
        o.ax,
        o.ay,
        o.az
    );
    assert!(
        o.roll.abs() < 1e-5 && o.pitch.abs() < 1e-5 && o.z.abs() < 1e-5,
        "back to the design attitude"
    );
    assert!(
        o.x.abs() < 1e-3 && o.omega.iter().all(|w| *w == 0.0),
        "held by the brakes"
    );
}

#[test]
fn eq1_matches_simulated_loads_in_steady_cornering() {
    // Steady circle R = 100 m at 15 and 20 m/s (ay about 2.3 and 4 m/s^2).
    let p = car();
    for v in [15.0, 20.0] {
        let log = run(&format!(
            r#"
name = "circle"
description = "steady circle"
duration = 25.0
initial_speed = {v}
[path]
kind = "circle"
radius = 100.0
turns = 2.0
[[segment]]
until = {{ time = 25.0 }}
longitudinal = {{ kind = "cruise", speed = {v} }}
lateral = {{ kind = "path" }}
"#
        ));
        let (ax, ay) = (
            mean(&log, ch::AX, 18.0, 25.0),
            mean(&log, ch::AY, 18.0, 25.0),
        );
        let expect = eq1(&p, ax, ay);
        let stat = p.static_wheel_loads();
        for (i, name) in [ch::FZ_FL, ch::FZ_FR, ch::FZ_RL, ch::FZ_RR]
            .iter()
            .enumerate()
        {
            let fz = mean(&log, name, 18.0, 25.0);
            // Eq. 1 splits the lateral transfer by axle load; the car splits it by roll
            // stiffness and roll-centre heights (front-heavier): 6 % of the static load.
            assert!(
                (fz - expect[i]).abs() < 0.06 * stat[i],
                "v {v}: {name} simulated {fz:.0} N, eq. 1 {:.0} N (static {:.0})",
                expect[i],
                stat[i]
            );
        }
        // The total lateral transfer is fixed by the moment balance alone: within 3 %.
        let transfer = |a: &str, b: &str, t: f64| {
            (mean(&log, b, 18.0, 25.0) - mean(&log, a, 18.0, 25.0)) * t / 2.0
        };
        let total = transfer(ch::FZ_FL, ch::FZ_FR, p.track_front)
            + transfer(ch::FZ_RL, ch::FZ_RR, p.track_rear);
        let moment = p.mass * ay * p.h_cog;
        assert!(
            (total - moment).abs() < 0.03 * moment,
            "v {v}: transfer moment {total:.0} vs m ay h {moment:.0}"
        );
    }
}

#[test]
fn eq1_matches_simulated_loads_in_steady_braking() {
    let p = car();
    let log = run(r#"
name = "brake"
description = "steady braking at 4 m/s^2"
initial_speed = 28.0
[[segment]]
until = { time = 5.0 }
longitudinal = { kind = "cruise", ramp_to = 8.0, ramp_time = 5.0 }
lateral = { kind = "straight" }
"#);
    let ax = mean(&log, ch::AX, 2.0, 4.5);
    assert!(
        (ax + 4.0).abs() < 0.4,
        "decelerating at about 4 m/s^2: {ax}"
    );
    let expect = eq1(&p, ax, 0.0);
    let stat = p.static_wheel_loads();
    for (i, name) in [ch::FZ_FL, ch::FZ_FR, ch::FZ_RL, ch::FZ_RR]
        .iter()
        .enumerate()
    {
        let fz = mean(&log, name, 2.0, 4.5);
        assert!(
            (fz - expect[i]).abs() < 0.03 * stat[i],
            "{name}: simulated {fz:.0} N, eq. 1 {:.0} N",
            expect[i]
        );
    }
}

/// Linear single-track reference from the parameters: axle cornering stiffnesses from the
/// Magic Formula at the static loads (Milliken and Milliken 1995, ch. 5), plus roll steer
/// times the quasi-static suspension roll gradient (Gillespie 1992, §8).
fn linear_understeer(p: &VehicleParams) -> f64 {
    let tire = vestim::vehicle::TireModel::new(p.tire.pacejka);
    let fz = p.static_wheel_loads();
    let cf = 2.0 * tire.coefficients(fz[0]).ky;
    let cr = 2.0 * tire.coefficients(fz[2]).ky;
    let k_tires = p.mass / p.wheelbase * (p.lr / cf - p.lf / cr);
    // Roll gradient: sprung mass ms at height hs above the ground, roll axis through the
    // roll centres, roll stiffness of springs (k t^2 / 2) and bars (k t^2).
    let mu = 2.0 * (p.front.unsprung_mass + p.rear.unsprung_mass);
    let ms = p.mass - mu;
    let rw = [p.r_stat_front(), p.r_stat_rear()];
    let hs = (p.mass * p.h_cog
        - 2.0 * (p.front.unsprung_mass * rw[0] + p.rear.unsprung_mass * rw[1]))
        / ms;
    let xs = -(2.0 * p.front.unsprung_mass * p.lf - 2.0 * p.rear.unsprung_mass * p.lr) / ms;
    let (hf, hr) = (p.front.roll_centre_height, p.rear.roll_centre_height);
    let e = hs - (hr + (hf - hr) * (xs + p.lr) / p.wheelbase);
    let k_roll = 0.5 * p.front.spring_rate * p.track_front.powi(2)
        + p.front.anti_roll_rate * p.track_front.powi(2)
        + 0.5 * p.rear.spring_rate * p.track_rear.powi(2)
        + p.rear.anti_roll_rate * p.track_rear.powi(2);
    // The tires deflect under the whole lateral transfer too (roll M h / K_t), and the
    // suspension carries the gravity moment of that extra roll.
    let k_tires_roll =
        0.5 * p.tire.vertical_stiffness * (p.track_front.powi(2) + p.track_rear.powi(2));
    let tire_roll = p.mass * p.h_cog / k_tires_roll;
    let roll_gradient = ms * e * (1.0 + p.g * tire_roll) / (k_roll - ms * p.g * e);
    k_tires + (p.front.roll_understeer + p.rear.roll_understeer) * roll_gradient
}

#[test]
fn steady_circle_iso4138_agrees_with_the_single_track_model() {
    // Constant radius 100 m, speed held on plateaus (quasi-steady), ay 0.25 to 1.2 m/s^2:
    // small enough for the linear model (load transfer and tire curvature are second order).
    let p = car();
    let r = 100.0;
    let speeds = [5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0];
    let mut table = String::from("[0.0, 5.0]");
    let mut windows = Vec::new();
    for (k, v) in speeds.iter().enumerate() {
        let t0 = 15.0 * k as f64;
        table.push_str(&format!(", [{}, {v}], [{}, {v}]", t0 + 3.0, t0 + 15.0));
        windows.push((*v, t0 + 10.0, t0 + 15.0));
    }
    let duration = 15.0 * speeds.len() as f64;
    let log = run(&format!(
        r#"
name = "iso4138"
description = "constant radius"
duration = {duration}
initial_speed = 5.0
[path]
kind = "circle"
radius = {r}
turns = 4.0
[[segment]]
until = {{ time = {duration} }}
longitudinal = {{ kind = "profile", by = "time", table = [{table}] }}
lateral = {{ kind = "path" }}
"#
    ));
    let mut ay_pts = Vec::new();
    let mut delta_pts = Vec::new();
    for &(v, t0, t1) in &windows {
        let speed = mean(&log, ch::SPEED, t0, t1);
        let yaw = mean(&log, ch::YAW_RATE, t0, t1);
        let ay = mean(&log, ch::AY_ROAD, t0, t1);
        // Radius actually driven by the CoG (centre of the circle at (0, R)).
        let x = mean(&log, ch::X, t1 - 0.02, t1);
        let y = mean(&log, ch::Y, t1 - 0.02, t1);
        let radius = (x * x + (y - r).powi(2)).sqrt();
        assert!((radius - r).abs() < 0.05, "CoG on the circle: {radius}");
        assert!((speed - v).abs() < 0.05, "speed held: {speed} vs {v}");
        // Kinematics of steady circular motion: yaw rate v/R and lateral acceleration v^2/R.
        assert!(
            (yaw - speed / radius).abs() < 0.005 * speed / radius,
            "yaw rate {yaw} vs v/R {}",
            speed / radius
        );
        assert!(
            (ay - speed * speed / radius).abs() < 0.01 * speed * speed / radius,
            "ay {ay} vs v^2/R"
        );
        // An accelerometer also feels gravity through the roll angle.
        let ay_meas = mean(&log, ch::AY, t0, t1);
        let roll = mean(&log, ch::ROLL, t0, t1);
        assert!(
            (ay_meas - (ay * roll.cos() + p.g * roll.sin())).abs() < 0.02,
            "accelerometer ay {ay_meas}"
        );
        ay_pts.push(ay);
        let sw = mean(&log, ch::DELTA_SW, t0, t1);
        delta_pts.push(sw / p.steering.ratio);
    }
    // Understeer gradient: slope of the mean road-wheel angle against ay at constant radius.
    let n = ay_pts.len() as f64;
    let (sx, sy) = (
        ay_pts.iter().sum::<f64>() / n,
        delta_pts.iter().sum::<f64>() / n,
    );
    let sxy: f64 = ay_pts
        .iter()
        .zip(&delta_pts)
        .map(|(x, y)| (x - sx) * (y - sy))
        .sum();
    let sxx: f64 = ay_pts.iter().map(|x| (x - sx).powi(2)).sum();
    let k_sim = sxy / sxx;
    let k_lin = linear_understeer(&p);
    // Intercept: the Ackermann angle l/R.
    let intercept = sy - k_sim * sx;
    assert!(
        (intercept - p.wheelbase / r).abs() < 0.03 * p.wheelbase / r,
        "l/R {intercept} vs {}",
        p.wheelbase / r
    );
    assert!(
        (k_sim - k_lin).abs() < 0.15 * k_lin,
        "understeer gradient: simulated {k_sim:.5} rad/(m/s^2), linear single track {k_lin:.5}"
    );
    assert!(k_sim > 0.0, "the E30 understeers");
    eprintln!(
        "ISO 4138 R = {r} m: K simulated {k_sim:.5}, linear {k_lin:.5} rad/(m/s^2) ({:+.1} %), l/R {intercept:.5} vs {:.5}",
        100.0 * (k_sim / k_lin - 1.0),
        p.wheelbase / r
    );
}

#[test]
fn yaw_rate_gain_agrees_with_the_single_track_model() {
    // Constant speed 20 m/s, small fixed steering-wheel angle (ay about 1.5 m/s^2).
    let p = car();
    let v = 20.0;
    let sw = 0.3;
    let log = run(&format!(
        r#"
name = "step steer"
description = "fixed small steer"
duration = 12.0
initial_speed = {v}
[[segment]]
until = {{ time = 12.0 }}
longitudinal = {{ kind = "cruise", speed = {v} }}
lateral = {{ kind = "fixed", angle = {sw} }}
"#
    ));
    let yaw = mean(&log, ch::YAW_RATE, 8.0, 12.0);
    let speed = mean(&log, ch::SPEED, 8.0, 12.0);
    let delta = sw / p.steering.ratio;
    let gain_sim = yaw / delta;
    let gain_lin = speed / (p.wheelbase + linear_understeer(&p) * speed * speed);
    eprintln!("yaw-rate gain at {speed:.1} m/s: simulated {gain_sim:.3}, linear {gain_lin:.3} 1/s");
    assert!(
        (gain_sim - gain_lin).abs() < 0.10 * gain_lin,
        "yaw-rate gain: simulated {gain_sim:.2} 1/s, linear single track {gain_lin:.2} 1/s"
    );
}

fn first_time(log: &Log, name: &str, pred: impl Fn(f64) -> bool) -> f64 {
    let t = log.column(ch::T).unwrap();
    let c = log.column(name).unwrap();
    t[c.iter().position(|v| pred(*v)).expect("condition reached")]
}

#[test]
fn full_throttle_acceleration_is_plausible() {
    let log = run(r#"
name = "wot"
description = "full throttle from rest"
duration = 14.0
[[segment]]
until = { time = 14.0 }
longitudinal = { kind = "accpedal", throttle = 1.0 }
lateral = { kind = "straight" }
"#);
    let t60 = first_time(&log, ch::SPEED, |v| v >= 60.0 * 0.44704);
    let t100 = first_time(&log, ch::SPEED, |v| v >= 100.0 / 3.6);
    // Published 0-60 mph: 7.6 s (1988 US 325i); magazines measured 0-100 km/h in 8-8.5 s.
    assert!((6.8..=8.6).contains(&t60), "0-60 mph in {t60:.2} s");
    assert!((7.2..=9.5).contains(&t100), "0-100 km/h in {t100:.2} s");
    // Never faster than the grip of the driven rear axle allows, with its load raised by the
    // longitudinal transfer: ax <= mu g (lf/l) / (1 - mu h/l), mu = 1.1 (tire peak).
    let p = car();
    let mu = 1.1;
    let bound = mu * p.g * (p.lf / p.wheelbase) / (1.0 - mu * p.h_cog / p.wheelbase);
    let ax_max = log
        .column(ch::AX_ROAD)
        .unwrap()
        .iter()
        .fold(0.0f64, |m, v| m.max(*v));
    assert!(
        ax_max < bound,
        "ax {ax_max} above the traction bound {bound}"
    );
    eprintln!(
        "0-60 mph {t60:.2} s, 0-100 km/h {t100:.2} s, peak ax {ax_max:.2} m/s^2 (bound {bound:.2})"
    );
}

#[test]
fn braking_distance_from_100_kmh_is_plausible() {
    let v0 = 100.0 / 3.6;
    let log = run(&format!(
        r#"
name = "brake"
description = "full braking from 100 km/h"
duration = 6.0
initial_speed = {v0}
[[segment]]
until = {{ time = 6.0 }}
longitudinal = {{ kind = "accpedal", brake = [[0.0, 0.0], [0.15, 1.0]] }}
lateral = {{ kind = "straight" }}
"#
    ));
    let t_stop = first_time(&log, ch::SPEED, |v| v < 0.01);
    let x = log.column(ch::X).unwrap();
    let dist = x[x.len() - 1];
    // Period tests of the E30 report 100-0 km/h in roughly 40-45 m; physics bounds it below
    // by v^2 / (2 mu g) with mu about 1.05.
    assert!(
        (37.0..=48.0).contains(&dist),
        "braking distance {dist:.1} m"
    );
    assert!(
        dist > v0 * v0 / (2.0 * 1.1 * 9.81),
        "faster than the tires allow"
    );
    assert!(t_stop < 4.0, "stopped after {t_stop} s");
    eprintln!("100-0 km/h: {dist:.1} m in {t_stop:.2} s");
}

#[test]
fn coasting_decelerates_by_drag_and_rolling_resistance_alone() {
    let p = car();
    let mut v = Vehicle::new(&p, 1.0).unwrap();
    v.set_rolling(30.0, 0); // neutral
    let inputs = Inputs::default();
    let mut o = Outputs::default();
    // Let the tire deflections settle.
    for _ in 0..2000 {
        v.step(&inputs, None);
    }
    let rho_cda = p.aero.air_density * p.aero.drag_coefficient * p.aero.frontal_area;
    let wheel_inertia = 2.0 * (p.front.wheel_inertia + p.rear.wheel_inertia);
    let r = 0.5 * (p.r_stat_front() + p.r_stat_rear());
    let m_eff = p.mass + wheel_inertia / (r * r);
    let mut checked = 0;
    for k in 0..20_000 {
        v.step(&inputs, Some(&mut o));
        if k % 2000 == 0 {
            let speed = o.vx;
            let fr = p.tire.rolling_resistance + p.tire.rolling_resistance_v2 * speed * speed;
            let decel = (0.5 * rho_cda * speed * speed + fr * p.mass * p.g) / m_eff;
            assert!(
                (-o.ax_road - decel).abs() < 0.02 * decel,
                "at {speed:.2} m/s: decel {:.4} vs drag + rolling {decel:.4}",
                -o.ax_road
            );
            assert!(
                o.fx.iter().all(|f| *f < 0.0),
                "no wheel drives or brakes: {:?}",
                o.fx
            );
            checked += 1;
        }
    }
    assert_eq!(checked, 10);
    assert!(o.vx > 10.0 && o.vx < 30.0);
}
