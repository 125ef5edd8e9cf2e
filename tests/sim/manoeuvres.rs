//! The built-in manoeuvres: sample counts, finiteness everywhere (standstill and full lock
//! included), the ISO 3888-1 gates, a quiet standstill, the training sets being harder than
//! the validation set, robustness variants, user files and error reporting.

use vestim::log::{channels as ch, Log};
use vestim::sim::{simulate, simulate_with, Manoeuvre, Run, SimError, SimOptions};
use vestim::vehicle::{Outputs, VehicleParams};

fn car() -> VehicleParams {
    VehicleParams::e30_325i()
}

fn sim(name: &str) -> Log {
    simulate(&car(), &Manoeuvre::builtin(name).unwrap(), &mut |_| {}).unwrap()
}

fn peak(log: &Log, name: &str) -> f64 {
    log.column(name)
        .unwrap()
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()))
}

fn assert_physical(name: &str, log: &Log) {
    for c in log.channels() {
        let col = log.column(&c.name).unwrap();
        assert!(
            col.iter().all(|v| v.is_finite()),
            "{name}: {} has a non-finite value",
            c.name
        );
    }
    for w in [ch::FZ_FL, ch::FZ_FR, ch::FZ_RL, ch::FZ_RR] {
        assert!(
            log.column(w).unwrap().iter().all(|f| *f >= 0.0),
            "{name}: {w} negative (lift-off guard)"
        );
    }
    let t = log.column(ch::T).unwrap();
    for (k, w) in t.windows(2).enumerate() {
        assert!(
            (w[1] - w[0] - 0.01).abs() < 1e-9,
            "{name}: sample {k} not at 100 Hz"
        );
    }
}

#[test]
fn paper_sample_counts_and_finite_logs() {
    for (name, samples) in [
        ("slalom", 4000),
        ("velocity_profile", 5500),
        ("double_lane_change", 2300),
        ("cease", 3200),
    ] {
        let log = sim(name);
        assert_eq!(log.len(), samples, "{name}");
        assert_eq!(log.channels().len(), ch::COUNT);
        assert_physical(name, &log);
    }
}

#[test]
fn standstill_and_full_lock_stay_finite_and_quiet() {
    let log = sim("full_lock");
    assert_physical("full_lock", &log);
    let p = car();
    let sw = peak(&log, ch::DELTA_SW);
    assert!(
        (sw - p.steering.ratio * p.steering.max_road_wheel_angle).abs() < 1e-9,
        "reached full lock: {sw}"
    );
    // It really drove round a tight circle at full lock.
    assert!(peak(&log, ch::YAW_RATE) > 0.5, "tight circle");
    // The last 3 s: parked, the steering unwound, nothing moves or rings.
    let n = log.len();
    for name in [
        ch::VX,
        ch::VY,
        ch::YAW_RATE,
        ch::OMEGA_FL,
        ch::OMEGA_RR,
        ch::PITCH_RATE,
        ch::ROLL_RATE,
    ] {
        let tail = &log.column(name).unwrap()[n - 300..];
        assert!(
            tail.iter().all(|v| v.abs() < 1e-3),
            "{name} not at rest at the end"
        );
    }
    let ax = &log.column(ch::AX).unwrap()[n - 300..];
    let mean = ax.iter().sum::<f64>() / ax.len() as f64;
    let jitter = (ax.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / ax.len() as f64).sqrt();
    assert!(jitter < 1e-3, "accelerometer jitter at standstill {jitter}");
}

#[test]
fn cease_ends_at_rest_without_jitter() {
    let log = sim("cease");
    let n = log.len();
    let v = log.column(ch::SPEED).unwrap();
    assert!(
        v[..n / 2].iter().any(|s| (s - 20.0).abs() < 0.3),
        "reaches 72 km/h"
    );
    // Stopped within the last 6 s segment (the body then rocks once on its springs, a
    // physical 1.4 Hz pitch decay); the wheels are held still by the brakes.
    let tail = 30;
    assert!(
        v[n - tail..].iter().all(|s| *s < 2e-3),
        "not at rest at the end"
    );
    for w in [ch::OMEGA_FL, ch::OMEGA_FR, ch::OMEGA_RL, ch::OMEGA_RR] {
        assert!(
            log.column(w).unwrap()[n - tail..].iter().all(|o| *o == 0.0),
            "{w} turns at rest"
        );
    }
    // No numerical chatter once stopped: consecutive accelerometer samples differ little
    // (the smooth pitch decay changes ax by about 0.01 m/s^2 per sample).
    let ax = &log.column(ch::AX).unwrap()[n - 60..];
    let step = ax
        .windows(2)
        .map(|w| (w[1] - w[0]).abs())
        .fold(0.0f64, f64::max);
    assert!(
        step < 0.05,
        "ax chatters at rest: {step} m/s^2 between samples"
    );
    // The pedal is released abruptly mid-curve: throttle drops to zero while ay is high.
    let th = log.column(ch::THROTTLE).unwrap();
    let ay = log.column(ch::AY_ROAD).unwrap();
    let t = log.column(ch::T).unwrap();
    let release = (1..n)
        .find(|&k| t[k] > 20.0 && th[k - 1] > 0.3 && th[k] == 0.0)
        .expect("pedal released");
    assert!(
        (t[release] - 21.0).abs() < 0.05 && ay[release] > 3.0,
        "released at {} s with ay {}",
        t[release],
        ay[release]
    );
}

#[test]
fn velocity_profile_ends_parked_and_still() {
    let log = sim("velocity_profile");
    let n = log.len();
    // At least the last second is a standstill on the brakes: nothing moves at all.
    for name in [
        ch::SPEED,
        ch::YAW_RATE,
        ch::PITCH_RATE,
        ch::OMEGA_FL,
        ch::OMEGA_RL,
    ] {
        let tail = &log.column(name).unwrap()[n - 100..];
        assert!(tail.iter().all(|v| v.abs() < 1e-4), "{name} not at rest");
    }
    let ax = &log.column(ch::AX).unwrap()[n - 100..];
    let spread =
        ax.iter().fold(f64::MIN, |m, v| m.max(*v)) - ax.iter().fold(f64::MAX, |m, v| m.min(*v));
    assert!(
        spread < 1e-3,
        "accelerometer moves at rest by {spread} m/s^2"
    );
    assert!(
        peak(&log, ch::SPEED) > 30.0 && peak(&log, ch::AX_ROAD) > 8.0,
        "a hard profile"
    );
}

#[test]
fn double_lane_change_stays_inside_the_iso3888_1_gates() {
    let p = car();
    let m = Manoeuvre::builtin("double_lane_change").unwrap();
    let lanes = m.path.as_ref().unwrap().iso3888(p.width).unwrap().lanes();
    let mut run = Run::new(&p, &m, &SimOptions::default()).unwrap();
    let rear = p.length - p.lf - p.front_overhang;
    let front = p.lf + p.front_overhang;
    let mut worst = f64::MIN;
    let mut inside = [false; 3];
    while !run.finished() {
        run.step(None).unwrap();
        let s = run.vehicle().state();
        let (sn, cs) = s.psi.sin_cos();
        // Points along the car's outline: its two sides at 9 stations from rear to front.
        for k in 0..=8 {
            let bx = -rear + (front + rear) * k as f64 / 8.0;
            for by in [0.5 * p.width, -0.5 * p.width] {
                let x = s.x + bx * cs - by * sn;
                let y = s.y + bx * sn + by * cs;
                for (i, l) in lanes.iter().enumerate() {
                    if x >= l.x_start && x <= l.x_end {
                        inside[i] = true;
                        worst = worst.max((y - l.y_centre).abs() - 0.5 * l.width);
                    }
                }
            }
        }
    }
    assert!(inside.iter().all(|b| *b), "drove through all three lanes");
    assert!(
        worst < 0.0,
        "the car touches a cone line: {worst:.3} m outside"
    );
    eprintln!(
        "ISO 3888-1 at 80 km/h: closest approach to a cone line {:.3} m",
        -worst
    );
}

#[test]
fn training_sets_are_harder_than_the_validation_set() {
    let slalom = sim("slalom");
    let profile = sim("velocity_profile");
    let dlc = sim("double_lane_change");
    // The paper: "the turns in slalom are harder and the speed and braking in the velocity
    // profile are more abrupt than the ones in the double lane change".
    assert!(peak(&slalom, ch::AY_ROAD) > 1.1 * peak(&dlc, ch::AY_ROAD));
    // Both run at 80 km/h, where yaw rate follows lateral acceleration (r = ay / v).
    assert!(peak(&slalom, ch::YAW_RATE) > 1.1 * peak(&dlc, ch::YAW_RATE));
    assert!(peak(&slalom, ch::ROLL) > peak(&dlc, ch::ROLL));
    assert!(peak(&profile, ch::AX_ROAD) > 5.0 * peak(&dlc, ch::AX_ROAD));
    assert!(peak(&profile, ch::SPEED) > peak(&dlc, ch::SPEED));
    // The DLC keeps the slip well below 10 % (as in the paper's figure 6).
    for w in [ch::SLIP_FL, ch::SLIP_FR, ch::SLIP_RL, ch::SLIP_RR] {
        assert!(peak(&dlc, w) < 0.1, "{w}");
    }
}

#[test]
fn robustness_variants_run_heavy_wet_and_fast() {
    // The loaded car and the wet road at 80 km/h spin (see `experiments::robustness`): this
    // test checks that the model runs through them, not that the driver holds the car.
    let free = || SimOptions {
        control_limits: None,
        ..SimOptions::default()
    };
    let p = car().scaled_load(1.2, 0.05);
    let m = Manoeuvre::builtin("double_lane_change").unwrap();
    let base = simulate(&car(), &m, &mut |_| {}).unwrap();
    for opts in [
        free(),
        SimOptions {
            friction_scale: 0.5,
            ..free()
        },
        SimOptions {
            speed_scale: 1.1,
            ..free()
        },
    ] {
        let log = simulate_with(&p, &m, &opts, &mut |_| {}).unwrap();
        assert_eq!(log.len(), base.len());
        assert_physical("dlc variant", &log);
    }
    // A heavier car presses harder on the road at rest.
    let heavy = simulate_with(&p, &m, &free(), &mut |_| {}).unwrap();
    let fz = |l: &Log| l.column(ch::FZ_RL).unwrap()[0];
    assert!((fz(&heavy) / fz(&base) - 1.2).abs() < 0.02);
    // On a road of half the grip the car cannot generate more than about half the lateral acceleration.
    let wet = simulate_with(
        &car(),
        &m,
        &SimOptions {
            friction_scale: 0.5,
            ..free()
        },
        &mut |_| {},
    )
    .unwrap();
    assert!(
        peak(&wet, ch::AY_ROAD) < 0.6 * 9.81,
        "{}",
        peak(&wet, ch::AY_ROAD)
    );
    // A faster run starts faster.
    let fast = simulate_with(
        &car(),
        &m,
        &SimOptions {
            speed_scale: 1.1,
            ..free()
        },
        &mut |_| {},
    )
    .unwrap();
    assert!((fast.column(ch::VX).unwrap()[0] / base.column(ch::VX).unwrap()[0] - 1.1).abs() < 1e-9);
}

#[test]
fn user_files_progress_and_errors() {
    let dir = std::env::temp_dir().join(format!("vestim-sim-manoeuvres-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("roll.toml");
    std::fs::write(
        &file,
        r#"
name = "roll"
description = "roll out"
initial_speed = 10.0
[[segment]]
until = { speed_below = 9.0, timeout = 20.0 }
longitudinal = { kind = "accpedal", throttle = 0.0 }
lateral = { kind = "straight" }
"#,
    )
    .unwrap();
    let m = Manoeuvre::resolve(file.to_str().unwrap()).unwrap();
    let mut calls = Vec::new();
    let log = simulate(&car(), &m, &mut |p| calls.push(p)).unwrap();
    let v = log.column(ch::VX).unwrap();
    assert!(
        v[v.len() - 1] <= 9.01 && v[v.len() - 1] > 8.9,
        "ends when the speed condition is met"
    );
    assert!(!calls.is_empty() && calls.last().unwrap().fraction() == 1.0);
    assert!(calls.windows(2).all(|w| w[1].t >= w[0].t));

    // A speed that is never reached times out with a clear error.
    let stuck = std::fs::read_to_string(&file).unwrap().replace(
        "speed_below = 9.0, timeout = 20.0",
        "speed_above = 90.0, timeout = 2.0",
    );
    let m = Manoeuvre::from_toml_str(&stuck, "stuck.toml").unwrap();
    match simulate(&car(), &m, &mut |_| {}) {
        Err(e @ SimError::SegmentTimeout { segment: 1, .. }) => {
            assert!(e.to_string().contains("timeout"), "{e}")
        }
        other => panic!("expected a timeout, got {other:?}"),
    }
    // Unknown names list the built-ins; bad vehicles name the key.
    let e = Manoeuvre::resolve("no_such_manoeuvre")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("double_lane_change") && e.contains("slalom"),
        "{e}"
    );
    let mut bad = car();
    bad.front.spring_rate = -1.0;
    let e = simulate(&bad, &Manoeuvre::builtin("cease").unwrap(), &mut |_| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("front.spring_rate"), "{e}");
}

#[test]
fn run_exposes_the_millisecond_state() {
    let p = car();
    let m = Manoeuvre::builtin("double_lane_change").unwrap();
    let mut run = Run::new(&p, &m, &SimOptions::default()).unwrap();
    let mut o = Outputs::default();
    let mut steps = 0;
    while !run.finished() {
        run.step(Some(&mut o)).unwrap();
        steps += 1;
    }
    assert_eq!(steps, 23_000);
    assert!((run.time() - 23.0).abs() < 1e-9);
    assert!(
        (o.t - (23.0 - 0.001)).abs() < 1e-9,
        "outputs are at the start of the last step"
    );
}
