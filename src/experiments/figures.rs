//! The report's figures: the paper's Figs. 4-11 redrawn from vestim's runs, plus the noise
//! sweeps and the degradation chart. Each is written as `STEM.png` and `STEM.svg`.
//!
//! The time-series figures show the whole manoeuvre (the paper shows a snapshot), with gaps
//! where the estimator's sample filter drops samples (Fy only while turning, slip only while
//! moving). Fig. 8, the integrated estimator's structure, is drawn from the trained model
//! itself as an SVG diagram (and rasterised by plotters for the PNG).

use crate::estimators::evaluate::EstimateSeries;
use crate::estimators::integrated::IntegratedModel;
use crate::plot::{self, Bars, Figure, Line, PlotError, TimeSeries};
use std::path::{Path, PathBuf};

/// The series with NaN inserted wherever consecutive samples are more than 1.5 sample periods
/// apart, so plotted lines break where the filter dropped samples. Returns `(t, columns)`.
pub fn with_gaps(t: &[f64], columns: &[&[f64]]) -> (Vec<f64>, Vec<Vec<f64>>) {
    let mut dts: Vec<f64> = t
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|d| *d > 0.0)
        .collect();
    dts.sort_by(f64::total_cmp);
    let period = dts.get(dts.len() / 2).copied().unwrap_or(0.0);
    let mut tt = Vec::with_capacity(t.len());
    let mut cols: Vec<Vec<f64>> = vec![Vec::with_capacity(t.len()); columns.len()];
    for i in 0..t.len() {
        if i > 0 && period > 0.0 && t[i] - t[i - 1] > 1.5 * period {
            tt.push(0.5 * (t[i] + t[i - 1]));
            for c in cols.iter_mut() {
                c.push(f64::NAN);
            }
        }
        tt.push(t[i]);
        for (c, src) in cols.iter_mut().zip(columns) {
            c.push(src[i]);
        }
    }
    (tt, cols)
}

/// A time-series figure: target, network (and optionally further lines) over time.
pub fn write_estimate(
    stem: &Path,
    title: &str,
    y_label: &str,
    series: &EstimateSeries,
    baseline_label: Option<&str>,
    extra: &[(&str, &[f64])],
) -> Result<[PathBuf; 2], PlotError> {
    let mut cols: Vec<&[f64]> = vec![&series.target, &series.network];
    let mut labels = vec!["target (simulated)".to_string(), "network".to_string()];
    if let Some(b) = baseline_label {
        cols.push(&series.baseline);
        labels.push(b.to_string());
    }
    for (label, v) in extra {
        cols.push(v);
        labels.push((*label).to_string());
    }
    let (t, c) = with_gaps(&series.t, &cols);
    let lines = labels
        .into_iter()
        .zip(&c)
        .map(|(l, y)| Line::new(l, &t, y))
        .collect();
    let fig = Figure::TimeSeries(TimeSeries {
        title: title.into(),
        x_label: "t [s]".into(),
        y_label: y_label.into(),
        lines,
    });
    plot::write_png_and_svg(&fig, stem)
}

/// Fig. 10: a clean signal and its noisy version over time.
pub fn write_noisy_input(
    stem: &Path,
    title: &str,
    y_label: &str,
    t: &[f64],
    clean: &[f64],
    noisy: &[f64],
) -> Result<[PathBuf; 2], PlotError> {
    let fig = Figure::TimeSeries(TimeSeries {
        title: title.into(),
        x_label: "t [s]".into(),
        y_label: y_label.into(),
        lines: vec![
            Line::new("clean (simulated)", t, clean),
            Line::new("with eq. 5 noise (20 %)", t, noisy),
        ],
    });
    plot::write_png_and_svg(&fig, stem)
}

/// A noise sweep: one line per estimator, error [%] against noise level [%].
pub fn write_sweep(
    stem: &Path,
    title: &str,
    y_label: &str,
    levels_pct: &[f64],
    lines: &[(String, Vec<f64>)],
) -> Result<[PathBuf; 2], PlotError> {
    let fig = Figure::TimeSeries(TimeSeries {
        title: title.into(),
        x_label: "noise level [%]".into(),
        y_label: y_label.into(),
        lines: lines
            .iter()
            .map(|(l, y)| Line::new(l.clone(), levels_pct, y))
            .collect(),
    });
    plot::write_png_and_svg(&fig, stem)
}

/// Grouped bars (the degradation chart).
pub fn write_bars(stem: &Path, bars: Bars) -> Result<[PathBuf; 2], PlotError> {
    plot::write_png_and_svg(&Figure::Bars(bars), stem)
}

/// Fig. 8 as SVG text: the shared measured inputs (left), every network with its size (middle)
/// and its output (right), with the estimated vertical forces feeding the slip networks.
pub fn integrated_svg(model: &IntegratedModel) -> String {
    let inputs: Vec<String> = model.shared_inputs().iter().map(|f| f.name()).collect();
    let nets: Vec<(String, String, Vec<String>, Vec<String>)> = model
        .estimators()
        .iter()
        .map(|e| {
            let s = &e.spec;
            let measured: Vec<String> = s
                .inputs
                .iter()
                .filter(|f| f.run_time_estimator().is_none())
                .map(|f| f.name())
                .collect();
            let chained: Vec<String> = s
                .inputs
                .iter()
                .filter_map(|f| f.run_time_estimator().map(str::to_string))
                .collect();
            (
                s.name.clone(),
                format!("{}-{}-1", s.inputs.len(), s.hidden),
                measured,
                chained,
            )
        })
        .collect();
    let row = 34.0;
    let top = 60.0;
    let h = top + row * (nets.len().max(inputs.len()) as f64) + 30.0;
    let (w, xi, xn, xo) = (900.0, 30.0, 360.0, 700.0);
    let (bw, bh) = (170.0, 24.0);
    let y_in =
        |k: usize| top + k as f64 * (row * nets.len().max(1) as f64 / inputs.len().max(1) as f64);
    let y_net = |k: usize| top + k as f64 * row;
    let mut svg = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"DejaVu Sans, Arial, sans-serif\" font-size=\"13\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n<defs><marker id=\"a\" markerWidth=\"8\" markerHeight=\"8\" refX=\"7\" refY=\"4\" orient=\"auto\"><path d=\"M0,0 L8,4 L0,8 z\" fill=\"#888\"/></marker><marker id=\"o\" markerWidth=\"8\" markerHeight=\"8\" refX=\"7\" refY=\"4\" orient=\"auto\"><path d=\"M0,0 L8,4 L0,8 z\" fill=\"#d07020\"/></marker></defs>\n"
    );
    svg.push_str(&format!(
        "<text x=\"{xi}\" y=\"30\" font-weight=\"bold\">measured inputs (read once)</text><text x=\"{xn}\" y=\"30\" font-weight=\"bold\">networks (inputs-hidden-output)</text><text x=\"{xo}\" y=\"30\" font-weight=\"bold\">estimates</text>\n"
    ));
    let esc = crate::report::escape::escape;
    for (k, name) in inputs.iter().enumerate() {
        let y = y_in(k);
        svg.push_str(&format!(
            "<rect x=\"{xi}\" y=\"{y}\" width=\"{bw}\" height=\"{bh}\" rx=\"4\" fill=\"#e8f0fb\" stroke=\"#4a78c2\"/><text x=\"{}\" y=\"{}\">{}</text>\n",
            xi + 8.0,
            y + 17.0,
            esc(name)
        ));
    }
    for (k, (name, shape, measured, chained)) in nets.iter().enumerate() {
        let y = y_net(k);
        for m in measured {
            if let Some(i) = inputs.iter().position(|n| n == m) {
                svg.push_str(&format!(
                    "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"#bbb\" marker-end=\"url(#a)\"/>\n",
                    xi + bw,
                    y_in(i) + bh / 2.0,
                    xn - 2.0,
                    y + bh / 2.0
                ));
            }
        }
        for c in chained {
            if let Some(j) = nets.iter().position(|n| &n.0 == c) {
                // From the providing network's output line, around the right of the network
                // column, into this network's box (arriving from the right, below its output).
                let (x0, ys) = (xn + bw + 24.0, y_net(j) + bh / 2.0);
                let bend = xn + bw + 60.0 + 22.0 * (k % 4) as f64;
                let ye = y + bh / 2.0 + 6.0;
                svg.push_str(&format!(
                    "<circle cx=\"{x0}\" cy=\"{ys}\" r=\"2.5\" fill=\"#d07020\"/><path d=\"M{x0} {ys} C{bend} {ys}, {bend} {ye}, {} {ye}\" fill=\"none\" stroke=\"#d07020\" marker-end=\"url(#o)\"/>\n",
                    xn + bw + 2.0
                ));
            }
        }
        svg.push_str(&format!(
            "<rect x=\"{xn}\" y=\"{y}\" width=\"{bw}\" height=\"{bh}\" rx=\"4\" fill=\"#fdf0e0\" stroke=\"#d07020\"/><text x=\"{}\" y=\"{}\">MLP {}</text>\n<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"#888\" marker-end=\"url(#a)\"/><text x=\"{xo}\" y=\"{}\">{}</text>\n",
            xn + 8.0,
            y + 17.0,
            esc(shape),
            xn + bw,
            y + bh / 2.0,
            xo - 6.0,
            y + bh / 2.0,
            y + 17.0,
            esc(name)
        ));
    }
    svg.push_str(&format!(
        "<text x=\"{xi}\" y=\"{}\" fill=\"#d07020\">orange: estimated vertical forces feed the slip networks (paper's Fig. 8)</text>\n</svg>\n",
        h - 10.0
    ));
    svg
}
