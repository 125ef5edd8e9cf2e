//! `fit`: the one-estimator workflow (normalise, split, initialise, train, test).

use vestim::data::divide::Division;
use vestim::engine::cpu::CpuEngine;
use vestim::nn::model::fingerprint;
use vestim::nn::Channel;
use vestim::optim::train::TrainSettings;
use vestim::rng::Rng;
use vestim::training::fit::{fit, Data, FitSettings};

fn data(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut rng = Rng::seed_from_u64(5);
    // Raw units far from [-1, 1]: speeds in m/s and forces in N.
    let x: Vec<f64> = (0..2 * n)
        .map(|k| {
            if k % 2 == 0 {
                rng.uniform(0.0, 40.0)
            } else {
                rng.uniform(-8.0, 8.0)
            }
        })
        .collect();
    let y = x
        .chunks(2)
        .map(|r| 4000.0 + 300.0 * (r[0] / 10.0).sin() * r[1])
        .collect();
    (x, y)
}

#[test]
fn fits_raw_data_reproducibly_and_records_how() {
    let (x, y) = data(800);
    let inputs = [Channel::new("vx", "m/s"), Channel::new("ay", "m/s^2")];
    let output = Channel::new("fz_fl", "N");
    let d = Data {
        inputs: &inputs,
        output: &output,
        x: &x,
        y: &y,
    };
    let settings = FitSettings::new(10).unwrap().with_seed(9).with_train(
        TrainSettings::default()
            .with_epochs(300)
            .with_max_fail(30)
            .unwrap(),
    );
    let mut engine = CpuEngine::new();
    let a = fit(&mut engine, &d, &settings, &mut |_| {}).unwrap();
    let b = fit(
        &mut CpuEngine::with_threads(1).unwrap(),
        &d,
        &settings,
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(
        a.model.network, b.model.network,
        "same seed, same model, whatever the thread count"
    );
    assert_eq!(a.model.normalization, b.model.normalization);
    let (ia, ib) = (
        a.model.training.clone().unwrap(),
        b.model.training.clone().unwrap(),
    );
    assert_eq!((ia.loss, ia.validation_loss), (ib.loss, ib.validation_loss));
    assert_ne!(
        ia.engine, ib.engine,
        "the engine's description records the thread count"
    );

    let info = a.model.training.as_ref().unwrap();
    assert_eq!(info.samples, Division::default().counts(800));
    assert_eq!(info.data_fingerprint, fingerprint(2, &x, &y));
    assert_eq!(info.loss.len(), info.epochs + 1);
    assert_eq!(info.validation_loss.len(), info.epochs + 1);
    assert!(info.test_loss.is_some());

    // The model works in raw units: far better than predicting the mean.
    let est = a.model.predict(&x).unwrap();
    let mean = y.iter().sum::<f64>() / y.len() as f64;
    let mse = est
        .iter()
        .zip(&y)
        .map(|(e, t)| (e - t).powi(2))
        .sum::<f64>();
    let var = y.iter().map(|t| (t - mean).powi(2)).sum::<f64>();
    assert!(mse < 1e-2 * var, "mse {mse} vs {var}");

    let c = fit(&mut engine, &d, &settings.with_seed(10), &mut |_| {}).unwrap();
    assert_ne!(
        c.model.network, a.model.network,
        "another seed, another split and start"
    );
}

#[test]
fn bad_data_is_refused() {
    let (mut x, y) = data(20);
    let inputs = [Channel::new("a", ""), Channel::new("b", "")];
    let output = Channel::new("y", "");
    let s = FitSettings::new(3).unwrap();
    let mut engine = CpuEngine::new();
    x[7] = f64::NAN;
    let e = fit(
        &mut engine,
        &Data {
            inputs: &inputs,
            output: &output,
            x: &x,
            y: &y,
        },
        &s,
        &mut |_| {},
    )
    .unwrap_err();
    assert!(e.to_string().contains("sample 3"), "{e}");
    let e = fit(
        &mut engine,
        &Data {
            inputs: &inputs,
            output: &output,
            x: &x[..9],
            y: &y,
        },
        &s,
        &mut |_| {},
    )
    .unwrap_err();
    assert!(e.to_string().contains("do not make"), "{e}");
    let many: Vec<Channel> = (0..9).map(|i| Channel::new(&format!("c{i}"), "")).collect();
    let e = fit(
        &mut engine,
        &Data {
            inputs: &many,
            output: &output,
            x: &[0.0; 9],
            y: &[1.0],
        },
        &s,
        &mut |_| {},
    )
    .unwrap_err();
    assert!(e.to_string().contains("1 to 8 inputs"), "{e}");
    assert!(FitSettings::new(0).is_err());
}
