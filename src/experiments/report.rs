//! The written report: one document model rendered twice, as `report.md` (figures linked as
//! files beside it) and as a self-contained `report.html` (every figure embedded as a `data:`
//! URI by [`crate::report::html`]), so the two always say the same thing.
//!
//! Nothing in a report depends on the clock or the machine's speed: the same inputs give the
//! same bytes (timings go to a separate file, see [`super::reproduce`]).

use crate::fsio::{self, WriteError};
use crate::report::html::{Block, HtmlError, Image, Page};
use crate::report::table::Table;
use std::path::{Path, PathBuf};

/// One piece of a report.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Item {
    /// A heading; level 1 is the title, 2 a section, 3 a subsection.
    Heading(u8, String),
    /// A paragraph of plain text.
    Paragraph(String),
    /// A bulleted list of plain-text items.
    List(Vec<String>),
    /// A table with a caption above it.
    Table {
        /// The caption (may be empty).
        caption: String,
        /// The table.
        table: Table,
    },
    /// A figure: a `.png` (with its `.svg` beside it) or an `.svg`, relative to the report's
    /// folder.
    Figure {
        /// The image file, relative to the report's folder.
        file: PathBuf,
        /// Caption under it.
        caption: String,
    },
}

/// A report: a title and its items, in order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Document {
    /// The title (also the first heading).
    pub title: String,
    /// The content.
    pub items: Vec<Item>,
}

/// A report that could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// `report.md` could not be written.
    #[error(transparent)]
    Write(#[from] WriteError),
    /// A figure could not be embedded, or `report.html` not written.
    #[error("report.html: {0}")]
    Html(#[from] HtmlError),
}

impl Document {
    /// An empty document.
    pub fn new(title: impl Into<String>) -> Self {
        Self {
            title: title.into(),
            items: Vec::new(),
        }
    }

    /// Appends an item.
    pub fn push(&mut self, item: Item) -> &mut Self {
        self.items.push(item);
        self
    }

    /// Appends a section heading (level 2).
    pub fn section(&mut self, text: impl Into<String>) -> &mut Self {
        self.push(Item::Heading(2, text.into()))
    }

    /// Appends a subsection heading (level 3).
    pub fn subsection(&mut self, text: impl Into<String>) -> &mut Self {
        self.push(Item::Heading(3, text.into()))
    }

    /// Appends a paragraph.
    pub fn paragraph(&mut self, text: impl Into<String>) -> &mut Self {
        self.push(Item::Paragraph(text.into()))
    }

    /// Appends a table.
    pub fn table(&mut self, caption: impl Into<String>, table: Table) -> &mut Self {
        self.push(Item::Table {
            caption: caption.into(),
            table,
        })
    }

    /// Appends a figure (`file` relative to the report's folder).
    pub fn figure(&mut self, file: impl Into<PathBuf>, caption: impl Into<String>) -> &mut Self {
        self.push(Item::Figure {
            file: file.into(),
            caption: caption.into(),
        })
    }

    /// The figures' files, in order.
    pub fn figures(&self) -> Vec<&Path> {
        self.items
            .iter()
            .filter_map(|i| match i {
                Item::Figure { file, .. } => Some(file.as_path()),
                _ => None,
            })
            .collect()
    }

    /// The Markdown text (GitHub-flavoured); figures link to their file (and a PNG's SVG sibling).
    pub fn to_markdown(&self) -> String {
        let mut out = format!("# {}\n", self.title);
        for item in &self.items {
            out.push('\n');
            match item {
                Item::Heading(level, text) => {
                    let l = usize::from((*level).clamp(1, 6));
                    out.push_str(&format!("{} {text}\n", "#".repeat(l)));
                }
                Item::Paragraph(text) => {
                    out.push_str(text);
                    out.push('\n');
                }
                Item::List(items) => {
                    for i in items {
                        out.push_str(&format!("- {i}\n"));
                    }
                }
                Item::Table { caption, table } => {
                    if !caption.is_empty() {
                        out.push_str(&format!("{caption}\n\n"));
                    }
                    out.push_str(&table.to_markdown());
                    if !out.ends_with('\n') {
                        out.push('\n');
                    }
                }
                Item::Figure { file, caption } => {
                    let f = slash(file);
                    out.push_str(&format!("![{caption}]({f})\n\n*{caption}*"));
                    if file.extension().is_some_and(|e| e == "png") {
                        let svg = slash(&file.with_extension("svg"));
                        out.push_str(&format!(" ([SVG]({svg}))"));
                    }
                    out.push('\n');
                }
            }
        }
        out
    }

    /// The HTML page, every figure read from `dir` and embedded.
    pub fn to_page(&self, dir: &Path) -> Result<Page, HtmlError> {
        let mut page = Page::new(self.title.clone());
        page.push(Block::Heading {
            level: 1,
            text: self.title.clone(),
        });
        for item in &self.items {
            match item {
                Item::Heading(level, text) => {
                    page.push(Block::Heading {
                        level: *level,
                        text: text.clone(),
                    });
                }
                Item::Paragraph(text) => {
                    page.push(Block::Paragraph(text.clone()));
                }
                Item::List(items) => {
                    let lis: String = items
                        .iter()
                        .map(|i| format!("<li>{}</li>", crate::report::escape::escape(i)))
                        .collect();
                    page.push(Block::Raw(format!("<ul>{lis}</ul>")));
                }
                Item::Table { caption, table } => {
                    if !caption.is_empty() {
                        page.push(Block::Paragraph(caption.clone()));
                    }
                    page.push(Block::Table(table.clone()));
                }
                Item::Figure { file, caption } => {
                    let image = Image::read(&dir.join(file))?;
                    page.push(Block::Figure {
                        image,
                        caption: caption.clone(),
                    });
                }
            }
        }
        Ok(page)
    }

    /// Writes `report.md` and `report.html` into `dir` (atomically) and returns their paths.
    pub fn write(&self, dir: &Path) -> Result<[PathBuf; 2], ReportError> {
        let md = dir.join("report.md");
        let html = dir.join("report.html");
        let page = self.to_page(dir)?;
        fsio::atomic_write_bytes(&md, self.to_markdown().as_bytes())?;
        page.write(&html)?;
        Ok([md, html])
    }
}

/// A relative path with `/` separators, for links.
fn slash(p: &Path) -> String {
    p.components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect::<Vec<_>>()
        .join("/")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("vestim-report-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(d.join("figures")).unwrap();
        d
    }

    fn doc() -> Document {
        let mut t = Table::new(["estimator", "paper", "vestim"]);
        t.push_row(["Fz RL <max>", "10 %", "4.2 %"]).unwrap();
        let mut d = Document::new("vestim & the paper");
        d.section("Results")
            .paragraph("Fz: max error 10 % in the paper.")
            .push(Item::List(vec!["one".into(), "<two>".into()]))
            .table("Table 1: side by side", t)
            .figure(
                "figures/fig4.png",
                "Fig. 4: Fz RL on the double lane change",
            );
        d
    }

    #[test]
    fn markdown_has_the_headings_table_and_figure_links() {
        let md = doc().to_markdown();
        assert!(md.starts_with("# vestim & the paper\n"));
        assert!(md.contains("\n## Results\n"));
        assert!(md.contains("| Fz RL <max> | 10 % | 4.2 % |"));
        assert!(md.contains("![Fig. 4: Fz RL on the double lane change](figures/fig4.png)"));
        assert!(md.contains("(figures/fig4.svg)"));
        assert!(md.contains("- <two>\n"));
    }

    #[test]
    fn html_embeds_every_figure_and_escapes_text() {
        let dir = scratch("html");
        let png = crate::plot::render(
            &crate::plot::Figure::Bars(crate::plot::Bars {
                title: "t".into(),
                y_label: "y".into(),
                groups: vec!["a".into()],
                series: vec![("s".into(), vec![1.0])],
            }),
            crate::plot::Format::Png,
            (200, 100),
        )
        .unwrap();
        std::fs::write(dir.join("figures/fig4.png"), &png).unwrap();
        let [md, html] = doc().write(&dir).unwrap();
        assert!(md.exists());
        let text = std::fs::read_to_string(html).unwrap();
        assert_eq!(text.matches("<img src=\"data:image/png;base64,").count(), 1);
        assert!(text.contains("&lt;two&gt;") && text.contains("vestim &amp; the paper"));
        assert!(
            !text.contains("figures/fig4"),
            "the page must not link to files"
        );
    }

    #[test]
    fn a_missing_figure_is_an_error_naming_the_file() {
        let dir = scratch("missing");
        let e = doc().write(&dir).unwrap_err().to_string();
        assert!(e.contains("fig4.png"), "{e}");
        assert!(!dir.join("report.md").exists(), "no half report");
    }
}
