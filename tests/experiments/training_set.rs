//! Training sets (`vestim::experiments::training_set`): the built-in sets and the extended
//! manoeuvre files load, the extended set covers what issue 14 asks for (braking and
//! accelerating while turning, 40-120 km/h, friction 0.6-1.0, load +-20 %), it holds none of
//! the report's test manoeuvres or conditions, and a set that would train on one is refused.

use crate::common;

use vestim::experiments::robustness::{self, CONDITION_SPEED_SCALE};
use vestim::experiments::study::{CEASE, DLC, TEST, TRAINING};
use vestim::experiments::training_set::{
    held_out_conflicts, TrainingSet, TrainingSetError, EXTENDED_TOML, HELD_OUT_SPEEDS_KMH,
};
use vestim::sim::{Lateral, Longitudinal, Manoeuvre};
use vestim::vehicle::VehicleParams;

/// The extended set's text with one more run appended.
fn with_run(run: &str) -> Result<TrainingSet, TrainingSetError> {
    let text = format!("{EXTENDED_TOML}\n[[run]]\n{run}\n");
    TrainingSet::from_toml_str(&text, "test.toml", None)
}

fn held_out(run: &str, needle: &str) {
    match with_run(run) {
        Err(e @ TrainingSetError::HeldOut { .. }) => {
            let msg = e.to_string();
            assert!(msg.contains(needle), "{run}: no {needle:?} in {msg}");
            assert!(msg.contains("run 10"), "{msg}");
        }
        other => panic!("{run}: expected a held-out error, got {other:?}"),
    }
}

#[test]
fn every_extended_manoeuvre_file_loads_and_is_built_in() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/manoeuvres/extended");
    let mut names = Vec::new();
    for e in std::fs::read_dir(&dir).unwrap().flatten() {
        let p = e.path();
        if p.extension().is_some_and(|x| x == "toml") {
            let m = Manoeuvre::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            assert_eq!(
                Manoeuvre::builtin(&m.name).unwrap(),
                m,
                "{} is not the built-in",
                m.name
            );
            names.push(m.name);
        }
    }
    names.sort();
    assert_eq!(names, ["bends_120", "bends_45", "bends_95"]);
}

#[test]
fn the_paper_set_is_the_papers_and_the_extended_set_covers_the_issue() {
    let paper = TrainingSet::paper();
    assert_eq!(paper.names(), TRAINING);
    assert!(paper
        .runs
        .iter()
        .all(|r| r.friction == 1.0 && r.mass_scale == 1.0 && r.speed_scale == 1.0));
    let ext = TrainingSet::extended();
    // It extends the paper's set.
    for r in &paper.runs {
        assert!(
            ext.runs
                .iter()
                .any(|e| e.name == r.name && e.same_simulation(r)),
            "{} missing",
            r.name
        );
    }
    let fr: Vec<f64> = ext.runs.iter().map(|r| r.road_friction()).collect();
    let mass: Vec<f64> = ext.runs.iter().map(|r| r.mass_scale).collect();
    let min = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
    let max = |v: &[f64]| v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    assert_eq!((min(&fr), max(&fr)), (0.6, 1.0));
    assert_eq!((min(&mass), max(&mass)), (0.8, 1.15));
    // Every friction step of 0.1 from 0.6 to 1.0 is driven.
    for mu in [0.6, 0.7, 0.8, 0.9, 1.0] {
        assert!(fr.iter().any(|f| (f - mu).abs() < 1e-9), "friction {mu}");
    }
    // Braking and accelerating while the path follower turns, at low and high speed.
    let combined: Vec<f64> = ext
        .runs
        .iter()
        .filter(|r| {
            let segs = &r.manoeuvre.segments;
            let turning_with = |pred: &dyn Fn(&Longitudinal) -> bool| {
                segs.iter()
                    .any(|s| s.lateral == Lateral::Path && pred(&s.longitudinal))
            };
            r.manoeuvre.path.is_some()
                && turning_with(&|l| {
                    matches!(l, Longitudinal::AccPedal { brake, .. } if brake.points().iter().any(|p| p.1 > 0.0))
                })
                && turning_with(&|l| {
                    matches!(l, Longitudinal::AccPedal { throttle, .. } if throttle.points().iter().any(|p| p.1 > 0.5))
                })
        })
        .map(|r| r.manoeuvre.initial_speed * 3.6)
        .collect();
    assert!(min(&combined) <= 45.0 + 1e-6, "{combined:?}");
    assert!(max(&combined) >= 119.9, "{combined:?}");
}

#[test]
fn the_extended_set_holds_none_of_the_tests() {
    let ext = TrainingSet::extended();
    assert!(held_out_conflicts(&ext).is_empty());
    let dlc = Manoeuvre::builtin(DLC).unwrap();
    let conditions = robustness::conditions(&VehicleParams::e30_325i());
    for r in &ext.runs {
        // No test manoeuvre, by name or by content.
        assert!(!TEST.contains(&r.manoeuvre.name.as_str()), "{}", r.name);
        for t in TEST {
            let mut m = r.manoeuvre.clone();
            let test = Manoeuvre::builtin(t).unwrap();
            m.name = test.name.clone();
            m.description = test.description.clone();
            assert_ne!(m, test, "{} is {t}", r.name);
        }
        assert_ne!(
            r.manoeuvre.path, dlc.path,
            "{} drives the DLC course",
            r.name
        );
        // Not the wet road, not the loaded car, never holding a test's speed.
        assert!(r.road_friction() > 0.55, "{}", r.name);
        assert!(r.mass_scale < 1.175, "{}", r.name);
        for v in r.held_speeds_kmh() {
            for t in HELD_OUT_SPEEDS_KMH {
                assert!((v - t).abs() >= 3.0, "{} holds {v} km/h", r.name);
            }
        }
        // And no run is a condition test's car on its road.
        for c in &conditions {
            let same_car = r.vehicle(&VehicleParams::e30_325i()) == c.vehicle;
            let same_road = (r.road_friction() - c.options.friction_scale).abs() < 1e-9;
            assert!(
                !(same_car && same_road && r.speed_scale == c.options.speed_scale),
                "{} is the {} condition",
                r.name,
                c.name
            );
        }
    }
    assert_eq!(HELD_OUT_SPEEDS_KMH[0], 80.0 * CONDITION_SPEED_SCALE);
}

#[test]
fn a_run_of_a_test_manoeuvre_or_condition_is_refused() {
    held_out(
        "name = \"dlc\"\nmanoeuvre = \"double_lane_change\"",
        "test manoeuvre double_lane_change",
    );
    held_out(
        "name = \"c\"\nmanoeuvre = \"cease\"",
        "test manoeuvre cease",
    );
    held_out(
        "name = \"wet\"\nmanoeuvre = \"bends_95\"\nfriction = 0.5",
        "wet test",
    );
    held_out(
        "name = \"heavy\"\nmanoeuvre = \"bends_95\"\nmass_scale = 1.2\ncog_raise = 0.05",
        "loaded test",
    );
    // bends_45 at 4/3 of its speed holds 60 km/h, the condition tests' speed.
    held_out(
        "name = \"at60\"\nmanoeuvre = \"bends_45\"\nspeed_scale = 1.3333333333",
        "holds 60 km/h",
    );
    // The slalom at 0.9 of its speed holds 72 km/h, the cease manoeuvre's.
    held_out(
        "name = \"at72\"\nmanoeuvre = \"slalom\"\nspeed_scale = 0.9",
        "72 km/h",
    );
    // A renamed copy of the double lane change is still the double lane change.
    let dir = common::scratch_dir("training-set-copy");
    let copy = vestim::sim::manoeuvre::BUILTIN
        .iter()
        .find(|b| b.0 == DLC)
        .unwrap()
        .1
        .replace("name = \"double_lane_change\"", "name = \"my_lane_change\"");
    std::fs::write(dir.join("lc.toml"), copy).unwrap();
    let set = format!("{EXTENDED_TOML}\n[[run]]\nname = \"lc\"\nmanoeuvre = \"lc.toml\"\n");
    std::fs::write(dir.join("set.toml"), set).unwrap();
    let e = TrainingSet::load(&dir.join("set.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("test manoeuvre double_lane_change") && e.contains("set.toml"),
        "{e}"
    );
    assert!(CEASE != DLC);
}

#[test]
fn bad_sets_give_clear_errors() {
    let invalid = |run: &str, needles: &[&str]| {
        let e = with_run(run).unwrap_err().to_string();
        for n in needles {
            assert!(e.contains(n), "{run}: no {n:?} in {e}");
        }
    };
    invalid(
        "name = \"x\"\nmanoeuvre = \"bends_95\"\nfriction = 0",
        &["run 10 (x), friction", "0.05 to 1.5"],
    );
    invalid(
        "name = \"x\"\nmanoeuvre = \"bends_95\"\nmass_scale = nan",
        &["mass_scale", "0.5 to 2"],
    );
    invalid(
        "name = \"slalom\"\nmanoeuvre = \"bends_95\"",
        &["run 10 (slalom), name", "run 1 has the same name"],
    );
    invalid(
        "name = \"a b\"\nmanoeuvre = \"bends_95\"",
        &["run 10, name"],
    );
    invalid(
        "name = \"x\"\nmanoeuvre = \"no_such\"",
        &["run 10 (x), manoeuvre", "neither a built-in manoeuvre"],
    );
    invalid(
        "name = \"x\"\nmanoeuvre = \"bends_95\"\nload = 1.1",
        &["test.toml:", "unknown field `load`"],
    );
    let e = TrainingSet::from_toml_str("name = \"e\"\ndescription = \"d\"\n", "e.toml", None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("no [[run]]"), "{e}");
    let e = TrainingSet::resolve("nope").unwrap_err().to_string();
    assert!(e.contains("paper, extended"), "{e}");
}

#[test]
fn every_extended_run_drives_through() {
    let car = VehicleParams::e30_325i();
    let set = TrainingSet::extended();
    let runs = set.simulate(&car, &mut |_, _| {}).unwrap();
    assert_eq!(runs.len(), set.runs.len());
    for (r, run) in runs.iter().zip(&set.runs) {
        assert_eq!(r.label, run.name);
        let vx = r.log.column("vx").unwrap();
        let top = vx.iter().copied().fold(0.0, f64::max) * 3.6;
        assert!(top > 40.0 && top < 125.0, "{}: top speed {top}", r.label);
    }
}

#[test]
fn every_training_set_file_loads_and_keeps_the_tests_held_out() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/training_sets");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap().flatten() {
        let p = e.path();
        if p.extension().is_some_and(|x| x == "toml") {
            let set = TrainingSet::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            assert!(held_out_conflicts(&set).is_empty(), "{}", p.display());
            n += 1;
        }
    }
    assert!(n >= 3, "paper, extended, extended_noload");
    let noload = TrainingSet::load(&dir.join("extended_noload.toml")).unwrap();
    let ext = TrainingSet::extended();
    assert_eq!(noload.runs.len(), ext.runs.len());
    for (a, b) in noload.runs.iter().zip(&ext.runs) {
        assert_eq!((a.mass_scale, a.cog_raise), (1.0, 0.0), "{}", a.name);
        assert_eq!(
            (&a.manoeuvre, a.friction, a.speed_scale),
            (&b.manoeuvre, b.friction, b.speed_scale)
        );
    }
}
