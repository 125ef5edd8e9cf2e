//! The paper's formulas (src/estimators/physics.rs) against the 14-DOF vehicle model, in the
//! situations they were derived for: quasi-static driving. These tests pin the shared sign
//! conventions (ISO 8855: ay > 0 to the left loads the right wheels, a left turn has a
//! positive yaw rate) and show where the formulas' simplifications start to cost accuracy.

use vestim::estimators::physics::{BaselineParams, Physics};
use vestim::log::channels::Wheel;
use vestim::vehicle::{Inputs, Outputs, Vehicle, VehicleParams, DT};

/// Coasts (neutral) from `speed` with a fixed steering-wheel angle for `seconds` and returns
/// the outputs of the last `average` seconds.
fn coast(steering_wheel: f64, speed: f64, seconds: f64, average: f64) -> Vec<Outputs> {
    let params = VehicleParams::e30_325i();
    let mut car = Vehicle::new(&params, 1.0).unwrap();
    car.set_rolling(speed, 0);
    let inputs = Inputs {
        steering_wheel,
        ..Inputs::default()
    };
    let steps = (seconds / DT).round() as usize;
    let keep = (average / DT).round() as usize;
    let mut out = Vec::new();
    for k in 0..steps {
        let mut o = Outputs::default();
        car.step(&inputs, Some(&mut o));
        if k + keep >= steps {
            out.push(o);
        }
    }
    out
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    s / n as f64
}

fn physics() -> (Physics, VehicleParams) {
    let v = VehicleParams::e30_325i();
    (Physics::new(BaselineParams::from(&v)).unwrap(), v)
}

#[test]
fn eq1_matches_the_model_on_a_straight_coast() {
    let (p, _) = physics();
    let out = coast(0.0, 20.0, 3.0, 1.0);
    for w in Wheel::ALL {
        let i = w.index();
        let model = mean(out.iter().map(|o| o.fz[i]));
        let eq1 = mean(out.iter().map(|o| p.fz(o.ax, o.ay)[i]));
        assert!(
            (eq1 - model).abs() < 0.01 * model,
            "{w:?}: eq. 1 {eq1:.1} N, model {model:.1} N"
        );
    }
}

#[test]
fn eq1_follows_the_model_in_a_steady_left_turn() {
    let (p, v) = physics();
    let out = coast(0.5, 20.0, 4.0, 1.0);
    let ay = mean(out.iter().map(|o| o.ay));
    assert!(ay > 3.0, "a left turn: ay {ay}");
    let model: Vec<f64> = (0..4).map(|i| mean(out.iter().map(|o| o.fz[i]))).collect();
    let eq1: Vec<f64> = (0..4)
        .map(|i| mean(out.iter().map(|o| p.fz(o.ax, o.ay)[i])))
        .collect();
    let (fl, fr, rl, rr) = (
        Wheel::FL.index(),
        Wheel::FR.index(),
        Wheel::RL.index(),
        Wheel::RR.index(),
    );
    // Both load the outer (right) wheels.
    for f in [&model, &eq1] {
        assert!(f[fr] > f[fl] && f[rr] > f[rl], "{f:?}");
    }
    // Both carry the weight.
    let weight = v.mass * v.g;
    assert!((eq1.iter().sum::<f64>() - weight).abs() < 1e-6 * weight);
    assert!((model.iter().sum::<f64>() - weight).abs() < 0.01 * weight);
    // The total lateral transfer agrees; its split between the axles is where eq. 1 (split by
    // static axle load) and the model (split by roll stiffness and roll centres) differ.
    let transfer = |f: &[f64]| (f[fr] - f[fl]) + (f[rr] - f[rl]);
    let (te, tm) = (transfer(&eq1), transfer(&model));
    assert!(
        (te - tm).abs() < 0.15 * tm,
        "transfer: eq. 1 {te:.0} N, model {tm:.0} N"
    );
}

#[test]
fn eq4_and_eq3_err_by_the_load_dependent_rolling_radius() {
    let (p, v) = physics();
    let out = coast(0.5, 20.0, 4.0, 1.0);
    let (rl, rr) = (Wheel::RL.index(), Wheel::RR.index());
    let model = mean(out.iter().map(|o| o.yaw_rate));
    assert!(model > 0.1, "a left turn yaws left: {model}");
    // Eq. 4's kinematics hold with each wheel's true rolling radius ...
    let kinematic = mean(
        out.iter()
            .map(|o| (o.omega[rr] * o.r_eff[rr] - o.omega[rl] * o.r_eff[rl]) / v.track_rear),
    );
    assert!(
        (kinematic - model).abs() < 0.03 * model,
        "kinematic {kinematic:.4}, model {model:.4}"
    );
    // ... but with one static radius for both, the loaded outer wheel (smaller radius, so it
    // spins faster) makes eq. 4 overestimate a turn's yaw rate: the assumption that breaks.
    let eq4 = mean(out.iter().map(|o| p.yaw_rate(o.omega[rl], o.omega[rr])));
    assert!(eq4 > 1.05 * model, "eq. 4 {eq4:.4}, model {model:.4}");

    // Eq. 3 on a freely rolling wheel reads 1 - r_stat / r_eff instead of the true small slip.
    let straight = coast(0.0, 20.0, 3.0, 1.0);
    for w in Wheel::ALL {
        let i = w.index();
        let eq3 = mean(straight.iter().map(|o| p.slip(w, o.vx, o.omega[i])));
        let offset = 1.0 - p.r_stat(w) / mean(straight.iter().map(|o| o.r_eff[i]));
        let true_slip = mean(straight.iter().map(|o| o.slip[i]));
        assert!(offset > 0.0);
        assert!(
            (eq3 - (offset + true_slip)).abs() < 2e-3,
            "{w:?}: eq. 3 {eq3:.5}, offset {offset:.5}, model slip {true_slip:.5}"
        );
    }
}

#[test]
fn eq3_with_the_loaded_rolling_radius_reads_the_slip_that_the_static_radius_misses() {
    use vestim::estimators::reference::{Reference, ReferenceParams};
    let v = VehicleParams::e30_325i();
    let r = Reference::new(ReferenceParams::from_vehicle(&v)).unwrap();
    for (steer, seconds) in [(0.0, 3.0), (0.5, 4.0)] {
        let out = coast(steer, 20.0, seconds, 1.0);
        for w in Wheel::ALL {
            let i = w.index();
            // At the model's own load the formula's radius is the model's radius.
            for o in &out {
                let radius = r.rolling_radius(o.fz[i]).unwrap();
                assert!(
                    (radius - o.r_eff[i]).abs() < 2e-4,
                    "{w:?}: {radius} vs {}",
                    o.r_eff[i]
                );
            }
            let true_slip = mean(out.iter().map(|o| o.slip[i]));
            let loaded = mean(
                out.iter()
                    .map(|o| r.slip_loaded(w, o.vx, o.omega[i], o.ax, o.ay).unwrap()),
            );
            let stat = mean(out.iter().map(|o| r.physics().slip(w, o.vx, o.omega[i])));
            let (e_loaded, e_stat) = ((loaded - true_slip).abs(), (stat - true_slip).abs());
            // The static radius reads a slip of a few percent on a freely rolling wheel.
            assert!(
                e_stat > 0.01,
                "{w:?} steer {steer}: static eq. 3 off by {e_stat}"
            );
            // In the turn it still knows only the CoG speed, not each wheel centre's (the
            // inner wheels' centres move slower): it errs by up to about 0.006 there.
            let floor = if steer == 0.0 { 1e-3 } else { 8e-3 };
            assert!(
                e_loaded < 0.3 * e_stat && e_loaded < floor,
                "{w:?} steer {steer}: loaded {e_loaded:.5}, static {e_stat:.5}"
            );
        }
    }
}
