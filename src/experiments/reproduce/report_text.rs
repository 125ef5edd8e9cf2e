//! The report's text: `report.md` and `report.html` assembled section by section from what
//! the stages found, with the figures written beside them into `figures/`.

use super::paper::{PaperFigure, PAPER_FIGURES};
use super::stages::{Logs, Robustness, Scanned, Tests};
use super::{error::plot_err, ReproduceConfig, ReproduceError, FAMILY_REPRESENTATIVES};
use crate::data::noise::NoiseModel;
use crate::estimators::evaluate::{Evaluation, Method, Segment};
use crate::estimators::integrated::IntegratedModel;
use crate::estimators::spec::EstimatorSpec;
use crate::experiments::evaluation::{baseline_label, num, opt};
use crate::experiments::figures;
use crate::experiments::report::{Document, Item};
use crate::experiments::robustness::{self, Condition, DegradationRow, SweepPoint};
use crate::experiments::scan::{self, EstimatorSummary, ScanConfig};
use crate::experiments::study::{Run, DLC};
use crate::fsio;
use crate::plot::Bars;
use crate::report::table::{fmt_sig, Table};
use crate::vehicle::VehicleParams;
use std::path::{Path, PathBuf};

/// Everything the report is written from.
pub(super) struct Study<'a> {
    pub(super) cfg: &'a ReproduceConfig,
    pub(super) car: &'a VehicleParams,
    pub(super) specs: &'a [EstimatorSpec],
    pub(super) model: &'a IntegratedModel,
    pub(super) train_runs: &'a [Run],
    pub(super) dlc: &'a Run,
    pub(super) cease: &'a Run,
    pub(super) eval_dlc: &'a Evaluation,
    pub(super) eval_cease: &'a Evaluation,
    pub(super) eq5: &'a Evaluation,
    pub(super) eq5_seed: u64,
    pub(super) sweep: &'a [SweepPoint],
    pub(super) conditions: &'a [(Condition, Evaluation)],
    pub(super) degradation: &'a [DegradationRow],
    pub(super) test_names: &'a [String],
    pub(super) summaries: &'a [EstimatorSummary],
    pub(super) scan_config: Option<&'a ScanConfig>,
    pub(super) engine: String,
    /// The best configuration, when the run has one apart from the paper's.
    pub(super) best: Option<&'a super::best::Best>,
}

impl<'a> Study<'a> {
    /// The report's view of a run's results.
    pub(super) fn new(
        cfg: &'a ReproduceConfig,
        car: &'a VehicleParams,
        specs: &'a [EstimatorSpec],
        model: &'a IntegratedModel,
        results: (&'a Logs, &'a Tests, &'a Robustness, &'a Scanned),
        engine: String,
    ) -> Self {
        let (logs, tests, robust, scanned) = results;
        Study {
            cfg,
            car,
            specs,
            model,
            train_runs: &logs.train,
            dlc: &logs.dlc,
            cease: &logs.cease,
            eval_dlc: &tests.dlc,
            eval_cease: &tests.cease,
            eq5: &robust.eq5,
            eq5_seed: robust.eq5_seed,
            sweep: &robust.sweep,
            conditions: &robust.conditions,
            degradation: &robust.degradation,
            test_names: &robust.test_names,
            summaries: &scanned.summaries,
            scan_config: scanned.config.as_ref(),
            engine,
            best: None,
        }
    }

    /// The training seeds in words: `5 training seeds (1-5)` or `seed 1`.
    pub(super) fn seeds_text(&self) -> String {
        seeds_text(&self.cfg.seeds, self.first_seed())
    }

    /// The first training seed: its model is the one drawn, exported and diagnosed.
    pub(super) fn first_seed(&self) -> u64 {
        self.cfg.seeds.first().copied().unwrap_or(self.cfg.seed)
    }

    pub(super) fn has(&self, name: &str) -> bool {
        self.specs.iter().any(|s| s.name == name)
    }

    /// Writes the figures into `out/figures` and assembles the document.
    pub(super) fn document(
        &self,
        out: &Path,
        files: &mut Vec<PathBuf>,
    ) -> Result<Document, ReproduceError> {
        let fig_dir = out.join("figures");
        let mut doc =
            Document::new("vestim: Vehicle Variable Estimation in Diagnostic Context, reproduced");
        doc.paragraph(format!(
            "This report was written by `vestim reproduce{}` with seed {} and {}: every figure is the median over the training seeds, with its smallest and largest value in brackets where tables have room; the plotted estimates, Table 2, Fig. 8, the export and the diagnosis are those of the first seed's model. It re-runs the study of Khaled et al., \"Vehicle Variable Estimation in Diagnostic Context\", on vestim's own simulator of the paper's car (a 1988 BMW 325i, E30: {:.0} kg, wheelbase {:.3} m, centre of gravity {:.2} m high) instead of veDyna, and extends it with the tests the paper leaves for future work. The same seed on the same engine gives the same report, byte for byte.",
            if self.cfg.full { " --full" } else { "" },
            self.cfg.seed,
            self.seeds_text(),
            self.car.mass,
            self.car.wheelbase,
            self.car.h_cog,
        ));

        self.setup_section(&mut doc);
        if let Some(table3) = self.paper_section(&mut doc) {
            let path = out.join("table3.csv");
            crate::fsio::atomic_write_bytes(&path, table3.to_csv().as_bytes())?;
            files.push(path);
        }
        self.sizes_table(&mut doc);
        // Figs. 4-7.
        doc.section("Estimation on the double lane change (Figs. 4-7)");
        for f in &PAPER_FIGURES[..4] {
            self.estimate_figure(&mut doc, files, &fig_dir, f, self.eval_dlc)?;
        }

        // Fig. 8.
        doc.section("The integrated estimator (Fig. 8)");
        let svg = fig_dir.join("fig8.svg");
        fsio::atomic_write_bytes(&svg, figures::integrated_svg(self.model).as_bytes())?;
        files.push(svg);
        doc.figure("figures/fig8.svg", "Fig. 8: the integrated estimator as trained: every measured input is read once, each network's output is an estimate, and the estimated vertical forces feed the slip networks. It is one file (estimators.json), run with `vestim estimate --model estimators.json --data log.csv`.");

        self.noise_sections(&mut doc, files, &fig_dir)?;
        self.degradation_section(&mut doc, files, &fig_dir)?;
        self.scan_section(&mut doc);
        doc.section("Files");
        doc.paragraph("logs/*.csv (simulated manoeuvres), estimators.json (the first seed's integrated estimator), estimators.seed-S.json (every seed's, with more than one seed; `vestim evaluate --model estimators.json --seeds ...` reads them), evaluation.csv (every metric for every estimator and baseline: the median over seeds with `_min` and `_max` columns), robustness.csv, noise-sweep.csv, training-sets.csv and training-sets.json (the training sets side by side, when compared; the other set's own logs in logs/SET/), scan/ (scan table, summary and plots), figures/ (PNG and SVG).");
        Ok(doc)
    }

    /// Tables 1 and 2: the simulated manoeuvres and the trained estimators.
    fn setup_section(&self, doc: &mut Document) {
        // Setup.
        doc.section("Setup");
        let mut runs = Table::new(["manoeuvre", "role", "samples (100 Hz)"]);
        for r in self.train_runs {
            runs.push_row([
                r.label.clone(),
                "training (advanced PID driver)".into(),
                r.log.len().to_string(),
            ])
            .expect("3 cells");
        }
        runs.push_row([
            self.dlc.label.clone(),
            "test".into(),
            self.dlc.log.len().to_string(),
        ])
        .expect("3 cells");
        runs.push_row([
            self.cease.label.clone(),
            "test: changed driver (primitives)".into(),
            self.cease.log.len().to_string(),
        ])
        .expect("3 cells");
        for (c, _) in self.conditions {
            runs.push_row([
                format!("{DLC} ({})", c.name),
                format!("test: {}", c.description),
                self.dlc.log.len().to_string(),
            ])
            .expect("3 cells");
        }
        doc.table("Table 1: simulated manoeuvres (paper: 4000 slalom, 5500 velocity profile, 2300 double lane change, 3200 cease samples).", runs);
        let mut nets = Table::new([
            "estimator",
            "inputs",
            "hidden",
            "training samples",
            "validation samples",
            "stop",
            "epochs",
        ]);
        for e in self.model.estimators() {
            let (_, _, _, tr, va) = e.dataset.totals();
            nets.push_row([
                e.spec.name.clone(),
                e.spec
                    .inputs
                    .iter()
                    .map(|f| f.name())
                    .collect::<Vec<_>>()
                    .join(", "),
                e.spec.hidden.to_string(),
                tr.to_string(),
                va.to_string(),
                e.training.stop_reason.clone(),
                e.training.epochs.to_string(),
            ])
            .expect("7 cells");
        }
        doc.table(
            format!(
                "Table 2: the estimators of the first seed ({}); every seed's, {} networks in all, trained together as one batch ({} restarts each, whose outputs are averaged as an ensemble; at most {} BFGS epochs, early stopping after {} validation failures; stop and epochs are those of the restart best on validation) on {}.",
                self.first_seed(),
                self.specs.len() * self.cfg.restarts * self.cfg.seeds.len().max(1),
                self.cfg.restarts,
                self.cfg.epochs,
                self.cfg.max_fail,
                self.engine
            ),
            nets,
        );
    }

    /// Table 4: the paper's hidden sizes beside the scan's.
    fn sizes_table(&self, doc: &mut Document) {
        if !self.summaries.is_empty() {
            let mut t = Table::new([
                "estimator",
                "paper H",
                "vestim chosen H",
                "best H",
                "median validation RMSE at chosen H",
            ]);
            for s in self.summaries {
                t.push_row([
                    s.estimator.clone(),
                    scan::paper_hidden(&s.estimator).map_or("-".into(), |h| h.to_string()),
                    s.chosen.map_or("-".into(), |h| h.to_string()),
                    s.best.map_or("-".into(), |h| h.to_string()),
                    s.chosen
                        .and_then(|h| s.size(h))
                        .map_or("-".into(), |z| num(z.validation.median)),
                ])
                .expect("5 cells");
            }
            doc.table(format!("Table 4: hidden sizes: the paper's choice and the smallest H whose median validation error is within {:.0} % of the best (scan below).", self.cfg.tolerance * 100.0), t);
        }
    }

    /// Figs. 9-11 and the noise sweep: a changed driver and input errors.
    fn noise_sections(
        &self,
        doc: &mut Document,
        files: &mut Vec<PathBuf>,
        fig_dir: &Path,
    ) -> Result<(), ReproduceError> {
        doc.section("Robustness: changed driver (Fig. 9)");
        self.estimate_figure(doc, files, fig_dir, &PAPER_FIGURES[4], self.eval_cease)?;
        doc.section("Robustness: input errors (Figs. 10-11)");
        doc.paragraph("Every measured input (accelerations, steering-wheel angle, wheel speeds, speed, yaw rate) is multiplied by its own factor drawn uniformly from [0.8, 1.2], the paper's eq. 5; targets stay clean. The paper applies eq. 5 to the accelerations of the Fz network only; here every estimator gets it on all its inputs. Independent errors of 20 % on the four wheel speeds swamp their left-right differences (a fraction of a percent of the wheel speed in a lane change), so every estimate built on wheel-speed differences, the yaw-rate network and eq. 4 alike, cannot survive them.");
        let noisy = robustness::noisy_log(
            self.dlc.labelled(),
            &["ay"],
            &NoiseModel::PAPER_EQ5,
            self.eq5_seed,
        )?;
        if let (Ok(t), Ok(clean), Ok(ay)) = (
            self.dlc.log.column("t"),
            self.dlc.log.column("ay"),
            noisy.column("ay"),
        ) {
            let stem = fig_dir.join("fig10");
            let title = "Fig. 10: lateral acceleration with 20 % input error (eq. 5)";
            let paths = figures::write_noisy_input(&stem, title, "ay [m/s^2]", t, clean, ay)
                .map_err(plot_err("fig10"))?;
            files.extend(paths);
            doc.figure(
                "figures/fig10.png",
                "Fig. 10: effect of 20 % inaccuracy (eq. 5) on ay.",
            );
        }
        self.estimate_figure(doc, files, fig_dir, &PAPER_FIGURES[5], self.eq5)?;
        self.sweep_section(doc, files, fig_dir)?;
        Ok(())
    }

    /// Table 5 and the degradation chart: every estimator under every robustness test.
    fn degradation_section(
        &self,
        doc: &mut Document,
        files: &mut Vec<PathBuf>,
        fig_dir: &Path,
    ) -> Result<(), ReproduceError> {
        doc.section("Robustness: how far each estimator degrades");
        let mut headers = vec![
            "estimator".to_string(),
            "method".to_string(),
            "double lane change".to_string(),
        ];
        headers.extend(self.test_names.iter().cloned());
        let mut t = Table::new(headers);
        for r in self.degradation {
            let several = self.cfg.seeds.len() > 1;
            let range = |r: Option<(f64, f64)>| match r {
                // A baseline is the same for every seed: no range to show.
                Some((lo, hi)) if several && lo != hi => format!(" [{}-{}]", num(lo), num(hi)),
                _ => String::new(),
            };
            let mut cells = vec![
                r.estimator.clone(),
                r.method.name().to_string(),
                format!("{}{}", opt(r.nominal), range(r.nominal_range)),
            ];
            for ((v, f), rg) in r.tests.iter().zip(r.factors()).zip(&r.test_ranges) {
                cells.push(match (v, f) {
                    (Some(v), Some(f)) => {
                        format!("{} (x{}){}", num(*v), fmt_sig(f, 2), range(*rg))
                    }
                    (Some(v), None) => format!("{}{}", num(*v), range(*rg)),
                    _ => "-".into(),
                });
            }
            t.push_row(cells).expect("one cell per header");
        }
        let conds: Vec<String> = self
            .conditions
            .iter()
            .map(|(c, _)| format!("{}: {}", c.name, c.description))
            .collect();
        doc.table(format!("Table 5: total error ||e - y|| / ||y|| in % on the double lane change, and under each test (in round brackets: how many times the nominal error), the median over {} with the per-seed range in square brackets. The baselines keep the nominal car's parameters.", self.seeds_text()), t);
        if !conds.is_empty() {
            doc.push(Item::List(conds));
        }
        let networks: Vec<&DegradationRow> = self
            .degradation
            .iter()
            .filter(|r| r.method == Method::Network)
            .collect();
        if !networks.is_empty() {
            let groups = networks.iter().map(|r| r.estimator.clone()).collect();
            let series = self
                .test_names
                .iter()
                .enumerate()
                .map(|(k, name)| {
                    let v = networks
                        .iter()
                        .map(|r| r.factors()[k].unwrap_or(f64::NAN))
                        .collect();
                    (name.clone(), v)
                })
                .collect();
            let stem = fig_dir.join("degradation");
            let bars = Bars {
                title: "How far each network degrades: error relative to the double lane change"
                    .into(),
                y_label: "total error / nominal total error [-]".into(),
                groups,
                series,
            };
            files.extend(figures::write_bars(&stem, bars).map_err(plot_err("degradation"))?);
            doc.figure(
                "figures/degradation.png",
                "Total error of every network under each robustness test, as a multiple of its total error on the nominal double lane change (1 = no degradation).",
            );
        }
        Ok(())
    }

    /// The scan figures, one per scanned estimator.
    fn scan_section(&self, doc: &mut Document) {
        // Scans.
        if let Some(config) = self.scan_config {
            doc.section("Hidden-size scans");
            doc.paragraph(format!(
                "Every size in {} with {} restarts per size, all trained as one batch; the error is the RMSE in the target's unit, training and validation (early stopping's blocks of the training manoeuvres). The chosen size is the smallest H whose median validation error is within {:.0} % of the best median; the plot marks it and the paper's choice. `vestim scan` runs larger scans, resumable and in shards.",
                scan::table::compact(&config.plan.hidden),
                config.plan.restarts,
                self.cfg.tolerance * 100.0
            ));
            for s in self.summaries {
                doc.figure(
                    format!("scan/scan-{}.png", s.estimator),
                    format!(
                        "Scan of {}: chosen H = {}, paper H = {}.",
                        s.estimator,
                        s.chosen.map_or("-".into(), |h| h.to_string()),
                        scan::paper_hidden(&s.estimator).map_or("-".into(), |h| h.to_string())
                    ),
                );
            }
        }
    }

    pub(super) fn estimate_figure(
        &self,
        doc: &mut Document,
        files: &mut Vec<PathBuf>,
        fig_dir: &Path,
        fig: &PaperFigure,
        eval: &Evaluation,
    ) -> Result<(), ReproduceError> {
        let PaperFigure {
            stem,
            estimator,
            title,
            caption,
        } = *fig;
        let Some(series) = eval
            .series
            .iter()
            .find(|s| s.estimator == estimator)
            .filter(|_| self.has(estimator))
        else {
            doc.paragraph(format!(
                "({caption}: not drawn, {estimator} was not trained in this configuration.)"
            ));
            return Ok(());
        };
        let baseline = baseline_label(eval, estimator);
        let paths = figures::write_estimate(
            &fig_dir.join(stem),
            title,
            &format!("{estimator} [{}]", series.unit),
            series,
            baseline.as_deref(),
            &[],
        )
        .map_err(plot_err(stem))?;
        files.extend(paths);
        let metrics = eval
            .table
            .find(&eval.table.rows.first().map(|r| r.manoeuvre.clone()).unwrap_or_default(), estimator, Method::Network, Segment::All)
            .and_then(|r| r.metrics.as_ref())
            .map(|m| format!(" vestim: max error {} %, mean error {} %, total error {} %, within tolerance {} %.", num(m.max_error_pct), num(m.mean_error_pct), num(m.total_error_pct), num(m.within_pct)))
            .unwrap_or_default();
        doc.figure(
            format!("figures/{stem}.png"),
            format!("{caption}.{metrics}"),
        );
        Ok(())
    }

    fn sweep_section(
        &self,
        doc: &mut Document,
        files: &mut Vec<PathBuf>,
        fig_dir: &Path,
    ) -> Result<(), ReproduceError> {
        if self.sweep.is_empty() {
            return Ok(());
        }
        let spec = &self.cfg.sweep;
        let draws = spec.seeds.max(1);
        doc.section("Robustness: noise level sweep");
        doc.paragraph(format!(
            "The paper leaves \"an exhaustive study of the tolerance limit\" for future work. Each noise model disturbs every measured input at levels {} % ({draws} draw{} per level and training seed, each seed its own; the median over seeds and draws shown): eq. 5's uniform factor in [1 - L, 1 + L]; additive Gaussian noise of standard deviation L times the signal's RMS; a constant bias of L times the RMS; quantisation to a step of L times the RMS. One figure per estimator family; noise-sweep.csv has every estimator and baseline.",
            spec.levels.iter().map(|l| fmt_sig(l * 100.0, 2)).collect::<Vec<_>>().join(", "),
            if draws == 1 { "" } else { "s" },
        ));
        let levels_pct: Vec<f64> = spec.levels.iter().map(|l| l * 100.0).collect();
        let mut estimators: Vec<String> = Vec::new();
        for p in self.sweep {
            if !estimators.contains(&p.estimator) {
                estimators.push(p.estimator.clone());
            }
        }
        let shown: Vec<String> = FAMILY_REPRESENTATIVES
            .iter()
            .filter(|e| estimators.iter().any(|x| x == *e))
            .map(|e| e.to_string())
            .collect();
        for est in &shown {
            let lines: Vec<(String, Vec<f64>)> = spec
                .kinds
                .iter()
                .map(|&kind| {
                    let y = spec
                        .levels
                        .iter()
                        .map(|&l| {
                            self.sweep
                                .iter()
                                .find(|p| {
                                    p.kind == kind
                                        && p.level == l
                                        && &p.estimator == est
                                        && p.method == Method::Network
                                })
                                .and_then(|p| p.total_error_pct)
                                .unwrap_or(f64::NAN)
                        })
                        .collect();
                    (kind.name().replace('_', " "), y)
                })
                .collect();
            let name = format!("sweep-{est}");
            let title = format!("Noise sweep: {est} network, double lane change");
            let paths = figures::write_sweep(
                &fig_dir.join(&name),
                &title,
                "total error [%]",
                &levels_pct,
                &lines,
            )
            .map_err(plot_err(&name))?;
            files.extend(paths);
            doc.figure(
                format!("figures/{name}.png"),
                format!("Noise sweep of {est}: total error of the network against the noise level of each noise model (uniform factor: the paper's eq. 5)."),
            );
        }
        Ok(())
    }
}

/// Seeds in words: `5 training seeds (1-5)`, `3 training seeds (1, 4, 9)` or `training seed
/// 1` (`first` when `seeds` is empty).
pub(super) fn seeds_text(s: &[u64], first: u64) -> String {
    let consecutive = s.windows(2).all(|w| w[1] == w[0].wrapping_add(1));
    match s.len() {
        0 | 1 => format!("training seed {}", s.first().copied().unwrap_or(first)),
        n if consecutive => format!("{n} training seeds ({}-{})", s[0], s[n - 1]),
        n => format!(
            "{n} training seeds ({})",
            s.iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}
