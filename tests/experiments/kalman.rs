//! The Kalman filter beside the networks and the formulas (src/experiments/kalman.rs): each
//! estimate is judged on its estimator's own samples, and the comparison reads the network and
//! formula rows of the same log and estimator.

use crate::estimators::kalman::fixture;
use vestim::estimators::evaluate::{EvalRow, EvalTable, Method, Segment};
use vestim::estimators::kalman_fit::YawSource;
use vestim::estimators::spec::{self, CatalogueConfig, Variable};
use vestim::experiments::kalman::{self, KalmanFilters};
use vestim::metrics::{self, Metrics};

fn filters() -> KalmanFilters {
    let f = fixture();
    KalmanFilters {
        wheel_speeds: f.wheels.clone(),
        gyro: f.gyro.clone(),
    }
}

#[test]
fn each_estimate_is_judged_on_its_estimators_samples_by_the_right_filter() {
    let f = fixture();
    let specs = spec::catalogue(&CatalogueConfig::default());
    let rows = kalman::evaluate_kalman(&filters(), &specs, f.dlc.labelled()).unwrap();
    // Four lateral forces, the yaw rate and the sideslip; no Fz or slip.
    let names: Vec<&str> = rows.iter().map(|r| r.estimator.as_str()).collect();
    assert_eq!(
        names,
        ["fy_fl", "fy_fr", "fy_rl", "fy_rr", "yaw_rate", "beta"]
    );
    for r in &rows {
        let s = spec::find(&specs, &r.estimator).unwrap();
        let ex = vestim::data::dataset::extract(s, f.dlc.labelled()).unwrap();
        let m = r.metrics.unwrap();
        assert_eq!(m.n, ex.len(), "{}", r.estimator);
        let want = if r.variable == Variable::Beta {
            YawSource::Gyro
        } else {
            YawSource::WheelSpeeds
        };
        assert_eq!(r.source, want);
    }
    // The sideslip row is the gyro filter's estimate on the moving samples.
    let beta = rows.iter().find(|r| r.estimator == "beta").unwrap();
    let series = f.gyro.run(f.dlc.labelled()).unwrap();
    let s = spec::find(&specs, "beta").unwrap();
    let ex = vestim::data::dataset::extract(s, f.dlc.labelled()).unwrap();
    let e = vestim::data::dataset::select_rows(&series.beta, &ex.rows);
    assert_eq!(
        beta.metrics.unwrap(),
        metrics::compute_with(&ex.target, &e, s.tolerance).unwrap()
    );
}

fn row(estimator: &str, method: Method, total: f64) -> EvalRow {
    let y = [1.0, -1.0];
    let e = [1.0 + total / 100.0, -1.0 - total / 100.0];
    EvalRow {
        manoeuvre: "double_lane_change".into(),
        estimator: estimator.into(),
        variable: Variable::YawRate,
        method,
        method_detail: String::new(),
        segment: Segment::All,
        unit: "rad/s".into(),
        metrics: Some(metrics::compute(&y, &e).unwrap()),
        seeds: None,
    }
}

#[test]
fn the_comparison_puts_network_formula_and_filter_side_by_side() {
    let f = fixture();
    let specs: Vec<_> = spec::catalogue(&CatalogueConfig::default())
        .into_iter()
        .filter(|s| s.name == "yaw_rate")
        .collect();
    let k = kalman::evaluate_kalman(&filters(), &specs, f.dlc.labelled()).unwrap();
    let kf: Metrics = k[0].metrics.unwrap();
    let mut transient = row("yaw_rate", Method::Network, 50.0);
    transient.segment = Segment::Transient;
    let table = EvalTable {
        rows: vec![
            transient,
            row("yaw_rate", Method::Network, 3.0),
            row("yaw_rate", Method::Baseline, 18.0),
            row("beta", Method::Network, 1.0),
        ],
    };
    let c = kalman::compare("double lane change", &table, &k);
    assert_eq!(c.len(), 1);
    let r = &c[0];
    assert_eq!(r.condition, "double lane change");
    assert!((r.network.unwrap().total_error_pct - 3.0).abs() < 1e-9);
    assert!((r.formula.unwrap().total_error_pct - 18.0).abs() < 1e-9);
    assert_eq!(r.kalman, Some(kf));
    let lowest = if kf.total_error_pct < 3.0 {
        "Kalman filter"
    } else {
        "network"
    };
    assert_eq!(r.best(), Some(lowest));
    let t = kalman::comparison_table(&c, |v| format!("{v:.2}"));
    let csv = t.to_csv();
    assert!(csv.contains("3.00") && csv.contains("18.00"), "{csv}");
    let full = kalman::comparison_csv(&c).to_csv();
    assert_eq!(full.lines().count(), 2);
    assert!(full
        .lines()
        .next()
        .unwrap()
        .contains("kalman_total_error_pct"));
}
