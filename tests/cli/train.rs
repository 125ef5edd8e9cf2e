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

/// `y` of the extrapolation test: a plane in `(ax, ay)` plus what a plane cannot fit, a product
/// and a bend (a vertical force has both: load transfer in `ax ay` and saturating tires).
fn plane_plus_curvature(ax: f64, ay: f64) -> f64 {
    3000.0 + 300.0 * ax + 400.0 * ay + 10.0 * ax * ay + 20.0 * (0.5 * ay).sin()
}

/// `n` seeded points with `ax` in `[-3, 3]` and `ay` in `ay_range` (or its mirror image).
fn extrapolation_rows(n: usize, seed: u64, ay_range: (f64, f64)) -> Vec<[f64; 3]> {
    let mut rng = vestim::rng::Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let ax = rng.uniform(-3.0, 3.0);
            let mut ay = rng.uniform(ay_range.0, ay_range.1);
            if rng.uniform(0.0, 1.0) < 0.5 {
                ay = -ay;
            }
            let y = plane_plus_curvature(ax, ay) + 5.0 * rng.normal();
            [ax, ay, y]
        })
        .collect()
}

/// The least-squares plane `c0 + c1 ax + c2 ay` through `rows` (normal equations, Cramer).
fn least_squares_plane(rows: &[[f64; 3]]) -> [f64; 3] {
    let mut a = [[0.0; 3]; 3];
    let mut b = [0.0; 3];
    for r in rows {
        let f = [1.0, r[0], r[1]];
        for i in 0..3 {
            for j in 0..3 {
                a[i][j] += f[i] * f[j];
            }
            b[i] += f[i] * r[2];
        }
    }
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(&a);
    std::array::from_fn(|k| {
        let mut m = a;
        for i in 0..3 {
            m[i][k] = b[i];
        }
        det(&m) / d
    })
}

#[test]
fn a_cascade_extrapolates_like_a_plane_where_a_plain_network_goes_flat() {
    // Training inputs: |ay| up to 4; test inputs: |ay| from 4 to 5.6, 40 % beyond the training
    // range in that input (ax stays inside).
    let dir = common::scratch_dir("cli-train-cascade");
    let data = dir.join("train.csv");
    let train = extrapolation_rows(1500, 11, (0.0, 4.0));
    let mut text = "ax [m/s^2],ay [m/s^2],fz [N]\n".to_string();
    for r in &train {
        text.push_str(&format!("{},{},{}\n", r[0], r[1], r[2]));
    }
    std::fs::write(&data, text).unwrap();
    let test = extrapolation_rows(500, 12, (4.0, 5.6));
    let rmse = |f: &dyn Fn(f64, f64) -> f64| {
        (test
            .iter()
            .map(|r| (f(r[0], r[1]) - r[2]).powi(2))
            .sum::<f64>()
            / test.len() as f64)
            .sqrt()
    };
    let network_rmse = |arch: &str, seed: &str| {
        let out = dir.join(format!("{arch}-{seed}.json"));
        let o = vestim(&[
            "--backend",
            "cpu",
            "train",
            "--data",
            data.to_str().unwrap(),
            "--inputs",
            "ax,ay",
            "--target",
            "fz",
            "--hidden",
            "19",
            "--arch",
            arch,
            "--seed",
            seed,
            "--epochs",
            "400",
            "--max-fail",
            "20",
            "--split",
            "85,15,0",
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let model = vestim::nn::Model::load(&out).unwrap();
        assert_eq!(
            model.network.layout().arch.name(),
            arch,
            "the file says what it is"
        );
        rmse(&|ax, ay| model.predict(&[ax, ay]).unwrap()[0])
    };
    let c = least_squares_plane(&train);
    let plane = rmse(&|ax, ay| c[0] + c[1] * ax + c[2] * ay);
    let mean = train.iter().map(|r| r[2]).sum::<f64>() / train.len() as f64;
    let constant = rmse(&|_, _| mean);
    assert!(constant > plane);
    // The paper's Fz size; three seeds (split and initial weights), each judged on its own.
    let mut plain = Vec::new();
    for seed in ["1", "2", "3"] {
        let cascade = network_rmse("cascade", seed);
        let mlp = network_rmse("mlp", seed);
        eprintln!(
            "seed {seed}: test RMSE beyond the training range: cascade {cascade:.1} N, plain \
             MLP {mlp:.1} N, least-squares plane {plane:.1} N, constant {constant:.1} N"
        );
        assert!(
            cascade <= plane,
            "seed {seed}: cascade {cascade} vs plane {plane}"
        );
        plain.push(mlp);
    }
    // The criterion measures something: plain networks, which go flat outside the data, fail
    // it (the median over the seeds; one seed's may pass), and so does a constant.
    plain.sort_by(f64::total_cmp);
    assert!(plain[1] > plane, "plain MLPs {plain:?} vs plane {plane}");
}
