//! Bad input against the real binary, one table row per case: every subcommand, each case
//! asserting the exit status, a message that names the problem (in the user's terms: no
//! `None`, `Some(..)` or panic), and that no existing file changed and no file appeared.

use crate::common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;

/// Exit status of a command-line (parse) error.
const USAGE: i32 = 2;
/// Exit status of any other failure.
const FAIL: i32 = 1;

/// One bad invocation: the arguments (run in a fresh copy of the fixtures), the exit status
/// and text the error message must contain (case-insensitively).
struct Case {
    args: &'static str,
    code: i32,
    says: &'static [&'static str],
}

const fn case(args: &'static str, code: i32, says: &'static [&'static str]) -> Case {
    Case { args, code, says }
}

/// The fixtures every case may name, by file name.
fn fixtures() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = common::scratch_dir("bad-input-fixtures");
        crate::cli::train::write_problem(&dir.join("d.csv"), 600, 1, true);
        std::fs::write(dir.join("header.csv"), "t [s],a [m],b [rad],y [N]\n").unwrap();
        std::fs::write(
            dir.join("one.csv"),
            "t [s],a [m],b [rad],y [N]\n0,0.1,0.2,3\n",
        )
        .unwrap();
        std::fs::write(
            dir.join("text.csv"),
            "t [s],a [m],b [rad],y [N]\n0,0.1,0.2,3\n0.01,zero,0.2,3\n",
        )
        .unwrap();
        std::fs::write(
            dir.join("g.csv"),
            "t [s],ax [g],ay [m/s^2]\n0,0.1,0.2\n0.01,0.1,0.2\n",
        )
        .unwrap();
        std::fs::write(dir.join("bad.json"), "{ \"format\": \"vestim-model\", ").unwrap();
        std::fs::write(dir.join("other.json"), "{\"format\": \"something-else\"}").unwrap();
        std::fs::write(dir.join("nover.json"), "{\"format\": \"vestim-mlp\"}").unwrap();
        std::fs::write(dir.join("afile"), "a file, not a folder\n").unwrap();
        std::fs::create_dir_all(dir.join("empty")).unwrap();
        std::fs::create_dir_all(dir.join("mine")).unwrap();
        std::fs::write(dir.join("mine/notes.txt"), "the user's own file\n").unwrap();
        std::fs::create_dir_all(dir.join("scanonly")).unwrap();
        std::fs::write(
            dir.join("scanonly/scan.csv"),
            "results of a scan whose scan.json is gone\n",
        )
        .unwrap();
        let run = |args: &[&str], out: &str| {
            let o = Command::new(common::vestim_bin())
                .current_dir(&dir)
                .args(args)
                .output()
                .unwrap();
            assert!(o.status.success(), "{args:?}: {}", text(&o.stderr));
            if !out.is_empty() {
                std::fs::write(dir.join(out), &o.stdout).unwrap();
            }
        };
        run(
            &[
                "--backend",
                "cpu",
                "train",
                "--data",
                "d.csv",
                "--inputs",
                "a,b",
                "--target",
                "y",
                "--hidden",
                "2",
                "--epochs",
                "3",
                "--quiet",
                "--out",
                "m.json",
            ],
            "",
        );
        run(&["manoeuvres", "--show-vehicle"], "car.toml");
        run(&["manoeuvres", "--show", "double_lane_change"], "man.toml");
        let car = std::fs::read_to_string(dir.join("car.toml")).unwrap();
        let set = |key: &str, value: &str| -> String {
            car.lines()
                .map(|l| {
                    if l.trim_start().starts_with(&format!("{key} =")) {
                        format!("{key} = {value}")
                    } else {
                        l.to_string()
                    }
                })
                .collect::<Vec<_>>()
                .join("\n")
        };
        std::fs::write(dir.join("fwf.toml"), set("front_weight_fraction", "1.5")).unwrap();
        std::fs::write(dir.join("ssf.toml"), set("h_cog", "0.9")).unwrap();
        std::fs::write(dir.join("broken.toml"), "[body\nmass = 1200\n").unwrap();
        dir
    })
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Every file under `dir` with its content.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                out.insert(p.strip_prefix(dir).unwrap().join(""), Vec::new());
                stack.push(p);
            } else {
                out.insert(
                    p.strip_prefix(dir).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                );
            }
        }
    }
    out
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).unwrap();
        }
    }
}

/// Runs `args` (split on spaces) in a fresh copy of the fixtures.
fn run_in_copy(n: usize, args: &str) -> (Output, PathBuf) {
    let dir = common::scratch_dir(&format!("bad-input-{n}"));
    copy_dir(fixtures(), &dir);
    let mut cmd = Command::new(common::vestim_bin());
    cmd.current_dir(&dir).stdin(Stdio::null());
    if !args.starts_with("--backend") {
        cmd.args(["--backend", "cpu"]);
    }
    let o = cmd.args(args.split_whitespace()).output().unwrap();
    (o, dir)
}

/// The table. Grouped by kind of problem; each group covers every subcommand it applies to.
const CASES: &[Case] = &[
    // --- Numbers out of range, NaN, infinite, negative: refused when parsed, with the range.
    case(
        "scan --estimator fz_fl --checkpoint inf",
        USAGE,
        &["--checkpoint", "[0, 86400]"],
    ),
    case(
        "scan --estimator fz_fl --checkpoint -1",
        USAGE,
        &["--checkpoint", "[0, 86400]"],
    ),
    case(
        "scan --estimator fz_fl --checkpoint NaN",
        USAGE,
        &["--checkpoint", "finite"],
    ),
    case(
        "scan --estimator fz_fl --restarts 18446744073709551615",
        USAGE,
        &["--restarts", "1..=10000"],
    ),
    case(
        "scan --estimator fz_fl --restarts 4294967295",
        USAGE,
        &["--restarts", "1..=10000"],
    ),
    case(
        "scan --estimator fz_fl --restarts 0",
        USAGE,
        &["--restarts", "1..=10000"],
    ),
    case(
        "scan --estimator fz_fl --restarts -3",
        USAGE,
        &["--restarts"],
    ),
    case(
        "scan --estimator fz_fl --tolerance NaN",
        USAGE,
        &["--tolerance", "finite"],
    ),
    case(
        "scan --estimator fz_fl --tolerance -0.1",
        USAGE,
        &["--tolerance", "[0, 10]"],
    ),
    case(
        "scan --estimator fz_fl --epochs 0",
        USAGE,
        &["--epochs", "1..=1000000"],
    ),
    case(
        "scan --estimator fz_fl --max-fail 0",
        USAGE,
        &["--max-fail", "1..=1000000"],
    ),
    case(
        "scan --estimator fz_fl --chunk 1.5",
        USAGE,
        &["--chunk", "whole number"],
    ),
    case(
        "scan --estimator fz_fl --hidden 0",
        USAGE,
        &["--hidden", "at least 1"],
    ),
    case(
        "scan --estimator fz_fl --hidden 1..18446744073709551615",
        USAGE,
        &["--hidden", "maximum"],
    ),
    case(
        "scan --estimator fz_fl --hidden 60..1",
        USAGE,
        &["--hidden", "downwards"],
    ),
    case(
        "scan --estimator fz_fl --hidden many",
        USAGE,
        &["--hidden", "1..60"],
    ),
    case(
        "scan --estimator fz_fl --hidden 1..60:0",
        USAGE,
        &["--hidden", "step 0"],
    ),
    case(
        "scan --estimator fz_fl --shard 3/2",
        FAIL,
        &["shard", "3/2"],
    ),
    case(
        "scan --estimator fz_fl --shard 0/2",
        FAIL,
        &["shard", "0/2"],
    ),
    case(
        "train --data d.csv --inputs a,b --target y --hidden 0",
        USAGE,
        &["--hidden", "1..=1024"],
    ),
    case(
        "train --data d.csv --inputs a,b --target y --hidden 5000",
        USAGE,
        &["--hidden", "1..=1024"],
    ),
    case(
        "train --data d.csv --inputs a,b --target y --hidden 2 --epochs 0",
        USAGE,
        &["--epochs", "1..=1000000"],
    ),
    case(
        "train --data d.csv --inputs a,b --target y --hidden 2 --goal NaN",
        USAGE,
        &["--goal", "finite"],
    ),
    case(
        "train --data d.csv --inputs a,b --target y --hidden 2 --goal -1",
        USAGE,
        &["--goal", "[0, inf)"],
    ),
    case(
        "train --data d.csv --inputs a,b --target y --hidden 2 --min-grad -1e-6",
        USAGE,
        &["--min-grad", "[0, inf)"],
    ),
    case(
        "train --data d.csv --inputs a,b --target y --hidden 2 --min-grad inf",
        USAGE,
        &["--min-grad", "finite"],
    ),
    case(
        "train --data d.csv --inputs a,b --target y --hidden 2 --max-fail 0",
        USAGE,
        &["--max-fail"],
    ),
    case(
        "train --data d.csv --inputs a,b --target y --hidden 2 --split 80,30,10",
        USAGE,
        &["--split", "sums to 120"],
    ),
    case(
        "train --data d.csv --inputs a,b --target y --hidden 2 --split 70,30",
        USAGE,
        &["--split", "three percentages"],
    ),
    case(
        "train --data d.csv --inputs a,b --target y --hidden 2 --split 0,50,50",
        USAGE,
        &["--split", "no rows for training"],
    ),
    case(
        "train --data d.csv --inputs a,b --target y --hidden 2 --split a,b,c",
        USAGE,
        &["--split", "not a number"],
    ),
    case(
        "train --data d.csv --inputs a,b --target y --hidden 2 --split -10,60,50",
        USAGE,
        &["--split", "[0, 100]"],
    ),
    case(
        "train --data d.csv --inputs a,b --target y --hidden 2 --seed -1",
        USAGE,
        &["--seed"],
    ),
    case(
        "train-estimators --restarts 0",
        USAGE,
        &["--restarts", "1..=10000"],
    ),
    case(
        "train-estimators --restarts 99999999999",
        USAGE,
        &["--restarts", "1..=10000"],
    ),
    case(
        "train-estimators --validation 1",
        USAGE,
        &["--validation", "[0, 1)"],
    ),
    case(
        "train-estimators --validation -0.1",
        USAGE,
        &["--validation", "[0, 1)"],
    ),
    case(
        "train-estimators --validation NaN",
        USAGE,
        &["--validation", "finite"],
    ),
    case(
        "train-estimators --trim-step 2",
        USAGE,
        &["--trim-step", "[0, 1]"],
    ),
    case(
        "train-estimators --trim-step nan",
        USAGE,
        &["--trim-step", "finite"],
    ),
    case(
        "train-estimators --fy-min-steering-deg -5",
        USAGE,
        &["--fy-min-steering-deg", "[0, 90]"],
    ),
    case(
        "train-estimators --fy-min-steering-deg NaN",
        USAGE,
        &["--fy-min-steering-deg", "finite"],
    ),
    case(
        "train-estimators --beta-hidden 0",
        USAGE,
        &["--beta-hidden", "1..=1024"],
    ),
    case("train-estimators --epochs 0", USAGE, &["--epochs"]),
    case("train-estimators --max-fail 0", USAGE, &["--max-fail"]),
    case(
        "train-estimators --trim-max-gap -1",
        USAGE,
        &["--trim-max-gap", "negative"],
    ),
    case(
        "evaluate --model m.json --friction 0",
        USAGE,
        &["--friction", "(0, 2]"],
    ),
    case(
        "evaluate --model m.json --friction NaN",
        USAGE,
        &["--friction", "finite"],
    ),
    case(
        "evaluate --model m.json --friction -1",
        USAGE,
        &["--friction"],
    ),
    case(
        "evaluate --model m.json --transient-jerk 0",
        USAGE,
        &["--transient-jerk", "(0, 1000]"],
    ),
    case(
        "evaluate --model m.json --transient-jerk inf",
        USAGE,
        &["--transient-jerk", "finite"],
    ),
    case(
        "simulate double_lane_change --friction 0",
        USAGE,
        &["--friction", "(0, 2]"],
    ),
    case(
        "simulate double_lane_change --friction inf",
        USAGE,
        &["--friction", "finite"],
    ),
    case(
        "simulate double_lane_change --speed-scale 0",
        USAGE,
        &["--speed-scale", "(0, 3]"],
    ),
    case(
        "simulate double_lane_change --speed-scale NaN",
        USAGE,
        &["--speed-scale", "finite"],
    ),
    case(
        "simulate double_lane_change --mass-scale 0",
        USAGE,
        &["--mass-scale", "[0.5, 3]"],
    ),
    case(
        "simulate double_lane_change --mass-scale -1",
        USAGE,
        &["--mass-scale"],
    ),
    case(
        "simulate double_lane_change --cog-raise 5",
        USAGE,
        &["--cog-raise", "[-0.3, 0.5]"],
    ),
    case(
        "simulate double_lane_change --cog-raise NaN",
        USAGE,
        &["--cog-raise", "finite"],
    ),
    case(
        "simulate double_lane_change --log-every 0",
        USAGE,
        &["--log-every", "1..=1000"],
    ),
    case(
        "simulate double_lane_change --log-every 99999999999",
        USAGE,
        &["--log-every", "1..=1000"],
    ),
    case(
        "reproduce --out r --seeds 0",
        USAGE,
        &["--seeds", "1..=10000"],
    ),
    case(
        "reproduce --out r --seeds 5..1",
        USAGE,
        &["--seeds", "empty range"],
    ),
    case(
        "reproduce --out r --seeds 1..20000",
        USAGE,
        &["--seeds", "at most 10000"],
    ),
    case(
        "train-estimators --seeds 1,2,1",
        USAGE,
        &["--seeds", "seed 1 twice"],
    ),
    case(
        "train-estimators --seeds x",
        USAGE,
        &["--seeds", "A..B", "A,B,C"],
    ),
    case(
        "evaluate --model m.json --seeds 1..-2",
        USAGE,
        &["--seeds", "not a seed"],
    ),
    case(
        "evaluate --model m.json --seeds 2 --out ev",
        FAIL,
        &["m.seed-1.json does not exist", "train-estimators --seeds"],
    ),
    case(
        "reproduce --out r --sweep-seeds 0",
        USAGE,
        &["--sweep-seeds", "1..=10000"],
    ),
    case(
        "reproduce --out r --sweep-levels 150",
        USAGE,
        &["--sweep-levels", "[0, 100]"],
    ),
    case(
        "reproduce --out r --sweep-levels 10,NaN",
        USAGE,
        &["--sweep-levels", "finite"],
    ),
    case(
        "reproduce --out r --scan-restarts 0",
        USAGE,
        &["--scan-restarts", "1..=10000"],
    ),
    case("reproduce --out r --epochs 0", USAGE, &["--epochs"]),
    case(
        "reproduce --out r --scan-hidden 0",
        USAGE,
        &["--scan-hidden", "at least 1"],
    ),
    case(
        "reproduce --out r --scan-hidden 1..99999",
        USAGE,
        &["--scan-hidden", "maximum"],
    ),
    case(
        "scan-merge empty --tolerance NaN",
        USAGE,
        &["--tolerance", "finite"],
    ),
    case(
        "scan-merge empty --tolerance -1",
        USAGE,
        &["--tolerance", "[0, 10]"],
    ),
    // --- An output that is an input of the same command.
    case(
        "train --data d.csv --inputs a,b --target y --hidden 2 --out d.csv",
        FAIL,
        &["--out d.csv", "--data", "replace the input"],
    ),
    case(
        "train --data d.csv --inputs a,b --target y --hidden 2 --out ./sub/../d.csv",
        FAIL,
        &["--data", "replace the input"],
    ),
    case(
        "predict --model m.json --data d.csv --out m.json",
        FAIL,
        &["--model", "replace the input"],
    ),
    case(
        "predict --model m.json --data d.csv --out d.csv",
        FAIL,
        &["--data", "replace the input"],
    ),
    case(
        "estimate --model m.json --data d.csv --out d.csv",
        FAIL,
        &["--data", "replace the input"],
    ),
    case(
        "estimate --model m.json --data d.csv --out m.json",
        FAIL,
        &["--model", "replace the input"],
    ),
    case(
        "simulate man.toml --out man.toml",
        FAIL,
        &["MANOEUVRE", "replace the input"],
    ),
    case(
        "simulate double_lane_change --vehicle car.toml --out car.toml",
        FAIL,
        &["--vehicle", "replace the input"],
    ),
    case(
        "train-estimators --data d.csv --out d.csv",
        FAIL,
        &["--data", "replace the input"],
    ),
    case(
        "train-estimators --vehicle car.toml --out car.toml",
        FAIL,
        &["--vehicle", "replace the input"],
    ),
    case(
        "evaluate --model m.json --out .",
        FAIL,
        &["--model", "replace the input"],
    ),
    case(
        "evaluate --model m.json --data d.csv --vehicle car.toml --out .",
        FAIL,
        &["replace the input"],
    ),
    // --- Missing, unreadable or wrong files, named correctly.
    case(
        "train --data missing.csv --inputs a,b --target y --hidden 2",
        FAIL,
        &["missing.csv"],
    ),
    case(
        "predict --model missing.json --data d.csv",
        FAIL,
        &["missing.json"],
    ),
    case("predict --model bad.json --data d.csv", FAIL, &["bad.json"]),
    case(
        "predict --model other.json --data d.csv",
        FAIL,
        &["other.json", "not a vestim model"],
    ),
    case(
        "predict --model nover.json --data d.csv",
        FAIL,
        &["nover.json", "version"],
    ),
    case("predict --model d.csv --data d.csv", FAIL, &["d.csv"]),
    case(
        "predict --model m.json --data missing.csv",
        FAIL,
        &["missing.csv"],
    ),
    case(
        "estimate --model missing.json --data d.csv",
        FAIL,
        &["missing.json"],
    ),
    case("estimate --model m.json --data d.csv", FAIL, &["m.json"]),
    case("evaluate --model bad.json --out ev", FAIL, &["bad.json"]),
    case(
        "evaluate --model missing.json --out ev",
        FAIL,
        &["missing.json"],
    ),
    case("simulate no_such_manoeuvre", FAIL, &["no_such_manoeuvre"]),
    case("simulate missing.toml", FAIL, &["missing.toml"]),
    case(
        "simulate double_lane_change --vehicle missing.toml",
        FAIL,
        &["missing.toml"],
    ),
    case(
        "simulate double_lane_change --vehicle broken.toml",
        FAIL,
        &["broken.toml:1"],
    ),
    case(
        "train-estimators --data missing.csv",
        FAIL,
        &["missing.csv"],
    ),
    case(
        "train-estimators --held-in missing.csv --arch auto",
        FAIL,
        &["missing.csv"],
    ),
    case(
        "train-estimators --data d.csv --held-in d.csv",
        FAIL,
        &["both as --data and as --held-in", "give each log once"],
    ),
    case(
        "train-estimators --held-in d.csv --out d.csv",
        FAIL,
        &["--held-in", "replace the input"],
    ),
    case(
        "train-estimators --vehicle broken.toml",
        FAIL,
        &["broken.toml"],
    ),
    case(
        "scan --data missing.csv --inputs a,b --target y",
        FAIL,
        &["missing.csv"],
    ),
    case("scan --estimator fz_fl --logs empty", FAIL, &["slalom"]),
    case(
        "scan-merge missing_dir",
        FAIL,
        &["missing_dir", "does not exist"],
    ),
    case("scan-merge d.csv", FAIL, &["d.csv has no d.json beside it"]),
    // --seeds writes one file per seed beside --out's name: not a stream, device or folder.
    case(
        "train-estimators --seeds 2 --out -",
        FAIL,
        &["--seeds", "standard output"],
    ),
    case(
        "train-estimators --seeds 2 --out /dev/null",
        FAIL,
        &["--seeds", "a device"],
    ),
    case(
        "train-estimators --seeds 2 --out empty",
        FAIL,
        &["--seeds", "a folder"],
    ),
    case("scan-merge empty", FAIL, &["empty", "no shard results"]),
    case(
        "manoeuvres --show no_such",
        FAIL,
        &["no_such", "double_lane_change"],
    ),
    // --- Bad content: no rows, one row, repeated or unknown columns, wrong parameters.
    case(
        "train --data header.csv --inputs a,b --target y --hidden 2",
        FAIL,
        &["header.csv", "no data rows"],
    ),
    case(
        "predict --model m.json --data header.csv",
        FAIL,
        &["header.csv", "no data rows"],
    ),
    // A scan of no rows leaves no folder behind (it used to keep its scan.json).
    case(
        "scan --data header.csv --inputs a,b --target y --hidden 1..2 --out sc",
        FAIL,
        &["header.csv", "no data rows"],
    ),
    case(
        "train --data one.csv --inputs a,b --target y --hidden 2",
        FAIL,
        &["one.csv", "1 rows", "validation"],
    ),
    case(
        "train --data d.csv --inputs a,a --target y --hidden 2",
        FAIL,
        &["--inputs", "`a` twice"],
    ),
    case(
        "train --data d.csv --inputs a, --target y --hidden 2",
        FAIL,
        &["--inputs", "empty name"],
    ),
    case(
        "train --data d.csv --inputs a,y --target y --hidden 2",
        FAIL,
        &["`y`", "--inputs"],
    ),
    case(
        "train --data d.csv --inputs a,nosuch --target y --hidden 2",
        FAIL,
        &["nosuch", "d.csv"],
    ),
    case(
        "train --data d.csv --inputs a,b --target nosuch --hidden 2",
        FAIL,
        &["nosuch", "d.csv"],
    ),
    case(
        "train --data text.csv --inputs a,b --target y --hidden 2",
        FAIL,
        &["text.csv", "zero"],
    ),
    case(
        "predict --model m.json --data one.csv --out o.csv --model m.json",
        USAGE,
        &["--model"],
    ),
    case(
        "scan --data d.csv --inputs a,a --target y",
        FAIL,
        &["--inputs", "`a` twice"],
    ),
    case(
        "scan --data d.csv --inputs a,y --target y",
        FAIL,
        &["`y`", "--inputs"],
    ),
    case("scan --data d.csv --inputs a,b", FAIL, &["--target"]),
    case("scan --estimator no_such", FAIL, &["no_such", "catalogue"]),
    case("scan", USAGE, &["--estimator", "--data"]),
    case(
        "simulate double_lane_change --vehicle fwf.toml",
        FAIL,
        &["front_weight_fraction", "1.5", "0.2"],
    ),
    case(
        "simulate double_lane_change --vehicle ssf.toml",
        FAIL,
        &["h_cog", "static stability factor"],
    ),
    case(
        "reproduce --out r --scan no_such",
        FAIL,
        &["--scan no_such", "no such estimator"],
    ),
    case(
        "reproduce --out r --estimators no_such",
        FAIL,
        &["--estimators no_such"],
    ),
    case(
        "reproduce --out r --estimators yaw_rate --scan fz_fl",
        FAIL,
        &["--scan fz_fl", "not trained"],
    ),
    case(
        "reproduce --out r --scan none,fz_fl",
        FAIL,
        &["none", "no scan"],
    ),
    // --- Folders: a file used as one, a folder of the user's, results without description.
    case(
        "scan --data d.csv --inputs a,b --target y --hidden 1 --restarts 1 --out scanonly",
        FAIL,
        &["scan.json", "missing"],
    ),
    case(
        "scan --data d.csv --inputs a,b --target y --hidden 1 --restarts 1 --out afile",
        FAIL,
        &["afile", "is a file, not a folder"],
    ),
    case(
        "evaluate --model m.json --out afile",
        FAIL,
        &["afile", "is a file, not a folder"],
    ),
    case(
        "evaluate --model m.json --out mine",
        FAIL,
        &["mine", "no .vestim-output"],
    ),
    case(
        "evaluate --model m.json --out afile/ev",
        FAIL,
        &["afile", "is a file, not a folder"],
    ),
    case(
        "reproduce --out afile",
        FAIL,
        &["afile", "is a file, not a folder"],
    ),
    case("reproduce --out mine", FAIL, &["mine", "no .vestim-output"]),
    case(
        "train --data d.csv --inputs a,b --target y --hidden 2 --epochs 2 --out afile/m.json",
        FAIL,
        &["afile is a file, not a folder"],
    ),
    case(
        "simulate double_lane_change --out afile/x.csv",
        FAIL,
        &["afile is a file, not a folder"],
    ),
    case(
        "simulate double_lane_change --out empty",
        FAIL,
        &["empty", "folder"],
    ),
    case(
        "train-estimators --out afile/e.json --epochs 1 --restarts 1",
        FAIL,
        &["afile"],
    ),
    case("scan-merge empty --out afile", FAIL, &["empty"]),
    // --- A car that leaves the road: an error saying when and what, no log written.
    case(
        "simulate slalom --cog-raise 0.15 --out s.csv",
        FAIL,
        &["lost control at t =", "wheels", "--allow-loss-of-control"],
    ),
    case(
        "simulate double_lane_change --friction 0.4 --out s.csv",
        FAIL,
        &["lost control at t =", "sideslip"],
    ),
    // --- Usage errors of every subcommand.
    case("no-such-command", USAGE, &["no-such-command"]),
    case("--backend quantum adapters", USAGE, &["quantum"]),
    case(
        "train --data d.csv --inputs a --hidden 2",
        USAGE,
        &["--target"],
    ),
    case("predict --data d.csv", USAGE, &["--model"]),
    case("estimate --model m.json", USAGE, &["--data"]),
    case("evaluate", USAGE, &["--model"]),
    case("simulate", USAGE, &["MANOEUVRE"]),
    case("scan-merge", USAGE, &["DIR|FILE.csv"]),
    case(
        "manoeuvres --show cease --show-vehicle",
        USAGE,
        &["--show-vehicle"],
    ),
    case("channels --header extra", USAGE, &["extra"]),
    case("adapters --check --nope", USAGE, &["--nope"]),
    // --- Architectures: unknown names, unknown estimators, a plan given twice.
    case(
        "train-estimators --arch rnn --out m.json",
        FAIL,
        &[
            "--arch",
            "`rnn` is not an architecture",
            "mlp, cascade, greybox, physics, greybox+vx, physics+vx, greybox+lp, physics+lp, greybox+fz, physics+fz or auto",
        ],
    ),
    case(
        "train-estimators --arch mlp,fq=cascade --out m.json",
        FAIL,
        &["--arch", "`fq`", "not an estimator or family", "fz_fl"],
    ),
    case(
        "train-estimators --arch mlp,cascade --out m.json",
        FAIL,
        &["--arch", "two defaults"],
    ),
    case(
        "reproduce --best-arch mlp,fz=bogus --out o",
        FAIL,
        &["--best-arch", "`bogus`"],
    ),
    case(
        "train --data d.csv --inputs a --target b --hidden 3 --arch rnn",
        USAGE,
        &["--arch", "mlp, cascade"],
    ),
];

#[test]
fn every_bad_input_fails_clearly_and_touches_no_file() {
    assert!(CASES.len() >= 100, "{} cases", CASES.len());
    let before = snapshot(fixtures());
    let mut failures = Vec::new();
    for (n, c) in CASES.iter().enumerate() {
        let (o, dir) = run_in_copy(n, c.args);
        let err = text(&o.stderr);
        let lower = err.to_lowercase();
        let mut problems = Vec::new();
        if o.status.code() != Some(c.code) {
            problems.push(format!("exit {:?}, expected {}", o.status.code(), c.code));
        }
        for s in c.says {
            if !lower.contains(&s.to_lowercase()) {
                problems.push(format!("message lacks {s:?}"));
            }
        }
        for internal in [
            "panicked",
            "found none",
            "some(",
            "os error 17",
            "backtrace",
        ] {
            if lower.contains(internal) {
                problems.push(format!("message shows Rust internals ({internal:?})"));
            }
        }
        let after = snapshot(&dir);
        if after != before {
            let changed: Vec<String> = after
                .keys()
                .chain(before.keys())
                .filter(|k| after.get(*k) != before.get(*k))
                .map(|k| k.display().to_string())
                .collect();
            problems.push(format!("files changed or appeared: {changed:?}"));
        }
        if problems.is_empty() {
            let _ = std::fs::remove_dir_all(&dir);
        } else {
            failures.push(format!(
                "`vestim {}`: {}\n{err}",
                c.args,
                problems.join("; ")
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} cases failed:\n{}",
        failures.len(),
        CASES.len(),
        failures.join("\n")
    );
}

/// Runs `script` in `sh` in a copy of the fixtures with `$V` the binary.
fn shell(n: &str, script: &str) -> (Output, PathBuf) {
    let dir = common::scratch_dir(&format!("bad-input-sh-{n}"));
    copy_dir(fixtures(), &dir);
    let o = Command::new("sh")
        .current_dir(&dir)
        .env("V", common::vestim_bin())
        .args(["-c", script])
        .output()
        .unwrap();
    (o, dir)
}

#[test]
fn a_closed_pipe_ends_every_printing_command_quietly() {
    for cmd in [
        "adapters",
        "channels",
        "manoeuvres",
        "manoeuvres --show-vehicle",
        "simulate double_lane_change -q --out -",
        "predict --model m.json --data d.csv",
        "--help",
    ] {
        // `exec 3>&1` keeps the pipeline's status of vestim itself, not of head.
        let (o, _) = shell(
            "pipe",
            &format!("\"$V\" --backend cpu {cmd} 2>err.txt | head -c 1 >/dev/null; cat err.txt"),
        );
        let err = text(&o.stdout);
        assert!(
            !err.contains("panicked") && !err.contains("Broken pipe") && !err.contains("error"),
            "`vestim {cmd} | head -c 1` complained:\n{err}"
        );
        let (o, _) = shell(
            "pipe-status",
            &format!("\"$V\" --backend cpu {cmd} 2>/dev/null | (head -c 1 >/dev/null; sleep 0.2); exit 0"),
        );
        assert!(o.status.success());
    }
}

#[test]
fn a_full_device_is_a_clear_error_and_a_full_stderr_is_no_panic() {
    if !Path::new("/dev/full").exists() {
        eprintln!("SKIPPED: no /dev/full");
        return;
    }
    for cmd in [
        "channels",
        "manoeuvres",
        "simulate double_lane_change -q --out -",
        "--help",
        "simulate --help",
    ] {
        let (o, _) = shell("full", &format!("\"$V\" {cmd} >/dev/full"));
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "`vestim {cmd} >/dev/full`: {err}");
        assert!(
            err.contains("No space left"),
            "`vestim {cmd} >/dev/full`: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
    let (o, dir) = shell(
        "full-stderr",
        "\"$V\" simulate double_lane_change 2>/dev/full",
    );
    assert!(
        o.status.success(),
        "simulate with stderr on /dev/full failed"
    );
    assert!(dir.join("double_lane_change.csv").is_file());
    let (o, _) = shell(
        "full-out",
        "\"$V\" simulate double_lane_change -q --out /dev/full",
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("No space left on device"));
}

#[test]
fn devices_and_dash_are_written_in_place() {
    let (o, dir) = shell(
        "dash",
        "\"$V\" simulate double_lane_change -q --out - | head -3 > head.txt; \"$V\" simulate cease -q --out /dev/null",
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    let head = std::fs::read_to_string(dir.join("head.txt")).unwrap();
    assert!(head.starts_with("t [s],"), "{head}");
    assert_eq!(head.lines().count(), 3);
    assert!(!dir.join("-").exists());
    use std::os::unix::fs::FileTypeExt;
    assert!(std::fs::metadata("/dev/null")
        .unwrap()
        .file_type()
        .is_char_device());
    let (o, dir) = shell(
        "predict-dash",
        "\"$V\" --backend cpu predict --model m.json --data d.csv --out - > p.csv",
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    let p = std::fs::read_to_string(dir.join("p.csv")).unwrap();
    assert!(p.lines().next().unwrap().contains("y_est"), "{p}");
    assert_eq!(p.lines().count(), 601);
}

#[test]
fn a_scan_refuses_results_of_another_engine_and_a_rerun_keeps_one_set_of_files() {
    let dir = common::scratch_dir("bad-input-engine");
    copy_dir(fixtures(), &dir);
    let scan = |extra: &[&str]| {
        Command::new(common::vestim_bin())
            .current_dir(&dir)
            .args([
                "--backend",
                "cpu",
                "scan",
                "--data",
                "d.csv",
                "--inputs",
                "a,b",
                "--target",
                "y",
            ])
            .args([
                "--hidden",
                "1..2",
                "--restarts",
                "1",
                "--epochs",
                "3",
                "--out",
                "s",
            ])
            .args(extra)
            .output()
            .unwrap()
    };
    let o = scan(&[]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let json = dir.join("s/scan.json");
    let desc = std::fs::read_to_string(&json).unwrap();
    assert!(desc.contains("\"engine\": \"cpu"), "{desc}");
    // The same scan as if trained on another engine: resuming on the CPU must refuse it.
    let other = desc.replace("\"engine\": \"cpu", "\"engine\": \"gpu: llvmpipe (was cpu");
    std::fs::write(&json, &other).unwrap();
    let csv = std::fs::read(dir.join("s/scan.csv")).unwrap();
    let o = scan(&[]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("engine") && err.contains("--backend"), "{err}");
    assert!(!err.contains("Some("), "{err}");
    assert_eq!(std::fs::read(dir.join("s/scan.csv")).unwrap(), csv);
    assert_eq!(std::fs::read_to_string(&json).unwrap(), other);
}

#[test]
fn evaluate_and_reproduce_folders_hold_one_run() {
    // A folder vestim wrote is replaced whole: an earlier file that the new run does not
    // write is gone, and a failed run leaves the earlier folder as it was.
    let dir = common::scratch_dir("bad-input-folder");
    let out = dir.join("ev");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join(vestim::fsio::OUTPUT_MARKER), "").unwrap();
    std::fs::write(
        out.join("paper.csv"),
        "a dry-road table of an earlier run\n",
    )
    .unwrap();
    let staged = vestim::fsio::OutputDir::begin(&out, &[]).unwrap();
    std::fs::write(staged.path().join("evaluation.csv"), "new\n").unwrap();
    let dest = staged.commit().unwrap();
    assert!(!dest.join("paper.csv").exists());
    assert_eq!(
        std::fs::read_to_string(dest.join("evaluation.csv")).unwrap(),
        "new\n"
    );
    let staged = vestim::fsio::OutputDir::begin(&out, &["scan"]).unwrap();
    std::fs::write(staged.path().join("evaluation.csv"), "half\n").unwrap();
    staged.abort(&["scan"]);
    assert_eq!(
        std::fs::read_to_string(out.join("evaluation.csv")).unwrap(),
        "new\n"
    );
    assert_eq!(snapshot(&dir).len(), 3, "{:?}", snapshot(&dir).keys());
}
