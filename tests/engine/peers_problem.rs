//! The benches' loader of the peers' problem (`benches/common/peers_problem.rs`) on a folder
//! that `scripts/peers_problem.py` writes: the peers' exact data and starts (figures from the
//! peers' `python3 common.py`), the initial-loss check on the CPU engine, and clear refusals.

use crate::common::{python_with, scratch_dir};
use vestim::engine::cpu::CpuEngine;
use vestim::engine::GradientEngine;
use vestim::nn::Layout;

#[path = "../../benches/common/peers_problem.rs"]
mod loader;

use loader::{PeersProblem, ProblemError};

fn write_problem(test: &str) -> Option<std::path::PathBuf> {
    let py = python_with(test, &["numpy"])?;
    let dir = scratch_dir(test);
    let out = std::process::Command::new(py)
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scripts/peers_problem.py"
        ))
        .args([
            "--peers",
            concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/peers"),
        ])
        .arg("--out")
        .arg(&dir)
        .output()
        .expect("run python");
    assert!(
        out.status.success(),
        "peers_problem.py failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    Some(dir)
}

#[test]
fn loads_the_peers_data_and_starts() {
    let Some(dir) = write_problem("peers_problem_loads") else {
        return;
    };
    let peers = PeersProblem::open_at(&dir).unwrap();
    let mut engine = CpuEngine::new();
    for (inputs, hidden, n, x0, loss) in [
        // The peers' `python3 common.py`: X[0] and the initial loss (0.5 mean r^2) per case.
        (2, 19, 10_000, [0.27392337, -0.46042657, 0.0], 0.465154),
        (
            3,
            53,
            10_000,
            [0.27392337, -0.46042657, -0.91805295],
            0.151469,
        ),
        (2, 40, 10_000, [0.27392337, -0.46042657, 0.0], 0.291407),
    ] {
        let samples = peers.samples(inputs, n).unwrap();
        assert_eq!(samples.len(), n);
        for (i, &want) in x0.iter().take(inputs).enumerate() {
            assert!((samples.x_row(0)[i] - want).abs() < 1e-8, "x[0][{i}]");
        }
        let layout = Layout::new(inputs, hidden).unwrap();
        let start = peers.start(&layout).unwrap();
        assert_eq!(start.len(), layout.len());
        let id = engine.add_samples(&samples).unwrap();
        let got = peers
            .check_start(&mut engine, id, n, layout, &start)
            .unwrap();
        assert!((got - loss).abs() < 1e-6, "I={inputs} H={hidden}: {got}");
    }
    // Every network of the scan has its own start; a start on the wrong data is refused.
    let scan = peers.samples(2, 10_000).unwrap();
    let id = engine.add_samples(&scan).unwrap();
    for h in 1..=60 {
        let layout = Layout::new(2, h).unwrap();
        let start = peers.start(&layout).unwrap();
        peers
            .check_start(&mut engine, id, 10_000, layout, &start)
            .unwrap();
    }
    let layout = Layout::new(2, 19).unwrap();
    let wrong = vec![0.0; layout.len()];
    let e = peers
        .check_start(&mut engine, id, 10_000, layout, &wrong)
        .unwrap_err();
    assert!(e.to_string().contains("initial loss"), "{e}");
}

#[test]
fn a_missing_or_damaged_folder_names_the_command_that_writes_it() {
    let empty = scratch_dir("peers_problem_missing");
    let e = PeersProblem::open_at(&empty).unwrap_err();
    assert!(matches!(e, ProblemError::Read { .. }), "{e}");
    assert!(e.to_string().contains("scripts/peers_problem.py"), "{e}");
    let Some(dir) = write_problem("peers_problem_damaged") else {
        return;
    };
    let file = dir.join("theta_I2_H19.f64");
    let bytes = std::fs::read(&file).unwrap();
    std::fs::write(&file, &bytes[..bytes.len() - 8]).unwrap();
    let peers = PeersProblem::open_at(&dir).unwrap();
    let e = peers.start(&Layout::new(2, 19).unwrap()).unwrap_err();
    assert!(matches!(e, ProblemError::Bad { .. }), "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("theta_I2_H19.f64") && msg.contains("scripts/peers_problem.py"),
        "{msg}"
    );
}
