//! Each fault model changes the signal as its definition says; scenarios refuse bad faults.

use vestim::diagnose::scenario::{Scenario, ScenarioError};
use vestim::diagnose::{Fault, FaultKind, Sensor};

fn t() -> Vec<f64> {
    (0..1000).map(|k| k as f64 * 0.01).collect()
}

fn x(t: &[f64]) -> Vec<f64> {
    t.iter().map(|v| 0.3 * (0.7 * v).sin() + 0.1).collect()
}

fn fault(kind: FaultKind, size: Option<f64>) -> Fault {
    Fault {
        sensor: Sensor::YawRate,
        kind,
        onset: 2.0,
        duration: Some(3.0),
        size,
        rate: 5.0,
        seed: 9,
    }
}

fn applied(f: &Fault) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let t = t();
    let healthy = x(&t);
    let mut y = healthy.clone();
    f.apply(&t, &mut y);
    (t, healthy, y)
}

#[test]
fn every_fault_model_changes_the_signal_as_defined_and_only_while_active() {
    let active = |t: f64| (2.0..5.0).contains(&t);
    for kind in FaultKind::ALL {
        let size = kind.needs_size().then_some(0.05);
        let f = fault(kind, size);
        let (t, h, y) = applied(&f);
        for k in 0..t.len() {
            if !active(t[k]) {
                assert_eq!(y[k], h[k], "{kind} changed sample {k} outside its interval");
            }
        }
        let on: Vec<usize> = (0..t.len()).filter(|k| active(t[*k])).collect();
        let k0 = on[0];
        match kind {
            FaultKind::Bias => on
                .iter()
                .for_each(|&k| assert!((y[k] - h[k] - 0.05).abs() < 1e-15)),
            FaultKind::Drift => on
                .iter()
                .for_each(|&k| assert!((y[k] - h[k] - 0.05 * (t[k] - 2.0)).abs() < 1e-12)),
            FaultKind::Gain => on
                .iter()
                .for_each(|&k| assert!((y[k] - 1.05 * h[k]).abs() < 1e-15)),
            FaultKind::StuckAt => on.iter().for_each(|&k| assert_eq!(y[k], h[k0])),
            FaultKind::Dropout => on.iter().for_each(|&k| assert_eq!(y[k], 0.0)),
            FaultKind::Noise => {
                let d: Vec<f64> = on.iter().map(|&k| y[k] - h[k]).collect();
                let m = d.iter().sum::<f64>() / d.len() as f64;
                let sd = (d.iter().map(|v| (v - m).powi(2)).sum::<f64>() / d.len() as f64).sqrt();
                assert!(
                    m.abs() < 0.01 && (sd - 0.05).abs() < 0.008,
                    "mean {m} sd {sd}"
                );
            }
            FaultKind::Spikes => {
                let d: Vec<f64> = on.iter().map(|&k| y[k] - h[k]).collect();
                assert!(d
                    .iter()
                    .all(|v| *v == 0.0 || (v.abs() - 0.05).abs() < 1e-12));
                // 5 per second over 3 s: about 15.
                let n = d.iter().filter(|v| **v != 0.0).count();
                assert!((5..=30).contains(&n), "{n} spikes");
            }
        }
        // Seeded: the same fault gives the same signal.
        assert_eq!(applied(&f).2, y, "{kind} is not reproducible");
    }
    // A stuck-at with a value freezes at that value.
    let (_, _, y) = applied(&fault(FaultKind::StuckAt, Some(0.7)));
    assert_eq!(y[300], 0.7);
}

#[test]
fn scenarios_refuse_unknown_sensors_sizes_without_units_and_faults_outside_the_log() {
    let parse = |body: &str| {
        Scenario::from_toml(&format!("seed = 1\n[[fault]]\n{body}"), "s.toml")
            .and_then(|s| s.resolve("s.toml", 0.0, 20.0))
    };
    let ok =
        parse("sensor = \"gyro\"\nkind = \"bias\"\nsize = \"2 deg/s\"\nonset_s = 3.0").unwrap();
    assert_eq!(ok[0].sensor, Sensor::YawRate);
    assert!((ok[0].size.unwrap() - 2f64.to_radians()).abs() < 1e-15);
    let msg = |e: ScenarioError| {
        use std::error::Error;
        let mut s = e.to_string();
        let mut src = e.source();
        while let Some(c) = src {
            s += &format!(" / {c}");
            src = c.source();
        }
        s
    };
    let e = msg(
        parse("sensor = \"compass\"\nkind = \"bias\"\nsize = \"2 deg/s\"\nonset_s = 3.0")
            .unwrap_err(),
    );
    assert!(
        e.contains("unknown sensor \"compass\"") && e.contains("omega_fl"),
        "{e}"
    );
    let e =
        msg(parse("sensor = \"ay\"\nkind = \"bias\"\nsize = \"0.5\"\nonset_s = 3.0").unwrap_err());
    assert!(e.contains("no unit") && e.contains("m/s^2"), "{e}");
    let e = msg(
        parse("sensor = \"ay\"\nkind = \"bias\"\nsize = \"0.5 m/s^2\"\nonset_s = 30.0")
            .unwrap_err(),
    );
    assert!(
        e.contains("outside the log's time range") && e.contains("20 s"),
        "{e}"
    );
    let e = msg(
        parse("sensor = \"ay\"\nkind = \"wobble\"\nsize = \"1 g\"\nonset_s = 3.0").unwrap_err(),
    );
    assert!(e.contains("unknown fault kind"), "{e}");
    let e = msg(parse(
        "sensor = \"omega_rl\"\nkind = \"dropout\"\nsize = \"1 rad/s\"\nonset_s = 3.0",
    )
    .unwrap_err());
    assert!(e.contains("takes no size"), "{e}");
    // The shipped scenarios parse and fit the double lane change (23 s).
    for f in std::fs::read_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/faults")).unwrap() {
        let p = f.unwrap().path();
        let s = Scenario::from_toml(
            &std::fs::read_to_string(&p).unwrap(),
            &p.display().to_string(),
        )
        .unwrap();
        s.resolve("asset", 0.0, 22.99).unwrap();
    }
}
