//! Random and mutated model JSON (single networks and integrated estimators) fed to the
//! parsers: a clear error or a usable model, never a panic.

use proptest::prelude::*;
use std::path::Path;
use vestim::nn::model::{Channel, Model, TrainingInfo};
use vestim::nn::{Layout, MinMax, Mlp, Normalization};

/// A valid model file's text.
fn valid_json() -> String {
    let layout = Layout::new(2, 3).unwrap();
    let params: Vec<f64> = (0..layout.len()).map(|i| (i as f64 * 0.37).sin()).collect();
    let norm = Normalization {
        inputs: vec![
            MinMax {
                min: -1.0,
                max: 2.0,
            },
            MinMax { min: 0.0, max: 5.0 },
        ],
        output: MinMax {
            min: -10.0,
            max: 30.0,
        },
    };
    let info = TrainingInfo {
        data_fingerprint: "fnv1a64:0123456789abcdef".into(),
        seed: 1,
        init: "nguyen-widrow".into(),
        engine: "cpu".into(),
        samples: [70, 15, 15],
        epochs: 3,
        best_epoch: 2,
        evaluations: 5,
        stop_reason: "validation stop".into(),
        loss: vec![1.0, 0.5, 0.1],
        validation_loss: vec![1.1, 0.6, 0.2],
        test_loss: Some(0.21),
    };
    Model::new(
        vec![Channel::new("ax", "m/s^2"), Channel::new("ay", "m/s^2")],
        Channel::new("fz_fl", "N"),
        Some(norm),
        Mlp::new(layout, params).unwrap(),
        Some(info),
    )
    .unwrap()
    .to_json()
    .unwrap()
}

/// One edit of a text: delete, insert, replace or duplicate a stretch.
#[derive(Debug, Clone)]
pub enum Mutation {
    Delete(usize, usize),
    Insert(usize, String),
    Replace(usize, String),
    Duplicate(usize, usize),
    Truncate(usize),
}

/// Random edits; inserted text favours characters that matter to parsers.
pub fn mutations() -> impl Strategy<Value = Vec<Mutation>> {
    let piece = || {
        prop::string::string_regex(
            r#"([-0-9eE.,:;\[\]{}"= \n]|NaN|inf|null|true|1e999|-0|\u{1F600}|\t){0,12}"#,
        )
        .unwrap()
    };
    let m = prop_oneof![
        (any::<usize>(), 0usize..64).prop_map(|(a, n)| Mutation::Delete(a, n)),
        (any::<usize>(), piece()).prop_map(|(a, s)| Mutation::Insert(a, s)),
        (any::<usize>(), piece()).prop_map(|(a, s)| Mutation::Replace(a, s)),
        (any::<usize>(), 0usize..200).prop_map(|(a, n)| Mutation::Duplicate(a, n)),
        any::<usize>().prop_map(Mutation::Truncate),
    ];
    prop::collection::vec(m, 1..6)
}

/// Applies `edits` to `text` at character boundaries.
pub fn mutate(text: &str, edits: &[Mutation]) -> String {
    let mut s: Vec<char> = text.chars().collect();
    for e in edits {
        let n = s.len().max(1);
        match e {
            Mutation::Delete(a, len) => {
                let a = a % n;
                let b = (a + len).min(s.len());
                if a < b {
                    s.drain(a..b);
                }
            }
            Mutation::Insert(a, t) => {
                let a = (a % n).min(s.len());
                s.splice(a..a, t.chars());
            }
            Mutation::Replace(a, t) => {
                let a = (a % n).min(s.len());
                let b = (a + t.chars().count()).min(s.len());
                s.splice(a..b, t.chars());
            }
            Mutation::Duplicate(a, len) => {
                let a = (a % n).min(s.len());
                let b = (a + len).min(s.len());
                let copy: Vec<char> = s[a..b].to_vec();
                s.splice(b..b, copy);
            }
            Mutation::Truncate(a) => s.truncate(a % n),
        }
    }
    s.into_iter().collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn mutated_model_json_never_panics(edits in mutations()) {
        let text = mutate(&valid_json(), &edits);
        if let Ok(m) = Model::from_json(&text, Path::new("fuzz.json")) {
            // A model that parses must also run.
            let x = vec![0.5; m.inputs.len() * 3];
            let _ = m.predict(&x);
        }
    }

    #[test]
    fn random_text_is_never_a_panic(text in "\\PC{0,300}") {
        let _ = Model::from_json(&text, Path::new("fuzz.json"));
        let _ = vestim::estimators::integrated::IntegratedModel::from_json(&text, "fuzz.json");
    }

    #[test]
    fn mutated_integrated_models_never_panic(edits in mutations()) {
        // An integrated estimator's envelope around a single network's JSON.
        let base = format!(
            "{{\"format\": \"{}\", \"version\": 1, \"estimators\": [{{\"model\": {}}}]}}",
            vestim::estimators::integrated::FORMAT,
            valid_json()
        );
        let _ = vestim::estimators::integrated::IntegratedModel::from_json(&mutate(&base, &edits), "fuzz.json");
    }
}
