//! The report's "inside and outside what was learned" section: on every test, the share of each
//! estimator's samples whose inputs lie outside its training envelope ([`crate::nn::envelope`]),
//! and its error and ensemble spread inside against outside; `envelope.csv`.

use super::stages::Logs;
use super::ReproduceError;
use crate::data::dataset;
use crate::estimators::integrated::{FzSource, IntegratedModel};
use crate::experiments::evaluation::num;
use crate::experiments::report::Document;
use crate::experiments::study::{Run, DLC};
use crate::fsio;
use crate::nn::Envelope;
use crate::report::table::Table;
use std::path::{Path, PathBuf};

/// One estimator on one test.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EnvelopeRow {
    /// The test.
    pub test: String,
    /// The estimator.
    pub estimator: String,
    /// Its unit.
    pub unit: String,
    /// Samples judged (the estimator's own, as in the evaluation).
    pub samples: usize,
    /// Share of them outside the envelope, in %.
    pub outside_pct: f64,
    /// RMS error inside [unit] (NaN when none is inside).
    pub rmse_inside: f64,
    /// RMS error outside [unit] (NaN when none is outside).
    pub rmse_outside: f64,
    /// Mean ensemble spread inside [unit].
    pub spread_inside: f64,
    /// Mean ensemble spread outside [unit].
    pub spread_outside: f64,
}

fn rms(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    (v.iter().map(|e| e * e).sum::<f64>() / v.len() as f64).sqrt()
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.iter().sum::<f64>() / v.len() as f64
}

/// The rows of `model` on the named tests.
pub fn envelope_rows(
    model: &IntegratedModel,
    tests: &[(String, &Run)],
) -> Result<Vec<EnvelopeRow>, ReproduceError> {
    let mut rows = Vec::new();
    for (name, run) in tests {
        let log = run.labelled();
        let out = model
            .run(log, FzSource::Estimated)
            .map_err(|e| ReproduceError::Envelope(e.to_string()))?;
        for e in model.estimators() {
            let spec = &e.spec;
            let ex = dataset::extract(spec, log)
                .map_err(|err| ReproduceError::Envelope(err.to_string()))?;
            let est = out.get(&spec.name).expect("every estimator ran");
            let score = out.envelope(&spec.name).expect("every estimator ran");
            let spread = out.spread(&spec.name).expect("every estimator ran");
            let (mut err_in, mut err_out, mut sp_in, mut sp_out) =
                (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            for (k, &r) in ex.rows.iter().enumerate() {
                let err = est[r] - ex.target[k];
                if score[r].is_nan() {
                    continue;
                }
                if Envelope::inside(score[r]) {
                    err_in.push(err);
                    sp_in.push(spread[r]);
                } else {
                    err_out.push(err);
                    sp_out.push(spread[r]);
                }
            }
            let judged = err_in.len() + err_out.len();
            if judged == 0 {
                continue;
            }
            rows.push(EnvelopeRow {
                test: name.clone(),
                estimator: spec.name.clone(),
                unit: e.unit().to_string(),
                samples: judged,
                outside_pct: 100.0 * err_out.len() as f64 / judged as f64,
                rmse_inside: rms(&err_in),
                rmse_outside: rms(&err_out),
                spread_inside: mean(&sp_in),
                spread_outside: mean(&sp_out),
            });
        }
    }
    Ok(rows)
}

/// Computes the rows of the first seed's `model` on the double lane change, the cease
/// manoeuvre and every condition, writes `envelope.csv` into `out` and adds the section.
pub(super) fn section(
    doc: &mut Document,
    model: &IntegratedModel,
    logs: &Logs,
    out: &Path,
    files: &mut Vec<PathBuf>,
) -> Result<(), ReproduceError> {
    if model.estimators().iter().all(|e| e.envelope.is_none()) {
        return Ok(());
    }
    let mut tests: Vec<(String, &Run)> = vec![
        ("double lane change".into(), &logs.dlc),
        ("cease".into(), &logs.cease),
    ];
    for (c, run) in &logs.conditions {
        tests.push((format!("{DLC} ({})", c.name), run));
    }
    let rows = envelope_rows(model, &tests)?;
    let mut csv = String::from(
        "test,estimator,unit,samples,outside_pct,rmse_inside,rmse_outside,spread_inside,spread_outside\n",
    );
    // An error over no sample (every sample inside, or none) is an empty cell, not NaN.
    let cell = |v: f64| {
        if v.is_finite() {
            v.to_string()
        } else {
            String::new()
        }
    };
    for r in &rows {
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{},{}\n",
            r.test,
            r.estimator,
            r.unit,
            r.samples,
            r.outside_pct,
            cell(r.rmse_inside),
            cell(r.rmse_outside),
            cell(r.spread_inside),
            cell(r.spread_outside)
        ));
    }
    let path = out.join("envelope.csv");
    fsio::atomic_write_bytes(&path, csv.as_bytes())?;
    files.push(path);

    doc.section("Inside and outside what the estimators learned");
    doc.paragraph(format!(
        "Every estimate carries the ensemble's spread and an envelope score (`vestim estimate` writes them as `<target>_spread`, `<target>_envelope` and `<target>_inside`): the distance of the estimator's inputs to its training and validation inputs in its normalised input space, over the radius that {} representative training inputs cover (farthest-point sampling, stored in the model file). A sample is outside when its score exceeds {}. The table shows, for the first training seed's estimators, the share of each test's samples (the estimator's own, as in the evaluation) that lie outside, and the RMS error and mean spread inside against outside; envelope.csv has every row. Rows where every sample is inside are left out.",
        crate::nn::envelope::DEFAULT_POINTS,
        crate::nn::envelope::INSIDE
    ));
    let mut table = Table::new([
        "test",
        "estimator",
        "outside %",
        "RMS error inside",
        "RMS error outside",
        "mean spread inside / outside",
    ]);
    let mut any = false;
    for r in rows.iter().filter(|r| r.outside_pct > 0.0) {
        any = true;
        table
            .push_row([
                r.test.clone(),
                r.estimator.clone(),
                format!("{:.1}", r.outside_pct),
                format!("{} {}", num(r.rmse_inside), r.unit),
                format!("{} {}", num(r.rmse_outside), r.unit),
                format!("{} / {}", num(r.spread_inside), num(r.spread_outside)),
            ])
            .expect("six cells");
    }
    if any {
        doc.table(
            "Table 7: samples outside the training envelope, and the error inside against outside.",
            table,
        );
    }
    Ok(())
}
