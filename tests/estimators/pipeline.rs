//! The estimators end to end through the library, reduced: short stretches of the simulated
//! training manoeuvres, few epochs, one restart. Checks that every estimator learns (its error
//! on unseen stretches of driving is far below a constant predictor's), that the integrated
//! model survives its file, and that its slip networks read its Fz networks' outputs.

use vestim::data::dataset::{self, LabelledLog};
use vestim::engine::cpu::CpuEngine;
use vestim::estimators::evaluate::{evaluate, EvalOptions, Method, Segment};
use vestim::estimators::integrated::{FzSource, IntegratedModel};
use vestim::estimators::reference::{Reference, ReferenceParams};
use vestim::estimators::spec::{catalogue, CatalogueConfig};
use vestim::estimators::train::{train_estimators, TrainConfig, TrainProgress};
use vestim::log::Log;
use vestim::sim::{simulate, Manoeuvre};
use vestim::vehicle::VehicleParams;

struct Setup {
    model: IntegratedModel,
    /// Unseen stretches of the training manoeuvres: (slalom, velocity profile) odd blocks.
    held_out: [Log; 2],
    vehicle: VehicleParams,
}

fn sim(v: &VehicleParams, name: &str) -> Log {
    simulate(v, &Manoeuvre::builtin(name).unwrap(), &mut |_| {}).unwrap()
}

/// Alternate 0.5 s blocks of `log`: the even ones (`odd = false`) or the odd ones.
fn blocks(log: &Log, odd: bool) -> Log {
    const BLOCK: usize = 50;
    let mut out: Option<Log> = None;
    for (k, start) in (0..log.len()).step_by(BLOCK).enumerate() {
        if (k % 2 == 1) != odd {
            continue;
        }
        let part = log.slice(start..(start + BLOCK).min(log.len()));
        match &mut out {
            None => out = Some(part),
            Some(o) => o.append(&part).unwrap(),
        }
    }
    out.unwrap()
}

/// The one [`train`]ed setup, shared by the tests of this file.
fn setup() -> &'static Setup {
    static SETUP: std::sync::OnceLock<Setup> = std::sync::OnceLock::new();
    SETUP.get_or_init(train)
}

/// Trains the full catalogue on every other 0.5 s block of the slalom and the velocity profile
/// (few epochs, two restarts) and keeps the blocks in between as unseen driving.
fn train() -> Setup {
    let v = VehicleParams::e30_325i();
    let (sl, vp) = (sim(&v, "slalom"), sim(&v, "velocity_profile"));
    let (sl_train, vp_train) = (blocks(&sl, false), blocks(&vp, false));
    let held_out = [blocks(&sl, true), blocks(&vp, true)];
    let logs = [
        LabelledLog {
            label: "slalom (even 0.5 s blocks)",
            log: &sl_train,
        },
        LabelledLog {
            label: "velocity profile (even 0.5 s blocks)",
            log: &vp_train,
        },
    ];
    let cfg = TrainConfig {
        epochs: 200,
        restarts: 2,
        ..TrainConfig::new(3)
    };
    let specs = catalogue(&CatalogueConfig {
        beta_hidden: 10,
        ..CatalogueConfig::default()
    });
    let mut rounds = 0usize;
    let model = train_estimators(&specs, &logs, &cfg, &mut CpuEngine::new(), &mut |p| {
        if let TrainProgress::Round { .. } = p {
            rounds += 1;
        }
    })
    .unwrap();
    assert!(rounds > 0, "the progress callback saw no round");
    Setup {
        model,
        held_out,
        vehicle: v,
    }
}

/// Mean squared errors of the network and of the training-target mean on `log`'s filtered rows.
fn errors(model: &IntegratedModel, name: &str, log: &Log) -> Option<(f64, f64, usize)> {
    let e = model
        .estimators()
        .iter()
        .find(|e| e.spec.name == name)
        .unwrap();
    let l = LabelledLog {
        label: "held out",
        log,
    };
    let ex = dataset::extract(&e.spec, l).ok()?;
    let out = model.run(l, FzSource::Estimated).unwrap();
    let est = dataset::select_rows(out.get(name).unwrap(), &ex.rows);
    // The constant predictor: the middle of the training target range (the normalisation's
    // zero), i.e. what an untrained network with zero output weights returns.
    let norm = e.networks[0].normalization.as_ref().unwrap();
    let c = norm.output.reverse(0.0);
    let mse = |f: &dyn Fn(usize) -> f64| {
        (0..ex.len())
            .map(|i| (f(i) - ex.target[i]).powi(2))
            .sum::<f64>()
            / ex.len() as f64
    };
    Some((mse(&|i| est[i]), mse(&|_| c), ex.len()))
}

#[test]
fn every_estimator_learns_and_the_model_file_round_trips() {
    let s = setup();
    assert_eq!(s.model.estimators().len(), 14);
    for e in s.model.estimators() {
        // Over the unseen blocks of both manoeuvres together (the lateral-force networks only
        // have samples in the slalom's).
        let (mut net, mut constant, mut n) = (0.0, 0.0, 0);
        for log in &s.held_out {
            if let Some((a, b, k)) = errors(&s.model, &e.spec.name, log) {
                net += a * k as f64;
                constant += b * k as f64;
                n += k;
            }
        }
        eprintln!(
            "{}: MSE ratio network / constant = {:.4}",
            e.spec.name,
            net / constant
        );
        assert!(n > 1000, "{}: only {n} samples", e.spec.name);
        // A reduced run (short manoeuvres, few epochs, a two-network ensemble): every network
        // must be at least ten times better than a constant (measured: at most 0.026).
        assert!(
            net < 0.1 * constant,
            "{}: network MSE {:e} is not far below the constant predictor's {:e}",
            e.spec.name,
            net / n as f64,
            constant / n as f64
        );
    }
    let text = s.model.to_json();
    let back = IntegratedModel::from_json(&text, "estimators.json").unwrap();
    assert_eq!(back, s.model);
    let l = LabelledLog {
        label: "slalom tail",
        log: &s.held_out[0],
    };
    assert_eq!(
        back.estimate(l).unwrap(),
        s.model.estimate(l).unwrap(),
        "a reloaded model estimates exactly the same"
    );
}

#[test]
fn the_integrated_model_feeds_its_fz_estimates_to_the_slip_networks_and_is_judged_against_physics()
{
    let s = setup();
    let dlc = sim(&s.vehicle, "double_lane_change");
    let l = LabelledLog {
        label: "double_lane_change",
        log: &dlc,
    };
    let chained = s.model.run(l, FzSource::Estimated).unwrap();
    for w in ["fl", "fr", "rl", "rr"] {
        let slip = s
            .model
            .estimators()
            .iter()
            .find(|e| e.spec.name == format!("slip_{w}"))
            .unwrap();
        let fz = chained.get(&format!("fz_{w}")).unwrap();
        let (vx, om) = (
            dlc.column("vx").unwrap(),
            dlc.column(&format!("omega_{w}")).unwrap(),
        );
        let x: Vec<f64> = (0..dlc.len()).flat_map(|r| [vx[r], om[r], fz[r]]).collect();
        assert_eq!(
            slip.predict(&x).unwrap(),
            chained.get(&slip.spec.name).unwrap(),
            "slip_{w} reads fz_{w}'s estimate"
        );
    }
    let reference = Reference::new(ReferenceParams::from_vehicle(&s.vehicle)).unwrap();
    let e = evaluate(&s.model, &reference, l, &EvalOptions::default()).unwrap();
    for spec in s.model.specs() {
        for method in [Method::Network, Method::Baseline] {
            let row = e
                .table
                .find("double_lane_change", &spec.name, method, Segment::All)
                .unwrap_or_else(|| panic!("{} {method:?} row missing", spec.name));
            let m = row.metrics.unwrap();
            assert!(m.n > 0 && m.rmse.is_finite());
        }
    }
    // The vertical forces, a smooth function of ax and ay, are estimated to a few per cent
    // even after this short training.
    let fz = e
        .table
        .find("double_lane_change", "fz_rl", Method::Network, Segment::All)
        .unwrap()
        .metrics
        .unwrap();
    assert!(fz.total_error_pct < 10.0, "{fz:?}");
}

#[test]
fn every_estimate_carries_the_ensembles_spread_and_an_envelope_flag() {
    use vestim::nn::envelope::INSIDE;
    let s = setup();
    let held = &s.held_out[0];
    let l = LabelledLog {
        label: "slalom, odd blocks",
        log: held,
    };
    let out = s.model.run(l, FzSource::Estimated).unwrap();
    let est = s.model.estimate(l).unwrap();
    for e in s.model.estimators() {
        let name = &e.spec.name;
        assert!(e.envelope.is_some(), "{name} has no envelope");
        let ex = match dataset::extract(&e.spec, l) {
            Ok(ex) => ex,
            Err(_) => continue,
        };
        let score = out.envelope(name).unwrap();
        let spread = out.spread(name).unwrap();
        // Unseen blocks between the training blocks: the same driving, so nearly all inside.
        let inside = ex.rows.iter().filter(|&&r| score[r] <= INSIDE).count();
        assert!(
            inside as f64 >= 0.95 * ex.len() as f64,
            "{name}: only {inside} of {} held-out samples inside",
            ex.len()
        );
        // Two networks: a spread, somewhere above zero, never negative.
        assert!(spread.iter().all(|v| v.is_finite() && *v >= 0.0), "{name}");
        assert!(spread.iter().any(|v| *v > 0.0), "{name}: no spread at all");
        // The written channels are these values.
        let target = &e.spec.target;
        assert_eq!(est.column(&format!("{target}_envelope")).unwrap(), score);
        assert_eq!(est.column(&format!("{target}_spread")).unwrap(), spread);
        let flag = est.column(&format!("{target}_inside")).unwrap();
        for (f, v) in flag.iter().zip(score) {
            assert_eq!(*f, f64::from(u8::from(*v <= INSIDE)));
        }
    }
    // The same driving with the lateral acceleration 60 % beyond anything in training: the
    // Fz networks (inputs ax, ay) are outside wherever |ay| exceeds the training maximum.
    let ay_max = s.held_out[0]
        .column("ay")
        .unwrap()
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let cols: Vec<Vec<f64>> = held
        .channels()
        .iter()
        .map(|c| {
            let v = held.column(&c.name).unwrap();
            if c.name == "ay" {
                v.iter().map(|a| a * 1.6).collect()
            } else {
                v.to_vec()
            }
        })
        .collect();
    let pushed = Log::from_columns(held.channels().to_vec(), cols).unwrap();
    let lp = LabelledLog {
        label: "slalom, ay x 1.6",
        log: &pushed,
    };
    let out = s.model.run(lp, FzSource::Estimated).unwrap();
    let score = out.envelope("fz_fl").unwrap();
    let ay = pushed.column("ay").unwrap();
    let beyond: Vec<usize> = (0..ay.len())
        .filter(|&r| ay[r].abs() > 1.2 * ay_max)
        .collect();
    assert!(
        beyond.len() > 50,
        "too few pushed samples: {}",
        beyond.len()
    );
    for &r in &beyond {
        assert!(
            score[r] > INSIDE,
            "row {r}: ay {} beyond the training maximum {ay_max}, but score {}",
            ay[r],
            score[r]
        );
    }
}
