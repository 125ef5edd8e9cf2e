//! Driving the real `vestim` binary: run it, assert its exit and read its output, and check
//! that a failing command left a folder exactly as it was.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs `vestim ARGS` and returns what it did.
pub fn vestim(args: &[&str]) -> Output {
    Command::new(super::vestim_bin())
        .args(args)
        .output()
        .expect("run vestim")
}

/// Runs `vestim ARGS`, asserts that it succeeded (showing its stderr if not) and returns it.
pub fn ok(args: &[&str]) -> Output {
    let out = vestim(args);
    assert!(
        out.status.success(),
        "vestim {args:?} failed:\n{}",
        stderr(&out)
    );
    out
}

/// Runs `vestim ARGS`, asserts that it failed with a message containing every one of `needles`
/// and returns the message.
pub fn fails(args: &[&str], needles: &[&str]) -> String {
    let out = vestim(args);
    let err = stderr(&out);
    assert!(!out.status.success(), "vestim {args:?} succeeded:\n{err}");
    for n in needles {
        assert!(err.contains(n), "vestim {args:?}: no {n:?} in:\n{err}");
    }
    err
}

/// The standard error of a run, as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Every file under `dir` with its bytes, to assert later that nothing changed.
pub fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    fn walk(d: &Path, out: &mut BTreeMap<PathBuf, Vec<u8>>) {
        let Ok(entries) = std::fs::read_dir(d) else {
            return;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(&p, out);
            } else if let Ok(bytes) = std::fs::read(&p) {
                out.insert(p, bytes);
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, &mut out);
    out
}
