//! Robustness tests on a small trained model: noise reaches only measured inputs, never a
//! target; zero noise changes nothing; the untrained conditions change what they say; the
//! degradation table and the noise sweep are consistent with the evaluations they come from.

use vestim::data::dataset::LabelledLog;
use vestim::data::noise::{NoiseKind, NoiseModel};
use vestim::engine::cpu::CpuEngine;
use vestim::estimators::evaluate::{self, EvalOptions, Method, Segment};
use vestim::estimators::integrated::IntegratedModel;
use vestim::estimators::reference::{Reference, ReferenceParams};
use vestim::estimators::spec::{self, CatalogueConfig};
use vestim::estimators::train::{train_estimators, TrainConfig};
use vestim::experiments::robustness::{self, SweepSpec};
use vestim::log::Log;
use vestim::sim::{simulate, Manoeuvre};
use vestim::vehicle::VehicleParams;

struct Fixture {
    model: IntegratedModel,
    reference: Reference,
    dlc: Log,
}

fn fixture() -> &'static Fixture {
    static F: std::sync::OnceLock<Fixture> = std::sync::OnceLock::new();
    F.get_or_init(|| {
        let car = VehicleParams::e30_325i();
        let sim =
            |name: &str| simulate(&car, &Manoeuvre::builtin(name).unwrap(), &mut |_| {}).unwrap();
        let (slalom, profile, dlc) = (
            sim("slalom"),
            sim("velocity_profile"),
            sim("double_lane_change"),
        );
        let names = ["fz_rl", "yaw_rate", "beta"];
        let specs: Vec<_> = spec::catalogue(&CatalogueConfig::default())
            .into_iter()
            .filter(|s| names.contains(&s.name.as_str()))
            .collect();
        let logs = [
            LabelledLog {
                log: &slalom,
                label: "slalom",
            },
            LabelledLog {
                log: &profile,
                label: "velocity_profile",
            },
        ];
        let cfg = TrainConfig {
            epochs: 30,
            restarts: 1,
            ..TrainConfig::new(3)
        };
        let model =
            train_estimators(&specs, &logs, &cfg, &mut CpuEngine::new(), &mut |_| {}).unwrap();
        let reference = Reference::new(ReferenceParams::from_vehicle(&car)).unwrap();
        Fixture {
            model,
            reference,
            dlc,
        }
    })
}

fn dlc(f: &Fixture) -> LabelledLog<'_> {
    LabelledLog {
        log: &f.dlc,
        label: "double_lane_change",
    }
}

/// The fixture's model and reference on the double lane change, inputs as logged.
fn clean(f: &Fixture) -> evaluate::Evaluation {
    evaluate::evaluate(&f.model, &f.reference, dlc(f), &EvalOptions::default()).unwrap()
}

/// The same with the paper's eq. 5 noise on the measured inputs, drawn from `seed`.
fn eq5(f: &Fixture, seed: u64) -> evaluate::Evaluation {
    robustness::evaluate_noisy(
        &f.model,
        &f.reference,
        dlc(f),
        &NoiseModel::PAPER_EQ5,
        seed,
        &EvalOptions::default(),
    )
    .unwrap()
}

#[test]
fn only_measured_signals_are_noised() {
    let f = fixture();
    let m = robustness::measured_channels(&f.model, &f.dlc);
    for c in [
        "ax", "ay", "omega_fl", "omega_fr", "omega_rl", "yaw_rate", "vx", "delta_sw",
    ] {
        assert!(m.iter().any(|x| x == c), "{c} not noised: {m:?}");
    }
    for c in ["fz_rl", "fz_fl", "beta", "slip_fl", "fy_fl", "t"] {
        assert!(
            !m.iter().any(|x| x == c),
            "{c} is not a sensor but would be noised"
        );
    }
}

#[test]
fn zero_noise_gives_the_clean_evaluation() {
    let f = fixture();
    let opts = EvalOptions::default();
    let clean = clean(f);
    for kind in NoiseKind::ALL {
        let noisy = robustness::evaluate_noisy(
            &f.model,
            &f.reference,
            dlc(f),
            &kind.at_level(0.0),
            9,
            &opts,
        )
        .unwrap();
        assert_eq!(
            noisy.table, clean.table,
            "{kind:?} at level 0 changed the metrics"
        );
    }
}

#[test]
fn noisy_inputs_are_judged_against_clean_targets() {
    let f = fixture();
    let clean = clean(f);
    let noisy = eq5(f, 4);
    // The yaw rate is a sensor (beta reads it) and a target (yaw_rate estimates it).
    let target = |e: &evaluate::Evaluation, name: &str| {
        e.series
            .iter()
            .find(|s| s.estimator == name)
            .unwrap()
            .target
            .clone()
    };
    assert_eq!(target(&noisy, "yaw_rate"), target(&clean, "yaw_rate"));
    assert_eq!(target(&noisy, "fz_rl"), target(&clean, "fz_rl"));
    // The noise does reach the estimates.
    let net = |e: &evaluate::Evaluation, name: &str| {
        e.series
            .iter()
            .find(|s| s.estimator == name)
            .unwrap()
            .network
            .clone()
    };
    assert_ne!(net(&noisy, "fz_rl"), net(&clean, "fz_rl"));
    assert_ne!(net(&noisy, "beta"), net(&clean, "beta"));
    // Same seed, same noise; another seed, other noise.
    let again = eq5(f, 4);
    assert_eq!(again, noisy);
    let other = eq5(f, 5);
    assert_ne!(other.table, noisy.table);
}

#[test]
fn the_sweep_starts_at_the_clean_error_and_covers_every_point() {
    let f = fixture();
    let opts = EvalOptions::default();
    let clean = clean(f);
    let spec = SweepSpec {
        kinds: vec![NoiseKind::UniformFactor, NoiseKind::Bias],
        levels: vec![0.0, 0.3],
        seeds: 2,
        seed: 1,
    };
    let mut calls = 0;
    let points = robustness::sweep(
        &[&f.model],
        &f.reference,
        dlc(f),
        &spec,
        &opts,
        &mut |d, t| {
            calls += 1;
            assert!(d <= t);
        },
    )
    .unwrap();
    assert_eq!(calls, spec.len());
    // 2 kinds x 2 levels x 3 estimators x (network, baseline).
    assert_eq!(points.len(), 2 * 2 * 3 * 2);
    for p in points.iter().filter(|p| p.level == 0.0) {
        let want = clean
            .table
            .find("double_lane_change", &p.estimator, p.method, Segment::All)
            .and_then(|r| r.metrics.as_ref())
            .map(|m| m.total_error_pct);
        assert_eq!(p.total_error_pct, want, "{p:?}");
    }
    // A 30 % bias on the accelerations hurts the Fz network.
    let at = |kind, level| {
        points
            .iter()
            .find(|p| {
                p.kind == kind
                    && p.level == level
                    && p.estimator == "fz_rl"
                    && p.method == Method::Network
            })
            .and_then(|p| p.total_error_pct)
            .unwrap()
    };
    assert!(at(NoiseKind::Bias, 0.3) > at(NoiseKind::Bias, 0.0));
}

#[test]
fn degradation_rows_relate_each_test_to_the_nominal_error() {
    let f = fixture();
    let clean = clean(f);
    let noisy = eq5(f, 4);
    let rows = robustness::degradation(&clean.table, &[&clean.table, &noisy.table]);
    assert_eq!(rows.len(), 3 * 2, "one row per estimator and method");
    for r in &rows {
        assert_eq!(r.tests[0], r.nominal);
        let f = r.factors();
        if let Some(f0) = f[0] {
            assert!((f0 - 1.0).abs() < 1e-12);
        }
        match (r.nominal, r.tests[1], f[1]) {
            (Some(n), Some(v), Some(k)) => assert!((k * n - v).abs() <= 1e-9 * v.abs()),
            (_, _, None) => {}
            other => panic!("inconsistent {other:?}"),
        }
    }
}

#[test]
fn the_conditions_change_what_they_say() {
    let car = VehicleParams::e30_325i();
    let c = robustness::conditions(&car);
    let by = |n: &str| c.iter().find(|x| x.name == n).unwrap();
    let loaded = by("loaded");
    assert!((loaded.vehicle.mass / car.mass - robustness::LOADED_MASS_FACTOR).abs() < 1e-12);
    assert!((loaded.vehicle.h_cog - car.h_cog - robustness::LOADED_COG_RAISE).abs() < 1e-12);
    let slow = by("slow");
    assert_eq!(slow.vehicle, car);
    assert_eq!(slow.options.speed_scale, robustness::CONDITION_SPEED_SCALE);
    assert_eq!(slow.options.friction_scale, 1.0);
    // Loaded and wet differ from their control, the slow run, in one thing each.
    assert_eq!(loaded.options, slow.options);
    let wet = by("wet");
    assert_eq!(wet.vehicle, car);
    assert_eq!(wet.options.friction_scale, robustness::WET_FRICTION_SCALE);
    assert_eq!(wet.options.speed_scale, slow.options.speed_scale);
    let dlc = Manoeuvre::builtin("double_lane_change").unwrap();
    for cond in &c {
        let l =
            vestim::sim::simulate_with(&cond.vehicle, &dlc, &cond.options, &mut |_| {}).unwrap();
        // Every condition is driven, not spun: the body sideslip stays small and the car ends
        // the run heading the way it started.
        let peak_beta = l
            .column("beta")
            .unwrap()
            .iter()
            .fold(0.0f64, |m, b| m.max(b.abs()));
        let psi_end = *l.column("psi").unwrap().last().unwrap();
        assert!(peak_beta < 0.1, "{}: sideslip {peak_beta} rad", cond.name);
        assert!(
            psi_end.abs() < 0.05,
            "{}: heading {psi_end} rad at the end",
            cond.name
        );
        // The loaded car really is heavier in the simulation: the static wheel loads sum to
        // its m g.
        let fz: f64 = ["fz_fl", "fz_fr", "fz_rl", "fz_rr"]
            .iter()
            .map(|w| l.column(w).unwrap()[50])
            .sum();
        let mg = cond.vehicle.mass * cond.vehicle.g;
        assert!((fz - mg).abs() < 0.02 * mg, "{}: {fz} vs {mg}", cond.name);
    }
}
