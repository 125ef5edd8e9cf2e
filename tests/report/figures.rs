//! Figures and tables end to end: metrics into a table, a time-series plot and a scan plot
//! into a self-contained HTML page whose embedded images decode as what they claim to be.

use vestim::metrics::{self, Metrics};
use vestim::plot::{self, Figure, Format, Line, Scan, ScanPoint, TimeSeries};
use vestim::report::html::{Block, Image, Page};
use vestim::report::table::{fmt_sig, Table};

use crate::common;

/// Base64 decoder for the check (independent of the crate's encoder).
fn unbase64(s: &str) -> Vec<u8> {
    let alphabet = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut bits = 0u32;
    let mut n = 0;
    let mut out = Vec::new();
    for c in s.bytes().take_while(|&c| c != b'=') {
        let v = alphabet
            .iter()
            .position(|&a| a == c)
            .expect("base64 character") as u32;
        bits = (bits << 6) | v;
        n += 6;
        if n >= 8 {
            n -= 8;
            out.push((bits >> n) as u8);
            bits &= (1 << n) - 1;
        }
    }
    out
}

#[test]
fn a_report_page_embeds_decodable_figures_and_a_metrics_table() {
    let dir = common::scratch_dir("report-figures");
    let t: Vec<f64> = (0..1000).map(|i| i as f64 * 0.01).collect();
    let y: Vec<f64> = t.iter().map(|s| 3000.0 + 500.0 * (s * 1.1).sin()).collect();
    let e: Vec<f64> = y.iter().map(|v| v * 1.02).collect();
    let m = metrics::compute(&y, &e).unwrap();
    assert!((m.total_error_pct - 2.0).abs() < 1e-9);

    let ts = Figure::TimeSeries(TimeSeries {
        title: "Fz RL".into(),
        x_label: "t [s]".into(),
        y_label: "Fz RL [N]".into(),
        lines: vec![Line::new("simulator", &t, &y), Line::new("network", &t, &e)],
    });
    let scan = Figure::Scan(Scan {
        title: "scan".into(),
        y_label: "MSE [-]".into(),
        points: (1..=10)
            .map(|h| ScanPoint {
                hidden: h,
                train: vec![1.0 / h as f64, 1.2 / h as f64],
                validation: vec![1.5 / h as f64, 1.7 / h as f64],
            })
            .collect(),
        chosen: Some(6),
        paper: Some(19),
        log_y: true,
    });
    let [png, svg] = plot::write_png_and_svg(&ts, &dir.join("fz_rl")).unwrap();

    let mut table = Table::new(std::iter::once("estimator").chain(Metrics::COLUMNS));
    table
        .push_row(
            std::iter::once("Fz RL".to_string()).chain(m.values().iter().map(|v| fmt_sig(*v, 4))),
        )
        .unwrap();

    let mut page = Page::new("vestim report");
    page.push(Block::Heading {
        level: 1,
        text: "vestim".into(),
    })
    .push(Block::Figure {
        image: Image::read(&png).unwrap(),
        caption: "Fig. 4".into(),
    })
    .push(Block::Figure {
        image: Image::read(&svg).unwrap(),
        caption: "Fig. 4 (SVG)".into(),
    })
    .push(Block::Figure {
        image: Image::Png(plot::render(&scan, Format::Png, (640, 400)).unwrap()),
        caption: "scan".into(),
    })
    .push(Block::Table(table.clone()));
    let out = dir.join("report.html");
    page.write(&out).unwrap();
    let html = std::fs::read_to_string(&out).unwrap();

    let uris: Vec<&str> = html
        .split("src=\"data:")
        .skip(1)
        .map(|s| &s[..s.find('"').unwrap()])
        .collect();
    assert_eq!(uris.len(), 3);
    for uri in uris {
        let (mime, b64) = uri.split_once(";base64,").unwrap();
        let bytes = unbase64(b64);
        match mime {
            "image/png" => assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n"),
            "image/svg+xml" => assert!(String::from_utf8(bytes).unwrap().starts_with("<svg")),
            other => panic!("unexpected mime {other}"),
        }
    }
    assert!(html.contains("<th style=\"text-align:right\">total_error_pct</th>"));
    assert!(table.to_markdown().contains("| Fz RL | 1000 |"));
    std::fs::remove_dir_all(&dir).unwrap();
}
