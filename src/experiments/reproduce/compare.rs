//! The training sets side by side (issue 14, section 4): the other training set
//! ([`ReproduceConfig::compare_set`], the extended one by default) is trained on the first
//! [`ReproduceConfig::compare_seeds`] seeds, and both sets' models of those seeds are judged on
//! the same tests: the Table 3 figures (double lane change, cease manoeuvre, eq. 5 noise) and
//! every estimator's total error on each test condition against its physical baseline. Written
//! as a report section and as `training-sets.csv` and `training-sets.json`.

use super::stages::{train_event, Logs, Setup, Sink, Trained};
use super::{ReproduceConfig, ReproduceError};
use crate::data::noise::NoiseModel;
use crate::engine::GradientEngine;
use crate::estimators::evaluate::{
    self, paper_comparison, EvalOptions, EvalTable, Evaluation, Method, PaperRow,
};
use crate::estimators::integrated::IntegratedModel;
use crate::estimators::reference::Reference;
use crate::estimators::train::train_estimators_over_seeds;
use crate::experiments::evaluation::{combined, num, opt};
use crate::experiments::report::{Document, Item};
use crate::experiments::robustness::{self, DegradationRow};
use crate::experiments::scan;
use crate::experiments::study::{self, Run, CEASE, DLC};
use crate::experiments::training_set::TrainingSet;
use crate::fsio;
use crate::report::table::Table;
use serde::Serialize;

/// One training set's results on the comparison seeds.
#[derive(Debug, Clone, Serialize)]
pub(super) struct SetResults {
    /// The set's name.
    pub set: String,
    /// Its description.
    pub description: String,
    /// Its runs' names.
    pub runs: Vec<String>,
    /// Logged samples of all its runs (100 Hz).
    pub samples: usize,
    /// The Table 3 rows (medians over the comparison seeds).
    pub table3: Vec<PaperRow>,
    /// Every estimator's total error on each test ([`Comparison::tests`]), network and
    /// baseline.
    pub total_errors: Vec<DegradationRow>,
}

/// Both sets side by side.
#[derive(Debug, Clone, Serialize)]
pub(super) struct Comparison {
    /// The seeds both sets are judged over.
    pub seeds: Vec<u64>,
    /// The tests of [`DegradationRow::tests`], after the nominal double lane change.
    pub tests: Vec<String>,
    /// The training set, then the other.
    pub sets: [SetResults; 2],
}

/// The models of `seeds` out of `trained`, in that order.
fn subset<'a>(trained: &'a Trained, seeds: &[u64]) -> Vec<(u64, &'a IntegratedModel)> {
    seeds
        .iter()
        .filter_map(|s| trained.models.iter().find(|(x, _)| x == s))
        .map(|(s, m)| (*s, m))
        .collect()
}

/// Evaluates every model on one log and combines the tables over the seeds.
fn over_seeds(
    models: &[(u64, &IntegratedModel)],
    one: &dyn Fn(&IntegratedModel) -> Result<Evaluation, ReproduceError>,
) -> Result<Evaluation, ReproduceError> {
    let evals = models
        .iter()
        .map(|(s, m)| Ok((*s, one(m)?)))
        .collect::<Result<Vec<_>, ReproduceError>>()?;
    let tables: Vec<(u64, &EvalTable)> = evals.iter().map(|(s, e)| (*s, &e.table)).collect();
    let table = EvalTable::over_seeds(&tables).map_err(|e| ReproduceError::Seeds(e.to_string()))?;
    Ok(Evaluation {
        table,
        series: Vec::new(),
    })
}

/// Judges `models` (one set's, over the comparison seeds) on every test.
fn judge(
    cfg: &ReproduceConfig,
    set: &TrainingSet,
    runs: &[Run],
    models: &[(u64, &IntegratedModel)],
    reference: &Reference,
    logs: &Logs,
) -> Result<(SetResults, Vec<String>), ReproduceError> {
    let opts = EvalOptions::default();
    let on = |run: &Run| {
        over_seeds(models, &|m| {
            Ok(evaluate::evaluate(m, reference, run.labelled(), &opts)?)
        })
    };
    let dlc = on(&logs.dlc)?;
    let cease = on(&logs.cease)?;
    // The same noise draw as the robustness stage's.
    let eq5_seed = scan::job_seed(cfg.seed, "eq5", 0, 0);
    let eq5 = over_seeds(models, &|m| {
        Ok(robustness::evaluate_noisy(
            m,
            reference,
            logs.dlc.labelled(),
            &NoiseModel::PAPER_EQ5,
            eq5_seed,
            &opts,
        )?)
    })?;
    let mut table3 = paper_comparison(&combined(&[&dlc, &cease]), DLC, CEASE);
    table3.push(super::paper::eq5_row(&eq5));
    let mut named: Vec<(String, Evaluation)> = vec![
        ("changed driver (cease)".into(), cease),
        ("eq. 5 noise 20 %".into(), eq5),
    ];
    for (c, r) in &logs.conditions {
        named.push((c.name.clone(), on(r)?));
    }
    let tables: Vec<&EvalTable> = named.iter().map(|(_, e)| &e.table).collect();
    let total_errors = robustness::degradation(&dlc.table, &tables);
    let results = SetResults {
        set: set.name.clone(),
        description: set.description.clone(),
        runs: set.names().iter().map(|s| s.to_string()).collect(),
        samples: runs.iter().map(|r| r.log.len()).sum(),
        table3,
        total_errors,
    };
    Ok((results, named.into_iter().map(|(n, _)| n).collect()))
}

/// Trains the other set over the comparison seeds and judges both sets; `None` without a
/// comparison.
pub(super) fn compare(
    setup: &Setup<'_>,
    logs: &Logs,
    trained: &Trained,
    reference: &Reference,
    engine: &mut dyn GradientEngine,
    sink: &mut Sink<'_>,
) -> Result<Option<Comparison>, ReproduceError> {
    let cfg = setup.cfg;
    let Some(other) = &cfg.compare_set else {
        return Ok(None);
    };
    let seeds = cfg.comparison_seeds();
    let progress = &mut sink.progress;
    // The paper configuration (plain MLPs) on both sets: the comparison is of training data.
    let plain = crate::estimators::train::TrainConfig {
        arch: crate::estimators::spec::ArchPlan::default(),
        ..setup.train_cfg.clone()
    };
    let other_models = train_estimators_over_seeds(
        &setup.specs,
        &study::labelled(&logs.compare_train),
        &[],
        &plain,
        &seeds,
        engine,
        &mut |p| {
            if let Some(e) = train_event(p) {
                progress(e)
            }
        },
    )?;
    let other_trained = Trained {
        models: seeds.iter().copied().zip(other_models).collect(),
        best: None,
        gyro_candidates: Vec::new(),
    };
    let (first, tests) = judge(
        cfg,
        &cfg.training_set,
        &logs.train,
        &subset(trained, &seeds),
        reference,
        logs,
    )?;
    let (second, _) = judge(
        cfg,
        other,
        &logs.compare_train,
        &subset(&other_trained, &seeds),
        reference,
        logs,
    )?;
    let c = Comparison {
        seeds,
        tests,
        sets: [first, second],
    };
    let csv = sink.out.join("training-sets.csv");
    fsio::atomic_write_bytes(&csv, c.csv().to_csv().as_bytes())?;
    sink.files.push(csv);
    let json = sink.out.join("training-sets.json");
    let text = serde_json::to_string_pretty(&c).expect("the comparison serialises");
    fsio::atomic_write_bytes(&json, text.as_bytes())?;
    sink.files.push(json);
    Ok(Some(c))
}

/// A total error with its range over seeds.
type TestValue = (Option<f64>, Option<(f64, f64)>);

/// `a` beats `b` (both present, `a` strictly lower).
fn lower(a: Option<f64>, b: Option<f64>) -> Option<bool> {
    match (a, b) {
        (Some(a), Some(b)) => Some(a < b),
        _ => None,
    }
}

fn yes_no(v: Option<bool>) -> String {
    v.map_or("-", |m| if m { "yes" } else { "no" }).to_string()
}

/// The network's and the baseline's rows of `estimator`.
fn rows<'a>(
    rows: &'a [DegradationRow],
    estimator: &str,
) -> (Option<&'a DegradationRow>, Option<&'a DegradationRow>) {
    let find = |m: Method| {
        rows.iter()
            .find(|r| r.estimator == estimator && r.method == m)
    };
    (find(Method::Network), find(Method::Baseline))
}

impl Comparison {
    /// Every test's name, the nominal double lane change first.
    fn all_tests(&self) -> Vec<String> {
        std::iter::once("double lane change".to_string())
            .chain(self.tests.iter().cloned())
            .collect()
    }

    /// The total errors of row `r` on every test, the nominal first.
    fn values(r: &DegradationRow) -> Vec<TestValue> {
        std::iter::once((r.nominal, r.nominal_range))
            .chain(r.tests.iter().copied().zip(r.test_ranges.iter().copied()))
            .collect()
    }

    /// The estimators, in the first set's order.
    fn estimators(&self) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for r in &self.sets[0].total_errors {
            if !out.contains(&r.estimator) {
                out.push(r.estimator.clone());
            }
        }
        out
    }

    /// `training-sets.csv`: one row per Table 3 figure and per estimator and test, with each
    /// set's median, minimum and maximum over the comparison seeds, and whether it meets the
    /// paper's figure (Table 3) or beats the physical baseline (total errors).
    pub(super) fn csv(&self) -> Table {
        let [a, b] = &self.sets;
        let mut headers = vec![
            "kind".to_string(),
            "item".into(),
            "test".into(),
            "paper".into(),
            "baseline".into(),
        ];
        for s in [a, b] {
            for k in ["median", "min", "max", "judged"] {
                headers.push(format!("{}_{k}", s.set));
            }
        }
        let mut t = Table::new(headers);
        let f = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
        let flag = |v: Option<bool>| v.map_or(String::new(), |m| m.to_string());
        for (ra, rb) in a.table3.iter().zip(&b.table3) {
            let mut cells = vec![
                "table3".to_string(),
                ra.claim.clone(),
                ra.manoeuvre.clone(),
                ra.paper.to_string(),
                f(ra.baseline),
            ];
            for r in [ra, rb] {
                cells.push(f(r.vestim));
                cells.push(f(r.vestim_range.map(|x| x.0)));
                cells.push(f(r.vestim_range.map(|x| x.1)));
                cells.push(flag(r.met));
            }
            t.push_row(cells).expect("one cell per header");
        }
        let tests = self.all_tests();
        for e in self.estimators() {
            let (na, ba) = rows(&a.total_errors, &e);
            let (nb, _) = rows(&b.total_errors, &e);
            let (Some(na), Some(nb)) = (na, nb) else {
                continue;
            };
            let base = ba.map(Self::values);
            for (k, test) in tests.iter().enumerate() {
                let baseline = base.as_ref().and_then(|v| v[k].0);
                let mut cells = vec![
                    "total_error_pct".to_string(),
                    e.clone(),
                    test.clone(),
                    String::new(),
                    f(baseline),
                ];
                for n in [na, nb] {
                    let (v, range) = Self::values(n)[k];
                    cells.push(f(v));
                    cells.push(f(range.map(|x| x.0)));
                    cells.push(f(range.map(|x| x.1)));
                    cells.push(flag(lower(v, baseline)));
                }
                t.push_row(cells).expect("one cell per header");
            }
        }
        t
    }

    /// The report section.
    pub(super) fn section(&self, doc: &mut Document, seeds_text: &str, all_seeds: usize) {
        let [a, b] = &self.sets;
        doc.section("Training data beyond the paper");
        let fewer = if self.seeds.len() < all_seeds {
            format!(" The {} set is trained on {} of the run's {all_seeds} training seeds only (`--compare-seeds`; the quick run's default keeps it under two minutes on a 2-core machine), so both sets are judged here over those seeds, and the {} set's figures may differ from Tables 3 and 5, which take every seed.", b.set, self.seeds.len(), a.set)
        } else {
            String::new()
        };
        doc.paragraph(format!(
            "The networks extrapolate where a test leaves what they were trained on. The {} set ({}; {} runs, {} samples) and the {} set ({}; {} runs, {} samples) train the same estimators with the same settings on {seeds_text}, and are judged on the same tests; the test manoeuvres and conditions stay unseen by both (a set is refused when it loads if a run is a test manoeuvre, holds 60 or 72 km/h, drives on friction 0.55 or less or carries the loaded car's mass or more: vestim::experiments::training_set). Every figure is the median over these seeds with the per-seed range. training-sets.csv and training-sets.json have every number.{fewer}",
            a.set,
            a.description,
            a.runs.len(),
            a.samples,
            b.set,
            b.description,
            b.runs.len(),
            b.samples,
        ));
        let mut t = Table::new([
            "paper figure".to_string(),
            "manoeuvre".into(),
            "paper %".into(),
            format!("{} set %", a.set),
            format!("{} set %", b.set),
            "physical baseline %".into(),
            format!("matched ({})", a.set),
            format!("matched ({})", b.set),
        ]);
        let cell = |r: &PaperRow| match (r.vestim, r.vestim_range) {
            (Some(v), Some((lo, hi))) if r.seeds > 1 => {
                format!("{} [{}-{}]", num(v), num(lo), num(hi))
            }
            (v, _) => opt(v),
        };
        for (ra, rb) in a.table3.iter().zip(&b.table3) {
            t.push_row([
                ra.claim.clone(),
                ra.manoeuvre.clone(),
                num(ra.paper),
                cell(ra),
                cell(rb),
                ra.cells(num)[6].clone(),
                yes_no(ra.met),
                yes_no(rb.met),
            ])
            .expect("8 cells");
        }
        doc.table(
            format!(
                "Table 8: the paper's figures (as Table 3) with the networks trained on the {} set and on the {} set.",
                a.set, b.set
            ),
            t,
        );
        let tests = self.all_tests();
        let mut headers = vec!["estimator".to_string()];
        headers.extend(tests.iter().cloned());
        let mut t = Table::new(headers);
        // Per test: how many networks beat their baseline, with each set.
        let mut wins = vec![[0usize; 2]; tests.len()];
        let mut judged = vec![0usize; tests.len()];
        for e in self.estimators() {
            let (Some(na), base) = rows(&a.total_errors, &e) else {
                continue;
            };
            let Some(nb) = rows(&b.total_errors, &e).0 else {
                continue;
            };
            let base = base.map(Self::values);
            let (va, vb) = (Self::values(na), Self::values(nb));
            let mut cells = vec![e.clone()];
            for k in 0..tests.len() {
                let bl = base.as_ref().and_then(|v| v[k].0);
                for (s, v) in [va[k].0, vb[k].0].into_iter().enumerate() {
                    if lower(v, bl) == Some(true) {
                        wins[k][s] += 1;
                    }
                }
                if bl.is_some() && va[k].0.is_some() && vb[k].0.is_some() {
                    judged[k] += 1;
                }
                cells.push(format!("{} / {} ({})", opt(va[k].0), opt(vb[k].0), opt(bl)));
            }
            t.push_row(cells).expect("one cell per header");
        }
        let mut cells = vec!["networks better than their baseline".to_string()];
        for k in 0..tests.len() {
            cells.push(format!("{} / {} of {}", wins[k][0], wins[k][1], judged[k]));
        }
        t.push_row(cells).expect("one cell per header");
        doc.table(
            format!(
                "Table 9: total error ||e - y|| / ||y|| in % of every network on each test, trained on the {} set / on the {} set (in brackets the physical baseline, which keeps the nominal car's parameters and is the same for both), the median over {seeds_text}.",
                a.set, b.set
            ),
            t,
        );
        doc.push(Item::List(vec![
            format!("{}: {}", a.set, a.runs.join(", ")),
            format!("{}: {}", b.set, b.runs.join(", ")),
        ]));
    }
}
