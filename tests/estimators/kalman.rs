//! The single-track extended Kalman filter (src/estimators/kalman.rs) and its tuning on
//! training logs (src/estimators/kalman_fit.rs): Jacobians against finite differences,
//! convergence on a simulated steady corner, a test manoeuvre against crude estimates, and
//! determinism.

use std::sync::OnceLock;
use vestim::data::dataset::LabelledLog;
use vestim::estimators::kalman::{
    AxleTire, KalmanError, KalmanParams, NoiseLevels, Sample, SingleTrackCar, SingleTrackEkf,
};
use vestim::estimators::kalman_fit::{self, FittedFilter, NoiseGrid, YawSource};
use vestim::estimators::physics::{BaselineParams, Physics};
use vestim::estimators::spec::CatalogueConfig;
use vestim::experiments::study::{self, Run};
use vestim::metrics;
use vestim::sim::SimOptions;
use vestim::vehicle::VehicleParams;

/// The simulated logs and the two filters tuned on the training logs (shared with
/// tests/experiments/kalman.rs).
pub(crate) struct Fixture {
    pub car: VehicleParams,
    pub train: Vec<Run>,
    pub dlc: Run,
    pub circle: Run,
    pub wheels: FittedFilter,
    pub gyro: FittedFilter,
}

pub(crate) fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let car = VehicleParams::e30_325i();
        let sim = |m: &str| {
            study::simulate_builtin(&car, m, &SimOptions::default(), m, &mut |_| {}).unwrap()
        };
        let train: Vec<Run> = study::TRAINING.iter().map(|m| sim(m)).collect();
        let (dlc, circle) = (sim(study::DLC), sim("steady_circle"));
        let logs = study::labelled(&train);
        let cat = CatalogueConfig::default();
        let grid = NoiseGrid::default();
        let fit = |s| kalman_fit::fit(&logs, &car, s, &cat, &grid).unwrap();
        let (wheels, gyro) = (fit(YawSource::WheelSpeeds), fit(YawSource::Gyro));
        Fixture {
            car,
            train,
            dlc,
            circle,
            wheels,
            gyro,
        }
    })
}

fn params() -> KalmanParams {
    KalmanParams {
        car: SingleTrackCar::from(&VehicleParams::e30_325i()),
        front: AxleTire::new(95_000.0, -5.0e6).unwrap(),
        rear: AxleTire::new(110_000.0, -9.0e6).unwrap(),
        ay_gain: 1.1,
        noise: NoiseLevels {
            q_vy: 0.1,
            q_r: 0.01,
            r_ay: 0.09,
            r_yaw: 1e-4,
        },
        min_speed: 2.0,
        substeps: 10,
    }
}

/// Central differences of a vector map in each state component.
fn numeric_jacobian(
    f: impl Fn(&nalgebra::Vector2<f64>) -> nalgebra::Vector2<f64>,
    x: nalgebra::Vector2<f64>,
) -> nalgebra::Matrix2<f64> {
    let mut j = nalgebra::Matrix2::zeros();
    for k in 0..2 {
        let h = 1e-6 * (1.0 + x[k].abs());
        let mut up = x;
        let mut down = x;
        up[k] += h;
        down[k] -= h;
        let d = (f(&up) - f(&down)) / (2.0 * h);
        j[(0, k)] = d[0];
        j[(1, k)] = d[1];
    }
    j
}

#[test]
fn the_jacobians_match_finite_differences() {
    let ekf = SingleTrackEkf::new(params()).unwrap();
    // Straight, mild and hard cornering (one axle near its peak), forwards at several speeds.
    let cases = [
        (0.0, 0.0, 20.0, 0.0),
        (0.3, 0.1, 22.0, 0.03),
        (-0.8, -0.35, 15.0, -0.06),
        (0.5, 0.45, 8.0, 0.04),
        (1.2, 0.2, 30.0, 0.01),
    ];
    for (vy, r, vx, delta) in cases {
        let x = nalgebra::Vector2::new(vy, r);
        let checks: [(&str, nalgebra::Matrix2<f64>, nalgebra::Matrix2<f64>); 3] = [
            (
                "df/dx",
                ekf.derivative(&x, vx, delta).1,
                numeric_jacobian(|x| ekf.derivative(x, vx, delta).0, x),
            ),
            (
                "transition",
                ekf.transition(&x, vx, delta, 0.01).1,
                numeric_jacobian(|x| ekf.transition(x, vx, delta, 0.01).0, x),
            ),
            (
                "H",
                ekf.measure(&x, vx, delta).1,
                numeric_jacobian(|x| ekf.measure(x, vx, delta).0, x),
            ),
        ];
        for (name, analytic, numeric) in checks {
            let scale = numeric.abs().max().max(1.0);
            let err = (analytic - numeric).abs().max();
            assert!(
                err < 1e-6 * scale,
                "{name} at vy {vy}, r {r}, vx {vx}, delta {delta}: analytic {analytic} numeric {numeric}"
            );
        }
    }
}

#[test]
fn a_wrong_jacobian_would_be_caught() {
    // The check above can fail: the transition's Jacobian is not df/dx, and differs from the
    // finite differences of the transition by far more than the tolerance.
    let ekf = SingleTrackEkf::new(params()).unwrap();
    let x = nalgebra::Vector2::new(0.3, 0.1);
    let wrong = ekf.derivative(&x, 22.0, 0.03).1;
    let numeric = numeric_jacobian(|x| ekf.transition(x, 22.0, 0.03, 0.01).0, x);
    assert!((wrong - numeric).abs().max() > 1e-6 * numeric.abs().max().max(1.0));
}

/// Samples of the steady circle after the first 5 s (the filter starts at rest, the car on the
/// circle at 5 m/s), up to 7 m/s^2 (0.7 g, the double lane change's peak).
fn steady_rows(log: &vestim::log::Log) -> Vec<usize> {
    let t = log.column("t").unwrap();
    let ay = log.column("ay").unwrap();
    (0..t.len())
        .filter(|&i| t[i] >= 5.0 && ay[i].abs() <= 7.0)
        .collect()
}

#[test]
fn on_a_simulated_steady_corner_the_filter_converges_to_the_simulator() {
    // ISO 4138 constant-radius circle (100 m), speed raised slowly from 5 to 27 m/s (0.03 to
    // 0.8 g, quasi-steady throughout): a corner the training (slalom, straight-line runs) never
    // had. From 5 s on and up to 0.7 g, the gyro filter's sideslip is within 0.25 deg of the
    // simulator's, and the wheel-speed filter's yaw rate within 5 % of its own value
    // (the paper's band for the yaw rate, here per sample rather than of the peak). (Beyond 0.75 g the
    // fitted rear tire reaches its peak, the accelerometer no longer corrects the sideslip, and
    // the estimate drifts: 1.2 deg off at 0.8 g.)
    let f = fixture();
    let log = &f.circle.log;
    let rows = steady_rows(log);
    assert!(rows.len() > 9_000, "{} samples", rows.len());
    let beta = log.column("beta").unwrap();
    let r = log.column("yaw_rate").unwrap();
    let gyro = f.gyro.run(f.circle.labelled()).unwrap();
    let wheels = f.wheels.run(f.circle.labelled()).unwrap();
    let worst_beta = rows
        .iter()
        .map(|&i| (gyro.beta[i] - beta[i]).abs())
        .fold(0.0, f64::max);
    let worst_r = rows
        .iter()
        .map(|&i| ((wheels.yaw_rate[i] - r[i]) / r[i]).abs())
        .fold(0.0, f64::max);
    assert!(
        worst_beta < 0.25_f64.to_radians(),
        "sideslip error up to {:.3} deg",
        worst_beta.to_degrees()
    );
    assert!(
        worst_r < 0.05,
        "yaw rate error up to {:.2} %",
        100.0 * worst_r
    );
    // Crude estimates fail the same bands: the kinematic sideslip l_R r / v_x, and eq. 4 for
    // the yaw rate (rear wheel speeds, static radius).
    let vx = log.column("vx").unwrap();
    let lr = f.car.lr;
    let worst_kin = rows
        .iter()
        .map(|&i| (lr * r[i] / vx[i] - beta[i]).abs())
        .fold(0.0, f64::max);
    assert!(worst_kin > 0.25_f64.to_radians(), "kinematic {worst_kin}");
    let p = Physics::new(BaselineParams::from(&f.car)).unwrap();
    let eq4 = p
        .yaw_rate_series(
            log.column("omega_rl").unwrap(),
            log.column("omega_rr").unwrap(),
        )
        .unwrap();
    let worst_eq4 = rows
        .iter()
        .map(|&i| ((eq4[i] - r[i]) / r[i]).abs())
        .fold(0.0, f64::max);
    assert!(worst_eq4 > 0.05, "eq. 4 within {:.2} %", 100.0 * worst_eq4);
    // A constant would not be this close either: beta on the circle spans more than a degree.
    let span = rows.iter().map(|&i| beta[i]).fold(f64::MIN, f64::max)
        - rows.iter().map(|&i| beta[i]).fold(f64::MAX, f64::min);
    assert!(span > 4.0 * 0.25_f64.to_radians(), "beta span {span}");
}

fn total(y: &[f64], e: &[f64]) -> f64 {
    metrics::total_error_pct(y, e).unwrap()
}

#[test]
fn on_the_double_lane_change_the_filter_beats_crude_estimates() {
    let f = fixture();
    let log = &f.dlc.log;
    let vx = log.column("vx").unwrap();
    let r = log.column("yaw_rate").unwrap();
    let beta = log.column("beta").unwrap();
    let moving: Vec<usize> = (0..vx.len()).filter(|&i| vx[i] >= 2.0).collect();
    let pick = |v: &[f64]| moving.iter().map(|&i| v[i]).collect::<Vec<f64>>();
    let gyro = f.gyro.run(f.dlc.labelled()).unwrap();
    let y = pick(beta);
    let filter = total(&y, &pick(&gyro.beta));
    let zero = total(&y, &vec![0.0; y.len()]);
    let lr = f.car.lr;
    let kinematic: Vec<f64> = moving.iter().map(|&i| lr * r[i] / vx[i]).collect();
    let kin = total(&y, &kinematic);
    assert!(
        filter < 0.5 * zero.min(kin),
        "beta total error: filter {filter:.1} %, beta = 0 {zero:.1} %, kinematic {kin:.1} %"
    );
    // The yaw rate without the gyro beats eq. 4 (rear wheel speeds, static radius).
    let wheels = f.wheels.run(f.dlc.labelled()).unwrap();
    let p = Physics::new(BaselineParams::from(&f.car)).unwrap();
    let eq4 = p
        .yaw_rate_series(
            log.column("omega_rl").unwrap(),
            log.column("omega_rr").unwrap(),
        )
        .unwrap();
    let (kf, e4) = (total(r, &wheels.yaw_rate), total(r, &eq4));
    assert!(
        kf < 0.5 * e4,
        "yaw rate total error: filter {kf:.2} %, eq. 4 {e4:.2} %"
    );
    // The front axle's lateral force beats m a_y l_R / l (eq. 2's axle force).
    let fl = log.column("fy_fl").unwrap();
    let fr = log.column("fy_fr").unwrap();
    let ay = log.column("ay").unwrap();
    let axle: Vec<f64> = fl.iter().zip(fr).map(|(a, b)| a + b).collect();
    let eq2: Vec<f64> = ay
        .iter()
        .map(|a| f.car.mass * a * f.car.lr / f.car.wheelbase)
        .collect();
    let (kf, e2) = (total(&axle, &wheels.axle[0]), total(&axle, &eq2));
    assert!(
        kf < e2,
        "front axle force total error: filter {kf:.2} %, eq. 2 {e2:.2} %"
    );
}

#[test]
fn tuning_and_filtering_are_deterministic() {
    let f = fixture();
    let logs = study::labelled(&f.train);
    let again = kalman_fit::fit(
        &logs,
        &f.car,
        YawSource::WheelSpeeds,
        &CatalogueConfig::default(),
        &NoiseGrid::default(),
    )
    .unwrap();
    assert_eq!(again, f.wheels);
    let a = f.wheels.run(f.dlc.labelled()).unwrap();
    let b = again.run(f.dlc.labelled()).unwrap();
    assert_eq!(a, b);
    // The chosen noise levels are the grid's best on the training logs.
    let best = f
        .wheels
        .report
        .grid
        .iter()
        .map(|p| p.score)
        .fold(f64::INFINITY, f64::min);
    assert_eq!(best, f.wheels.report.score);
    assert_eq!(f.wheels.report.grid.len(), 150);
}

#[test]
fn the_fitted_parameters_are_physical() {
    let f = fixture();
    let p = &f.wheels.params;
    // Two Pacejka '87 tires near 3-4 kN have about 50 kN/rad each; the cubic fall-off puts
    // the peak at a few degrees; the roll adds to the accelerometer's reading.
    for t in [p.front, p.rear] {
        assert!((50_000.0..200_000.0).contains(&t.stiffness), "{t:?}");
        assert!((0.03..0.2).contains(&t.peak_slip()), "{t:?}");
    }
    assert!((1.0..1.3).contains(&p.ay_gain), "{}", p.ay_gain);
    // r_dyn / b_F near 0.29 / 1.407.
    let a = f.wheels.wheel_yaw.a_diff;
    assert!((0.18..0.24).contains(&a), "{a}");
    assert!(f.wheels.report.front_residual_pct < 10.0 && f.wheels.report.rear_residual_pct < 10.0);
}

#[test]
fn bad_inputs_and_logs_are_refused_clearly() {
    let samples = [
        Sample {
            vx: 20.0,
            delta_sw: 0.0,
            ay: 0.0,
            yaw_rate: 0.0,
        },
        Sample {
            vx: 20.0,
            delta_sw: f64::NAN,
            ay: 0.0,
            yaw_rate: 0.0,
        },
    ];
    let e = SingleTrackEkf::run(params(), &[0.0, 0.01], &samples).unwrap_err();
    assert!(
        matches!(
            e,
            KalmanError::NonFinite {
                name: "delta_sw",
                index: 1,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("delta_sw at sample 1"), "{e}");
    // A log without wheel speeds cannot feed the wheel-speed filter.
    let f = fixture();
    let mut log = f.dlc.log.clone();
    let keep: Vec<&str> = log
        .names()
        .into_iter()
        .filter(|n| *n != "omega_fr")
        .collect();
    let cols: Vec<Vec<f64>> = keep
        .iter()
        .map(|n| log.column(n).unwrap().to_vec())
        .collect();
    let info = keep
        .iter()
        .map(|n| vestim::log::ChannelInfo::new(n, "", ""))
        .collect();
    log = vestim::log::Log::from_columns(info, cols).unwrap();
    let err = f
        .wheels
        .run(LabelledLog {
            label: "no-wheels",
            log: &log,
        })
        .unwrap_err();
    assert!(err.to_string().contains("omega_fr"), "{err}");
    // Training logs without cornering cannot fit the tires.
    let straight = [f.train[1].labelled()];
    let err = kalman_fit::fit(
        &straight,
        &f.car,
        YawSource::Gyro,
        &CatalogueConfig::default(),
        &NoiseGrid::default(),
    )
    .unwrap_err();
    assert!(err.to_string().contains("front tire"), "{err}");
}
