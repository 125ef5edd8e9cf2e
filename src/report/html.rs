//! A self-contained HTML page: headings, paragraphs, tables and figures, with every image
//! embedded as a base64 `data:` URI (RFC 2397, base64 of RFC 4648 §4), so the one file opens
//! anywhere, offline, with nothing beside it.

use super::escape::escape;
use super::table::Table;
use crate::fsio;
use std::path::{Path, PathBuf};

/// An embedded image.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Image {
    /// PNG bytes.
    Png(Vec<u8>),
    /// SVG text.
    Svg(String),
}

impl Image {
    /// The image's `data:` URI.
    pub fn data_uri(&self) -> String {
        match self {
            Image::Png(b) => format!("data:image/png;base64,{}", base64(b)),
            Image::Svg(s) => format!("data:image/svg+xml;base64,{}", base64(s.as_bytes())),
        }
    }

    /// Reads a `.png` or `.svg` file.
    pub fn read(path: &Path) -> Result<Image, HtmlError> {
        let err = |source| HtmlError::Read {
            path: path.to_path_buf(),
            source,
        };
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("png") => Ok(Image::Png(std::fs::read(path).map_err(err)?)),
            Some("svg") => Ok(Image::Svg(std::fs::read_to_string(path).map_err(err)?)),
            _ => Err(HtmlError::UnknownImage {
                path: path.to_path_buf(),
            }),
        }
    }
}

/// A page that cannot be assembled or written.
#[derive(Debug, thiserror::Error)]
pub enum HtmlError {
    /// An image file that cannot be read.
    #[error("cannot read image {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// A file that is neither `.png` nor `.svg`.
    #[error("{path} is not a .png or .svg image")]
    UnknownImage {
        /// The file.
        path: PathBuf,
    },
    /// Writing the page failed.
    #[error(transparent)]
    Write(#[from] fsio::WriteError),
}

/// One piece of a page.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Block {
    /// `<h1>`..`<h6>` (levels outside 1..=6 are clamped).
    Heading {
        /// 1 for the page title, 2 for sections, ...
        level: u8,
        /// The text (escaped).
        text: String,
    },
    /// A paragraph of plain text (escaped).
    Paragraph(String),
    /// An embedded image with a caption (escaped).
    Figure {
        /// The image.
        image: Image,
        /// Caption under it; also the image's alt text.
        caption: String,
    },
    /// A table.
    Table(Table),
    /// Trusted HTML, inserted as is (for markup the other blocks cannot express).
    Raw(String),
}

/// A whole page.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Page {
    /// `<title>` text.
    pub title: String,
    /// The content, in order.
    pub blocks: Vec<Block>,
}

impl Page {
    /// An empty page.
    pub fn new(title: impl Into<String>) -> Self {
        Page {
            title: title.into(),
            blocks: Vec::new(),
        }
    }

    /// Appends a block.
    pub fn push(&mut self, block: Block) -> &mut Self {
        self.blocks.push(block);
        self
    }

    /// The page's HTML text.
    pub fn to_html(&self) -> String {
        let mut out = String::new();
        out.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
        out.push_str(&format!("<title>{}</title>\n", escape(&self.title)));
        out.push_str(STYLE);
        out.push_str("</head>\n<body>\n");
        for b in &self.blocks {
            match b {
                Block::Heading { level, text } => {
                    let l = (*level).clamp(1, 6);
                    out.push_str(&format!("<h{l}>{}</h{l}>\n", escape(text)));
                }
                Block::Paragraph(text) => out.push_str(&format!("<p>{}</p>\n", escape(text))),
                Block::Figure { image, caption } => {
                    let c = escape(caption);
                    out.push_str(&format!(
                        "<figure><img src=\"{}\" alt=\"{c}\"><figcaption>{c}</figcaption></figure>\n",
                        image.data_uri()
                    ));
                }
                Block::Table(t) => out.push_str(&t.to_html()),
                Block::Raw(html) => {
                    out.push_str(html);
                    out.push('\n');
                }
            }
        }
        out.push_str("</body>\n</html>\n");
        out
    }

    /// Writes the page atomically.
    pub fn write(&self, path: &Path) -> Result<(), HtmlError> {
        fsio::atomic_write_bytes(path, self.to_html().as_bytes())?;
        Ok(())
    }
}

const STYLE: &str = "<style>\n\
body{font-family:'DejaVu Sans',Arial,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222;line-height:1.45}\n\
table{border-collapse:collapse;margin:1em 0}th,td{border:1px solid #ccc;padding:.3em .6em}th{background:#f3f3f3}\n\
figure{margin:1.5em 0}figure img{max-width:100%;height:auto;border:1px solid #eee}figcaption{font-size:.9em;color:#555}\n\
</style>\n";

/// Standard base64 with padding (RFC 4648 §4).
pub fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(ALPHABET[((n >> (18 - 6 * k)) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A base64 decoder for the tests only, written independently of the encoder.
    fn decode(s: &str) -> Vec<u8> {
        let val = |c: u8| match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => panic!("bad base64 character {c}"),
        };
        let mut bits = 0u32;
        let mut nbits = 0;
        let mut out = Vec::new();
        for &c in s.as_bytes().iter().filter(|&&c| c != b'=') {
            bits = (bits << 6) | u32::from(val(c));
            nbits += 6;
            if nbits >= 8 {
                nbits -= 8;
                out.push((bits >> nbits) as u8);
                bits &= (1 << nbits) - 1;
            }
        }
        out
    }

    #[test]
    fn base64_matches_the_rfc_4648_test_vectors() {
        for (plain, coded) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(plain.as_bytes()), coded);
        }
    }

    #[test]
    fn base64_round_trips_every_byte_value_and_length() {
        let bytes: Vec<u8> = (0..=255u8).chain((0..=255u8).rev()).collect();
        for n in 0..bytes.len() {
            let enc = base64(&bytes[..n]);
            assert_eq!(enc.len() % 4, 0);
            assert_eq!(decode(&enc), &bytes[..n]);
        }
    }

    #[test]
    fn a_page_embeds_its_figures_and_escapes_text() {
        let mut page = Page::new("vestim <report>");
        let mut t = Table::new(["a", "b"]);
        t.push_row(["x", "1"]).unwrap();
        page.push(Block::Heading {
            level: 9,
            text: "Fz & slip".into(),
        })
        .push(Block::Paragraph("5 < 6".into()))
        .push(Block::Figure {
            image: Image::Png(vec![0x89, b'P', b'N', b'G']),
            caption: "Fig. 4 \"RL\"".into(),
        })
        .push(Block::Figure {
            image: Image::Svg("<svg></svg>".into()),
            caption: "svg".into(),
        })
        .push(Block::Table(t));
        let html = page.to_html();
        assert!(html.starts_with("<!DOCTYPE html>"));
        assert!(html.contains("<title>vestim &lt;report&gt;</title>"));
        assert!(html.contains("<h6>Fz &amp; slip</h6>"));
        assert!(html.contains("<p>5 &lt; 6</p>"));
        assert!(html.contains(&format!(
            "src=\"data:image/png;base64,{}\"",
            base64(&[0x89, b'P', b'N', b'G'])
        )));
        assert!(html.contains(&format!(
            "data:image/svg+xml;base64,{}",
            base64(b"<svg></svg>")
        )));
        assert!(html.contains("alt=\"Fig. 4 &quot;RL&quot;\""));
        assert_eq!(html.matches("<img ").count(), 2);
        assert!(html.contains("<table>"));
        // Nothing refers outside the file.
        assert!(!html.contains("src=\"http") && !html.contains("href="));
    }

    #[test]
    fn images_are_read_by_extension() {
        let dir = std::env::temp_dir().join(format!("vestim-html-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.svg");
        std::fs::write(&p, "<svg/>").unwrap();
        assert_eq!(Image::read(&p).unwrap(), Image::Svg("<svg/>".into()));
        assert!(matches!(
            Image::read(&dir.join("a.gif")),
            Err(HtmlError::UnknownImage { .. })
        ));
        assert!(matches!(
            Image::read(&dir.join("missing.png")),
            Err(HtmlError::Read { .. })
        ));
        let out = dir.join("page.html");
        Page::new("t").write(&out).unwrap();
        assert!(std::fs::read_to_string(&out)
            .unwrap()
            .contains("<title>t</title>"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
