//! Throughput of the data tools at the paper's sizes: metrics and trimming of a 9500-sample
//! training set (5500 velocity-profile + 4000 slalom samples), eq. 5 noise, and rendering one
//! time-series figure (2300 double-lane-change samples, three lines) as PNG and SVG.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use vestim::data::noise::NoiseModel;
use vestim::data::trim::{trim, TrimRule};
use vestim::metrics;
use vestim::plot::{self, Figure, Format, Line, TimeSeries};

fn signals(n: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
    let t: Vec<f64> = (0..n).map(|i| i as f64 * 0.01).collect();
    let ax: Vec<f64> = t.iter().map(|s| 0.8 * (0.3 * s).sin()).collect();
    let ay: Vec<f64> = t.iter().map(|s| 4.0 * (0.9 * s).sin()).collect();
    let fz: Vec<f64> = ax
        .iter()
        .zip(&ay)
        .map(|(a, b)| 3000.0 + 130.0 * a - 420.0 * b)
        .collect();
    (t, ax, ay, fz)
}

fn bench(c: &mut Criterion) {
    let (_, ax, ay, fz) = signals(9500);
    let est: Vec<f64> = fz.iter().map(|v| v * 1.01 + 3.0).collect();
    c.bench_function("metrics::compute 9500", |b| {
        b.iter(|| metrics::compute(black_box(&fz), black_box(&est)).unwrap())
    });
    c.bench_function("trim 9500 x 2 inputs", |b| {
        b.iter(|| trim(&[black_box(&ax), black_box(&ay)], &fz, &TrimRule::default()).unwrap())
    });
    c.bench_function("eq. 5 noise 9500", |b| {
        b.iter(|| {
            NoiseModel::PAPER_EQ5
                .apply_seeded(black_box(&ax), 1)
                .unwrap()
        })
    });

    let (t, _, _, fz) = signals(2300);
    let e1: Vec<f64> = fz.iter().map(|v| v * 1.02).collect();
    let e2: Vec<f64> = fz.iter().map(|v| v * 0.97 + 20.0).collect();
    let fig = Figure::TimeSeries(TimeSeries {
        title: "Fz RL".into(),
        x_label: "t [s]".into(),
        y_label: "Fz RL [N]".into(),
        lines: vec![
            Line::new("simulator", &t, &fz),
            Line::new("network", &t, &e1),
            Line::new("eq. 1", &t, &e2),
        ],
    });
    let mut g = c.benchmark_group("plot");
    g.sample_size(10);
    for format in [Format::Png, Format::Svg] {
        g.bench_function(format!("time series 2300 x 3, {format:?}"), |b| {
            b.iter(|| plot::render(&fig, format, plot::DEFAULT_SIZE).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
