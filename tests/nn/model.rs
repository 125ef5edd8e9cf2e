//! Model files: exact round trips through disk, and clear refusals of damaged files.

use std::path::{Path, PathBuf};
use vestim::nn::model::{Channel, Model, ModelError, TrainingInfo, FORMAT_VERSION};
use vestim::nn::{Arch, Layout, MinMax, Mlp, Normalization};
use vestim::rng::Rng;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vestim-nn-model-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn model(ni: usize, nh: usize, seed: u64) -> Model {
    arch_model(ni, nh, seed, Arch::Mlp)
}

fn arch_model(ni: usize, nh: usize, seed: u64, arch: Arch) -> Model {
    let layout = Layout::with_arch(ni, nh, arch).unwrap();
    let mut rng = Rng::seed_from_u64(seed);
    let params: Vec<f64> = (0..layout.len())
        .map(|_| rng.normal() * 10f64.powi(rng.below(9) as i32 - 4))
        .collect();
    let inputs: Vec<Channel> = (0..ni)
        .map(|i| Channel::new(&format!("in{i}"), "m/s^2"))
        .collect();
    let norm = Normalization {
        inputs: (0..ni)
            .map(|i| MinMax {
                min: -1.0 - i as f64,
                max: 2.0 + rng.next_f64(),
            })
            .collect(),
        output: MinMax {
            min: -5000.0,
            max: 12000.0 / 7.0,
        },
    };
    let info = TrainingInfo {
        data_fingerprint: "fnv1a64:0123456789abcdef".into(),
        seed,
        init: "nguyen-widrow".into(),
        engine: "cpu".into(),
        samples: [70, 15, 15],
        epochs: 3,
        best_epoch: 2,
        evaluations: 5,
        stop_reason: "validation stop".into(),
        loss: vec![1.0, 0.5, 0.1 / 3.0, 0.03],
        validation_loss: vec![1.1, 0.6, 0.2, 0.25],
        test_loss: Some(0.21),
    };
    Model::new(
        inputs,
        Channel::new("fz_fl", "N"),
        Some(norm),
        Mlp::new(layout, params).unwrap(),
        Some(info),
    )
    .unwrap()
}

#[test]
fn files_round_trip_bit_for_bit() {
    let dir = scratch("roundtrip");
    for ((ni, nh, seed), arch) in [(1, 1, 1), (2, 19, 2), (3, 53, 3), (8, 256, 4)]
        .into_iter()
        .flat_map(|c| Arch::ALL.map(|a| (c, a)))
    {
        let m = arch_model(ni, nh, seed, arch);
        assert_eq!(
            m.to_json().unwrap().contains("\"skip\""),
            arch == Arch::Cascade
        );
        let p = dir.join(format!("m{ni}_{nh}_{arch}.json"));
        m.save(&p).unwrap();
        let back = Model::load(&p).unwrap();
        assert_eq!(back, m);
        let bits = |m: &Model| {
            m.network
                .params()
                .iter()
                .map(|v| v.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&back), bits(&m));
        let x: Vec<f64> = (0..ni * 5).map(|k| k as f64 * 0.1 - 1.0).collect();
        assert_eq!(back.predict(&x).unwrap(), m.predict(&x).unwrap());
    }
    let mut plain = model(2, 4, 9);
    plain.normalization = None;
    plain.training = None;
    let p = dir.join("plain.json");
    plain.save(&p).unwrap();
    assert_eq!(Model::load(&p).unwrap(), plain);
}

/// Loads `text` (written to a file) and returns the error message.
fn load_err(text: &str, name: &str) -> (ModelError, String) {
    let p = scratch("bad").join(name);
    std::fs::write(&p, text).unwrap();
    let e = Model::load(&p).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains(name), "the message names the file: {msg}");
    (e, msg)
}

fn good_json() -> serde_json::Value {
    serde_json::from_str(&model(2, 3, 5).to_json().unwrap()).unwrap()
}

#[test]
fn a_cascade_with_the_wrong_number_of_direct_weights_is_refused() {
    let mut j: serde_json::Value =
        serde_json::from_str(&arch_model(2, 3, 5, Arch::Cascade).to_json().unwrap()).unwrap();
    j["weights"]["skip"] = serde_json::json!([0.5]);
    let (_, msg) = load_err(&j.to_string(), "short_skip.json");
    assert!(
        msg.contains("weights.skip has 1 values, expected one per input (2)"),
        "{msg}"
    );
    j["weights"]["skip"] = serde_json::json!([0.5, null]);
    let (_, msg) = load_err(&j.to_string(), "null_skip.json");
    assert!(msg.contains("weights.skip[1]"), "{msg}");
}

#[test]
fn damaged_files_are_refused_with_the_field_named() {
    let mut v = good_json();
    v["version"] = serde_json::json!(FORMAT_VERSION + 1);
    let (e, msg) = load_err(&v.to_string(), "version.json");
    assert!(
        matches!(e, ModelError::Version { found, .. } if found == u64::from(FORMAT_VERSION) + 1)
    );
    assert!(msg.contains("version 2"), "{msg}");

    let mut v = good_json();
    v["format"] = serde_json::json!("keras");
    let (e, _) = load_err(&v.to_string(), "format.json");
    assert!(matches!(e, ModelError::Format { .. }));

    let (e, _) = load_err("[1, 2, 3]", "array.json");
    assert!(matches!(e, ModelError::Json { .. }));

    let mut v = good_json();
    v["weights"]["w1"][1][0] = serde_json::Value::Null; // how serde_json writes a NaN
    let (e, msg) = load_err(&v.to_string(), "null.json");
    assert!(matches!(e, ModelError::NonFinite { .. }));
    assert!(msg.contains("weights.w1[1][0]"), "{msg}");

    let text = good_json()
        .to_string()
        .replacen("\"b2\":", "\"b2\":NaN,\"x\":", 1);
    let (e, msg) = load_err(&text, "nan-token.json");
    assert!(matches!(e, ModelError::Json { .. }));
    assert!(msg.contains("line 1"), "{msg}");

    let mut v = good_json();
    v["weights"]["w1"].as_array_mut().unwrap().pop();
    let (e, msg) = load_err(&v.to_string(), "rows.json");
    assert!(matches!(e, ModelError::Shape { .. }));
    assert!(msg.contains("weights.w1 has 2 rows"), "{msg}");

    let mut v = good_json();
    v["weights"]["w1"][0]
        .as_array_mut()
        .unwrap()
        .push(serde_json::json!(1.0));
    let (_, msg) = load_err(&v.to_string(), "row-width.json");
    assert!(msg.contains("weights.w1[0] has 3 values"), "{msg}");

    let mut v = good_json();
    v["weights"]["w2"]
        .as_array_mut()
        .unwrap()
        .push(serde_json::json!(1.0));
    let (_, msg) = load_err(&v.to_string(), "w2.json");
    assert!(msg.contains("weights.w2 has 4 values"), "{msg}");

    let mut v = good_json();
    v["normalization"]["inputs"].as_array_mut().unwrap().pop();
    let (_, msg) = load_err(&v.to_string(), "norm-count.json");
    assert!(msg.contains("normalization.inputs has 1 ranges"), "{msg}");

    let mut v = good_json();
    v["normalization"]["output"]["min"] = serde_json::json!(1e9);
    let (e, _) = load_err(&v.to_string(), "norm-range.json");
    assert!(matches!(e, ModelError::Norm { .. }));

    let mut v = good_json();
    v["hidden"] = serde_json::json!(0);
    let (e, _) = load_err(&v.to_string(), "hidden.json");
    assert!(matches!(e, ModelError::Layout { .. }));

    let mut v = good_json();
    v.as_object_mut().unwrap().remove("weights");
    let (e, msg) = load_err(&v.to_string(), "missing.json");
    assert!(matches!(e, ModelError::Json { .. }));
    assert!(msg.contains("weights"), "{msg}");

    let e = Model::load(Path::new("/nonexistent/m.json")).unwrap_err();
    assert!(matches!(e, ModelError::Read { .. }));
}

#[test]
fn inconsistent_models_cannot_be_built_or_saved() {
    let m = model(2, 3, 6);
    let e = Model::new(
        vec![Channel::new("a", "")],
        m.output.clone(),
        None,
        m.network.clone(),
        None,
    )
    .unwrap_err();
    assert!(
        e.to_string()
            .contains("1 input names for a network with 2 inputs"),
        "{e}"
    );
    let e = Model::new(
        m.inputs.clone(),
        m.output.clone(),
        Some(Normalization {
            inputs: vec![MinMax { min: 0.0, max: 1.0 }],
            output: MinMax { min: 0.0, max: 1.0 },
        }),
        m.network.clone(),
        None,
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("normalization has 1 input ranges"),
        "{e}"
    );
    let dir = scratch("unwritable");
    let blocker = dir.join("file");
    std::fs::write(&blocker, "x").unwrap();
    assert!(matches!(
        m.save(&blocker.join("m.json")),
        Err(ModelError::Write(_))
    ));
}
