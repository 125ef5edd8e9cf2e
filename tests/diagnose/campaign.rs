//! The campaign's figures from hand-built runs: the smallest detectable size per threshold
//! scale and the comparison of the two sets at the same false-alarm rate.
use vestim::diagnose::campaign::{Campaign, CampaignConfig, Case, FaultFree};
use vestim::diagnose::{Fault, FaultKind, ResidualSet, Sensor};
use vestim::experiments::diagnosis::{physics_at_network_rate, AtRate};

/// A gyro-bias run of `size` deg/s in `set`, detected at the scales where `found` says so
/// (in the order of the campaign's scales); at the calibrated scale (index 1) as `delay`.
fn case(set: ResidualSet, size: f64, found: [bool; 3]) -> Case {
    let at: Vec<Option<f64>> = found.iter().map(|f| f.then_some(0.5)).collect();
    Case {
        set,
        log: "log".into(),
        fault: Fault {
            sensor: Sensor::YawRate,
            kind: FaultKind::Bias,
            onset: 1.0,
            duration: Some(5.0),
            size: Some(size.to_radians()),
            rate: 0.0,
            seed: 0,
        },
        delay: at[1],
        isolated: at[1].map(|_| Sensor::YawRate),
        kind: at[1].map(|_| FaultKind::Bias),
        early_alarms: 0,
        delay_at_scale: at,
    }
}

/// One hour of fault-free driving in `set` with `alarms` per scale (index 1 calibrated).
fn free(set: ResidualSet, alarms: [usize; 3]) -> FaultFree {
    FaultFree {
        set,
        log: "log".into(),
        seconds: 3600.0,
        alarms: alarms[1],
        alarms_at_scale: alarms.to_vec(),
        alarm_sensors: vec![Sensor::YawRate; alarms[1]],
    }
}

/// Scales deliberately out of order: 2, 1 (calibrated), 0.5.
fn campaign(cases: Vec<Case>, fault_free: Vec<FaultFree>) -> Campaign {
    Campaign {
        config: CampaignConfig {
            threshold_scales: vec![2.0, 1.0, 0.5],
            ..CampaignConfig::full(1)
        },
        cases,
        fault_free,
        other_fault_free: Vec::new(),
    }
}

use ResidualSet::{Network as N, Physics as P};

#[test]
fn the_smallest_size_per_scale_follows_the_scales_order_and_the_rule_from_the_top() {
    let c = campaign(
        vec![
            // Network: 1 deg/s found at 1 and 0.5, 2 deg/s everywhere, 0.5 deg/s only at 0.5.
            case(N, 0.5, [false, false, true]),
            case(N, 1.0, [false, true, true]),
            case(N, 2.0, [true, true, true]),
            // Physics: 1 deg/s at 0.5 only, and 0.5 deg/s at 0.5 but 2 deg/s missed there: the
            // rule counts down from the largest size and stops at the first miss.
            case(P, 0.5, [false, false, true]),
            case(P, 1.0, [false, false, false]),
            case(P, 2.0, [true, true, true]),
        ],
        vec![free(N, [0, 2, 9]), free(P, [0, 0, 1])],
    );
    let by = c.smallest_detectable_by_scale(N, Sensor::YawRate, FaultKind::Bias, 0.95);
    let deg = |v: Option<f64>| v.map(|x| (x.to_degrees() * 1e9).round() / 1e9);
    let got: Vec<(f64, f64, Option<f64>)> = by.iter().map(|b| (b.0, b.1, deg(b.2))).collect();
    assert_eq!(
        got,
        [
            (2.0, 0.0, Some(2.0)),
            (1.0, 2.0, Some(1.0)),
            (0.5, 9.0, Some(0.5))
        ]
    );
    assert_eq!(
        by[1].2,
        c.smallest_detectable(N, Sensor::YawRate, FaultKind::Bias, 0.95, None)
    );
    let by = c.smallest_detectable_by_scale(P, Sensor::YawRate, FaultKind::Bias, 0.95);
    let got: Vec<Option<f64>> = by.iter().map(|b| deg(b.2)).collect();
    assert_eq!(got, [Some(2.0), Some(2.0), Some(2.0)]);
    assert_eq!(c.false_alarms_at_scales(P, false), [0.0, 0.0, 1.0]);
}

#[test]
fn the_physics_set_is_judged_where_it_raises_no_more_false_alarms_than_the_network_set() {
    let sizes = |p: [bool; 3], q: [bool; 3]| {
        vec![
            case(N, 1.0, [true, true, true]),
            case(P, 1.0, p),
            case(P, 2.0, q),
        ]
    };
    // The network set: 2 per hour at its thresholds. The physics set: 1 per hour at 0.5, where
    // it finds 1 deg/s; 2 deg/s from 2 down.
    let c = campaign(
        sizes([false, false, true], [true, true, true]),
        vec![free(N, [0, 2, 9]), free(P, [0, 0, 1])],
    );
    let at = physics_at_network_rate(&c, false).unwrap();
    assert_eq!((at.network_rate, at.scales), (2.0, 3));
    let (size, scale, rate) = at.physics.unwrap();
    assert!((size.to_degrees() - 1.0).abs() < 1e-9 && scale == 0.5 && rate == 1.0);
    // At 3 per hour at 0.5 it no longer qualifies there: 2 deg/s, at the largest scale that
    // finds it (2, the most conservative).
    let c = campaign(
        sizes([false, false, true], [true, true, true]),
        vec![free(N, [0, 2, 9]), free(P, [0, 0, 3])],
    );
    let at = physics_at_network_rate(&c, false).unwrap();
    let (size, scale, _) = at.physics.unwrap();
    assert!(
        (size.to_degrees() - 2.0).abs() < 1e-9 && scale == 2.0,
        "{at:?}"
    );
    assert_eq!(at.scales, 2);
    // Noisier than the network set at every scale: no scale qualifies.
    let c = campaign(
        sizes([true, true, true], [true, true, true]),
        vec![free(N, [0, 2, 9]), free(P, [5, 5, 9])],
    );
    assert_eq!(
        physics_at_network_rate(&c, false),
        Some(AtRate {
            network_rate: 2.0,
            scales: 0,
            physics: None
        })
    );
    // Qualifying scales where it finds nothing of the grid.
    let c = campaign(
        sizes([false; 3], [false; 3]),
        vec![free(N, [0, 2, 9]), free(P, [0, 0, 0])],
    );
    let at = physics_at_network_rate(&c, false).unwrap();
    assert_eq!((at.scales, at.physics), (3, None));
    // Without a calibrated scale in the grid there is no comparison.
    let mut c = c;
    c.config.threshold_scales = vec![2.0, 1.5, 0.5];
    assert_eq!(physics_at_network_rate(&c, false), None);
}
