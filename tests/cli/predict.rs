//! `vestim predict` driven through the real binary.

use crate::common;
use crate::common::cli::{stderr, vestim};

/// Writes `y = sin(2 a) + b^2` on a grid and trains a small model on it.
fn trained(dir: &std::path::Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let data = dir.join("train.csv");
    let mut text = "a [m],b [m],y [N]\n".to_string();
    for i in 0..20 {
        for j in 0..20 {
            let (a, b) = (i as f64 / 9.5 - 1.0, j as f64 / 9.5 - 1.0);
            text.push_str(&format!("{a},{b},{}\n", (2.0 * a).sin() + b * b));
        }
    }
    std::fs::write(&data, text).unwrap();
    let model = dir.join("model.json");
    let o = vestim(&[
        "--backend",
        "cpu",
        "train",
        "--data",
        data.to_str().unwrap(),
        "--inputs",
        "a,b",
        "--target",
        "y",
        "--hidden",
        "6",
        "--epochs",
        "400",
        "--max-fail",
        "20",
        "--seed",
        "1",
        "--out",
        model.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    (data, model)
}

#[test]
fn writes_estimates_that_match_the_model_and_the_target() {
    let dir = common::scratch_dir("cli-predict-ok");
    let (data, model) = trained(&dir);
    let out = dir.join("pred.csv");
    let o = vestim(&[
        "predict",
        "--model",
        model.to_str().unwrap(),
        "--data",
        data.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("RMSE against the `y` column"),
        "{}",
        stderr(&o)
    );
    let pred = vestim::log::Log::read_csv(&out).unwrap();
    assert_eq!(pred.names(), vec!["a", "b", "y_est", "y"]);
    assert_eq!(pred.channels()[2].unit, "N");
    let m = vestim::nn::Model::load(&model).unwrap();
    let x: Vec<f64> = pred
        .column("a")
        .unwrap()
        .iter()
        .zip(pred.column("b").unwrap())
        .flat_map(|(a, b)| [*a, *b])
        .collect();
    assert_eq!(
        pred.column("y_est").unwrap(),
        m.predict(&x).unwrap().as_slice()
    );
    let y = pred.column("y").unwrap();
    let e = pred.column("y_est").unwrap();
    let n = y.len() as f64;
    let rmse = (e.iter().zip(y).map(|(a, b)| (a - b).powi(2)).sum::<f64>() / n).sqrt();
    let mean = y.iter().sum::<f64>() / n;
    let std = (y.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
    assert!(rmse < 0.1 * std, "rmse {rmse} vs the target's spread {std}");

    // Without --out the CSV goes to standard output.
    let o = vestim(&[
        "predict",
        "--model",
        model.to_str().unwrap(),
        "--data",
        data.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    let text = String::from_utf8(o.stdout).unwrap();
    assert!(
        text.starts_with("a [m],b [m],y_est [N],y [N]\n"),
        "{}",
        &text[..60]
    );
    assert_eq!(text.lines().count(), 401);
}

#[test]
fn missing_columns_wrong_units_and_bad_models_fail_clearly() {
    let dir = common::scratch_dir("cli-predict-bad");
    let (_, model) = trained(&dir);
    let m = model.to_str().unwrap();
    let only_a = dir.join("only_a.csv");
    std::fs::write(&only_a, "a [m]\n0.5\n").unwrap();
    let o = vestim(&["predict", "--model", m, "--data", only_a.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("no channel named `b`"),
        "{}",
        stderr(&o)
    );

    let wrong_unit = dir.join("mm.csv");
    std::fs::write(&wrong_unit, "a [mm],b [m]\n0.5,0.1\n").unwrap();
    let o = vestim(&[
        "predict",
        "--model",
        m,
        "--data",
        wrong_unit.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("[mm] but the model was trained on [m]"),
        "{}",
        stderr(&o)
    );

    let garbage = dir.join("garbage.json");
    std::fs::write(&garbage, "{\"format\": \"vestim-mlp\", \"version\": 7}").unwrap();
    let o = vestim(&[
        "predict",
        "--model",
        garbage.to_str().unwrap(),
        "--data",
        only_a.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("version 7"), "{}", stderr(&o));
}
