//! The best configuration beside the paper's: per estimator the candidate that validates best
//! (plain MLP, cascade, grey-box or the physical structure alone, trained from the same starts
//! in the same batch, chosen on the validation blocks of the training manoeuvres and the
//! held-in runs, never on a test), judged on the same tests as the paper configuration: Table 3's "best configuration" column and the per-condition table of every
//! estimator's total error against its physical baseline.

use super::error::ReproduceError;
use super::stages::{evaluate_over_seeds, Logs, Trained};
use crate::data::noise::NoiseModel;
use crate::estimators::evaluate::{EvalOptions, EvalTable, Evaluation, Method, Segment};
use crate::estimators::integrated::IntegratedModel;
use crate::estimators::reference::Reference;
use crate::experiments::evaluation::num;
use crate::experiments::report::Document;
use crate::experiments::robustness::{self, Condition};
use crate::fsio;
use crate::report::table::Table;
use std::path::{Path, PathBuf};

/// The best configuration's models and their evaluations (medians over the seeds).
pub(super) struct Best {
    /// Each seed's model.
    pub models: Vec<(u64, IntegratedModel)>,
    /// On the double lane change.
    pub dlc: Evaluation,
    /// On the cease manoeuvre.
    pub cease: Evaluation,
    /// The double lane change with eq. 5 noise (the paper configuration's draw).
    pub eq5: Evaluation,
    /// The untrained conditions.
    pub conditions: Vec<(Condition, Evaluation)>,
    /// The held-in runs the choice was judged on, by name.
    pub held_in: Vec<String>,
    /// The yaw rate's share of double-lane-change samples within +-2.5 % of its peak, over
    /// the seeds (the tighter of the two yaw-rate bands; Table 3 has the paper's +-5 %).
    pub yaw_tight: Option<crate::metrics::SeedStats>,
}

/// Half-width of the tight yaw-rate band, as a share of the test's peak.
const YAW_TIGHT: f64 = 0.025;

/// Evaluates the best configuration on every test the paper configuration is judged on;
/// `None` when the run has no best configuration apart from the paper's.
pub(super) fn evaluate(
    trained: &Trained,
    reference: &Reference,
    logs: &Logs,
    eq5_seed: u64,
) -> Result<Option<Best>, ReproduceError> {
    let Some(models) = &trained.best else {
        return Ok(None);
    };
    let best = Trained {
        models: models.clone(),
        best: None,
        gyro_candidates: Vec::new(),
    };
    let opts = EvalOptions::default();
    let on = |log: crate::data::dataset::LabelledLog<'_>| {
        evaluate_over_seeds(&best, &|m, _| {
            Ok(crate::estimators::evaluate::evaluate(
                m, reference, log, &opts,
            )?)
        })
    };
    let dlc = on(logs.dlc.labelled())?;
    let cease = on(logs.cease.labelled())?;
    let eq5 = evaluate_over_seeds(&best, &|m, _| {
        Ok(robustness::evaluate_noisy(
            m,
            reference,
            logs.dlc.labelled(),
            &NoiseModel::PAPER_EQ5,
            eq5_seed,
            &opts,
        )?)
    })?;
    let conditions = logs
        .conditions
        .iter()
        .map(|(c, r)| Ok((c.clone(), on(r.labelled())?)))
        .collect::<Result<Vec<_>, ReproduceError>>()?;
    // Each seed's yaw-rate series on the lane change, in the tight band.
    let band = crate::metrics::Tolerance::Relative {
        fraction: YAW_TIGHT,
        floor_fraction: 1.0,
    };
    let mut tight = Vec::with_capacity(best.models.len());
    for (_, m) in &best.models {
        let e = crate::estimators::evaluate::evaluate(m, reference, logs.dlc.labelled(), &opts)?;
        if let Some(s) = e.series.iter().find(|s| s.estimator == "yaw_rate") {
            if let Ok(v) = crate::metrics::within_pct(&s.target, &s.network, band) {
                tight.push(v);
            }
        }
    }
    let yaw_tight = if tight.len() == best.models.len() {
        crate::metrics::seed_stats(&tight)
    } else {
        None
    };
    Ok(Some(Best {
        yaw_tight,
        models: best.models,
        dlc,
        cease,
        eq5,
        conditions,
        held_in: logs.held_in.iter().map(|r| r.label.clone()).collect(),
    }))
}

/// The network's (or baseline's) total error of `estimator` on the whole test, the median
/// over seeds.
fn total(table: &EvalTable, estimator: &str, method: Method) -> Option<f64> {
    table
        .rows
        .iter()
        .find(|r| r.estimator == estimator && r.method == method && r.segment == Segment::All)
        .and_then(|r| r.metrics.as_ref())
        .map(|m| m.total_error_pct)
        .filter(|v| v.is_finite())
}

impl Best {
    /// Per estimator, what each seed's model holds ("mlp", "cascade", "greybox", "physics"),
    /// in seed order.
    fn held(&self) -> Vec<(String, Vec<&'static str>)> {
        let Some((_, first)) = self.models.first() else {
            return Vec::new();
        };
        first
            .estimators()
            .iter()
            .map(|e| {
                let kinds = self
                    .models
                    .iter()
                    .filter_map(|(_, m)| {
                        m.estimators()
                            .iter()
                            .find(|x| x.spec.name == e.spec.name)
                            .map(|x| x.structure())
                    })
                    .collect();
                (e.spec.name.clone(), kinds)
            })
            .collect()
    }

    /// "greybox 3, mlp 2" for the kinds held over the seeds, most frequent first.
    fn held_text(kinds: &[&str]) -> String {
        let mut counts: Vec<(&str, usize)> = Vec::new();
        for k in kinds {
            match counts.iter_mut().find(|(n, _)| n == k) {
                Some((_, c)) => *c += 1,
                None => counts.push((k, 1)),
            }
        }
        counts.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(b.0)));
        match counts.as_slice() {
            [(k, _)] => (*k).to_string(),
            _ => counts
                .iter()
                .map(|(k, c)| format!("{k} {c}"))
                .collect::<Vec<_>>()
                .join(", "),
        }
    }

    /// The per-condition table: every estimator's total error, paper configuration against
    /// best configuration against the physical baseline, on every test; written as
    /// `conditions-best.csv`. Returns the table and the counts of rows where each
    /// configuration is at most its baseline.
    pub(super) fn condition_table(
        &self,
        paper: &[(String, &EvalTable)],
        out: &Path,
        files: &mut Vec<PathBuf>,
    ) -> Result<(Table, [usize; 3]), ReproduceError> {
        let mine: Vec<&EvalTable> = [&self.dlc.table, &self.cease.table]
            .into_iter()
            .chain(self.conditions.iter().map(|(_, e)| &e.table))
            .collect();
        let mut t = Table::new([
            "test",
            "estimator",
            "paper configuration total error %",
            "best configuration total error %",
            "best holds",
            "physical baseline %",
            "paper config <= baseline",
            "best config <= baseline",
        ]);
        let held = self.held();
        let mut counts = [0usize; 3];
        for ((name, p), b) in paper.iter().zip(&mine) {
            for (est, kinds) in &held {
                let (Some(base), Some(np), Some(nb)) = (
                    total(p, est, Method::Baseline),
                    total(p, est, Method::Network),
                    total(b, est, Method::Network),
                ) else {
                    continue;
                };
                counts[0] += 1;
                counts[1] += usize::from(np <= base);
                counts[2] += usize::from(nb <= base);
                let holds = Self::held_text(kinds);
                let yes = |v: bool| if v { "yes" } else { "no" }.to_string();
                t.push_row([
                    name.clone(),
                    est.clone(),
                    num(np),
                    num(nb),
                    holds,
                    num(base),
                    yes(np <= base),
                    yes(nb <= base),
                ])
                .expect("eight cells");
            }
        }
        let path = out.join("conditions-best.csv");
        fsio::atomic_write_bytes(&path, t.to_csv().as_bytes())?;
        files.push(path);
        Ok((t, counts))
    }

    /// The report's section on the best configuration: which architecture each estimator
    /// holds and the per-condition table.
    pub(super) fn section(
        &self,
        doc: &mut Document,
        paper: &[(String, &EvalTable)],
        out: &Path,
        files: &mut Vec<PathBuf>,
    ) -> Result<(), ReproduceError> {
        doc.section(
            "The best configuration: plain, cascade, grey-box or physics, chosen on validation and held-in runs",
        );
        let seeds = self.models.len();
        let held: Vec<String> = self
            .held()
            .iter()
            .map(|(e, k)| format!("{e}: {}", Self::held_text(k)))
            .collect();
        let judged = if self.held_in.is_empty() {
            "Per estimator and seed the candidate with the lowest RMSE on the validation blocks of the training manoeuvres is kept (the training set leaves no held-in run)".to_string()
        } else {
            format!(
                "Per estimator and seed the candidate is kept whose worst ratio to the best candidate, over the RMSE on the validation blocks of the training manoeuvres and the median absolute error on each of {} held-in runs ({}: the extended training set's runs that this training set lacks, braking and throttle in bends on other roads and with other loads), is smallest: it must hold both where the training drove and on driving it never saw. On a held-in run the median, not the RMSE: on friction 0.6 the wheels lock and spin in a few hundred samples, where no estimator of the wheel speeds knows the yaw rate and every candidate errs by 0.05-0.18 rad/s, and those samples decided the RMSE. Errors below {resolution} % of the target's training range count as equal: on the straight held-in run the yaw rate and the sideslip are near 0, and the ratios of their near-zero errors (2e-5 against 1.4e-4 rad/s) decided the choice. The validation blocks alone favour the networks, which fit the training manoeuvres 1-5 % closer than the structure alone and can err twice as much in a braked bend",
                self.held_in.len(),
                self.held_in.join(", "),
                resolution = crate::estimators::train::RESOLUTION * 100.0,
            )
        };
        doc.paragraph(format!(
            "Every estimator was trained as up to eight candidates from the same starts in the same batch: the paper's plain MLP; a cascade network (direct input-to-output weights beside the hidden layer, MATLAB's cascadeforwardnet; its direct terms read the inputs unclamped, its tanh units clamped to the training range, so that beyond it the estimate continues along a plane); a grey-box estimator (the physical structure, linear in its parameters, fitted by least squares on the training samples: eq. 1's terms 1, ax, ay, ax*ay for Fz, eq. 4's wheel-speed differences for the yaw rate, the single-track model's terms for Fy and beta; a plain network on what it leaves); and that structure alone, without a network (physics). The yaw rate has two more, the grey-box and the structure alone with vx as a fourth input (greybox+vx, physics+vx): eq. 4's wheel speeds turn on a rolling radius that shrinks with each wheel's load, and the lateral load transfer adds a term in ay*vx, whose share grows with the square of the speed in a steady turn, which the paper's inputs cannot tell apart at another speed; and the grey-box and the structure alone with vx and the front wheels' loads (greybox+fz, physics+fz: 1, the two wheel-speed differences, vx*fz_fl, vx*fz_fr), the loads read at run time from the Fz estimators and in training from the Fz structures with the body's dynamics fitted on the same training blocks, which follow the load transfer through the body's roll where ay leads it. Fz has two more, the grey-box and the structure alone with the body's dynamics (greybox+lp, physics+lp): a wheel's load follows the accelerations at once (roll and pitch centres, unsprung masses) and through the springs as the body rolls and pitches, so the structure adds ax and ay through a second-order low-pass (1, ax, ay, ax*ay, lowpass(ax), lowpass(ay)), each filter's natural frequency and damping chosen from a grid by least squares on the training blocks. Slip has no such structure and has the first two. {judged}; the tests play no part in the choice. What the best configuration holds over the {seeds} seeds: {}. estimators-best.json is the first seed's best configuration.",
            held.join("; ")
        ));
        let (t, [rows, paper_ok, best_ok]) = self.condition_table(paper, out, files)?;
        doc.table(
            format!(
                "Table 3b: total error in % per test and estimator, the median over {seeds} seeds, paper configuration (plain MLPs) against the best configuration and the physical baseline with the car's exact parameters (conditions-best.csv). At most the baseline: paper configuration in {paper_ok} of {rows} rows, best configuration in {best_ok} of {rows}."
            ),
            t,
        );
        if let Some(y) = &self.yaw_tight {
            doc.paragraph(format!(
                "The yaw rate within +-{} % of its peak on the double lane change (the tighter yaw band, a target of at least 99 % of the samples): {} [{}-{}] % over the {} seeds, the median and range of each seed's share.",
                YAW_TIGHT * 100.0,
                num(y.median),
                num(y.min),
                num(y.max),
                y.seeds
            ));
        }
        Ok(())
    }
}
