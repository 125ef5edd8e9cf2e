//! `vestim train` driven through the real binary.

use crate::common;
use crate::common::cli::{stderr, vestim};

use std::path::Path;

/// A CSV of `y = sin(2 a) cos(b) + 0.3 a b` on `n` seeded random points, with units in the
/// header when `units` is set.
pub fn write_problem(path: &Path, n: usize, seed: u64, units: bool) {
    let mut rng = vestim::rng::Rng::seed_from_u64(seed);
    let mut text = if units {
        "t [s],a [m],b [rad],y [N]\n".to_string()
    } else {
        "t,a,b,y\n".to_string()
    };
    for k in 0..n {
        let (a, b) = (rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0));
        let y = common::problem::target(&[a, b]);
        text.push_str(&format!("{},{a},{b},{}\n", k as f64 * 0.01, 10.0 * y + 3.0));
    }
    std::fs::write(path, text).unwrap();
}

#[test]
fn trains_a_model_that_beats_a_constant_and_is_reproducible() {
    let dir = common::scratch_dir("cli-train-ok");
    let data = dir.join("data.csv");
    write_problem(&data, 600, 1, true);
    let (m1, m2) = (dir.join("m1.json"), dir.join("m2.json"));
    for m in [&m1, &m2] {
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
            "8",
            "--seed",
            "3",
            "--epochs",
            "300",
            "--max-fail",
            "20",
            "--out",
            m.to_str().unwrap(),
            "--quiet",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(stderr(&o).contains("model written to"), "{}", stderr(&o));
    }
    assert_eq!(
        std::fs::read(&m1).unwrap(),
        std::fs::read(&m2).unwrap(),
        "same seed, same file"
    );
    let model = vestim::nn::Model::load(&m1).unwrap();
    assert_eq!(model.inputs[0], vestim::nn::Channel::new("a", "m"));
    assert_eq!(model.output, vestim::nn::Channel::new("y", "N"));
    let info = model.training.as_ref().unwrap();
    assert_eq!(info.samples.iter().sum::<usize>(), 600);
    assert_eq!(info.seed, 3);

    // Error far below a constant predictor's on the same rows (the target's spread).
    let log = vestim::log::Log::read_csv(&data).unwrap();
    let a = log.column("a").unwrap();
    let b = log.column("b").unwrap();
    let y = log.column("y").unwrap();
    let x: Vec<f64> = a.iter().zip(b).flat_map(|(p, q)| [*p, *q]).collect();
    let est = model.predict(&x).unwrap();
    let mean = y.iter().sum::<f64>() / y.len() as f64;
    let mse = est.iter().zip(y).map(|(e, t)| (e - t).powi(2)).sum::<f64>() / y.len() as f64;
    let var = y.iter().map(|t| (t - mean).powi(2)).sum::<f64>() / y.len() as f64;
    assert!(mse < 1e-2 * var, "mse {mse} vs variance {var}");
}

#[test]
fn plain_headers_work_too() {
    let dir = common::scratch_dir("cli-train-plain");
    let data = dir.join("plain.csv");
    write_problem(&data, 200, 2, false);
    let out = dir.join("m.json");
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
        "4",
        "--epochs",
        "50",
        "--split",
        "100,0,0",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let m = vestim::nn::Model::load(&out).unwrap();
    assert_eq!(m.inputs[1], vestim::nn::Channel::new("b", ""));
    assert_eq!(m.training.unwrap().samples, [200, 0, 0]);
}

#[test]
fn bad_input_fails_with_a_clear_message() {
    let dir = common::scratch_dir("cli-train-bad");
    let data = dir.join("data.csv");
    write_problem(&data, 50, 3, true);
    let d = data.to_str().unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["--inputs", "a,zz", "--target", "y", "--hidden", "3"],
            "no channel named `zz`",
        ),
        (
            vec!["--inputs", "a,b", "--target", "nope", "--hidden", "3"],
            "Available channels: t, a, b, y",
        ),
        (
            vec!["--inputs", "a,b", "--target", "y", "--hidden", "0"],
            "1..=1024",
        ),
        (
            vec!["--inputs", "a,b", "--target", "b", "--hidden", "3"],
            "also listed in --inputs",
        ),
        (
            vec![
                "--inputs", "a,b", "--target", "y", "--hidden", "3", "--split", "0,50,50",
            ],
            "no rows for training",
        ),
        (
            vec![
                "--inputs",
                "a,b",
                "--target",
                "y",
                "--hidden",
                "3",
                "--goal=-1",
            ],
            "--goal",
        ),
    ];
    for (extra, needle) in cases {
        let mut args = vec![
            "--backend",
            "cpu",
            "train",
            "--data",
            d,
            "--quiet",
            "--out",
            "/dev/null/x.json",
        ];
        args.extend(extra);
        let o = vestim(&args);
        assert!(!o.status.success(), "{args:?} should fail");
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
    }

    let broken = dir.join("broken.csv");
    std::fs::write(&broken, "a [m],b,y\n1,2,3\n4,oops,6\n").unwrap();
    let o = vestim(&[
        "--backend",
        "cpu",
        "train",
        "--data",
        broken.to_str().unwrap(),
        "--inputs",
        "a,b",
        "--target",
        "y",
        "--hidden",
        "2",
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("broken.csv:3:2"), "{}", stderr(&o));

    let ragged = dir.join("ragged.csv");
    std::fs::write(&ragged, "a,b,y\n1,2,3\n4,5\n").unwrap();
    let o = vestim(&[
        "--backend",
        "cpu",
        "train",
        "--data",
        ragged.to_str().unwrap(),
        "--inputs",
        "a,b",
        "--target",
        "y",
        "--hidden",
        "2",
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("2 fields but the header has 3"),
        "{}",
        stderr(&o)
    );

    let o = vestim(&[
        "--backend",
        "cpu",
        "train",
        "--data",
        "/nonexistent.csv",
        "--inputs",
        "a",
        "--target",
        "y",
        "--hidden",
        "2",
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("/nonexistent.csv"), "{}", stderr(&o));

    let o = vestim(&[
        "--backend",
        "gpu",
        "train",
        "--data",
        d,
        "--inputs",
        "a,b",
        "--target",
        "y",
        "--hidden",
        "2",
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--backend cpu"), "{}", stderr(&o));
}
