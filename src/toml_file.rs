//! The TOML input files (vehicles, manoeuvres, training sets): reading one, and parsing it with
//! the line and column of a mistake. One error type serves every kind of file; each kind's own
//! error type wraps it beside its own checks of the values.

use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};

/// A TOML file that cannot be read or parsed.
#[derive(Debug, thiserror::Error)]
pub enum TomlFileError {
    /// The file cannot be read.
    #[error("cannot read {kind} file {path}: {source}")]
    Read {
        /// What the file holds ("vehicle", "manoeuvre", "training-set").
        kind: &'static str,
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// Malformed TOML, an unknown or missing key, a wrong type.
    #[error("{origin}:{line}:{column}: {message}")]
    Toml {
        /// The file (or what the text came from, e.g. `built-in`).
        origin: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What the TOML reader said.
        message: String,
    },
}

/// The text of the `kind` file at `path`.
pub fn read(kind: &'static str, path: &Path) -> Result<String, TomlFileError> {
    std::fs::read_to_string(path).map_err(|source| TomlFileError::Read {
        kind,
        path: path.to_path_buf(),
        source,
    })
}

/// `text` parsed as `T`; `origin` names the text in errors, which carry the line and column.
pub fn parse<T: DeserializeOwned>(text: &str, origin: &str) -> Result<T, TomlFileError> {
    toml::from_str(text).map_err(|e| {
        let (line, column) = line_col(text, e.span().map_or(0, |s| s.start));
        TomlFileError::Toml {
            origin: origin.to_owned(),
            line,
            column,
            message: e.message().trim().to_owned(),
        }
    })
}

/// 1-based line and column (in characters) of a byte offset.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_col_counts_from_one() {
        assert_eq!(line_col("ab\ncd", 0), (1, 1));
        assert_eq!(line_col("ab\ncd", 4), (2, 2));
        assert_eq!(line_col("ab\ncd", 99), (2, 3));
        assert_eq!(line_col("é\nx", 2), (1, 2));
    }

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Two {
        a: f64,
        b: String,
    }

    #[test]
    fn parse_errors_name_the_origin_line_and_column() {
        let e = parse::<Two>("a = 1.0\nb = \"x\"\nc = 2\n", "f.toml").unwrap_err();
        match &e {
            TomlFileError::Toml {
                origin,
                line,
                message,
                ..
            } => {
                assert_eq!(origin, "f.toml");
                assert_eq!(*line, 3);
                assert!(message.contains('c'), "{message}");
            }
            other => panic!("unexpected {other}"),
        }
        assert!(e.to_string().starts_with("f.toml:3:"), "{e}");
        let e = parse::<Two>("a = \"no\"\nb = \"x\"\n", "g.toml").unwrap_err();
        assert!(matches!(e, TomlFileError::Toml { line: 1, .. }), "{e}");
        assert_eq!(parse::<Two>("a = 2.5\nb = \"y\"", "h").unwrap().a, 2.5);
    }

    #[test]
    fn read_errors_name_the_kind_and_the_file() {
        let e = read("vehicle", Path::new("/no/such/file.toml")).unwrap_err();
        let text = e.to_string();
        assert!(
            text.contains("cannot read vehicle file /no/such/file.toml"),
            "{text}"
        );
    }
}
