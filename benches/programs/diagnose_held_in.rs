//! Where the detector's fault-free CUSUM statistics peak: on the held-in logs the thresholds
//! are chosen on, and on the test logs, for both residual sets of the built-in calibration.
//!
//! ```text
//! cargo run --release --example diagnose_held_in -- estimators.json
//! ```
//!
//! For each log (one noise draw, the tuning's own for the held-in logs) and each residual
//! whose largest statistic reaches 30 % of its threshold: the statistic, when, the operating
//! point (speed, ax, ay), whether the yaw network was outside what it learned, its envelope
//! score, the ensemble's spread and the raw residual there.

use vestim::diagnose::calibrate::Calibration;
use vestim::diagnose::detect::{normalise, Cusum};
use vestim::diagnose::residual::{Signals, COUNT, NAMES, SENSOR_NOISE, WINDOW};
use vestim::diagnose::ResidualSet;
use vestim::estimators::integrated::IntegratedModel;
use vestim::experiments::diagnosis::{calibrate_builtin, held_in_logs, test_logs};
use vestim::vehicle::VehicleParams;

fn report(cal: &Calibration, model: &IntegratedModel, logs: &[(String, Signals)], tag: &str) {
    for (label, clean) in logs {
        let mut s = clean.clone();
        s.add_noise(
            &SENSOR_NOISE,
            vestim::rng::stream_seed(cal.config.seed, &format!("held-in {label} 0")),
        );
        let r = cal.residuals(Some(model), &s).expect("residuals");
        let z = normalise(&r, &cal.models);
        let mut line = format!("{tag} {label:30}");
        for i in 0..COUNT {
            let mut c = Cusum::new(cal.nu, f64::INFINITY);
            let (mut m, mut at) = (0.0f64, 0usize);
            for (k, v) in z[i].iter().enumerate().skip(WINDOW) {
                c.step(*v, k);
                if c.statistic() > m {
                    m = c.statistic();
                    at = k;
                }
            }
            if m >= 0.3 * cal.thresholds[i] {
                let env = r
                    .estimates
                    .as_ref()
                    .map(|e| e.yaw_envelope[at])
                    .unwrap_or(f64::NAN);
                line += &format!(
                    "\n    {} {:.0} of {:.0} at {:.1} s (vx {:.0} km/h, ax {:.1}, ay {:.1} m/s^2; outside {}, envelope score {:.2}, spread {:.3} deg/s, residual {:.4})",
                    NAMES[i],
                    m,
                    cal.thresholds[i],
                    s.t[at],
                    s.vx[at] * 3.6,
                    r.op_ax[at],
                    r.op_ay[at],
                    r.outside[at],
                    env,
                    r.spread[at].to_degrees(),
                    r.values[i][at]
                );
            }
        }
        println!("{line}");
    }
}

fn main() {
    let path = std::env::args()
        .nth(1)
        .expect("usage: diagnose_held_in estimators.json");
    let text = std::fs::read_to_string(&path).expect("read the model");
    let model = IntegratedModel::from_json(&text, &path).expect("a model of train-estimators");
    let car = VehicleParams::e30_325i();
    let held = held_in_logs(&car).expect("held-in logs");
    let tests = test_logs(&car).expect("test logs");
    for set in [ResidualSet::Network, ResidualSet::Physics] {
        let cal = calibrate_builtin(set, Some(&model), 1).expect("calibration");
        println!(
            "{} set: yaw_mean window {} samples, operating tolerance {} m/s^2",
            set.name(),
            cal.coefficients.mean_window,
            cal.config.operating_tolerance
        );
        report(&cal, &model, &held, "held-in");
        report(&cal, &model, &tests, "test");
    }
}
