//! `vestim export` refuses what it cannot export with a clear error, a non-zero exit and
//! nothing written.

use super::{fixture, ok, s, vestim};
use crate::common::{scratch_dir, vestim_bin};
use std::path::Path;
use std::process::Command;

fn fails(args: &[&str], expect: &[&str]) {
    let out = vestim(args);
    assert!(!out.status.success(), "vestim {args:?} succeeded");
    let err = String::from_utf8_lossy(&out.stderr);
    for e in expect {
        assert!(err.contains(e), "vestim {args:?}: {e:?} not in:\n{err}");
    }
}

/// Nothing named after `out` in its parent but what was there before.
fn no_leftovers(parent: &Path) -> Vec<String> {
    std::fs::read_dir(parent)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".export-") || n.contains(".old-"))
        .collect()
}

#[test]
fn wrong_model_kinds_versions_and_formats_are_refused() {
    let fx = fixture();
    let dir = scratch_dir("export-bad-kind");
    let out = dir.join("out");
    // A log is not a model.
    fails(
        &[
            "export",
            "--model",
            s(&fx.log_csv),
            "--format",
            "c",
            "--out",
            s(&out),
        ],
        &["dlc.csv", "is not a vestim model file"],
    );
    // JSON of another kind.
    let other = dir.join("other.json");
    std::fs::write(&other, r#"{"format": "vestim-export", "version": 1}"#).unwrap();
    fails(
        &[
            "export",
            "--model",
            s(&other),
            "--format",
            "onnx",
            "--out",
            s(&out),
        ],
        &["\"vestim-export\" file", "vestim train-estimators"],
    );
    // A version this vestim does not read.
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&fx.model).unwrap()).unwrap();
    v["version"] = 99.into();
    let old = dir.join("old.json");
    std::fs::write(&old, v.to_string()).unwrap();
    fails(
        &[
            "export",
            "--model",
            s(&old),
            "--format",
            "c",
            "--out",
            s(&out),
        ],
        &["version 99"],
    );
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&fx.network).unwrap()).unwrap();
    v["version"] = 7.into();
    let old_net = dir.join("old-net.json");
    std::fs::write(&old_net, v.to_string()).unwrap();
    fails(
        &[
            "export",
            "--model",
            s(&old_net),
            "--format",
            "c",
            "--out",
            s(&out),
        ],
        &["version 7"],
    );
    // An unknown format, and a name that is no C identifier.
    fails(
        &[
            "export",
            "--model",
            s(&fx.model),
            "--format",
            "xml",
            "--out",
            s(&out),
        ],
        &["xml", "c, onnx, fmu"],
    );
    fails(
        &[
            "export",
            "--model",
            s(&fx.model),
            "--format",
            "c",
            "--name",
            "9 lives",
            "--out",
            s(&out),
        ],
        &["C identifier"],
    );
    assert!(!out.exists());
    assert!(no_leftovers(&dir).is_empty());
}

#[test]
fn a_folder_with_other_files_is_kept_and_a_previous_export_is_replaced() {
    let fx = fixture();
    let dir = scratch_dir("export-bad-folder");
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    fails(
        &[
            "export",
            "--model",
            s(&fx.model),
            "--format",
            "c",
            "--out",
            s(&out),
        ],
        &["already holds files that are not a vestim export (notes.txt)"],
    );
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine"
    );
    assert_eq!(std::fs::read_dir(&out).unwrap().count(), 1);
    // A file where the folder should be.
    fails(
        &[
            "export",
            "--model",
            s(&fx.model),
            "--format",
            "c",
            "--out",
            s(&out.join("notes.txt")),
        ],
        &["is not a folder"],
    );
    // A fresh export, then the same again over it: replaced whole, same bytes.
    let fresh = dir.join("fresh");
    ok(&[
        "export",
        "--model",
        s(&fx.model),
        "--format",
        "onnx",
        "--out",
        s(&fresh),
    ]);
    let first = std::fs::read(fresh.join("vestim.onnx")).unwrap();
    ok(&[
        "export",
        "--model",
        s(&fx.model),
        "--format",
        "c",
        "--out",
        s(&fresh),
    ]);
    assert!(
        !fresh.join("vestim.onnx").exists(),
        "the old export is replaced whole"
    );
    ok(&[
        "export",
        "--model",
        s(&fx.model),
        "--format",
        "onnx",
        "--out",
        s(&fresh),
    ]);
    assert_eq!(std::fs::read(fresh.join("vestim.onnx")).unwrap(), first);
    // A previous export with a file of the user's added is not replaced.
    std::fs::write(fresh.join("mine.txt"), "x").unwrap();
    fails(
        &[
            "export",
            "--model",
            s(&fx.model),
            "--format",
            "c",
            "--out",
            s(&fresh),
        ],
        &["mine.txt"],
    );
    assert!(fresh.join("vestim.onnx").exists());
    assert!(no_leftovers(&dir).is_empty());
}

#[test]
fn a_failing_compiler_leaves_nothing_behind() {
    let fx = fixture();
    let dir = scratch_dir("export-bad-cc");
    let out = dir.join("fmu");
    let run = Command::new(vestim_bin())
        .args([
            "export",
            "--model",
            s(&fx.model),
            "--format",
            "fmu",
            "--out",
            s(&out),
        ])
        .env("CC", "false")
        .output()
        .unwrap();
    assert!(!run.status.success());
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("`false -std=c99"), "{err}");
    let run = Command::new(vestim_bin())
        .args([
            "export",
            "--model",
            s(&fx.model),
            "--format",
            "fmu",
            "--out",
            s(&out),
        ])
        .env("CC", "/no/such/compiler")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("needs a C compiler"), "{err}");
    assert!(!out.exists());
    assert!(no_leftovers(&dir).is_empty());
}
