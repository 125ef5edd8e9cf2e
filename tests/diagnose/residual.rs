//! The residuals' excitation signals: a fault on one sensor cannot hide the manoeuvre from the
//! error models.

use vestim::diagnose::residual::{compute, fit_coefficients, Geometry, Signals, SENSOR_NOISE};
use vestim::diagnose::{Fault, FaultKind, ResidualSet, Sensor};
use vestim::sim::{simulate, Manoeuvre};
use vestim::vehicle::VehicleParams;

#[test]
fn a_lost_or_stuck_steering_signal_does_not_hide_the_steering_from_the_error_models() {
    // The lane change steers from about 3 s on; the steering sensor fails at 2 s.
    let car = VehicleParams::e30_325i();
    let log = simulate(
        &car,
        &Manoeuvre::builtin("double_lane_change").unwrap(),
        &mut |_| {},
    )
    .unwrap();
    let mut healthy = Signals::from_log(&log.slice(0..1200), "dlc").unwrap();
    healthy.add_noise(&SENSOR_NOISE, 11);
    let g = Geometry::from(&car);
    let c = fit_coefficients(&[&healthy], &g);
    let base = compute(ResidualSet::Physics, &g, &c, &healthy, None);
    let (from, to) = (
        healthy.t.partition_point(|t| *t < 2.5),
        healthy.t.partition_point(|t| *t < 12.0),
    );
    let sum = |v: &[f64]| v[from..to].iter().sum::<f64>();
    let steering = sum(&base.steer_rate);
    assert!(steering > 0.0);
    for kind in [FaultKind::Dropout, FaultKind::StuckAt] {
        let mut s = healthy.clone();
        s.apply(&[Fault {
            sensor: Sensor::SteeringWheel,
            kind,
            onset: 2.0,
            duration: None,
            size: None,
            rate: 0.0,
            seed: 1,
        }]);
        let r = compute(ResidualSet::Physics, &g, &c, &s, None);
        // The sensor's own rate is 0 after the fault; the relation's rate from ay and the yaw
        // rate still sees the lane change (it lags the steering, so it is smaller).
        let sensor_only: f64 = s.sensor(Sensor::SteeringWheel)[from..to]
            .windows(2)
            .map(|w| (w[1] - w[0]).abs())
            .sum();
        assert_eq!(sensor_only, 0.0, "{kind:?}");
        let seen = sum(&r.steer_rate);
        assert!(
            seen > 0.4 * steering,
            "{kind:?}: the error models see {seen:.3} of {steering:.3}"
        );
    }
    // A gyro fault moves one of the relation's two rates only: spikes on the gyro leave the
    // steering rate where the healthy sensors put it.
    let mut s = healthy.clone();
    s.apply(&[Fault {
        sensor: Sensor::YawRate,
        kind: FaultKind::Spikes,
        onset: 2.0,
        duration: None,
        size: Some(20f64.to_radians()),
        rate: 5.0,
        seed: 1,
    }]);
    let r = compute(ResidualSet::Physics, &g, &c, &s, None);
    let spiky = sum(&r.steer_rate);
    assert!(spiky < 1.2 * steering, "{spiky:.3} against {steering:.3}");
}
