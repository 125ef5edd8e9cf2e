//! `vestim reproduce` end to end on a reduced configuration (a few estimators, a tiny scan,
//! two noise levels): it writes the report and every table, the same seed gives the same
//! files byte for byte, and headless Chromium renders every figure of `report.html`.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::Command;

/// The reduced study: the four Fz networks, the yaw rate and the sideslip, 40 epochs, one
/// restart, two training seeds, a scan of two sizes, the noise sweep at 0 and 20 % with one
/// draw.
const REDUCED: [&str; 18] = [
    "--estimators",
    "fz_fl,fz_fr,fz_rl,fz_rr,yaw_rate,beta",
    "--epochs",
    "40",
    "--scan",
    "fz_rl",
    "--scan-hidden",
    "3,19",
    "--scan-restarts",
    "1",
    "--sweep-levels",
    "0,20",
    "--sweep-seeds",
    "1",
    "--seed",
    "5",
    "--seeds",
    "2",
];

fn reproduce(out: &Path) -> String {
    let mut args = vec![
        "--backend",
        "cpu",
        "reproduce",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(REDUCED);
    let o = Command::new(common::vestim_bin())
        .args(&args)
        .output()
        .expect("run vestim");
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "vestim reproduce failed:\n{err}");
    err
}

/// Runs the reduced study once per test binary and returns its folder.
fn study() -> &'static PathBuf {
    static DIR: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    DIR.get_or_init(|| {
        let dir = common::scratch_dir("reproduce-a");
        reproduce(&dir);
        dir
    })
}

/// Every file under `dir`, relative, sorted.
fn tree(dir: &Path) -> Vec<PathBuf> {
    fn walk(base: &Path, d: &Path, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(base, &p, out);
            } else {
                out.push(p.strip_prefix(base).unwrap().to_path_buf());
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out.sort();
    out
}

#[test]
fn the_report_and_its_tables_are_written() {
    let dir = study();
    for f in [
        "report.md",
        "report.html",
        "estimators.json",
        "estimators.seed-5.json",
        "estimators.seed-6.json",
        "evaluation.csv",
        "robustness.csv",
        "noise-sweep.csv",
        "timings.json",
        "scan/scan.csv",
        "scan/scan-fz_rl.png",
        "figures/fig4.png",
        "figures/fig8.svg",
        "figures/fig9.png",
        "figures/fig10.png",
        "figures/fig11.png",
        "logs/double_lane_change.csv",
        "training-sets.csv",
        "training-sets.json",
        "logs/extended/bends_95-mu0.8-m1.15.csv",
    ] {
        assert!(dir.join(f).exists(), "{f} missing");
    }
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    for needle in [
        "Fig. 4",
        "Fig. 8",
        "Fig. 9",
        "Fig. 10",
        "Fig. 11",
        "3.86",
        "15.8",
        "paper H",
        "median over 2 training seeds (5-6)",
        "worst seed",
        "Training data beyond the paper",
        "Table 8: the paper's figures (as Table 3) with the networks trained on the paper set and on the extended set",
        "networks better than their baseline",
    ] {
        assert!(md.contains(needle), "report.md lacks {needle:?}");
    }
    // The comparison puts both sets side by side: one column group per set.
    let csv = std::fs::read_to_string(dir.join("training-sets.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(
        header.contains("paper_median") && header.contains("extended_median"),
        "{header}"
    );
    assert!(
        csv.lines().any(|l| l.starts_with("table3,Fz max error")),
        "{csv}"
    );
    assert!(
        csv.lines()
            .any(|l| l.starts_with("total_error_pct,fz_rl,wet,")),
        "{csv}"
    );
    // Every figure the Markdown links exists.
    for line in md.lines().filter(|l| l.starts_with("![")) {
        let file = line.rsplit_once("](").unwrap().1.trim_end_matches(')');
        assert!(dir.join(file).exists(), "linked figure {file} missing");
    }
}

#[test]
fn the_same_seed_gives_the_same_files() {
    let a = study();
    let b = common::scratch_dir("reproduce-b");
    reproduce(&b);
    let files = tree(a);
    assert_eq!(files, tree(&b), "the two runs wrote different files");
    for f in files.iter().filter(|f| !f.ends_with("timings.json")) {
        let (x, y) = (
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
        );
        assert!(
            x == y,
            "{} differs between two runs with the same seed",
            f.display()
        );
    }
}

fn chromium() -> Option<PathBuf> {
    let found = ["/usr/bin/chromium", "/usr/bin/chromium-browser"]
        .iter()
        .map(PathBuf::from)
        .find(|p| p.exists());
    if found.is_none() {
        if common::adapter_required() {
            panic!(
                "VESTIM_REQUIRE_ADAPTER=1 but chromium is not installed (apt-get install chromium)"
            );
        }
        eprintln!("SKIPPED report rendering: chromium is not installed (apt-get install chromium)");
    }
    found
}

#[test]
fn headless_chromium_renders_every_figure_of_the_report() {
    let Some(chromium) = chromium() else { return };
    let dir = study();
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    let figures = html.matches("<img ").count();
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert_eq!(
        figures,
        md.lines().filter(|l| l.starts_with("![")).count(),
        "report.html and report.md have different figures"
    );
    assert!(figures >= 8, "only {figures} figures");
    assert!(
        !html.contains("src=\"figures/"),
        "report.html must embed, not link, its figures"
    );
    // After load, a small script marks each image by whether it decoded (naturalWidth > 0).
    let probe = "<script>window.addEventListener('load',()=>{let ok=0,bad=0;for(const i of document.images){if(i.complete&&i.naturalWidth>0){ok++}else{bad++;i.setAttribute('data-broken','1')}}document.body.setAttribute('data-rendered',ok+'/'+(ok+bad))});</script>";
    let checked = common::scratch_dir("chromium-page").join("report.html");
    std::fs::write(
        &checked,
        html.replace("</body>", &format!("{probe}</body>")),
    )
    .unwrap();
    let profile = common::scratch_dir("chromium-profile");
    let out = Command::new(chromium)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            &format!("--user-data-dir={}", profile.display()),
            "--virtual-time-budget=10000",
            "--dump-dom",
        ])
        .arg(format!("file://{}", checked.display()))
        .output()
        .expect("run chromium");
    let dom = String::from_utf8_lossy(&out.stdout);
    let want = format!("data-rendered=\"{figures}/{figures}\"");
    assert!(
        dom.contains(&want),
        "not every figure rendered (want {want}); broken: {}\nstderr: {}",
        dom.matches("data-broken").count(),
        String::from_utf8_lossy(&out.stderr)
            .lines()
            .rev()
            .take(5)
            .collect::<Vec<_>>()
            .join("\n")
    );
}

#[test]
fn the_report_puts_the_kalman_filter_beside_networks_and_formulas() {
    let dir = study();
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(
        md.contains("Table 6") && md.contains("Kalman filter"),
        "report.md lacks Table 6"
    );
    // The reduced study trains the yaw rate and the sideslip (no Fy): one row each on the
    // double lane change, the cease manoeuvre and the three conditions.
    let csv = std::fs::read_to_string(dir.join("kalman.csv")).unwrap();
    let mut lines = csv.lines();
    assert!(lines.next().unwrap().contains("kalman_total_error_pct"));
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 10, "{csv}");
    assert!(rows
        .iter()
        .all(|r| r.contains(",yaw_rate,") || r.contains(",beta,")));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("kalman.json")).unwrap()).unwrap();
    assert!(json["filters"]["wheel_speeds"]["params"]["front"]["stiffness"].is_number());
    assert_eq!(json["rows"].as_array().unwrap().len(), 10);
}
