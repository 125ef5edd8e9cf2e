//! One table type rendered three ways: GitHub-flavoured Markdown, HTML and CSV (RFC 4180).

use serde::{Deserialize, Serialize};

/// Horizontal alignment of a column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Align {
    /// Text.
    Left,
    /// Numbers.
    Right,
    /// Centred.
    Center,
}

/// A row with the wrong number of cells.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("table row {row} has {cells} cells but the table has {columns} columns")]
pub struct TableError {
    /// Index of the row (0-based, headers not counted).
    pub row: usize,
    /// Cells in it.
    pub cells: usize,
    /// Columns of the table.
    pub columns: usize,
}

/// A table of text cells with a header row.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Table {
    headers: Vec<String>,
    align: Vec<Align>,
    rows: Vec<Vec<String>>,
}

impl Table {
    /// An empty table; the first column is left-aligned, the others right-aligned (labels,
    /// then numbers).
    pub fn new<S: Into<String>>(headers: impl IntoIterator<Item = S>) -> Self {
        let headers: Vec<String> = headers.into_iter().map(Into::into).collect();
        let align = (0..headers.len())
            .map(|i| if i == 0 { Align::Left } else { Align::Right })
            .collect();
        Table {
            headers,
            align,
            rows: Vec::new(),
        }
    }

    /// Sets the alignment of column `col` (ignored beyond the last column).
    pub fn with_align(mut self, col: usize, align: Align) -> Self {
        if let Some(a) = self.align.get_mut(col) {
            *a = align;
        }
        self
    }

    /// Appends a row; it must have one cell per column.
    pub fn push_row<S: Into<String>>(
        &mut self,
        cells: impl IntoIterator<Item = S>,
    ) -> Result<(), TableError> {
        let row: Vec<String> = cells.into_iter().map(Into::into).collect();
        if row.len() != self.headers.len() {
            return Err(TableError {
                row: self.rows.len(),
                cells: row.len(),
                columns: self.headers.len(),
            });
        }
        self.rows.push(row);
        Ok(())
    }

    /// The header cells.
    pub fn headers(&self) -> &[String] {
        &self.headers
    }

    /// The body rows.
    pub fn rows(&self) -> &[Vec<String>] {
        &self.rows
    }

    /// GitHub-flavoured Markdown; `|` in cells is escaped, newlines become spaces.
    pub fn to_markdown(&self) -> String {
        let cell = |s: &str| s.replace('|', "\\|").replace(['\n', '\r'], " ");
        let line = |cells: &[String]| {
            let inner: Vec<String> = cells.iter().map(|c| cell(c)).collect();
            format!("| {} |\n", inner.join(" | "))
        };
        let mut out = line(&self.headers);
        let rule: Vec<&str> = self
            .align
            .iter()
            .map(|a| match a {
                Align::Left => ":---",
                Align::Right => "---:",
                Align::Center => ":---:",
            })
            .collect();
        out.push_str(&format!("| {} |\n", rule.join(" | ")));
        for r in &self.rows {
            out.push_str(&line(r));
        }
        out
    }

    /// An HTML `<table>` with escaped cells.
    pub fn to_html(&self) -> String {
        let style = |a: Align| match a {
            Align::Left => "left",
            Align::Right => "right",
            Align::Center => "center",
        };
        let mut out = String::from("<table>\n<thead><tr>");
        for (h, a) in self.headers.iter().zip(&self.align) {
            out.push_str(&format!(
                "<th style=\"text-align:{}\">{}</th>",
                style(*a),
                super::escape::escape(h)
            ));
        }
        out.push_str("</tr></thead>\n<tbody>\n");
        for r in &self.rows {
            out.push_str("<tr>");
            for (c, a) in r.iter().zip(&self.align) {
                out.push_str(&format!(
                    "<td style=\"text-align:{}\">{}</td>",
                    style(*a),
                    super::escape::escape(c)
                ));
            }
            out.push_str("</tr>\n");
        }
        out.push_str("</tbody>\n</table>\n");
        out
    }

    /// CSV text (header line, then rows), quoted where needed.
    pub fn to_csv(&self) -> String {
        let mut w = csv::Writer::from_writer(Vec::new());
        // Writing to memory cannot fail; the rows are all the same length by construction.
        w.write_record(&self.headers).expect("in-memory CSV");
        for r in &self.rows {
            w.write_record(r).expect("in-memory CSV");
        }
        String::from_utf8(w.into_inner().expect("in-memory CSV"))
            .expect("CSV of UTF-8 cells is UTF-8")
    }
}

/// A number with `sig` significant digits for tables (`1.23e-5` style outside
/// `[1e-3, 1e6)`, `NaN` as `-`).
pub fn fmt_sig(v: f64, sig: usize) -> String {
    let sig = sig.max(1);
    if v.is_nan() {
        return "-".into();
    }
    if v == 0.0 || v.is_infinite() {
        return format!("{v}");
    }
    let a = v.abs();
    if !(1e-3..1e6).contains(&a) {
        return format!("{:.*e}", sig - 1, v);
    }
    let digits = a.log10().floor() as i64 + 1;
    let decimals = (sig as i64 - digits).max(0) as usize;
    format!("{v:.decimals$}")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table() -> Table {
        let mut t = Table::new(["estimator", "max error [%]", "note"]).with_align(2, Align::Left);
        t.push_row(["Fz RL", "9.8", "a|b"]).unwrap();
        t.push_row(["yaw <rate>", "4.1", "line1\nline2, \"quoted\""])
            .unwrap();
        t
    }

    #[test]
    fn markdown_has_a_rule_line_with_alignment_and_escaped_pipes() {
        let md = table().to_markdown();
        let lines: Vec<&str> = md.lines().collect();
        assert_eq!(lines.len(), 4);
        assert_eq!(lines[0], "| estimator | max error [%] | note |");
        assert_eq!(lines[1], "| :--- | ---: | :--- |");
        assert!(lines[2].contains("a\\|b"));
        assert!(lines[3].contains("line1 line2"));
        // Every line has the same number of unescaped separators.
        let seps = |l: &str| l.replace("\\|", "").matches('|').count();
        assert!(lines.iter().all(|l| seps(l) == 4));
    }

    #[test]
    fn html_escapes_cells() {
        let h = table().to_html();
        assert!(h.contains("<td style=\"text-align:left\">yaw &lt;rate&gt;</td>"));
        assert_eq!(h.matches("<tr>").count(), 3);
    }

    #[test]
    fn csv_round_trips_through_a_reader() {
        let csv_text = table().to_csv();
        let mut r = csv::Reader::from_reader(csv_text.as_bytes());
        assert_eq!(
            r.headers().unwrap(),
            vec!["estimator", "max error [%]", "note"]
        );
        let rows: Vec<csv::StringRecord> = r.records().map(|x| x.unwrap()).collect();
        assert_eq!(&rows[1][2], "line1\nline2, \"quoted\"");
    }

    #[test]
    fn rows_must_fit_the_columns() {
        let mut t = Table::new(["a", "b"]);
        assert_eq!(
            t.push_row(["1"]),
            Err(TableError {
                row: 0,
                cells: 1,
                columns: 2
            })
        );
    }

    #[test]
    fn numbers_get_significant_digits() {
        assert_eq!(fmt_sig(3.86123, 3), "3.86");
        assert_eq!(fmt_sig(1234.7, 3), "1235");
        assert_eq!(fmt_sig(0.012345, 3), "0.0123");
        assert_eq!(fmt_sig(-0.5, 2), "-0.50");
        assert_eq!(fmt_sig(1.5e-5, 2), "1.5e-5");
        assert_eq!(fmt_sig(f64::NAN, 3), "-");
        assert_eq!(fmt_sig(0.0, 3), "0");
    }
}
