//! Evaluation tables over seeds and the slip criterion (src/estimators/evaluate.rs): a table
//! over seeds holds the median of the per-seed figures with their range, and the full-scale
//! slip band on the samples where slip is large fails a crude formula and a constant.

use vestim::data::dataset::{self, LabelledLog};
use vestim::estimators::evaluate::{
    paper_comparison, EvalRow, EvalTable, Method, SeedTableError, Segment, SLIPPING,
};
use vestim::estimators::reference::{Reference, ReferenceParams};
use vestim::estimators::spec::{catalogue, tolerance_of, CatalogueConfig, Variable};
use vestim::log::channels::Wheel;
use vestim::metrics::{self, seed_stats};
use vestim::sim::{simulate, Manoeuvre};
use vestim::vehicle::VehicleParams;

/// One seed's table: an Fz row whose estimate is the target scaled by `1 + k` plus a ripple.
fn table(k: f64) -> EvalTable {
    let y: Vec<f64> = (0..200)
        .map(|i| 3000.0 + 500.0 * (i as f64 * 0.05).sin())
        .collect();
    let e: Vec<f64> = y
        .iter()
        .enumerate()
        .map(|(i, v)| v * (1.0 + k) + 40.0 * k * (i as f64 * 0.3).cos())
        .collect();
    let m = metrics::compute_with(&y, &e, tolerance_of(Variable::Fz)).unwrap();
    let row = |segment| EvalRow {
        manoeuvre: "double_lane_change".into(),
        estimator: "fz_rl".into(),
        variable: Variable::Fz,
        method: Method::Network,
        method_detail: "MLP".into(),
        segment,
        unit: "N".into(),
        metrics: Some(m),
        seeds: None,
    };
    EvalTable {
        rows: vec![row(Segment::All), row(Segment::Transient)],
    }
}

#[test]
fn a_table_over_seeds_holds_the_median_of_the_per_seed_figures_and_their_range() {
    // Four seeds (an even number): the median is the mean of the two middle figures.
    let ks = [0.08, 0.01, 0.03, 0.2];
    let tables: Vec<EvalTable> = ks.iter().map(|k| table(*k)).collect();
    let named: Vec<(u64, &EvalTable)> = (11..).zip(&tables).collect();
    let over = EvalTable::over_seeds(&named).unwrap();
    assert_eq!(over.rows.len(), 2);
    let row = &over.rows[0];
    let spread = row.seeds.as_ref().unwrap();
    assert_eq!(spread.seeds, vec![11, 12, 13, 14]);
    let per_seed = |f: fn(&metrics::Metrics) -> f64| -> Vec<f64> {
        tables
            .iter()
            .map(|t| f(t.rows[0].metrics.as_ref().unwrap()))
            .collect()
    };
    let m = row.metrics.unwrap();
    for (got, lo, hi, f) in [
        (
            m.total_error_pct,
            spread.min.total_error_pct,
            spread.max.total_error_pct,
            (|m: &metrics::Metrics| m.total_error_pct) as fn(&metrics::Metrics) -> f64,
        ),
        (
            m.max_error_pct,
            spread.min.max_error_pct,
            spread.max.max_error_pct,
            |m| m.max_error_pct,
        ),
        (
            m.within_pct,
            spread.min.within_pct,
            spread.max.within_pct,
            |m| m.within_pct,
        ),
        (m.rmse, spread.min.rmse, spread.max.rmse, |m| m.rmse),
    ] {
        let s = seed_stats(&per_seed(f)).unwrap();
        assert_eq!((got, lo, hi), (s.median, s.min, s.max));
    }
    // The median error is neither the best nor the worst seed's.
    let totals = per_seed(|m| m.total_error_pct);
    assert!(totals.iter().all(|t| *t != m.total_error_pct));
    // The paper's table judges the median and shows the worst seed (the largest error).
    let paper = paper_comparison(&over, "double_lane_change", "cease");
    let fz = &paper[0];
    let maxes = per_seed(|m| m.max_error_pct);
    assert_eq!(fz.vestim, Some(seed_stats(&maxes).unwrap().median));
    assert_eq!(
        fz.worst_seed(),
        Some(maxes.iter().copied().fold(0.0, f64::max))
    );
    assert_eq!(fz.seeds, 4);
    assert_eq!(fz.met, Some(fz.vestim.unwrap() <= 10.0));
    // The CSV cells carry each metric's minimum and maximum.
    let headers = EvalTable::headers();
    let cells = &over.cells()[0];
    let at = |h: &str| headers.iter().position(|x| *x == h).unwrap();
    assert_eq!(
        cells[at("total_error_pct_max")],
        format!("{}", spread.max.total_error_pct)
    );
    assert_eq!(cells[at("seeds")], "11 12 13 14");
}

#[test]
fn one_seed_has_a_range_of_zero_width_and_mismatched_tables_are_refused() {
    let t = table(0.05);
    let over = EvalTable::over_seeds(&[(3, &t)]).unwrap();
    let s = over.rows[0].seeds.as_ref().unwrap();
    assert_eq!(over.rows[0].metrics, t.rows[0].metrics);
    assert_eq!(
        (s.min, s.max),
        (t.rows[0].metrics.unwrap(), t.rows[0].metrics.unwrap())
    );
    let mut other = table(0.02);
    other.rows[1].estimator = "fz_rr".into();
    let e = EvalTable::over_seeds(&[(1, &t), (2, &other)]).unwrap_err();
    assert!(
        matches!(
            e,
            SeedTableError::Mismatch {
                seed: 2,
                row: 1,
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(
        EvalTable::over_seeds(&[]).unwrap_err(),
        SeedTableError::Empty
    );
}

#[test]
fn the_slip_band_where_slip_is_large_fails_the_static_radius_and_a_constant() {
    let car = VehicleParams::e30_325i();
    let log = simulate(&car, &Manoeuvre::builtin("cease").unwrap(), &mut |_| {}).unwrap();
    let reference = Reference::new(ReferenceParams::from_vehicle(&car)).unwrap();
    let spec = catalogue(&CatalogueConfig::default())
        .into_iter()
        .find(|s| s.name == "slip_rl")
        .unwrap();
    let ex = dataset::extract(
        &spec,
        LabelledLog {
            label: "cease",
            log: &log,
        },
    )
    .unwrap();
    let large: Vec<usize> = (0..ex.len())
        .filter(|&i| ex.target[i].abs() > SLIPPING)
        .collect();
    assert!(
        large.len() > 50,
        "the cease manoeuvre has traction and braking phases"
    );
    let y: Vec<f64> = large.iter().map(|&i| ex.target[i]).collect();
    // The peak of the slipping samples is the test's peak: the band is full scale.
    assert_eq!(metrics::peak(&y), metrics::peak(&ex.target));
    let col = |c: &str| log.column(c).unwrap();
    let (vx, ax, ay) = (col("vx"), col("ax"), col("ay"));
    let omega = log.column("omega_rl").unwrap();
    let at =
        |f: &dyn Fn(usize) -> f64| -> Vec<f64> { large.iter().map(|&i| f(ex.rows[i])).collect() };
    let stat = at(&|r| reference.physics().slip(Wheel::RL, vx[r], omega[r]));
    let loaded = at(&|r| {
        reference
            .slip_loaded(Wheel::RL, vx[r], omega[r], ax[r], ay[r])
            .unwrap()
    });
    let tol = tolerance_of(Variable::Slip);
    let within = |e: &[f64]| metrics::within_pct(&y, e, tol).unwrap();
    let (w_stat, w_loaded, w_zero) = (within(&stat), within(&loaded), within(&vec![0.0; y.len()]));
    assert!(w_stat < 50.0, "static-radius eq. 3 must fail: {w_stat} %");
    assert!(w_zero < 50.0, "a constant must fail: {w_zero} %");
    assert!(
        w_loaded > w_stat,
        "the loaded radius reads slip better: {w_loaded} vs {w_stat} %"
    );
    // The old absolute band of 0.06 passed the static radius on every such sample.
    let abs = metrics::within_pct(&y, &stat, metrics::Tolerance::absolute(0.06)).unwrap();
    assert!(abs > 90.0, "{abs}");
}
