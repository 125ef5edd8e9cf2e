//! `--training-set` on `vestim train-estimators` and `vestim reproduce` through the real
//! binary: the option works, its help teaches it, and bad values give clear errors.

use crate::common;
use crate::common::cli::{fails, ok};

use vestim::estimators::integrated::IntegratedModel;

#[test]
fn train_estimators_trains_on_the_extended_set() {
    let dir = common::scratch_dir("cli-training-set");
    let model = dir.join("m.json");
    ok(&[
        "--backend",
        "cpu",
        "train-estimators",
        "--training-set",
        "extended",
        "--epochs",
        "2",
        "--restarts",
        "1",
        "--out",
        model.to_str().unwrap(),
    ]);
    let m =
        IntegratedModel::from_json(&std::fs::read_to_string(&model).unwrap(), "m.json").unwrap();
    let labels: Vec<String> = m.estimators()[0]
        .dataset
        .manoeuvres
        .iter()
        .map(|r| r.label.clone())
        .collect();
    let ext = vestim::experiments::training_set::TrainingSet::extended();
    assert_eq!(labels, ext.names());
    // The validation blocks come from the training runs themselves.
    assert!(m.estimators()[0]
        .dataset
        .manoeuvres
        .iter()
        .all(|r| r.validation > 0 && r.train > 0));
}

#[test]
fn help_teaches_the_training_sets() {
    for cmd in ["train-estimators", "reproduce"] {
        let o = ok(&[cmd, "--help"]);
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(
            text.contains("--training-set") && text.contains("extended"),
            "{cmd}: {text}"
        );
    }
    let o = ok(&["reproduce", "--help"]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("--compare-seeds") && text.contains("--no-compare"),
        "{text}"
    );
}

#[test]
fn bad_training_sets_are_refused_with_clear_errors() {
    for cmd in ["train-estimators", "reproduce"] {
        fails(
            &[cmd, "--training-set", "nope"],
            &[
                "--training-set",
                "neither a built-in set (paper, extended)",
                "give `paper`",
            ],
        );
    }
    let dir = common::scratch_dir("cli-training-set-bad");
    let set = dir.join("set.toml");
    std::fs::write(
        &set,
        "name = \"mine\"\ndescription = \"d\"\n[[run]]\nname = \"dlc\"\nmanoeuvre = \"double_lane_change\"\n",
    )
    .unwrap();
    fails(
        &["train-estimators", "--training-set", set.to_str().unwrap()],
        &["run 1 (dlc)", "test manoeuvre double_lane_change", "unseen"],
    );
    std::fs::write(
        &set,
        "name = \"mine\"\ndescription = \"d\"\n[[run]]\nname = \"b\"\nmanoeuvre = \"bends_95\"\nfriction = 0.4\n",
    )
    .unwrap();
    fails(
        &["reproduce", "--training-set", set.to_str().unwrap()],
        &["friction 0.4", "wet test"],
    );
    fails(
        &[
            "train-estimators",
            "--training-set",
            "extended",
            "--data",
            "x.csv",
        ],
        &["--training-set", "cannot be used with"],
    );
    fails(
        &["reproduce", "--seeds", "2", "--compare-seeds", "3"],
        &["--compare-seeds 3", "at most"],
    );
    fails(&["reproduce", "--compare-seeds", "0"], &["--compare-seeds"]);
    fails(
        &["reproduce", "--compare-seeds", "2", "--no-compare"],
        &["cannot be used with"],
    );
}
