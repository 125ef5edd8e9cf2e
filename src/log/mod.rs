//! Logged time series: named channels with units in a column-major table, read and written
//! as CSV.
//!
//! The CSV format is one header line whose columns are `name [unit]` (e.g. `t [s],ax [m/s^2]`)
//! followed by plain decimal numbers, one row per sample; any spreadsheet or
//! `pandas.read_csv` reads it. The channel names and units vestim uses are catalogued in
//! [`channels`].
//!
//! ```
//! use vestim::log::{channels, ChannelInfo, Log};
//! let mut log = Log::new(vec![
//!     ChannelInfo::new(channels::T, "s", "time"),
//!     ChannelInfo::new(channels::AX, "m/s^2", "longitudinal acceleration"),
//! ]);
//! log.push_row(&[0.0, 0.5]);
//! log.push_row(&[0.01, 0.6]);
//! assert_eq!(log.column(channels::AX).unwrap(), &[0.5, 0.6]);
//! ```

pub mod channels;
pub mod map;
pub mod mdf;
pub mod read;
pub mod units;

pub use map::ChannelMap;
pub use read::{read_any, read_any_report, read_table_report, ReadReport};

use crate::fsio::{self, WriteError};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Name, unit and meaning of one logged channel.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct ChannelInfo {
    /// snake_case name, e.g. `fz_rl` (see [`channels`]).
    pub name: String,
    /// SI unit as written in the CSV header, e.g. `m/s^2`; `-` for dimensionless.
    pub unit: String,
    /// One-line description (empty when read from a CSV with an unknown channel).
    pub description: String,
}

impl ChannelInfo {
    /// A channel description.
    pub fn new(name: &str, unit: &str, description: &str) -> Self {
        ChannelInfo {
            name: name.to_owned(),
            unit: unit.to_owned(),
            description: description.to_owned(),
        }
    }

    /// The CSV header cell: `name [unit]`.
    pub fn header(&self) -> String {
        format!("{} [{}]", self.name, self.unit)
    }
}

/// What went wrong with a log: a missing channel, a malformed CSV, a file that cannot be
/// read or written.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// A channel name that the log does not have.
    #[error("no channel named `{name}` in the log. Available channels: {}", available.join(", "))]
    UnknownChannel {
        /// The requested name.
        name: String,
        /// The names the log does have.
        available: Vec<String>,
    },
    /// Two channels with the same name.
    #[error("channel `{name}` appears twice (columns {first} and {second}); channel names must be unique")]
    DuplicateChannel {
        /// The repeated name.
        name: String,
        /// 1-based column of the first occurrence.
        first: usize,
        /// 1-based column of the second occurrence.
        second: usize,
    },
    /// Columns of different lengths passed to [`Log::from_columns`].
    #[error("column `{name}` has {found} samples but the log has {expected}; all columns must have the same length")]
    ColumnLength {
        /// The offending channel.
        name: String,
        /// The length of the first column.
        expected: usize,
        /// This column's length.
        found: usize,
    },
    /// The number of channel descriptions and data columns differ.
    #[error("{channels} channel descriptions but {columns} data columns")]
    ColumnCount {
        /// Channel descriptions given.
        channels: usize,
        /// Data columns given.
        columns: usize,
    },
    /// A NaN or infinite value that is about to be written.
    #[error("channel `{channel}` sample {sample} is {value}; logs hold finite numbers only")]
    NonFinite {
        /// The channel.
        channel: String,
        /// 0-based sample (row) index.
        sample: usize,
        /// The value.
        value: f64,
    },
    /// A file that cannot be opened or read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// What the operating system or the CSV reader said.
        #[source]
        source: std::io::Error,
    },
    /// A file that cannot be written.
    #[error(transparent)]
    Write(#[from] WriteError),
    /// An MDF file that cannot be read.
    #[error(transparent)]
    Mdf(Box<mdf::MdfError>),
    /// The MDF writer failed (a vestim bug rather than bad input).
    #[error("cannot encode the log as MDF 4: {0}")]
    MdfWrite(String),
    /// A channel map that cannot be used.
    #[error("channel map {path}: {message}")]
    Map {
        /// The map file.
        path: PathBuf,
        /// What is wrong and how to fix it.
        message: String,
    },
    /// A unit that is not the one expected.
    #[error(transparent)]
    Unit(Box<UnitMismatch>),
    /// A channel the map names that the log does not have.
    #[error(transparent)]
    MissingChannel(Box<MissingChannel>),
    /// Channels that cannot be put on one time grid.
    #[error("{path}: {message}")]
    Resample {
        /// The log file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// Gaps in channels, which vestim does not fill.
    #[error("{path}: gaps that vestim will not interpolate across: {}. Cut the log, or set `gaps = \"drop\"` under [resample] in a channel map to leave those rows out", gaps.join("; "))]
    Gaps {
        /// The log file.
        path: PathBuf,
        /// One line per gap.
        gaps: Vec<String>,
    },
    /// A malformed CSV file: bad header, bad number, wrong number of fields.
    #[error("{path}:{line}:{column}: {message}")]
    Csv {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: u64,
        /// 1-based column (field) number; 0 when the whole line is at fault.
        column: usize,
        /// What is wrong and how to fix it.
        message: String,
    },
}

impl From<mdf::MdfError> for LogError {
    fn from(e: mdf::MdfError) -> Self {
        LogError::Mdf(Box::new(e))
    }
}

/// A unit that is not the one expected ([`LogError::Unit`]).
#[derive(Debug, thiserror::Error)]
#[error("{path}: channel `{channel}` is in [{found}] but [{expected}] is expected; {hint}")]
pub struct UnitMismatch {
    /// The log file.
    pub path: PathBuf,
    /// The channel.
    pub channel: String,
    /// The unit found.
    pub found: String,
    /// The unit expected.
    pub expected: String,
    /// How to fix it.
    pub hint: String,
}

/// A channel the map names that the log lacks ([`LogError::MissingChannel`]).
#[derive(Debug, thiserror::Error)]
#[error("{path} has no channel `{logger}`, which the map {map} names as vestim's `{vestim}`. Channels in the log: {}", available.join(", "))]
pub struct MissingChannel {
    /// The log file.
    pub path: PathBuf,
    /// The map file.
    pub map: PathBuf,
    /// The logger name the map gives.
    pub logger: String,
    /// The vestim channel it was to become.
    pub vestim: String,
    /// The channels the log has.
    pub available: Vec<String>,
}

/// A column-major table of equally long `f64` channels (one column per channel).
///
/// The samples live in one allocation, column after column, each column with room for
/// `stride` samples. (One buffer rather than a vector per channel: a process that simulates
/// many runs, a scan or a robustness study, gets the same memory back from the allocator run
/// after run, where 56 separate columns were returned to the system and faulted in afresh;
/// BENCHMARKS.md has the measurement.)
#[derive(Debug, Clone)]
pub struct Log {
    channels: Vec<ChannelInfo>,
    /// Channel `i`'s samples are `data[i * stride..i * stride + len]`.
    data: Vec<f64>,
    /// Samples per channel.
    len: usize,
    /// Room per channel.
    stride: usize,
}

impl PartialEq for Log {
    /// The same channels with the same samples (the spare room does not count).
    fn eq(&self, other: &Log) -> bool {
        self.channels == other.channels
            && self.len == other.len
            && (0..self.channels.len()).all(|i| self.column_at(i) == other.column_at(i))
    }
}

impl Log {
    /// An empty log with these channels.
    ///
    /// # Panics
    /// If two channels share a name (a programming error; [`Log::from_columns`] and
    /// [`Log::read_csv`] report it as an error instead).
    pub fn new(channels: Vec<ChannelInfo>) -> Self {
        if let Err(e) = check_unique(&channels) {
            panic!("Log::new: {e}");
        }
        Log {
            channels,
            data: Vec::new(),
            len: 0,
            stride: 0,
        }
    }

    /// An empty log with room for `rows` samples per channel.
    ///
    /// # Panics
    /// As [`Log::new`].
    pub fn with_capacity(channels: Vec<ChannelInfo>, rows: usize) -> Self {
        let mut log = Log::new(channels);
        log.reserve(rows);
        log
    }

    /// Makes room for `additional` more samples per channel (moving the columns apart when the
    /// room per channel grows).
    fn reserve(&mut self, additional: usize) {
        let needed = self.len + additional;
        if needed <= self.stride {
            return;
        }
        let stride = needed.max(2 * self.stride);
        let n = self.channels.len();
        let mut data = vec![0.0; n * stride];
        for i in 0..n {
            data[i * stride..i * stride + self.len].copy_from_slice(self.column_at(i));
        }
        self.data = data;
        self.stride = stride;
    }

    /// A log from whole columns (`columns[i]` belongs to `channels[i]`); all columns must have
    /// the same length and the names must be unique.
    pub fn from_columns(
        channels: Vec<ChannelInfo>,
        columns: Vec<Vec<f64>>,
    ) -> Result<Self, LogError> {
        if channels.len() != columns.len() {
            return Err(LogError::ColumnCount {
                channels: channels.len(),
                columns: columns.len(),
            });
        }
        check_unique(&channels)?;
        let len = columns.first().map_or(0, Vec::len);
        for (c, col) in channels.iter().zip(&columns) {
            if col.len() != len {
                return Err(LogError::ColumnLength {
                    name: c.name.clone(),
                    expected: len,
                    found: col.len(),
                });
            }
        }
        Ok(Log {
            channels,
            data: columns.concat(),
            len,
            stride: len,
        })
    }

    /// A log from one buffer holding its columns one after another (`len` samples each):
    /// taken as it is, nothing copied.
    pub fn from_flat(
        channels: Vec<ChannelInfo>,
        data: Vec<f64>,
        len: usize,
    ) -> Result<Self, LogError> {
        check_unique(&channels)?;
        if data.len() != channels.len() * len {
            return Err(LogError::ColumnCount {
                channels: channels.len(),
                columns: data.len().checked_div(len).unwrap_or(0),
            });
        }
        Ok(Log {
            channels,
            data,
            len,
            stride: len,
        })
    }

    /// Appends one sample: `row[i]` is the value of channel `i`.
    ///
    /// # Panics
    /// If `row.len()` differs from the number of channels (a programming error).
    pub fn push_row(&mut self, row: &[f64]) {
        assert_eq!(
            row.len(),
            self.channels.len(),
            "Log::push_row: row has {} values but the log has {} channels",
            row.len(),
            self.channels.len()
        );
        self.reserve(1);
        for (i, &v) in row.iter().enumerate() {
            self.data[i * self.stride + self.len] = v;
        }
        self.len += 1;
    }

    /// Appends the samples of `rows`, row after row (row-major, one value per channel in
    /// each row): the same as [`Log::push_row`] on each, column by column.
    ///
    /// # Panics
    /// If `rows.len()` is not a multiple of the number of channels (a programming error).
    pub fn push_rows(&mut self, rows: &[f64]) {
        let n = self.channels.len();
        if n == 0 {
            return;
        }
        assert_eq!(
            rows.len() % n,
            0,
            "Log::push_rows: {} values are not whole rows of {n} channels",
            rows.len()
        );
        let count = rows.len() / n;
        self.reserve(count);
        for i in 0..n {
            let start = i * self.stride + self.len;
            let column = &mut self.data[start..start + count];
            for (slot, row) in column.iter_mut().zip(rows.chunks_exact(n)) {
                *slot = row[i];
            }
        }
        self.len += count;
    }

    /// Number of samples (rows).
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when the log has no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The channel descriptions, in column order.
    pub fn channels(&self) -> &[ChannelInfo] {
        &self.channels
    }

    /// The channel names, in column order.
    pub fn names(&self) -> Vec<&str> {
        self.channels.iter().map(|c| c.name.as_str()).collect()
    }

    /// The column index of a channel, if present.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.channels.iter().position(|c| c.name == name)
    }

    /// True when the log has this channel.
    pub fn has(&self, name: &str) -> bool {
        self.index_of(name).is_some()
    }

    /// The samples of a channel; the error lists the available names.
    pub fn column(&self, name: &str) -> Result<&[f64], LogError> {
        match self.index_of(name) {
            Some(i) => Ok(self.column_at(i)),
            None => Err(LogError::UnknownChannel {
                name: name.to_owned(),
                available: self.channels.iter().map(|c| c.name.clone()).collect(),
            }),
        }
    }

    /// The samples of the channel in column `index` (panics when out of range).
    pub fn column_at(&self, index: usize) -> &[f64] {
        assert!(
            index < self.channels.len(),
            "Log::column_at: column {index} of a log with {} channels",
            self.channels.len()
        );
        &self.data[index * self.stride..index * self.stride + self.len]
    }

    /// The columns in channel order.
    fn columns(&self) -> impl Iterator<Item = &[f64]> {
        (0..self.channels.len()).map(|i| self.column_at(i))
    }

    /// One sample across all channels (allocates; for inspection, not hot loops).
    pub fn row(&self, index: usize) -> Option<Vec<f64>> {
        (index < self.len()).then(|| self.columns().map(|c| c[index]).collect())
    }

    /// The samples `range` of every channel, as a new log.
    pub fn slice(&self, range: std::ops::Range<usize>) -> Log {
        let end = range.end.min(self.len());
        let start = range.start.min(end);
        let len = end - start;
        Log {
            channels: self.channels.clone(),
            data: self
                .columns()
                .flat_map(|c| &c[start..end])
                .copied()
                .collect(),
            len,
            stride: len,
        }
    }

    /// Appends the rows of `other`, which must have the same channel names in the same order.
    pub fn append(&mut self, other: &Log) -> Result<(), LogError> {
        for (i, c) in self.channels.iter().enumerate() {
            if other.channels.get(i).map(|o| &o.name) != Some(&c.name) {
                return Err(LogError::UnknownChannel {
                    name: c.name.clone(),
                    available: other.channels.iter().map(|c| c.name.clone()).collect(),
                });
            }
        }
        if other.channels.len() != self.channels.len() {
            return Err(LogError::ColumnCount {
                channels: self.channels.len(),
                columns: other.channels.len(),
            });
        }
        self.reserve(other.len);
        for i in 0..self.channels.len() {
            let start = i * self.stride + self.len;
            self.data[start..start + other.len].copy_from_slice(other.column_at(i));
        }
        self.len += other.len;
        Ok(())
    }

    /// Writes the log as CSV (header `name [unit]`, plain numbers that read back bit-exactly)
    /// through [`fsio::atomic_write`]. Refuses NaN and infinite values.
    pub fn write_csv(&self, path: &Path) -> Result<(), LogError> {
        for (c, col) in self.channels.iter().zip(self.columns()) {
            if let Some((sample, &value)) = col.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(LogError::NonFinite {
                    channel: c.name.clone(),
                    sample,
                    value,
                });
            }
        }
        fsio::atomic_write(path, |w| self.write_csv_to(w))?;
        Ok(())
    }

    /// Writes the log as MDF 4 when `path` ends in `.mf4` or `.mdf`, else as CSV.
    pub fn write_any(&self, path: &Path) -> Result<(), LogError> {
        let mdf = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("mf4") || e.eq_ignore_ascii_case("mdf"));
        if mdf {
            self.write_mdf(path)
        } else {
            self.write_csv(path)
        }
    }

    /// Writes the CSV text to any writer (no finiteness check; see [`Log::write_csv`]).
    pub fn write_csv_to(&self, w: &mut dyn Write) -> std::io::Result<()> {
        let header: Vec<String> = self.channels.iter().map(ChannelInfo::header).collect();
        writeln!(w, "{}", header.join(","))?;
        let mut line = String::with_capacity(self.channels.len() * 12);
        for r in 0..self.len() {
            line.clear();
            for (i, col) in self.columns().enumerate() {
                if i > 0 {
                    line.push(',');
                }
                use std::fmt::Write as _;
                // `{}` prints the shortest string that parses back to the same f64.
                let _ = write!(line, "{}", col[r]);
            }
            line.push('\n');
            w.write_all(line.as_bytes())?;
        }
        Ok(())
    }

    /// Reads a CSV written by [`Log::write_csv`] (or any CSV with a `name [unit]` header and
    /// finite numbers). Known channel names get their catalogue description. Errors carry the
    /// line and column.
    pub fn read_csv(path: &Path) -> Result<Log, LogError> {
        let file = std::fs::File::open(path).map_err(|source| LogError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::read_csv_from(std::io::BufReader::new(file), path)
    }

    /// Reads CSV text from any reader; `path` is only used in error messages.
    pub fn read_csv_from<R: std::io::Read>(mut reader: R, path: &Path) -> Result<Log, LogError> {
        let csv_err = |line: u64, column: usize, message: String| LogError::Csv {
            path: path.to_path_buf(),
            line,
            column,
            message,
        };
        // The whole text first: a record's line is counted from its byte offset (the csv
        // crate's own line count is one short after a `\r\n`).
        let mut text = Vec::new();
        reader
            .read_to_end(&mut text)
            .map_err(|source| LogError::Read {
                path: path.to_path_buf(),
                source,
            })?;
        let line_at = |byte: u64| {
            // After a `\r\n` the crate's record starts at the `\n`: skip line ends first.
            let mut b = (byte as usize).min(text.len());
            while b < text.len() && matches!(text[b], b'\r' | b'\n') {
                b += 1;
            }
            1 + text[..b].iter().filter(|&&c| c == b'\n').count() as u64
        };
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .trim(csv::Trim::All)
            .from_reader(&text[..]);
        let mut records = rdr.records();
        let header = match records.next() {
            None => {
                return Err(csv_err(
                    1,
                    0,
                    "empty file: expected a header line like `t [s],ax [m/s^2]`".into(),
                ))
            }
            Some(r) => r.map_err(|e| from_csv_error(e, path, &line_at))?,
        };
        let mut channels = Vec::with_capacity(header.len());
        for (i, cell) in header.iter().enumerate() {
            channels.push(parse_header_cell(cell).map_err(|m| csv_err(1, i + 1, m))?);
        }
        if let Err(LogError::DuplicateChannel {
            name,
            first,
            second,
        }) = check_unique(&channels)
        {
            return Err(csv_err(
                1,
                second,
                format!(
                    "channel `{name}` appears twice (columns {first} and {second}); rename one"
                ),
            ));
        }
        let mut columns: Vec<Vec<f64>> = vec![Vec::new(); channels.len()];
        for rec in records {
            let rec = rec.map_err(|e| from_csv_error(e, path, &line_at))?;
            // The line is counted only for an error (counting per row is quadratic).
            let byte = rec.position().map_or(0, |p| p.byte());
            if rec.len() == 1 && rec.get(0) == Some("") {
                continue; // blank line
            }
            if rec.len() != channels.len() {
                return Err(csv_err(
                    line_at(byte),
                    0,
                    format!(
                        "{} fields but the header has {} channels",
                        rec.len(),
                        channels.len()
                    ),
                ));
            }
            for (i, cell) in rec.iter().enumerate() {
                let v: f64 = cell.parse().map_err(|_| {
                    csv_err(
                        line_at(byte),
                        i + 1,
                        format!("`{cell}` in channel `{}` is not a number", channels[i].name),
                    )
                })?;
                if !v.is_finite() {
                    return Err(csv_err(
                        line_at(byte),
                        i + 1,
                        format!(
                            "`{cell}` in channel `{}` is not finite; logs hold finite numbers only",
                            channels[i].name
                        ),
                    ));
                }
                columns[i].push(v);
            }
        }
        Log::from_columns(channels, columns)
    }
}

fn from_csv_error(e: csv::Error, path: &Path, line_at: &dyn Fn(u64) -> u64) -> LogError {
    let line = e.position().map_or(0, |p| line_at(p.byte()));
    match e.into_kind() {
        csv::ErrorKind::Io(source) => LogError::Read {
            path: path.to_path_buf(),
            source,
        },
        csv::ErrorKind::Utf8 { err, .. } => LogError::Csv {
            path: path.to_path_buf(),
            line,
            column: err.field() + 1,
            message: "invalid UTF-8; save the file as UTF-8 text".into(),
        },
        other => LogError::Csv {
            path: path.to_path_buf(),
            line,
            column: 0,
            message: format!("{other:?}"),
        },
    }
}

/// Parses `name [unit]` (or a bare `name`, unit empty).
fn parse_header_cell(cell: &str) -> Result<ChannelInfo, String> {
    let cell = cell.trim().trim_start_matches('\u{feff}');
    let (name, unit) = match cell.find('[') {
        Some(open) => {
            let rest = &cell[open + 1..];
            let close = rest.find(']').ok_or_else(|| {
                format!("header cell `{cell}` has `[` without `]`; write `name [unit]`")
            })?;
            if !rest[close + 1..].trim().is_empty() {
                return Err(format!(
                    "header cell `{cell}` has text after `]`; write `name [unit]`"
                ));
            }
            (cell[..open].trim(), rest[..close].trim())
        }
        None => (cell, ""),
    };
    if name.is_empty() {
        return Err(format!(
            "header cell `{cell}` has no channel name; write `name [unit]`"
        ));
    }
    let description = channels::describe(name)
        .map(|c| c.description)
        .unwrap_or_default();
    Ok(ChannelInfo {
        name: name.to_owned(),
        unit: unit.to_owned(),
        description,
    })
}

fn check_unique(channels: &[ChannelInfo]) -> Result<(), LogError> {
    for (j, c) in channels.iter().enumerate() {
        if let Some(i) = channels[..j].iter().position(|o| o.name == c.name) {
            return Err(LogError::DuplicateChannel {
                name: c.name.clone(),
                first: i + 1,
                second: j + 1,
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two() -> Vec<ChannelInfo> {
        vec![
            ChannelInfo::new("t", "s", "time"),
            ChannelInfo::new("ax", "m/s^2", "accel"),
        ]
    }

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("vestim-log-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join(name)
    }

    fn read_str(s: &str) -> Result<Log, LogError> {
        Log::read_csv_from(s.as_bytes(), Path::new("mem.csv"))
    }

    #[test]
    fn csv_round_trip_is_bit_exact() {
        let mut log = Log::new(two());
        let vals = [
            0.1 + 0.2,
            -1e-300,
            1.0 / 3.0,
            12345.678901234567,
            -0.0,
            5e300,
        ];
        for (i, &v) in vals.iter().enumerate() {
            log.push_row(&[i as f64 * 0.01, v]);
        }
        let p = scratch("round.csv");
        log.write_csv(&p).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.starts_with("t [s],ax [m/s^2]\n"));
        let back = Log::read_csv(&p).unwrap();
        assert_eq!(back.len(), vals.len());
        for (a, b) in back.column("ax").unwrap().iter().zip(vals) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
        assert_eq!(back.channels()[1].unit, "m/s^2");
    }

    #[test]
    fn unknown_channel_lists_available_names() {
        let log = Log::new(two());
        let e = log.column("ay").unwrap_err().to_string();
        assert!(e.contains("`ay`") && e.contains("t, ax"), "{e}");
    }

    #[test]
    fn from_columns_checks_shapes_and_names() {
        assert!(matches!(
            Log::from_columns(two(), vec![vec![1.0, 2.0], vec![1.0]]),
            Err(LogError::ColumnLength {
                found: 1,
                expected: 2,
                ..
            })
        ));
        assert!(matches!(
            Log::from_columns(two(), vec![vec![1.0]]),
            Err(LogError::ColumnCount { .. })
        ));
        let dup = vec![
            ChannelInfo::new("t", "s", ""),
            ChannelInfo::new("t", "s", ""),
        ];
        assert!(matches!(
            Log::from_columns(dup, vec![vec![], vec![]]),
            Err(LogError::DuplicateChannel {
                first: 1,
                second: 2,
                ..
            })
        ));
        let log = Log::from_columns(two(), vec![vec![0.0, 1.0], vec![3.0, 4.0]]).unwrap();
        assert_eq!(log.row(1), Some(vec![1.0, 4.0]));
        assert_eq!(log.slice(1..5).len(), 1);
    }

    #[test]
    fn csv_error_lines_count_windows_line_ends_too() {
        let mut text = String::from("t [s],ax [m/s^2]\r\n");
        for k in 0..200 {
            text += &format!(
                "{},{}\r\n",
                k as f64 * 0.01,
                if k == 100 { "NaN" } else { "1" }
            );
        }
        // Data row 100 is line 102 (the header is line 1).
        let e = read_str(&text).unwrap_err();
        assert!(
            matches!(
                e,
                LogError::Csv {
                    line: 102,
                    column: 2,
                    ..
                }
            ),
            "{e}"
        );
    }

    #[test]
    fn malformed_csv_errors_carry_line_and_column() {
        let e = read_str("t [s],ax [m/s^2]\n0,1\n0.01,abc\n").unwrap_err();
        match e {
            LogError::Csv {
                line: 3,
                column: 2,
                ref message,
                ..
            } => assert!(message.contains("ax"), "{message}"),
            other => panic!("unexpected {other:?}"),
        }
        assert!(matches!(
            read_str("t [s],ax\n1,2,3\n"),
            Err(LogError::Csv {
                line: 2,
                column: 0,
                ..
            })
        ));
        assert!(matches!(
            read_str("t [s],ax [m\n"),
            Err(LogError::Csv {
                line: 1,
                column: 2,
                ..
            })
        ));
        assert!(matches!(read_str(""), Err(LogError::Csv { line: 1, .. })));
        assert!(matches!(
            read_str("t [s],t [s]\n"),
            Err(LogError::Csv {
                line: 1,
                column: 2,
                ..
            })
        ));
        assert!(matches!(
            read_str("t [s]\nNaN\n"),
            Err(LogError::Csv {
                line: 2,
                column: 1,
                ..
            })
        ));
    }

    #[test]
    fn header_without_units_and_known_descriptions() {
        let log = read_str("t,fz_rl [N]\r\n0,3000\r\n\r\n").unwrap();
        assert_eq!(log.channels()[0].unit, "");
        assert!(log.channels()[1].description.contains("rear left"));
        assert_eq!(log.len(), 1);
    }

    #[test]
    fn writing_refuses_non_finite_values() {
        let mut log = Log::new(two());
        log.push_row(&[0.0, f64::NAN]);
        let e = log.write_csv(&scratch("nan.csv")).unwrap_err();
        assert!(matches!(e, LogError::NonFinite { sample: 0, .. }), "{e}");
    }

    #[test]
    fn append_requires_same_channels() {
        let mut a = Log::from_columns(two(), vec![vec![0.0], vec![1.0]]).unwrap();
        let b = a.clone();
        a.append(&b).unwrap();
        assert_eq!(a.len(), 2);
        let c = Log::new(vec![ChannelInfo::new("t", "s", "")]);
        assert!(a.append(&c).is_err());
    }

    #[test]
    fn rows_pushed_one_by_one_in_blocks_or_appended_give_the_same_log() {
        // Row r holds (r, 10 r); 37 rows cross every growth of the room per channel.
        let rows: Vec<[f64; 2]> = (0..37).map(|r| [r as f64, 10.0 * r as f64]).collect();
        let mut one = Log::new(two());
        for row in &rows {
            one.push_row(row);
        }
        let mut blocks = Log::with_capacity(two(), 5);
        for chunk in rows.chunks(8) {
            blocks.push_rows(chunk.as_flattened());
        }
        let mut appended = Log::from_columns(two(), vec![vec![0.0], vec![0.0]]).unwrap();
        appended.append(&one.slice(1..37)).unwrap();
        let expected = Log::from_columns(
            two(),
            vec![
                rows.iter().map(|r| r[0]).collect(),
                rows.iter().map(|r| r[1]).collect(),
            ],
        )
        .unwrap();
        for log in [&one, &blocks, &appended] {
            assert_eq!(log, &expected);
            assert_eq!(log.len(), 37);
            assert_eq!(log.column("ax").unwrap()[36], 360.0);
            assert_eq!(log.row(20), Some(vec![20.0, 200.0]));
        }
        // Spare room is not part of the value.
        assert_eq!(Log::with_capacity(two(), 100), Log::new(two()));
    }
}
