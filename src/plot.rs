//! Figures as PNG and SVG: estimate against target over time (the paper's Figs. 4-7 and
//! 9-11), hidden-size scans, and grouped bar comparisons.
//!
//! Drawing uses plotters with its pure-Rust `ab_glyph` text renderer and the DejaVu Sans font
//! shipped in `assets/fonts` (embedded in the binary, registered once), so figures look the
//! same on every machine and need no system fonts. A figure is rendered to memory
//! ([`render`]) and written with [`crate::fsio::atomic_write_bytes`] ([`write()`]), so a file
//! on disk is always complete.
//!
//! Series values may contain NaN: a NaN `y` breaks the line (a gap, e.g. the lateral-force
//! estimate outside turns); infinities and NaN `x` are refused.

use crate::fsio;
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// DejaVu Sans (Bitstream Vera licence, see `assets/fonts/DejaVuSans-LICENSE.txt`).
static FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");

/// The font family every text element uses.
const FAMILY: &str = "sans-serif";

/// Default figure size in pixels (SVG user units).
pub const DEFAULT_SIZE: (u32, u32) = (1000, 560);

/// Line colours: the target first (black), then the estimates.
pub const PALETTE: [RGBColor; 7] = [
    RGBColor(0, 0, 0),
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// Output format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// 8-bit RGB PNG.
    Png,
    /// SVG 1.1 text.
    Svg,
}

impl Format {
    /// The format a path's extension names (`.png`, `.svg`, any case).
    pub fn from_path(path: &Path) -> Result<Format, PlotError> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("png") => Ok(Format::Png),
            Some("svg") => Ok(Format::Svg),
            _ => Err(PlotError::UnknownFormat {
                path: path.to_path_buf(),
            }),
        }
    }

    /// The file extension, without the dot.
    pub fn extension(self) -> &'static str {
        match self {
            Format::Png => "png",
            Format::Svg => "svg",
        }
    }
}

/// A figure that cannot be drawn or written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// Nothing to draw.
    #[error("figure \"{title}\" has no data to draw")]
    Empty {
        /// The figure's title.
        title: String,
    },
    /// A series whose x and y differ in length.
    #[error("series \"{series}\" has {x} x values but {y} y values")]
    LengthMismatch {
        /// Its label.
        series: String,
        /// x values.
        x: usize,
        /// y values.
        y: usize,
    },
    /// An infinite value, or a NaN where no gap is allowed.
    #[error("series \"{series}\" has {value} at index {index}; only finite values (and NaN y for gaps in lines) can be plotted")]
    NonFinite {
        /// Its label.
        series: String,
        /// Index of the value.
        index: usize,
        /// The value.
        value: f64,
    },
    /// A file name without `.png` or `.svg`.
    #[error("cannot tell the image format of {path}; name it .png or .svg")]
    UnknownFormat {
        /// The path.
        path: PathBuf,
    },
    /// The embedded font could not be loaded.
    #[error("the embedded DejaVu Sans font could not be registered with plotters")]
    Font,
    /// plotters failed while drawing.
    #[error("drawing \"{title}\" failed: {message}")]
    Draw {
        /// The figure's title.
        title: String,
        /// What plotters said.
        message: String,
    },
    /// PNG encoding failed.
    #[error("encoding a PNG failed: {0}")]
    Encode(String),
    /// Writing the file failed.
    #[error(transparent)]
    Write(#[from] fsio::WriteError),
}

/// One line of a time-series plot.
#[derive(Debug, Clone, PartialEq)]
pub struct Line<'a> {
    /// Legend text.
    pub label: String,
    /// x values (time \[s\]).
    pub x: &'a [f64],
    /// y values; NaN leaves a gap.
    pub y: &'a [f64],
}

impl<'a> Line<'a> {
    /// A line from its label and data.
    pub fn new(label: impl Into<String>, x: &'a [f64], y: &'a [f64]) -> Self {
        Line {
            label: label.into(),
            x,
            y,
        }
    }
}

/// Target against estimate(s) over time: the first line is the target (black, thicker), the
/// others are estimates, baselines or inputs in [`PALETTE`] order.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeSeries<'a> {
    /// Caption.
    pub title: String,
    /// x axis label with unit, e.g. `t [s]`.
    pub x_label: String,
    /// y axis label with unit, e.g. `Fz RL [N]`.
    pub y_label: String,
    /// The lines, target first.
    pub lines: Vec<Line<'a>>,
}

/// Errors of all restarts at one hidden size.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanPoint {
    /// Hidden-layer size.
    pub hidden: usize,
    /// Training error of each restart.
    pub train: Vec<f64>,
    /// Validation error of each restart.
    pub validation: Vec<f64>,
}

/// Training and validation error against hidden size: median line and min-max band over
/// restarts, vertical markers at the chosen size and at the paper's.
#[derive(Debug, Clone, PartialEq)]
pub struct Scan {
    /// Caption.
    pub title: String,
    /// y axis label with unit, e.g. `validation MSE [-]`.
    pub y_label: String,
    /// One point per hidden size (any order).
    pub points: Vec<ScanPoint>,
    /// The size vestim chose, if any.
    pub chosen: Option<usize>,
    /// The size the paper chose, if any.
    pub paper: Option<usize>,
    /// Logarithmic y axis (falls back to linear if any error is <= 0).
    pub log_y: bool,
}

/// Grouped bars: one group per category (e.g. estimator), one bar per series (e.g. network
/// and baseline). NaN values leave their bar out.
#[derive(Debug, Clone, PartialEq)]
pub struct Bars {
    /// Caption.
    pub title: String,
    /// y axis label with unit, e.g. `total error [%]`.
    pub y_label: String,
    /// Category names, along x.
    pub groups: Vec<String>,
    /// `(legend text, one value per group)`.
    pub series: Vec<(String, Vec<f64>)>,
}

/// Any figure.
#[derive(Debug, Clone, PartialEq)]
pub enum Figure<'a> {
    /// [`TimeSeries`].
    TimeSeries(TimeSeries<'a>),
    /// [`Scan`].
    Scan(Scan),
    /// [`Bars`].
    Bars(Bars),
}

impl Figure<'_> {
    /// The figure's caption.
    pub fn title(&self) -> &str {
        match self {
            Figure::TimeSeries(f) => &f.title,
            Figure::Scan(f) => &f.title,
            Figure::Bars(f) => &f.title,
        }
    }
}

/// Registers the embedded font with plotters, once per process.
fn ensure_font() -> Result<(), PlotError> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE
        .get_or_init(|| plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok());
    if ok {
        Ok(())
    } else {
        Err(PlotError::Font)
    }
}

/// Renders `figure` at `size` (pixels) into the bytes of a PNG or SVG file.
pub fn render(figure: &Figure, format: Format, size: (u32, u32)) -> Result<Vec<u8>, PlotError> {
    ensure_font()?;
    validate(figure)?;
    match format {
        Format::Png => {
            let (w, h) = size;
            let mut rgb = vec![255u8; w as usize * h as usize * 3];
            {
                let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
                draw(&root, figure)?;
                root.present().map_err(|e| draw_error(figure, e))?;
            }
            encode_png(&rgb, w, h)
        }
        Format::Svg => {
            let mut text = String::new();
            {
                let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
                draw(&root, figure)?;
                root.present().map_err(|e| draw_error(figure, e))?;
            }
            Ok(text.into_bytes())
        }
    }
}

/// Renders `figure` at [`DEFAULT_SIZE`] and writes it atomically to `path`, in the format its
/// extension names.
pub fn write(figure: &Figure, path: &Path) -> Result<(), PlotError> {
    let bytes = render(figure, Format::from_path(path)?, DEFAULT_SIZE)?;
    fsio::atomic_write_bytes(path, &bytes)?;
    Ok(())
}

/// Writes `figure` as `<stem>.png` and `<stem>.svg`; returns both paths.
pub fn write_png_and_svg(figure: &Figure, stem: &Path) -> Result<[PathBuf; 2], PlotError> {
    let paths = [Format::Png, Format::Svg].map(|f| {
        let mut name = stem.as_os_str().to_os_string();
        name.push(".");
        name.push(f.extension());
        PathBuf::from(name)
    });
    for p in &paths {
        write(figure, p)?;
    }
    Ok(paths)
}

fn encode_png(rgb: &[u8], w: u32, h: u32) -> Result<Vec<u8>, PlotError> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Default);
        let mut writer = enc
            .write_header()
            .map_err(|e| PlotError::Encode(e.to_string()))?;
        writer
            .write_image_data(rgb)
            .map_err(|e| PlotError::Encode(e.to_string()))?;
        writer
            .finish()
            .map_err(|e| PlotError::Encode(e.to_string()))?;
    }
    Ok(out)
}

fn draw_error<E: std::error::Error + Send + Sync>(
    figure: &Figure,
    e: DrawingAreaErrorKind<E>,
) -> PlotError {
    PlotError::Draw {
        title: figure.title().to_string(),
        message: e.to_string(),
    }
}

fn validate(figure: &Figure) -> Result<(), PlotError> {
    let empty = || PlotError::Empty {
        title: figure.title().to_string(),
    };
    let finite = |series: &str, values: &[f64], nan_ok: bool| match values
        .iter()
        .enumerate()
        .find(|(_, v)| v.is_infinite() || (!nan_ok && v.is_nan()))
    {
        Some((index, &value)) => Err(PlotError::NonFinite {
            series: series.to_string(),
            index,
            value,
        }),
        None => Ok(()),
    };
    match figure {
        Figure::TimeSeries(f) => {
            for l in &f.lines {
                if l.x.len() != l.y.len() {
                    return Err(PlotError::LengthMismatch {
                        series: l.label.clone(),
                        x: l.x.len(),
                        y: l.y.len(),
                    });
                }
                finite(&l.label, l.x, false)?;
                finite(&l.label, l.y, true)?;
            }
            if !f.lines.iter().any(|l| l.y.iter().any(|v| v.is_finite())) {
                return Err(empty());
            }
        }
        Figure::Scan(f) => {
            for p in &f.points {
                finite(&format!("train H={}", p.hidden), &p.train, false)?;
                finite(&format!("validation H={}", p.hidden), &p.validation, false)?;
            }
            if !f
                .points
                .iter()
                .any(|p| !p.train.is_empty() || !p.validation.is_empty())
            {
                return Err(empty());
            }
        }
        Figure::Bars(f) => {
            for (label, values) in &f.series {
                if values.len() != f.groups.len() {
                    return Err(PlotError::LengthMismatch {
                        series: label.clone(),
                        x: f.groups.len(),
                        y: values.len(),
                    });
                }
                finite(label, values, true)?;
            }
            if !f
                .series
                .iter()
                .any(|(_, v)| v.iter().any(|x| x.is_finite()))
            {
                return Err(empty());
            }
        }
    }
    Ok(())
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    figure: &Figure,
) -> Result<(), PlotError> {
    let e = |err| draw_error(figure, err);
    root.fill(&WHITE).map_err(e)?;
    match figure {
        Figure::TimeSeries(f) => draw_time_series(root, f).map_err(e),
        Figure::Scan(f) => draw_scan(root, f).map_err(e),
        Figure::Bars(f) => draw_bars(root, f).map_err(e),
    }
}

type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// `(lo, hi)` of the finite values, widened a little (and made non-empty).
fn padded_bounds(values: impl Iterator<Item = f64>, pad: f64) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span > 0.0 {
        (lo - pad * span, hi + pad * span)
    } else {
        let d = if lo != 0.0 { 0.1 * lo.abs() } else { 1.0 };
        (lo - d, hi + d)
    }
}

/// Splits a line into runs of finite `y` (NaN marks a gap).
fn segments<'a>(x: &'a [f64], y: &'a [f64]) -> impl Iterator<Item = Vec<(f64, f64)>> + 'a {
    let mut i = 0;
    std::iter::from_fn(move || {
        while i < y.len() && y[i].is_nan() {
            i += 1;
        }
        if i >= y.len() {
            return None;
        }
        let start = i;
        while i < y.len() && !y[i].is_nan() {
            i += 1;
        }
        Some((start..i).map(|k| (x[k], y[k])).collect())
    })
}

/// An axis tick: at most 6 decimals without trailing zeros (`3800`, `0.25`), scientific
/// notation for tiny and huge values (`1e-5`).
fn tick(v: &f64) -> String {
    let a = v.abs();
    let trim = |s: String| {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    };
    if a < 1e-12 {
        "0".into()
    } else if (1e-3..1e7).contains(&a) {
        trim(format!("{v:.6}"))
    } else {
        let s = format!("{v:.3e}");
        match s.split_once('e') {
            Some((m, e)) => format!("{}e{e}", trim(m.to_string())),
            None => s,
        }
    }
}

fn color(k: usize) -> RGBColor {
    PALETTE[k % PALETTE.len()]
}

fn draw_time_series<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    f: &TimeSeries,
) -> DrawResult<DB> {
    let (x0, x1) = padded_bounds(f.lines.iter().flat_map(|l| l.x.iter().copied()), 0.0);
    let (y0, y1) = padded_bounds(f.lines.iter().flat_map(|l| l.y.iter().copied()), 0.05);
    let mut chart = ChartBuilder::on(root)
        .caption(&f.title, (FAMILY, 22))
        .margin(12)
        .x_label_area_size(46)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc(&f.x_label)
        .y_desc(&f.y_label)
        .label_style((FAMILY, 14))
        .axis_desc_style((FAMILY, 16))
        .light_line_style(RGBColor(240, 240, 240))
        .max_light_lines(4)
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .draw()?;
    for (k, line) in f.lines.iter().enumerate() {
        let style = color(k).stroke_width(if k == 0 { 3 } else { 2 });
        let mut labelled = false;
        for seg in segments(line.x, line.y) {
            let anno = chart.draw_series(LineSeries::new(seg, style))?;
            if !labelled {
                anno.label(line.label.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
                labelled = true;
            }
        }
    }
    chart
        .configure_series_labels()
        .label_font((FAMILY, 14))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;
    Ok(())
}

/// Median, min and max of a non-empty set.
fn summary(values: &[f64]) -> Option<(f64, f64, f64)> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    let median = if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    };
    Some((median, v[0], v[v.len() - 1]))
}

fn draw_scan<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, f: &Scan) -> DrawResult<DB> {
    let mut points: Vec<&ScanPoint> = f.points.iter().collect();
    points.sort_by_key(|p| p.hidden);
    let hs = points
        .iter()
        .map(|p| p.hidden as f64)
        .chain(f.chosen.map(|h| h as f64))
        .chain(f.paper.map(|h| h as f64));
    let (x0, x1) = padded_bounds(hs, 0.03);
    let all = || {
        points
            .iter()
            .flat_map(|p| p.train.iter().chain(&p.validation).copied())
    };
    if f.log_y && all().all(|v| v > 0.0) {
        let lo = all().fold(f64::INFINITY, f64::min);
        let hi = all().fold(0.0, f64::max);
        let (lo, hi) = if hi > lo {
            (lo / 1.5, hi * 1.5)
        } else {
            (lo / 2.0, hi * 2.0)
        };
        scan_chart(root, f, &points, x0..x1, (lo..hi).log_scale(), (lo, hi))
    } else {
        let (lo, hi) = padded_bounds(all(), 0.05);
        scan_chart(root, f, &points, x0..x1, lo..hi, (lo, hi))
    }
}

fn scan_chart<DB: DrawingBackend, Y>(
    root: &DrawingArea<DB, Shift>,
    f: &Scan,
    points: &[&ScanPoint],
    x: std::ops::Range<f64>,
    y: Y,
    (lo, hi): (f64, f64),
) -> DrawResult<DB>
where
    Y: AsRangedCoord<Value = f64>,
    Y::CoordDescType: ValueFormatter<f64>,
{
    let mut chart = ChartBuilder::on(root)
        .caption(&f.title, (FAMILY, 22))
        .margin(12)
        .x_label_area_size(46)
        .y_label_area_size(80)
        .build_cartesian_2d(x, y)?;
    chart
        .configure_mesh()
        .x_desc("hidden neurons H")
        .y_labels(8)
        .y_desc(&f.y_label)
        .label_style((FAMILY, 14))
        .axis_desc_style((FAMILY, 16))
        .light_line_style(RGBColor(240, 240, 240))
        .max_light_lines(4)
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .draw()?;
    type Pick = fn(&ScanPoint) -> &[f64];
    let sets: [(&str, RGBColor, Pick); 2] = [
        ("training", PALETTE[1], |p| &p.train),
        ("validation", PALETTE[2], |p| &p.validation),
    ];
    for (name, c, get) in sets {
        let stats: Vec<(f64, (f64, f64, f64))> = points
            .iter()
            .filter_map(|p| summary(get(p)).map(|s| (p.hidden as f64, s)))
            .collect();
        if stats.is_empty() {
            continue;
        }
        let mut band: Vec<(f64, f64)> = stats.iter().map(|(h, (_, _, max))| (*h, *max)).collect();
        band.extend(stats.iter().rev().map(|(h, (_, min, _))| (*h, *min)));
        chart.draw_series(std::iter::once(Polygon::new(band, c.mix(0.18).filled())))?;
        let median: Vec<(f64, f64)> = stats.iter().map(|(h, (m, _, _))| (*h, *m)).collect();
        chart
            .draw_series(LineSeries::new(median.clone(), c.stroke_width(2)))?
            .label(format!("{name} (median, min-max band)"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(2)));
        chart.draw_series(median.into_iter().map(|p| Circle::new(p, 3, c.filled())))?;
    }
    let markers = [
        ("chosen", f.chosen, RGBColor(0, 0, 0), 2),
        ("paper", f.paper, RGBColor(120, 120, 120), 4),
    ];
    for (name, h, c, width) in markers {
        if let Some(h) = h {
            let style = c.mix(0.7).stroke_width(width);
            chart
                .draw_series(LineSeries::new(vec![(h as f64, lo), (h as f64, hi)], style))?
                .label(format!("{name}: H = {h}"))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
        }
    }
    chart
        .configure_series_labels()
        .label_font((FAMILY, 14))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;
    Ok(())
}

fn draw_bars<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, f: &Bars) -> DrawResult<DB> {
    let groups = f.groups.len();
    let (lo, hi) = padded_bounds(
        f.series
            .iter()
            .flat_map(|(_, v)| v.iter().copied())
            .chain([0.0]),
        0.08,
    );
    let lo = if f
        .series
        .iter()
        .all(|(_, v)| v.iter().all(|x| x.is_nan() || *x >= 0.0))
    {
        0.0
    } else {
        lo
    };
    // Headroom above the tallest bar for the legend (about 24 px per series on a 400 px plot),
    // so that it never hides a bar.
    let legend_share = (0.07 * f.series.len() as f64).min(0.5);
    let hi = lo + (hi - lo) / (1.0 - legend_share);
    let mut chart = ChartBuilder::on(root)
        .caption(&f.title, (FAMILY, 22))
        .margin(12)
        .x_label_area_size(46)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..groups as f64, lo..hi)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .y_desc(&f.y_label)
        .label_style((FAMILY, 14))
        .axis_desc_style((FAMILY, 16))
        .light_line_style(RGBColor(240, 240, 240))
        .max_light_lines(4)
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .draw()?;
    let ns = f.series.len().max(1) as f64;
    let width = 0.8 / ns;
    for (k, (label, values)) in f.series.iter().enumerate() {
        let c = color(k + 1);
        let bars = values
            .iter()
            .enumerate()
            .filter(|(_, v)| v.is_finite())
            .map(|(g, &v)| {
                let x = g as f64 + 0.1 + k as f64 * width;
                Rectangle::new([(x, 0.0), (x + width * 0.92, v)], c.filled())
            });
        chart
            .draw_series(bars)?
            .label(label.as_str())
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 16, y + 5)], c.filled()));
    }
    // Zero line and group names under the axis, centred on each group.
    chart.draw_series(LineSeries::new(
        vec![(0.0, 0.0), (groups as f64, 0.0)],
        BLACK.stroke_width(1),
    ))?;
    let style = TextStyle::from((FAMILY, 15).into_font()).pos(Pos::new(HPos::Center, VPos::Top));
    for (g, name) in f.groups.iter().enumerate() {
        let (px, py) = chart.backend_coord(&(g as f64 + 0.5, lo));
        root.draw(&Text::new(name.as_str(), (px, py + 8), style.clone()))?;
    }
    chart
        .configure_series_labels()
        .label_font((FAMILY, 14))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let t: Vec<f64> = (0..600).map(|i| i as f64 * 0.01).collect();
        let y: Vec<f64> = t.iter().map(|s| 3000.0 + 800.0 * (1.3 * s).sin()).collect();
        let e: Vec<f64> = t
            .iter()
            .map(|s| 3000.0 + 760.0 * (1.3 * s + 0.05).sin())
            .collect();
        (t, y, e)
    }

    fn time_series<'a>(t: &'a [f64], y: &'a [f64], e: &'a [f64]) -> Figure<'a> {
        Figure::TimeSeries(TimeSeries {
            title: "Fz RL, double lane change".into(),
            x_label: "t [s]".into(),
            y_label: "Fz RL [N]".into(),
            lines: vec![Line::new("simulator", t, y), Line::new("network", t, e)],
        })
    }

    /// Decodes a PNG and returns (width, height, RGB pixels).
    fn decode(bytes: &[u8]) -> (u32, u32, Vec<u8>) {
        let dec = png::Decoder::new(bytes);
        let mut reader = dec.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!(info.color_type, png::ColorType::Rgb);
        buf.truncate(info.buffer_size());
        (info.width, info.height, buf)
    }

    fn count_colour(rgb: &[u8], c: RGBColor) -> usize {
        rgb.chunks(3)
            .filter(|p| p[0] == c.0 && p[1] == c.1 && p[2] == c.2)
            .count()
    }

    #[test]
    fn a_time_series_png_is_valid_and_shows_both_lines() {
        let (t, y, e) = sample();
        let png = render(&time_series(&t, &y, &e), Format::Png, (800, 450)).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        assert!(png.len() > 5_000, "{} bytes", png.len());
        let (w, h, rgb) = decode(&png);
        assert_eq!((w, h), (800, 450));
        // The estimate's exact colour appears along a line, not in a few stray pixels.
        assert!(count_colour(&rgb, PALETTE[1]) > 500);
        let background = rgb.chunks(3).filter(|p| p == &[255, 255, 255]).count();
        assert!(background < (w * h) as usize, "not all background");
        // Text was drawn (dark pixels beyond the black target line alone).
        assert!(count_colour(&rgb, PALETTE[0]) > 1_000);
    }

    #[test]
    fn a_time_series_svg_has_the_series_paths_and_labels() {
        let (t, y, e) = sample();
        let svg =
            String::from_utf8(render(&time_series(&t, &y, &e), Format::Svg, DEFAULT_SIZE).unwrap())
                .unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert_eq!(svg.matches("<svg").count(), svg.matches("</svg>").count());
        assert!(svg.contains("<polyline"));
        assert!(svg.contains(&format!(
            "stroke=\"#{:02X}{:02X}{:02X}\"",
            PALETTE[1].0, PALETTE[1].1, PALETTE[1].2
        )));
        for text in ["Fz RL [N]", "t [s]", "network", "simulator"] {
            assert!(svg.contains(text), "{text} missing");
        }
    }

    #[test]
    fn nan_leaves_a_gap_and_infinity_is_refused() {
        let (t, y, mut e) = sample();
        for v in &mut e[200..300] {
            *v = f64::NAN;
        }
        let fig = time_series(&t, &y, &e);
        let svg = String::from_utf8(render(&fig, Format::Svg, DEFAULT_SIZE).unwrap()).unwrap();
        // Target: one polyline; estimate: two pieces; the legend adds a short path each.
        let c = format!(
            "stroke=\"#{:02X}{:02X}{:02X}\"",
            PALETTE[1].0, PALETTE[1].1, PALETTE[1].2
        );
        assert!(svg.matches(&c).count() >= 3);
        e[5] = f64::INFINITY;
        let err = render(&time_series(&t, &y, &e), Format::Png, DEFAULT_SIZE).unwrap_err();
        assert!(
            matches!(err, PlotError::NonFinite { index: 5, .. }),
            "{err}"
        );
        let short = Figure::TimeSeries(TimeSeries {
            title: "x".into(),
            x_label: "t [s]".into(),
            y_label: "y".into(),
            lines: vec![Line::new("bad", &t[..3], &y[..2])],
        });
        assert!(matches!(
            render(&short, Format::Svg, DEFAULT_SIZE),
            Err(PlotError::LengthMismatch { .. })
        ));
    }

    fn scan(log_y: bool) -> Figure<'static> {
        let points = (1..=30)
            .map(|h| {
                let base = 1.0 / h as f64 + 0.01;
                ScanPoint {
                    hidden: h,
                    train: (0..5).map(|r| base * (0.9 + 0.05 * r as f64)).collect(),
                    validation: (0..5)
                        .map(|r| base * (1.1 + 0.05 * r as f64) + 0.0005 * h as f64)
                        .collect(),
                }
            })
            .collect();
        Figure::Scan(Scan {
            title: "Fz hidden-size scan".into(),
            y_label: "MSE [-]".into(),
            points,
            chosen: Some(17),
            paper: Some(19),
            log_y,
        })
    }

    #[test]
    fn scan_plots_render_in_both_scales_and_formats() {
        for log_y in [false, true] {
            let fig = scan(log_y);
            let png = render(&fig, Format::Png, DEFAULT_SIZE).unwrap();
            let (_, _, rgb) = decode(&png);
            assert!(
                count_colour(&rgb, PALETTE[1]) > 200,
                "training median drawn"
            );
            assert!(
                count_colour(&rgb, PALETTE[2]) > 200,
                "validation median drawn"
            );
            let svg = String::from_utf8(render(&fig, Format::Svg, DEFAULT_SIZE).unwrap()).unwrap();
            assert!(svg.contains("chosen: H = 17") && svg.contains("paper: H = 19"));
            assert!(svg.contains("<polygon"), "min-max band");
        }
    }

    #[test]
    fn bars_render_with_group_names() {
        let fig = Figure::Bars(Bars {
            title: "total error on the double lane change".into(),
            y_label: "total error [%]".into(),
            groups: vec!["Fz FL".into(), "Fz RL".into(), "yaw rate".into()],
            series: vec![
                ("network".into(), vec![2.0, 3.5, 4.0]),
                ("eq. 1/4 baseline".into(), vec![5.0, 6.0, f64::NAN]),
            ],
        });
        let svg = String::from_utf8(render(&fig, Format::Svg, DEFAULT_SIZE).unwrap()).unwrap();
        for g in ["Fz FL", "Fz RL", "yaw rate", "network", "eq. 1/4 baseline"] {
            assert!(svg.contains(g), "{g} missing");
        }
        assert!(svg.matches("<rect").count() >= 5);
        let (_, _, rgb) = decode(&render(&fig, Format::Png, DEFAULT_SIZE).unwrap());
        assert!(count_colour(&rgb, PALETTE[2]) > 1_000, "filled bars");
    }

    #[test]
    fn files_are_written_atomically_in_the_named_format() {
        let dir = std::env::temp_dir().join(format!("vestim-plot-{}", std::process::id()));
        let (t, y, e) = sample();
        let fig = time_series(&t, &y, &e);
        let [png, svg] = write_png_and_svg(&fig, &dir.join("fz_rl")).unwrap();
        assert_eq!(&std::fs::read(&png).unwrap()[..4], b"\x89PNG");
        assert!(std::fs::read_to_string(&svg).unwrap().starts_with("<svg"));
        assert!(matches!(
            write(&fig, &dir.join("fz.jpg")),
            Err(PlotError::UnknownFormat { .. })
        ));
        let leftovers: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
            .collect();
        assert!(leftovers.is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn ticks_are_short() {
        assert_eq!(tick(&3800.0), "3800");
        assert_eq!(tick(&0.30000000000000004), "0.3");
        assert_eq!(tick(&-2.5), "-2.5");
        assert_eq!(tick(&1e-5), "1e-5");
        assert_eq!(tick(&1.5e-12), "1.5e-12");
        assert_eq!(tick(&0.0), "0");
    }

    #[test]
    fn empty_figures_are_refused() {
        let fig = Figure::TimeSeries(TimeSeries {
            title: "nothing".into(),
            x_label: "".into(),
            y_label: "".into(),
            lines: vec![],
        });
        assert_eq!(
            render(&fig, Format::Png, DEFAULT_SIZE)
                .unwrap_err()
                .to_string(),
            "figure \"nothing\" has no data to draw"
        );
    }
}
