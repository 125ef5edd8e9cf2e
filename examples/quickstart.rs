//! vestim as a library in one page: simulate the E30, train one virtual sensor, judge it
//! against the paper's physical formula on a manoeuvre it never saw.
//!
//! ```sh
//! cargo run --release --example quickstart
//! ```
//!
//! The rear-left vertical tire force `fz_rl` is estimated from the accelerometers (`ax`, `ay`)
//! by a small network trained on the simulated slalom and velocity profile, then evaluated on
//! the double lane change beside eq. 1 of the paper, which has the car's exact parameters.

use vestim::data::dataset::LabelledLog;
use vestim::engine::{open_engine, Backend};
use vestim::estimators::evaluate::{evaluate, EvalOptions, Method, Segment};
use vestim::estimators::reference::{Reference, ReferenceParams};
use vestim::estimators::spec::{catalogue, CatalogueConfig};
use vestim::estimators::train::{train_estimators, TrainConfig};
use vestim::sim::{simulate, Manoeuvre};
use vestim::vehicle::VehicleParams;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // 1. Simulate: the built-in BMW 325i through two training manoeuvres and one test.
    let car = VehicleParams::e30_325i();
    let run = |name: &str| simulate(&car, &Manoeuvre::builtin(name)?, &mut |_| {});
    let (slalom, profile, lane_change) = (
        run("slalom")?,
        run("velocity_profile")?,
        run("double_lane_change")?,
    );

    // 2. Train one estimator of the paper's catalogue (inputs ax, ay; 19 hidden units) with
    //    batched BFGS on the fastest engine here (a hardware GPU, else the CPU).
    let specs: Vec<_> = catalogue(&CatalogueConfig::default())
        .into_iter()
        .filter(|s| s.name == "fz_rl")
        .collect();
    let logs = [
        LabelledLog {
            label: "slalom",
            log: &slalom,
        },
        LabelledLog {
            label: "velocity profile",
            log: &profile,
        },
    ];
    let mut engine = open_engine(Backend::Auto, |_| {})?;
    eprintln!("{}", engine.reason);
    let model = train_estimators(
        &specs,
        &logs,
        &TrainConfig::new(1),
        engine.engine.as_mut(),
        &mut |_| {},
    )?;

    // 3. Evaluate on the double lane change, network against eq. 1.
    let reference = Reference::new(ReferenceParams::from_vehicle(&car))?;
    let test = LabelledLog {
        label: "double_lane_change",
        log: &lane_change,
    };
    let evaluation = evaluate(&model, &reference, test, &EvalOptions::default())?;
    for method in [Method::Network, Method::Baseline] {
        if let Some(m) = evaluation
            .table
            .find("double_lane_change", "fz_rl", method, Segment::All)
            .and_then(|row| row.metrics)
        {
            println!(
                "fz_rl on the double lane change, {method:?}: max error {:.2} %, total error {:.2} %, RMSE {:.1} N",
                m.max_error_pct, m.total_error_pct, m.rmse
            );
        }
    }
    Ok(())
}
