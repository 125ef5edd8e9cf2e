//! The paper's claims in the report: the figures it shows (Figs. 4-7, 9 and 11), Table 3 of
//! its numbers beside vestim's, and what the run's own data say about a claim it misses.

use super::report_text::Study;
use crate::estimators::evaluate::{self, paper_comparison, Evaluation, Method, PaperRow, Segment};
use crate::experiments::evaluation::{combined, num, opt, paper_table};
use crate::experiments::report::{Document, Item};
use crate::experiments::study::{CEASE, DLC};
use crate::metrics;
use crate::report::table::fmt_sig;

/// One of the paper's estimate-against-target figures.
pub(super) struct PaperFigure {
    pub stem: &'static str,
    pub estimator: &'static str,
    pub title: &'static str,
    pub caption: &'static str,
}

/// Figs. 4-7 (double lane change), 9 (cease) and 11 (double lane change with eq. 5 noise).
pub(super) const PAPER_FIGURES: [PaperFigure; 6] = [
    PaperFigure {
        stem: "fig4",
        estimator: "fz_rl",
        title: "Fig. 4: vertical force Fz, rear left, double lane change",
        caption: "Fig. 4: vertical force Fz, rear left wheel, double lane change (paper: max error 10 %)",
    },
    PaperFigure {
        stem: "fig5",
        estimator: "fy_fl",
        title: "Fig. 5: lateral force Fy, front left, double lane change",
        caption: "Fig. 5: lateral force Fy, front left wheel, while turning (paper: mean error 15.8 %)",
    },
    PaperFigure {
        stem: "fig6",
        estimator: "slip_fl",
        title: "Fig. 6: wheel slip, front left, double lane change",
        caption: "Fig. 6: wheel slip, front left wheel, the network reading the estimated Fz (paper: within +-6 %)",
    },
    PaperFigure {
        stem: "fig7",
        estimator: "yaw_rate",
        title: "Fig. 7: yaw rate, double lane change",
        caption: "Fig. 7: yaw rate (paper: within +-5 %)",
    },
    PaperFigure {
        stem: "fig9",
        estimator: "fz_rl",
        title: "Fig. 9: Fz rear left, cease manoeuvre (changed driver)",
        caption: "Fig. 9: Fz rear left on the cease manoeuvre, driven by the primitives instead of the advanced driver the networks were trained with (paper: total error 3.86 %)",
    },
    PaperFigure {
        stem: "fig11",
        estimator: "fz_rl",
        title: "Fig. 11: Fz rear left, double lane change, eq. 5 input error",
        caption: "Fig. 11: Fz rear left on the double lane change with eq. 5 noise (20 %) on its inputs (paper: total error 1.9 %)",
    },
];

impl Study<'_> {
    /// Table 3 and the claims missed, each with what the data say about it; returns Table 3
    /// with both configurations when the run has a best configuration.
    pub(super) fn paper_section(&self, doc: &mut Document) -> Option<crate::report::table::Table> {
        doc.section("The paper's numbers beside vestim's");
        // Each row with the evaluation its figure comes from.
        let mut rows: Vec<(PaperRow, &Evaluation)> =
            paper_comparison(&combined(&[self.eval_dlc, self.eval_cease]), DLC, CEASE)
                .into_iter()
                .map(|r| {
                    let eval = if r.manoeuvre == CEASE {
                        self.eval_cease
                    } else {
                        self.eval_dlc
                    };
                    (r, eval)
                })
                .collect();
        rows.push((eq5_row(self.eq5), self.eq5));
        let paper_rows: Vec<PaperRow> = rows.iter().map(|(r, _)| r.clone()).collect();
        let seeds = self.seeds_text();
        let mut table3 = None;
        match self.best {
            None => {
                let t = paper_table(&paper_rows);
                doc.table(format!("Table 3: errors in % (max, mean or total error as the paper reports each; for the tolerance bands the share of samples inside the band, the band being a share of the test's peak |value|, full scale). Each vestim figure is the median over {seeds}, with the smallest and largest per-seed value in brackets; \"worst seed\" is the per-seed value furthest on the bad side, and \"matched\" judges the median. The paper shows one wheel per figure; vestim reports the rear left for Fz, the front left otherwise (the driven rear left for slip where it is large), and the worst of the four wheels (of the medians)."), t);
            }
            Some(best) => {
                let mut best_rows =
                    paper_comparison(&combined(&[&best.dlc, &best.cease]), DLC, CEASE);
                best_rows.push(eq5_row(&best.eq5));
                let t = two_configurations(&paper_rows, &best_rows);
                table3 = Some(t.clone());
                doc.table(format!("Table 3: errors in % (max, mean or total error as the paper reports each; for the tolerance bands the share of samples inside the band, the band being a share of the test's peak |value|, full scale). The paper configuration is the paper's plain MLPs; the best configuration holds per estimator the plain network, the cascade, the grey-box estimator or the physical structure alone, whichever validates best (chosen on the training manoeuvres' validation blocks and on held-in runs, never on a test; see the section on it). Each vestim figure is the median over {seeds}, with the smallest and largest per-seed value in brackets; \"worst seed\" is the paper configuration's per-seed value furthest on the bad side, and \"matched\" judges the median (paper configuration / best configuration). The paper shows one wheel per figure; vestim reports the rear left for Fz, the front left otherwise (the driven rear left for slip where it is large). table3.csv has the table."), t);
            }
        }
        let missed: Vec<String> = rows
            .iter()
            .filter(|(r, _)| r.met == Some(false))
            .map(|(r, eval)| {
                format!(
                    "{}: vestim {} % (median; worst seed {} %) against the paper's {} %{}",
                    r.claim,
                    opt(r.vestim),
                    opt(r.worst_seed()),
                    num(r.paper),
                    miss_detail(r, eval, self.first_seed())
                )
            })
            .collect();
        doc.paragraph("Slip \"within +-6 %\" is read as within 6 % of the test's peak |slip| (full scale), judged on the double lane change as the paper's Fig. 6 and on the cease manoeuvre's traction and braking samples (|slip| > 1 %), where slip is large: on a lane change at constant speed a wheel hardly slips (its peak is near 0.001). Eq. 3 is shown with the static loaded radius, as the paper, and with the load-dependent effective rolling radius at eq. 1's load (a radial tire rolls on nearly its free radius; see `vestim::estimators::reference`).");
        if missed.is_empty() {
            doc.paragraph("Every figure the paper reports is matched or beaten.");
        } else {
            doc.paragraph("Not matched in this run:");
            doc.push(Item::List(missed));
        }
        table3
    }
}

/// The paper's Fig. 11 claim: Fz total error with eq. 5 noise on the inputs, 1.9 %.
pub(super) fn eq5_row(eq5: &Evaluation) -> PaperRow {
    evaluate::paper_row(
        &eq5.table,
        (
            "Fz total error with eq. 5 input error (Fig. 11)",
            DLC,
            crate::estimators::spec::Variable::Fz,
            evaluate::Figure::TotalError,
            Segment::All,
            1.9,
            "fz_rl",
        ),
    )
}

/// Table 3 with both configurations: paper | paper configuration | worst seed | best
/// configuration | physical baseline | matched (paper / best).
pub(super) fn two_configurations(
    paper: &[PaperRow],
    best: &[PaperRow],
) -> crate::report::table::Table {
    let mut t = crate::report::table::Table::new([
        "paper figure",
        "manoeuvre",
        "paper %",
        "paper configuration % (median [min-max])",
        "worst seed %",
        "best configuration % (median [min-max])",
        "physical baseline %",
        "matched (paper / best configuration)",
    ]);
    for (p, b) in paper.iter().zip(best) {
        let pc = p.cells(num);
        let bc = b.cells(num);
        t.push_row([
            pc[0].clone(),
            pc[1].clone(),
            pc[2].clone(),
            pc[3].clone(),
            pc[4].clone(),
            bc[3].clone(),
            pc[6].clone(),
            format!("{} / {}", pc[7], bc[7]),
        ])
        .expect("eight cells");
    }
    t
}

/// What the run's own data say about a figure it misses: for a tolerance band, how many
/// samples lie outside it, when, and by how much at most; for every figure, the physical
/// baseline's value on the same data. Empty when the series is not there.
fn miss_detail(r: &PaperRow, eval: &Evaluation, seed: u64) -> String {
    let mut out = String::new();
    let series = eval.series.iter().find(|s| s.estimator == r.estimator);
    let tolerance = eval
        .table
        .find(&r.manoeuvre, &r.estimator, Method::Network, Segment::All)
        .and_then(|row| row.metrics.as_ref())
        .map(|m| m.tolerance);
    let whole = r.segment == Segment::All;
    if let (evaluate::Figure::Within, Some(s), Some(tol), true) =
        (r.figure, series, tolerance, whole)
    {
        if let Ok(excess) = metrics::band_excess(&s.target, &s.network, tol) {
            let outside: Vec<usize> = (0..excess.len()).filter(|&k| excess[k] > 0.0).collect();
            if let (Some(&first), Some(&last)) = (outside.first(), outside.last()) {
                let k =
                    outside
                        .iter()
                        .copied()
                        .fold(first, |w, k| if excess[k] > excess[w] { k } else { w });
                out.push_str(&format!(
                    ": with seed {seed}, {} of {} samples lie outside the band, between t = {} and {} s, by at most {} {} (the band's half-width there: {} {})",
                    outside.len(),
                    excess.len(),
                    fmt_sig(s.t[first], 3),
                    fmt_sig(s.t[last], 3),
                    fmt_sig(excess[k], 2),
                    s.unit,
                    fmt_sig(tol.half_width(s.target[k], metrics::peak(&s.target)), 2),
                    s.unit
                ));
            }
        }
    }
    match (r.baseline, r.baseline_alt) {
        (Some(b), Some(alt)) => out.push_str(&format!(
            "; the physical baseline has {} % with the static radius and {} % with the loaded radius on the same data",
            num(b),
            num(alt)
        )),
        (Some(b), None) => out.push_str(&format!(
            "; the physical baseline has {} % on the same data",
            num(b)
        )),
        _ => {}
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimators::evaluate::{EstimateSeries, EvalRow, EvalTable, Figure};
    use crate::estimators::spec::Variable;
    use crate::metrics::Tolerance;

    /// A yaw-rate evaluation whose estimate leaves a +-5 %-of-peak band at two samples.
    fn yaw_case() -> (PaperRow, Evaluation) {
        let t: Vec<f64> = (0..100).map(|k| k as f64 * 0.01).collect();
        let target: Vec<f64> = t.iter().map(|s| 0.3 * (3.0 * s).sin()).collect();
        let mut network = target.clone();
        // Peak 0.3 rad/s, band +-0.015: 0.02 and 0.025 beyond the target at t = 0.40, 0.42 s.
        network[40] += 0.02;
        network[42] -= 0.025;
        let tolerance = Tolerance::Relative {
            fraction: 0.05,
            floor_fraction: 1.0,
        };
        let metrics = metrics::compute_with(&target, &network, tolerance).unwrap();
        let row = EvalRow {
            manoeuvre: DLC.into(),
            estimator: "yaw_rate".into(),
            variable: Variable::YawRate,
            method: Method::Network,
            method_detail: "network".into(),
            segment: Segment::All,
            unit: "rad/s".into(),
            metrics: Some(metrics),
            seeds: None,
        };
        let eval = Evaluation {
            table: EvalTable { rows: vec![row] },
            series: vec![EstimateSeries {
                estimator: "yaw_rate".into(),
                unit: "rad/s".into(),
                t,
                baseline: target.clone(),
                target,
                network,
                transient: vec![false; 100],
            }],
        };
        let paper = PaperRow {
            claim: "yaw rate within +-5 % (Fig. 7)".into(),
            manoeuvre: DLC.into(),
            variable: Variable::YawRate,
            figure: Figure::Within,
            segment: Segment::All,
            estimator: "yaw_rate".into(),
            paper: 100.0,
            vestim: Some(metrics.within_pct),
            vestim_range: Some((metrics.within_pct, metrics.within_pct)),
            seeds: 1,
            vestim_worst: Some(metrics.within_pct),
            baseline: Some(91.5),
            baseline_alt: None,
            met: Some(false),
        };
        (paper, eval)
    }

    #[test]
    fn a_missed_band_says_how_many_samples_miss_when_and_by_how_much() {
        let (row, eval) = yaw_case();
        let text = miss_detail(&row, &eval, 1);
        assert!(text.contains("with seed 1, 2 of 100 samples"), "{text}");
        assert!(text.contains("between t = 0.400 and 0.420 s"), "{text}");
        assert!(text.contains("by at most 0.010 rad/s"), "{text}");
        assert!(text.contains("half-width there: 0.015 rad/s"), "{text}");
        assert!(
            text.ends_with("the physical baseline has 91.5 % on the same data"),
            "{text}"
        );
    }

    #[test]
    fn other_figures_and_missing_series_give_only_what_is_known() {
        let (mut row, mut eval) = yaw_case();
        row.figure = Figure::TotalError;
        assert_eq!(
            miss_detail(&row, &eval, 1),
            "; the physical baseline has 91.5 % on the same data"
        );
        row.figure = Figure::Within;
        row.baseline = None;
        eval.series.clear();
        assert_eq!(miss_detail(&row, &eval, 1), "");
    }
}
