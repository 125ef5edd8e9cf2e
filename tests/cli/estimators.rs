//! `vestim train-estimators`, `vestim evaluate` and `vestim estimate` through the real binary:
//! a reduced run on short simulated logs written as CSV (as a user would bring measured data),
//! then the built-in simulated manoeuvres with a handful of epochs.

use crate::common;
use crate::common::cli::{ok, vestim};

use common::scratch_dir;
use std::path::{Path, PathBuf};
use vestim::estimators::integrated::IntegratedModel;
use vestim::log::{ChannelInfo, Log};
use vestim::sim::{simulate, Manoeuvre};
use vestim::vehicle::VehicleParams;

/// Short logs of the built-in manoeuvres as CSV files: 12 s of slalom, the first 25 s of the
/// velocity profile, and the double lane change.
fn short_logs(dir: &Path) -> [PathBuf; 3] {
    let v = VehicleParams::e30_325i();
    let sim = |n: &str| simulate(&v, &Manoeuvre::builtin(n).unwrap(), &mut |_| {}).unwrap();
    let files = [
        ("slalom", sim("slalom").slice(0..1200)),
        ("velocity_profile", sim("velocity_profile").slice(0..2500)),
        ("dlc", sim("double_lane_change")),
    ];
    files.map(|(name, log)| {
        let p = dir.join(format!("{name}.csv"));
        log.write_csv(&p).unwrap();
        p
    })
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn train_evaluate_and_estimate_on_user_csv_files() {
    let dir = scratch_dir("est-cli-csv");
    let [slalom, vprof, dlc] = short_logs(&dir);
    let model = dir.join("m.json");
    ok(&[
        "--backend",
        "cpu",
        "train-estimators",
        "--data",
        s(&slalom),
        "--data",
        s(&vprof),
        "--epochs",
        "40",
        "--restarts",
        "1",
        "--beta-hidden",
        "8",
        "--out",
        s(&model),
    ]);
    let m =
        IntegratedModel::from_json(&std::fs::read_to_string(&model).unwrap(), "m.json").unwrap();
    assert_eq!(m.estimators().len(), 14);
    assert_eq!(m.metadata.trained_on, vec![s(&slalom), s(&vprof)]);

    let eval = dir.join("eval");
    let out = ok(&[
        "evaluate",
        "--model",
        s(&model),
        "--data",
        s(&dlc),
        "--out",
        s(&eval),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("| fz_rl |") && stdout.contains("baseline"),
        "{stdout}"
    );
    let csv = std::fs::read_to_string(eval.join("evaluation.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    for col in [
        "manoeuvre",
        "estimator",
        "method",
        "max_error_pct",
        "within_pct",
        "rmse",
    ] {
        assert!(header.contains(col), "{col} not in {header}");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(eval.join("evaluation.json")).unwrap())
            .unwrap();
    let rows = json["rows"].as_array().unwrap();
    // 10 estimators x (network, baseline) x (all, transient), and 4 slip estimators x (network,
    // network fed the logged Fz, static and loaded-radius eq. 3) x (all, transient, slipping).
    assert_eq!(rows.len(), 10 * 2 * 2 + 4 * 4 * 3);
    for spec in m.specs() {
        for ext in ["png", "svg"] {
            let f = eval.join("dlc").join(format!("{}.{ext}", spec.name));
            assert!(
                std::fs::metadata(&f).is_ok_and(|m| m.len() > 1000),
                "{} missing",
                f.display()
            );
        }
    }

    let est = dir.join("est.csv");
    ok(&[
        "estimate",
        "--model",
        s(&model),
        "--data",
        s(&dlc),
        "--out",
        s(&est),
    ]);
    let e = Log::read_csv(&est).unwrap();
    let input = Log::read_csv(&dlc).unwrap();
    assert_eq!(e.len(), input.len());
    assert_eq!(e.channels()[0].name, "t");
    let unit = |n: &str| {
        e.channels()
            .iter()
            .find(|c| c.name == n)
            .unwrap()
            .unit
            .clone()
    };
    assert_eq!(unit("fz_rl_est"), "N");
    assert_eq!(unit("slip_fl_est"), "-");
    assert_eq!(unit("beta_est"), "rad");
    // The file the binary wrote estimates exactly what the library does with the same model.
    let lib = m
        .estimate(vestim::data::dataset::LabelledLog {
            label: "dlc",
            log: &input,
        })
        .unwrap();
    for c in lib.channels() {
        assert_eq!(
            e.column(&c.name).unwrap(),
            lib.column(&c.name).unwrap(),
            "{}",
            c.name
        );
    }
    // A header that gives a channel in another unit than the networks' is refused, naming it.
    let text = std::fs::read_to_string(&dlc).unwrap();
    let (header, rest) = text.split_once('\n').unwrap();
    assert!(header.contains("ax [m/s^2]"), "{header}");
    let g = dir.join("dlc-g.csv");
    std::fs::write(
        &g,
        format!("{}\n{rest}", header.replace("ax [m/s^2]", "ax [g]")),
    )
    .unwrap();
    let o = vestim(&[
        "estimate",
        "--model",
        s(&model),
        "--data",
        s(&g),
        "--out",
        s(&dir.join("g-est.csv")),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("`ax`") && err.contains("[g]") && err.contains("[m/s^2]"),
        "{err}"
    );
    assert!(!dir.join("g-est.csv").exists());
}

#[test]
fn a_log_without_a_needed_channel_is_refused_naming_the_channel_and_the_file() {
    let dir = scratch_dir("est-cli-missing");
    let [slalom, vprof, _] = short_logs(&dir);
    // Training data without omega_rl: the yaw-rate network (omega_fl - omega_rl) cannot be built.
    let log = Log::read_csv(&slalom).unwrap();
    let keep: Vec<ChannelInfo> = log
        .channels()
        .iter()
        .filter(|c| c.name != "omega_rl")
        .cloned()
        .collect();
    let cols = keep
        .iter()
        .map(|c| log.column(&c.name).unwrap().to_vec())
        .collect();
    let broken = dir.join("no_omega_rl.csv");
    Log::from_columns(keep, cols)
        .unwrap()
        .write_csv(&broken)
        .unwrap();
    let out = vestim(&[
        "--backend",
        "cpu",
        "train-estimators",
        "--data",
        s(&broken),
        "--data",
        s(&vprof),
        "--epochs",
        "2",
        "--out",
        s(&dir.join("m.json")),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("`omega_rl`") && err.contains("no_omega_rl.csv"),
        "{err}"
    );
    assert!(!dir.join("m.json").exists(), "no model is written on error");

    // The same for estimating on such a file.
    ok(&[
        "--backend",
        "cpu",
        "train-estimators",
        "--data",
        s(&slalom),
        "--data",
        s(&vprof),
        "--epochs",
        "2",
        "--restarts",
        "1",
        "--out",
        s(&dir.join("m.json")),
    ]);
    let out = vestim(&[
        "estimate",
        "--model",
        s(&dir.join("m.json")),
        "--data",
        s(&broken),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("`omega_rl`") && err.contains("no_omega_rl.csv"),
        "{err}"
    );
    // A file that is not a model.
    let out = vestim(&["estimate", "--model", s(&slalom), "--data", s(&slalom)]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("not an integrated-estimator file"));
}

/// The cells of `column` in the CSV rows whose first four cells are `key`.
fn csv_cell(csv: &str, key: [&str; 4], column: &str) -> f64 {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let at = header.iter().position(|h| *h == column).unwrap();
    let row: Vec<&str> = lines
        .map(|l| l.split(',').collect::<Vec<_>>())
        .find(|c| c[..4] == key)
        .unwrap_or_else(|| panic!("no row {key:?}"));
    row[at].parse().unwrap()
}

#[test]
fn the_builtin_manoeuvres_train_and_evaluate_over_seeds_with_the_papers_table() {
    let dir = scratch_dir("est-cli-builtin");
    let model = dir.join("m.json");
    // Two seeds in one batch: one file per seed beside --out.
    ok(&[
        "--backend",
        "cpu",
        "train-estimators",
        "--epochs",
        "15",
        "--restarts",
        "1",
        "--seed",
        "4",
        "--seeds",
        "2",
        "--out",
        s(&model),
    ]);
    assert!(
        !model.exists(),
        "with --seeds only the seed files are written"
    );
    for seed in [4, 5] {
        let p = dir.join(format!("m.seed-{seed}.json"));
        let m = IntegratedModel::from_json(&std::fs::read_to_string(&p).unwrap(), "m").unwrap();
        assert_eq!(m.metadata.seed, seed);
        assert_eq!(
            m.metadata.trained_on,
            vec!["slalom".to_string(), "velocity_profile".to_string()]
        );
    }
    let eval = dir.join("eval");
    let out = ok(&[
        "evaluate",
        "--model",
        s(&model),
        "--seed",
        "4",
        "--seeds",
        "4..5",
        "--out",
        s(&eval),
        "--no-plots",
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("The paper's figures"), "{stdout}");
    let paper = std::fs::read_to_string(eval.join("paper.csv")).unwrap();
    assert!(paper.contains("Fz total error (Fig. 9)") && paper.contains("cease"));
    assert!(paper.contains("median [min-max] over seeds") && paper.contains("worst seed"));
    assert!(
        paper.contains("traction and braking"),
        "slip judged where it is large"
    );
    assert_eq!(paper.lines().count(), 1 + 6);
    let csv = std::fs::read_to_string(eval.join("evaluation.csv")).unwrap();
    assert!(csv.contains("double_lane_change,") && csv.contains("cease,"));
    assert!(
        !eval.join("double_lane_change").exists(),
        "--no-plots draws nothing"
    );
    // Each figure over the seeds is the median of the per-seed figures (of two: their mean),
    // with their minimum and maximum.
    let mut per_seed = Vec::new();
    for seed in [4, 5] {
        let one = dir.join(format!("eval-{seed}"));
        let m = dir.join(format!("m.seed-{seed}.json"));
        ok(&["evaluate", "--model", s(&m), "--out", s(&one), "--no-plots"]);
        per_seed.push(std::fs::read_to_string(one.join("evaluation.csv")).unwrap());
    }
    for key in [
        ["double_lane_change", "fz_rl", "network", "all"],
        ["cease", "slip_rl", "network", "slipping"],
    ] {
        for metric in ["total_error_pct", "within_pct"] {
            let v: Vec<f64> = per_seed.iter().map(|c| csv_cell(c, key, metric)).collect();
            let got = |col: &str| csv_cell(&csv, key, col);
            assert!((got(metric) - 0.5 * (v[0] + v[1])).abs() <= 1e-9 * (1.0 + v[0].abs()));
            assert_eq!(got(&format!("{metric}_min")), v[0].min(v[1]));
            assert_eq!(got(&format!("{metric}_max")), v[0].max(v[1]));
        }
    }
}

#[test]
fn help_texts_explain_the_commands() {
    for (cmd, words) in [
        ("train-estimators", ["slalom", "--data", "--restarts"]),
        ("evaluate", ["eq. 1", "transient", "paper.csv"]),
        ("estimate", ["omega_fl", "_est", "turning"]),
    ] {
        let out = ok(&[cmd, "--help"]);
        let text = String::from_utf8_lossy(&out.stdout);
        for w in words {
            assert!(
                text.contains(w),
                "`vestim {cmd} --help` lacks {w:?}:\n{text}"
            );
        }
    }
}

#[test]
fn auto_chooses_on_held_in_logs_and_can_keep_the_structure_alone() {
    let dir = scratch_dir("est-cli-held-in");
    let [slalom, vprof, dlc] = short_logs(&dir);
    let model = dir.join("auto.json");
    let out = ok(&[
        "--backend",
        "cpu",
        "train-estimators",
        "--data",
        s(&slalom),
        "--data",
        s(&vprof),
        "--held-in",
        s(&dlc),
        "--epochs",
        "15",
        "--restarts",
        "1",
        "--beta-hidden",
        "4",
        "--arch",
        "mlp,fz=auto,yaw_rate=physics+vx",
        "--out",
        s(&model),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("1 held-in logs"), "{stderr}");
    let m =
        IntegratedModel::from_json(&std::fs::read_to_string(&model).unwrap(), "auto.json").unwrap();
    for e in m.estimators() {
        let c = &e.training.candidates;
        if e.spec.variable == vestim::estimators::spec::Variable::Fz {
            // Every candidate judged on the validation blocks and the held-in log, and the
            // kept one is the one with the smallest score.
            let names: Vec<&str> = c.iter().map(|s| s.candidate.as_str()).collect();
            assert_eq!(
                names,
                [
                    "mlp",
                    "cascade",
                    "greybox",
                    "physics",
                    "greybox+lp",
                    "physics+lp"
                ],
                "{}",
                e.spec.name
            );
            assert!(c
                .iter()
                .all(|s| s.held_in_rmse.len() == 1 && s.score.is_some()));
            let best = c
                .iter()
                .min_by(|a, b| a.score.unwrap().total_cmp(&b.score.unwrap()))
                .unwrap();
            assert_eq!(best.candidate, e.structure());
            assert!(c.iter().all(|s| s.score.unwrap() >= 1.0));
        } else {
            assert!(c.is_empty(), "{}", e.spec.name);
        }
    }
    let yaw = m
        .estimators()
        .iter()
        .find(|e| e.spec.name == "yaw_rate")
        .unwrap();
    // The structure with the speed input alone: eq. 4 with the loaded radius, reading vx.
    assert_eq!((yaw.structure(), yaw.networks.len()), ("physics+vx", 0));
    assert_eq!(yaw.input_channels().last().unwrap().name, "vx");
    assert!(
        stderr.contains("ay*vx alone, fitted by least squares"),
        "{stderr}"
    );
    // It estimates and writes its channels like any other estimator.
    let est = dir.join("est.csv");
    ok(&[
        "estimate",
        "--model",
        s(&model),
        "--data",
        s(&dlc),
        "--out",
        s(&est),
    ]);
    let log = vestim::log::Log::read_csv(&est).unwrap();
    let y = log.column("yaw_rate_est").unwrap();
    assert!(y.iter().all(|v| v.is_finite()) && y.iter().any(|v| *v != 0.0));
    assert!(log
        .column("yaw_rate_spread")
        .unwrap()
        .iter()
        .all(|v| *v == 0.0));
    // Without held-in logs the choice says so, and --held-in with --no-held-in is refused.
    let out = ok(&[
        "--backend",
        "cpu",
        "train-estimators",
        "--data",
        s(&slalom),
        "--data",
        s(&vprof),
        "--epochs",
        "5",
        "--restarts",
        "1",
        "--arch",
        "mlp,fz_rl=auto",
        "--out",
        s(&dir.join("plain.json")),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("validation blocks alone"), "{stderr}");
    let out = vestim(&[
        "train-estimators",
        "--held-in",
        s(&dlc),
        "--no-held-in",
        "--out",
        s(&dir.join("x.json")),
    ]);
    assert!(!out.status.success());
}
