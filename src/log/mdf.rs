//! ASAM MDF 4 files (`.mf4`): reading every numeric channel of every channel group with its
//! time master, and writing a [`Log`] as one channel group that other tools read.
//!
//! The blocks (identification, header, data and channel groups, channels, conversions,
//! texts) are parsed, and compressed `##DZ` data blocks (deflate and transposed deflate)
//! inflated, by the `mdf4-rs` crate. vestim decodes the samples of a group's records itself
//! (the crate's own per-value decoder returns an enum per sample and does not follow `##DZ`
//! blocks): from the data blocks as they are (records of interleaved groups split first),
//! in runs of 1024 records decoded in parallel (rayon), each run one channel after another
//! with a tight loop per layout and the conversion applied while the run is in cache. Every column (a group's time master, then
//! its channels) goes into one buffer ([`Signals::data`]), which a log on one time grid takes
//! as it is: the file's bytes and that buffer are the only large allocations.
//!
//! Conversions: none and 1:1, linear and rational are applied here exactly as asammdf
//! applies them (so the values agree bit for bit); algebraic and table conversions that give
//! numbers go through the crate; value-to-text and range-to-text conversions keep the raw
//! numeric value (a gear, a state) and say so in the channel's description. A channel of
//! text, bytes or another non-numeric type is an error when it is asked for.

use super::{ChannelInfo, Log, LogError};
use crate::fsio;
use mdf4_rs::blocks::{ChannelBlock, ConversionBlock, ConversionType, DataType};
use mdf4_rs::parsing::ResolvedDataBlock;
use mdf4_rs::{Channel, DecodedValue, MdfWriter, MDF};
use std::ops::Range;
use std::path::{Path, PathBuf};

/// What is wrong with an MDF file.
#[derive(Debug, thiserror::Error)]
pub enum MdfError {
    /// Not an MDF file at all.
    #[error("{path}: not an MDF file (it does not start with `MDF     `); vestim reads MDF 4 (.mf4) and CSV logs")]
    NotMdf {
        /// The file.
        path: PathBuf,
    },
    /// An MDF 3 (or older) file.
    #[error("{path}: MDF version {version}; vestim reads MDF 4.x. Convert it, e.g. with asammdf: `MDF(\"{name}\").convert(\"4.10\").save(\"{stem}.mf4\")`")]
    OldVersion {
        /// The file.
        path: PathBuf,
        /// The version found in the identification block.
        version: String,
        /// The file name.
        name: String,
        /// The file name without extension.
        stem: String,
    },
    /// A file whose blocks cannot be parsed: truncated, corrupted, or using parts of the
    /// standard vestim does not read.
    #[error("{path}: cannot read the MDF blocks ({detail}); the file is truncated or corrupted, or was not finished by the logger")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What failed.
        detail: String,
    },
    /// A channel that vestim cannot turn into numbers.
    #[error("{path}: channel `{channel}` (group {group}) holds {what}, not numbers; leave it out of the channel map")]
    NotNumeric {
        /// The file.
        path: PathBuf,
        /// The channel.
        channel: String,
        /// Its channel group (0-based, asammdf's numbering).
        group: usize,
        /// What it holds instead.
        what: String,
    },
    /// The same channel name in more than one channel group.
    #[error("{path}: channel `{channel}` appears in channel groups {first} and {second}; vestim cannot tell which one is meant")]
    Ambiguous {
        /// The file.
        path: PathBuf,
        /// The channel.
        channel: String,
        /// First group.
        first: usize,
        /// Second group.
        second: usize,
    },
    /// A channel group without a time master channel.
    #[error("{path}: channel group {group} has no time master channel, so its samples cannot be placed in time")]
    NoTime {
        /// The file.
        path: PathBuf,
        /// The group.
        group: usize,
    },
}

/// One channel as logged: where its time axis (shared with its channel group) and its
/// physical values lie in [`Signals::data`].
#[derive(Debug, Clone)]
pub struct Signal {
    /// The channel's name in the file.
    pub name: String,
    /// Its unit as written in the file (empty when there is none).
    pub unit: String,
    /// Its comment (the text of an XML comment), possibly empty.
    pub comment: String,
    /// 0-based channel group index (counted over data groups, as asammdf does).
    pub group: usize,
    /// Time stamps \[s\] of the group's time master (shared between a group's signals):
    /// their place in [`Signals::data`] (see [`Signals::time`]).
    pub time: Range<usize>,
    /// The time stamps of the valid samples, when some samples are invalid (then `values`
    /// holds only the valid ones).
    pub own_time: Option<Vec<f64>>,
    /// Physical values, one per time stamp: their place in [`Signals::data`].
    pub values: Range<usize>,
    /// True when a value-to-text conversion was left unapplied (values are the raw codes).
    pub text_table: bool,
}

/// Reads the channels of an MDF 4 file. `wanted`: the channel names to decode (None: every
/// numeric channel except the time masters). Names are looked up in every group; a wanted
/// name that is absent is not an error here (the caller reports what is missing).
pub fn read_signals(path: &Path, wanted: Option<&[&str]>) -> Result<Signals, LogError> {
    let mdf = open(path)?;
    match quiet_catch(|| decode(path, &mdf, wanted)) {
        Ok(r) => r,
        Err(p) => Err(corrupt(path, p)),
    }
}

/// The names of the data channels of an MDF 4 file (for messages), `name (group N)`.
pub fn channel_names(path: &Path) -> Result<Vec<String>, LogError> {
    let mdf = open(path)?;
    let names = quiet_catch(|| {
        let mut out = Vec::new();
        for (gi, g) in mdf.channel_groups().iter().enumerate() {
            for ch in g.channels() {
                if !is_master(ch.block()) {
                    out.push(format!("{} (group {gi})", name_of(&ch)));
                }
            }
        }
        out
    });
    names.map_err(|e| corrupt(path, e))
}

/// Checks the identification block, then parses the file's blocks.
fn open(path: &Path) -> Result<MDF, LogError> {
    let mut head = Vec::with_capacity(64 + 104);
    {
        use std::io::Read;
        let f = std::fs::File::open(path).map_err(|source| LogError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        f.take(64 + 104)
            .read_to_end(&mut head)
            .map_err(|source| LogError::Read {
                path: path.to_path_buf(),
                source,
            })?;
    }
    check_identification(path, &head)?;
    let Some(p) = path.to_str() else {
        return Err(corrupt(
            path,
            "the MDF reader needs a UTF-8 file name; rename the file".into(),
        ));
    };
    // The crate indexes its buffer with addresses from the file; in a corrupted file that
    // can panic. The panic is caught (silently) and reported as a corrupted file.
    match quiet_catch(|| MDF::from_file(p)) {
        Ok(Ok(m)) => Ok(m),
        Ok(Err(e)) => Err(corrupt(path, reason(&e))),
        Err(e) => Err(corrupt(path, e)),
    }
}

/// The MDF crate's error in a user's words (its buffer error names the crate's source file).
fn reason(e: &mdf4_rs::Error) -> String {
    match e {
        mdf4_rs::Error::TooShortBuffer {
            actual, expected, ..
        } => format!("a block needs {expected} bytes where the file has {actual}"),
        other => other.to_string(),
    }
}

fn corrupt(path: &Path, detail: String) -> LogError {
    LogError::from(MdfError::Corrupt {
        path: path.to_path_buf(),
        detail,
    })
}

fn is_master(b: &ChannelBlock) -> bool {
    b.channel_type == 2 || b.channel_type == 3
}

fn name_of(ch: &Channel<'_>) -> String {
    ch.name().ok().flatten().unwrap_or_default()
}

/// True when `bytes` start like an MDF file (finished or not).
pub fn looks_like_mdf(bytes: &[u8]) -> bool {
    bytes.starts_with(b"MDF     ") || bytes.starts_with(b"UnFinMF ")
}

fn check_identification(path: &Path, bytes: &[u8]) -> Result<(), LogError> {
    if !looks_like_mdf(bytes) {
        return Err(LogError::from(MdfError::NotMdf {
            path: path.to_path_buf(),
        }));
    }
    if bytes.len() < 64 + 104 {
        return Err(corrupt(
            path,
            format!(
                "{} bytes, shorter than the identification and header blocks",
                bytes.len()
            ),
        ));
    }
    let version = bytes
        .get(8..16)
        .map(|v| {
            String::from_utf8_lossy(v)
                .trim_matches(['\0', ' '])
                .to_owned()
        })
        .unwrap_or_default();
    if !version.starts_with('4') {
        let name = path
            .file_name()
            .map_or(String::new(), |n| n.to_string_lossy().into_owned());
        let stem = path
            .file_stem()
            .map_or(String::new(), |n| n.to_string_lossy().into_owned());
        return Err(LogError::from(MdfError::OldVersion {
            path: path.to_path_buf(),
            version,
            name,
            stem,
        }));
    }
    Ok(())
}

thread_local! {
    static QUIET: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Runs `f`, turning a panic into `Err(message)` without printing it. (A panic hook that
/// stays silent only on this thread and only while `f` runs; elsewhere the previous hook.)
fn quiet_catch<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    static INSTALL: std::sync::Once = std::sync::Once::new();
    INSTALL.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !QUIET.with(|q| q.get()) {
                previous(info);
            }
        }));
    });
    QUIET.with(|q| q.set(true));
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    QUIET.with(|q| q.set(false));
    r.map_err(|p| {
        p.downcast_ref::<String>()
            .cloned()
            .or_else(|| p.downcast_ref::<&str>().map(|s| (*s).to_owned()))
            .unwrap_or_else(|| "malformed block".into())
    })
}

/// Splits the records of a data group among its channel groups (records without ids).
/// `sizes`: per channel group, its record id and record length without the id.
fn split_records(
    path: &Path,
    data: Vec<u8>,
    id_size: usize,
    sizes: &[(u64, usize)],
) -> Result<Vec<Vec<u8>>, LogError> {
    if sizes.len() == 1 && id_size == 0 {
        return Ok(vec![data]);
    }
    // Unsorted: records of several groups interleaved, each preceded by its record id.
    let mut out = vec![Vec::new(); sizes.len()];
    let mut pos = 0;
    while pos + id_size <= data.len() {
        let mut id = 0u64;
        for (k, b) in data[pos..pos + id_size].iter().enumerate() {
            id |= (*b as u64) << (8 * k);
        }
        let Some(g) = sizes.iter().position(|&(rid, _)| rid == id) else {
            return Err(corrupt(
                path,
                format!("unknown record id {id} at byte {pos} of a data group"),
            ));
        };
        let start = pos + id_size;
        let end = start + sizes[g].1;
        if end > data.len() {
            break; // a last, incomplete record: truncated file (the record count tells)
        }
        out[g].extend_from_slice(&data[start..end]);
        pos = end;
    }
    Ok(out)
}

/// The text of `<TX>` in an XML comment (`<CNcomment><TX>speed</TX></CNcomment>`), or the
/// text itself.
fn strip_xml(s: &str) -> String {
    if let (Some(a), Some(b)) = (s.find("<TX>"), s.find("</TX>")) {
        if a + 4 <= b {
            return s[a + 4..b].trim().to_owned();
        }
    }
    s.trim().trim_end_matches('\0').to_owned()
}

/// The decoded channels of a file: every decoded column (a group's time master, then its
/// channels) in one buffer, column after column, so that a log on one time grid takes the
/// buffer as it is.
#[derive(Debug, Clone, Default)]
pub struct Signals {
    /// The columns, one after another.
    pub data: Vec<f64>,
    /// The channels, in file order (group by group).
    pub signals: Vec<Signal>,
}

impl Signals {
    /// The time stamps \[s\] of `s`.
    pub fn time<'a>(&'a self, s: &'a Signal) -> &'a [f64] {
        match &s.own_time {
            Some(t) => t,
            None => &self.data[s.time.clone()],
        }
    }

    /// The physical values of `s`.
    pub fn values(&self, s: &Signal) -> &[f64] {
        &self.data[s.values.clone()]
    }
}

/// How one column is stored in a record.
#[derive(Debug, Clone, Copy)]
enum Kind {
    /// No bytes: the record index.
    Virtual,
    F64 {
        off: usize,
        be: bool,
    },
    F32 {
        off: usize,
        be: bool,
    },
    Int {
        off: usize,
        width: usize,
        bit_off: usize,
        bits: usize,
        signed: bool,
        be: bool,
    },
}

/// One column to decode: its layout, its conversion and where it goes in the group's block.
struct Column<'a> {
    kind: Kind,
    conversion: Option<&'a ConversionBlock>,
    name: String,
}

/// Checks channel `b` and says how to decode it (and whether a text table is left unapplied).
fn plan_column<'a>(
    path: &Path,
    b: &'a ChannelBlock,
    record_size: usize,
    group: usize,
    name: &str,
) -> Result<(Column<'a>, bool), LogError> {
    let not_numeric = |what: &str| {
        LogError::from(MdfError::NotNumeric {
            path: path.to_path_buf(),
            channel: name.to_owned(),
            group,
            what: what.to_owned(),
        })
    };
    let off = b.byte_offset as usize;
    let bits = b.bit_count as usize;
    let bit_off = b.bit_offset as usize;
    let width = (bit_off + bits).div_ceil(8);
    let virtual_channel = b.channel_type == 3 || b.channel_type == 6;
    if !virtual_channel && bits == 0 {
        return Err(not_numeric("0-bit values"));
    }
    if !virtual_channel
        && (off + width > record_size
            || width > 8 && !matches!(b.data_type, DataType::FloatLE | DataType::FloatBE))
    {
        return Err(not_numeric(&format!(
            "{bits}-bit values at byte {off} of {record_size}-byte records"
        )));
    }
    let kind = if virtual_channel {
        Kind::Virtual
    } else {
        match b.data_type {
            DataType::UnsignedIntegerLE
            | DataType::UnsignedIntegerBE
            | DataType::SignedIntegerLE
            | DataType::SignedIntegerBE => Kind::Int {
                off,
                width,
                bit_off,
                bits,
                signed: matches!(
                    b.data_type,
                    DataType::SignedIntegerLE | DataType::SignedIntegerBE
                ),
                be: matches!(
                    b.data_type,
                    DataType::UnsignedIntegerBE | DataType::SignedIntegerBE
                ),
            },
            DataType::FloatLE | DataType::FloatBE if bit_off == 0 && (bits == 32 || bits == 64) => {
                let be = matches!(b.data_type, DataType::FloatBE);
                if bits == 64 {
                    Kind::F64 { off, be }
                } else {
                    Kind::F32 { off, be }
                }
            }
            DataType::StringLatin1
            | DataType::StringUtf8
            | DataType::StringUtf16LE
            | DataType::StringUtf16BE => return Err(not_numeric("text")),
            DataType::FloatLE | DataType::FloatBE => {
                return Err(not_numeric(&format!(
                    "{bits}-bit floats (vestim reads 32 and 64)"
                )))
            }
            other => return Err(not_numeric(&format!("{other:?} data"))),
        }
    };
    if b.channel_type == 1 {
        return Err(not_numeric("variable-length data (text or bytes)"));
    }
    let text_table = match b.conversion.as_ref().map(|c| c.conversion_type) {
        Some(
            ConversionType::ValueToText
            | ConversionType::RangeToText
            | ConversionType::BitfieldText,
        ) => true,
        Some(ConversionType::TextToValue | ConversionType::TextToText) => {
            return Err(not_numeric("text"))
        }
        _ => false,
    };
    Ok((
        Column {
            kind,
            conversion: b.conversion.as_ref(),
            name: name.to_owned(),
        },
        text_table,
    ))
}

/// Decodes `kind` from the records `recs` (`rs` bytes each; record `first` is the first)
/// into `out`, one value per record. A tight loop per layout.
fn decode_column(kind: Kind, recs: &[u8], rs: usize, first: usize, out: &mut [f64]) {
    let rows = recs.chunks_exact(rs);
    match kind {
        Kind::Virtual => {
            for (k, o) in out.iter_mut().enumerate() {
                *o = (first + k) as f64;
            }
        }
        Kind::F64 { off, be: false } => {
            for (o, r) in out.iter_mut().zip(rows) {
                *o = f64::from_le_bytes(r[off..off + 8].try_into().expect("8 bytes"));
            }
        }
        Kind::F64 { off, be: true } => {
            for (o, r) in out.iter_mut().zip(rows) {
                *o = f64::from_be_bytes(r[off..off + 8].try_into().expect("8 bytes"));
            }
        }
        Kind::F32 { off, be: false } => {
            for (o, r) in out.iter_mut().zip(rows) {
                *o = f32::from_le_bytes(r[off..off + 4].try_into().expect("4 bytes")) as f64;
            }
        }
        Kind::F32 { off, be: true } => {
            for (o, r) in out.iter_mut().zip(rows) {
                *o = f32::from_be_bytes(r[off..off + 4].try_into().expect("4 bytes")) as f64;
            }
        }
        Kind::Int {
            off,
            width,
            bit_off,
            bits,
            signed,
            be,
        } => {
            let mask = if bits >= 64 {
                u64::MAX
            } else {
                (1u64 << bits) - 1
            };
            let shift = 64 - bits.min(64);
            for (o, r) in out.iter_mut().zip(rows) {
                let row = &r[off..off + width];
                let mut x = 0u64;
                if be {
                    for &byte in row {
                        x = (x << 8) | byte as u64;
                    }
                } else {
                    for (k, &byte) in row.iter().enumerate() {
                        x |= (byte as u64) << (8 * k);
                    }
                }
                let x = (x >> bit_off) & mask;
                *o = if signed {
                    (((x << shift) as i64) >> shift) as f64
                } else {
                    x as f64
                };
            }
        }
    }
}

/// Applies a conversion in place the way asammdf does (linear and rational bit for bit).
/// Text conversions were sorted out by [`plan_column`].
fn convert(cc: &ConversionBlock, x: &mut [f64], mmap: &[u8]) -> Result<(), String> {
    let v = &cc.values;
    match cc.conversion_type {
        ConversionType::Identity => Ok(()),
        ConversionType::Linear if v.len() >= 2 => {
            let (b, a) = (v[0], v[1]);
            if (a, b) != (1.0, 0.0) {
                if b != 0.0 {
                    x.iter_mut().for_each(|s| *s = *s * a + b);
                } else {
                    x.iter_mut().for_each(|s| *s *= a);
                }
            }
            Ok(())
        }
        ConversionType::Rational if v.len() >= 6 => {
            let (p1, p2, p3, p4, p5, p6) = (v[0], v[1], v[2], v[3], v[4], v[5]);
            if (p1, p3, p4, p5) == (0.0, 0.0, 0.0, 0.0) {
                if p2 != p6 {
                    let k = p2 / p6;
                    x.iter_mut().for_each(|s| *s *= k);
                }
            } else if (p2, p3, p4, p6) == (0.0, 0.0, 0.0, 0.0) {
                if p1 != p5 {
                    let k = p1 / p5;
                    x.iter_mut().for_each(|s| *s *= k);
                }
            } else {
                for s in x {
                    let q = *s * *s;
                    *s = (p1 * q + p2 * *s + p3) / (p4 * q + p5 * *s + p6);
                }
            }
            Ok(())
        }
        ConversionType::ValueToText
        | ConversionType::RangeToText
        | ConversionType::BitfieldText
        | ConversionType::TextToValue
        | ConversionType::TextToText => Ok(()),
        _ => {
            // Algebraic and table conversions: the crate evaluates them sample by sample.
            for s in x {
                let phys = cc
                    .apply_decoded(DecodedValue::Float(*s), mmap)
                    .map_err(|e| {
                        format!(
                            "values its {:?} conversion cannot convert ({e:?})",
                            cc.conversion_type
                        )
                    })?;
                *s = match phys {
                    DecodedValue::Float(f) => f,
                    DecodedValue::UnsignedInteger(u) => u as f64,
                    DecodedValue::SignedInteger(i) => i as f64,
                    _ => return Err(format!("text from its {:?} conversion", cc.conversion_type)),
                };
            }
            Ok(())
        }
    }
}

/// The records of one data group: its data blocks as they are (each holding whole records
/// of its only channel group), or its records split per channel group.
enum Records<'a> {
    Blocks(Vec<ResolvedDataBlock<'a>>),
    Split(Vec<Vec<u8>>),
}

/// One channel group to decode.
struct Work<'a> {
    group: usize,
    /// Index into the data groups' records, and the channel group's place in its data group.
    records: usize,
    k: usize,
    record_size: usize,
    /// The group's data bytes (without the invalidation bytes) per record.
    data_size: usize,
    invalidation_size: usize,
    n: usize,
    /// Column 0: the time master; then the channels.
    columns: Vec<Column<'a>>,
    /// Per channel (columns 1..): its invalidation bit, when it has one.
    invalid_bit: Vec<Option<usize>>,
    /// Per channel (columns 1..): whether it is flagged as all values invalid.
    all_invalid: Vec<bool>,
    /// Index of the group's first column in `Signals::data`.
    start: usize,
}

/// Records per decoding task: about 0.5 MB of 488-byte records, so that decoding a task's
/// columns one after another reads its records from the core's cache.
const TASK_RECORDS: usize = 1024;

fn decode(path: &Path, mdf: &MDF, wanted: Option<&[&str]>) -> Result<Signals, LogError> {
    let groups = mdf.channel_groups();
    let all_channels: Vec<Vec<Channel<'_>>> = groups.iter().map(|g| g.channels()).collect();
    let mut signals: Vec<Signal> = Vec::new();
    let mut records: Vec<(*const u8, Records<'_>)> = Vec::new();
    let mut work: Vec<Work<'_>> = Vec::new();
    let mut total = 0usize;
    // First the layout: every wanted channel checked, the data blocks read (##DZ inflated),
    // the record counts checked against the data, and each column's place in the buffer.
    for (gi, (g, channels)) in groups.iter().zip(&all_channels).enumerate() {
        let needed = channels.iter().any(|ch| {
            !is_master(ch.block()) && wanted.is_none_or(|w| w.contains(&name_of(ch).as_str()))
        });
        if !needed {
            continue;
        }
        let dg = g.raw_data_group();
        let key = dg as *const _ as *const u8;
        let ri = match records.iter().position(|(k, _)| *k == key) {
            Some(ri) => ri,
            None => {
                let blocks = dg.resolved_data_blocks(g.mmap()).map_err(|e| {
                    corrupt(
                        path,
                        format!("data blocks of channel group {gi}: {}", reason(&e)),
                    )
                })?;
                let id_size = dg.block.record_id_size as usize;
                let mut whole = false;
                if dg.channel_groups.len() == 1 && id_size == 0 {
                    let size = dg.channel_groups[0].block.record_size as usize
                        + dg.channel_groups[0].block.invalidation_size as usize;
                    whole = size > 0 && blocks.iter().all(|b| b.data.len() % size == 0);
                }
                let r = if whole {
                    // Whole records in every block: decoded in place, nothing copied.
                    Records::Blocks(blocks)
                } else {
                    let mut data: Vec<u8> =
                        Vec::with_capacity(blocks.iter().map(|b| b.data.len()).sum());
                    for b in &blocks {
                        data.extend_from_slice(b.data.as_slice());
                    }
                    drop(blocks);
                    let sizes: Vec<(u64, usize)> = dg
                        .channel_groups
                        .iter()
                        .map(|cg| {
                            (
                                cg.block.record_id,
                                cg.block.record_size as usize + cg.block.invalidation_size as usize,
                            )
                        })
                        .collect();
                    Records::Split(split_records(path, data, id_size, &sizes)?)
                };
                records.push((key, r));
                records.len() - 1
            }
        };
        let cg = g.raw_channel_group();
        let k = dg
            .channel_groups
            .iter()
            .position(|c| std::ptr::eq(c, cg))
            .expect("the group belongs to its data group");
        let cgb = &cg.block;
        let record_size = cgb.record_size as usize + cgb.invalidation_size as usize;
        let cycles = cgb.cycle_count as usize;
        if record_size == 0 {
            continue;
        }
        let available: usize = match &records[ri].1 {
            Records::Blocks(b) => b.iter().map(|b| b.data.len() / record_size).sum(),
            Records::Split(s) => s[k].len() / record_size,
        };
        if available < cycles {
            return Err(corrupt(
                path,
                format!("channel group {gi} promises {cycles} records but its data holds {available}; the file is truncated"),
            ));
        }
        let n = cycles;
        let Some(master) = channels
            .iter()
            .find(|c| is_master(c.block()) && c.block().sync_type == 1)
        else {
            return Err(LogError::from(MdfError::NoTime {
                path: path.to_path_buf(),
                group: gi,
            }));
        };
        let mut columns = Vec::new();
        let mut invalid_bit = Vec::new();
        let mut all_invalid = Vec::new();
        let start = total;
        for ch in channels {
            let b = ch.block();
            if is_master(b) {
                continue;
            }
            let name = name_of(ch);
            if wanted.is_some_and(|w| !w.contains(&name.as_str())) {
                continue;
            }
            if let Some(prev) = signals.iter().find(|s| s.name == name) {
                return Err(LogError::from(MdfError::Ambiguous {
                    path: path.to_path_buf(),
                    channel: name,
                    first: prev.group,
                    second: gi,
                }));
            }
            if columns.is_empty() {
                let (t, _) = plan_column(path, master.block(), record_size, gi, "time")?;
                columns.push(t);
            }
            let (c, text_table) = plan_column(path, b, record_size, gi, &name)?;
            let bit = (b.flags & 0b10 != 0 && cgb.invalidation_size > 0)
                .then_some(b.pos_invalidation_bit as usize);
            if bit.is_some_and(|bit| bit / 8 >= cgb.invalidation_size as usize) {
                return Err(corrupt(
                    path,
                    format!(
                        "channel {name} (group {gi}): invalidation bit {} lies outside the records' {} invalidation bytes",
                        b.pos_invalidation_bit, cgb.invalidation_size
                    ),
                ));
            }
            columns.push(c);
            invalid_bit.push(bit);
            // cn_flags bit 0: every value of the channel is invalid.
            all_invalid.push(b.flags & 0b1 != 0);
            signals.push(Signal {
                unit: ch
                    .unit()
                    .ok()
                    .flatten()
                    .unwrap_or_default()
                    .trim()
                    .to_owned(),
                comment: strip_xml(&ch.comment().ok().flatten().unwrap_or_default()),
                name,
                group: gi,
                time: start..start + n,
                values: 0..0,
                own_time: None,
                text_table,
            });
        }
        total = columns
            .len()
            .checked_mul(n)
            .and_then(|c| c.checked_add(total))
            .ok_or_else(|| corrupt(path, format!("channel group {gi}: {n} records")))?;
        work.push(Work {
            group: gi,
            records: ri,
            k,
            record_size,
            data_size: cgb.record_size as usize,
            invalidation_size: cgb.invalidation_size as usize,
            n,
            columns,
            invalid_bit,
            all_invalid,
            start,
        });
    }
    // Fresh zero pages: each is touched first by the task that writes it.
    let mut data = vec![0.0f64; total];
    let mut rest: &mut [f64] = &mut data;
    let mut next = 0;
    for w in &work {
        let (block, tail) = std::mem::take(&mut rest).split_at_mut(w.columns.len() * w.n);
        rest = tail;
        let chunks: Vec<&[u8]> = match &records[w.records].1 {
            Records::Blocks(b) => b.iter().map(|b| b.data.as_slice()).collect(),
            Records::Split(s) => vec![&s[w.k][..]],
        };
        let mmap = groups[w.group].mmap();
        decode_work(path, w, &chunks, block, mmap)?;
        // The signals of this group, in order: their value columns.
        for (c, s) in signals[next..next + w.columns.len() - 1]
            .iter_mut()
            .enumerate()
        {
            s.time = w.start..w.start + w.n;
            s.values = w.start + (c + 1) * w.n..w.start + (c + 2) * w.n;
        }
        // Invalid samples (invalidation bit set) are left out: they show up as gaps; a channel
        // flagged as all invalid has no samples.
        for (c, bit) in w.invalid_bit.iter().enumerate() {
            let s = &mut signals[next + c];
            if w.all_invalid[c] {
                s.values.end = s.values.start;
                s.own_time = Some(Vec::new());
                continue;
            }
            let Some(bit) = *bit else { continue };
            let valid: Vec<bool> = chunks
                .iter()
                .flat_map(|c| c.chunks_exact(w.record_size))
                .take(w.n)
                .map(|r| r[w.data_size + bit / 8] >> (bit % 8) & 1 == 0)
                .collect();
            debug_assert!(w.invalidation_size > 0);
            if valid.iter().any(|v| !v) {
                let time: Vec<f64> = block[..w.n]
                    .iter()
                    .zip(&valid)
                    .filter(|(_, v)| **v)
                    .map(|(t, _)| *t)
                    .collect();
                let col = &mut block[(c + 1) * w.n..(c + 2) * w.n];
                let mut m = 0;
                for r in 0..w.n {
                    if valid[r] {
                        col[m] = col[r];
                        m += 1;
                    }
                }
                s.values.end = s.values.start + m;
                s.own_time = Some(time);
            }
        }
        next += w.columns.len() - 1;
    }
    Ok(Signals { data, signals })
}

/// Decodes the columns of one channel group into `block` (column after column, `w.n`
/// values each), in parallel over runs of [`TASK_RECORDS`] records.
fn decode_work(
    path: &Path,
    w: &Work<'_>,
    chunks: &[&[u8]],
    block: &mut [f64],
    mmap: &[u8],
) -> Result<(), LogError> {
    use rayon::prelude::*;
    if w.n == 0 {
        return Ok(());
    }
    let rs = w.record_size;
    // The tasks: (records, index of the first, count).
    let mut tasks: Vec<(&[u8], usize, usize)> = Vec::new();
    let mut first = 0;
    'chunks: for c in chunks {
        for run in c.chunks(TASK_RECORDS * rs) {
            let count = (run.len() / rs).min(w.n - first);
            if count == 0 {
                break 'chunks;
            }
            tasks.push((&run[..count * rs], first, count));
            first += count;
        }
    }
    debug_assert_eq!(first, w.n);
    let mut outs: Vec<Vec<&mut [f64]>> = (0..tasks.len())
        .map(|_| Vec::with_capacity(w.columns.len()))
        .collect();
    for col in block.chunks_mut(w.n) {
        let mut rest = col;
        for (t, &(_, _, count)) in tasks.iter().enumerate() {
            let (a, b) = std::mem::take(&mut rest).split_at_mut(count);
            outs[t].push(a);
            rest = b;
        }
    }
    let failed = tasks
        .into_par_iter()
        .zip(outs)
        .map(|((recs, first, _), outs)| {
            for (c, (col, out)) in w.columns.iter().zip(outs).enumerate() {
                decode_column(col.kind, recs, rs, first, out);
                if let Some(cc) = col.conversion {
                    convert(cc, out, mmap).map_err(|e| (c, e))?;
                }
            }
            Ok(())
        })
        .find_map_first(|r: Result<(), (usize, String)>| r.err());
    match failed {
        None => Ok(()),
        Some((c, what)) => Err(LogError::from(MdfError::NotNumeric {
            path: path.to_path_buf(),
            channel: w.columns[c].name.clone(),
            group: w.group,
            what,
        })),
    }
}

impl Log {
    /// Writes the log as MDF 4.10 through [`fsio::atomic_write`]: one channel group named
    /// `vestim`, the `t` channel as its time master, every channel as a 64-bit float with
    /// its name, unit and description (as the channel comment). The values are written as
    /// they are, so asammdf reads back the same `f64` bits. The log must have a `t` channel.
    pub fn write_mdf(&self, path: &Path) -> Result<(), LogError> {
        let bytes = self.mdf_bytes()?;
        fsio::atomic_write(path, |w| std::io::Write::write_all(w, &bytes))?;
        Ok(())
    }

    /// The MDF 4 bytes that [`Log::write_mdf`] writes.
    pub fn mdf_bytes(&self) -> Result<Vec<u8>, LogError> {
        let t = self
            .index_of(super::channels::T)
            .ok_or_else(|| LogError::UnknownChannel {
                name: super::channels::T.into(),
                available: self.names().iter().map(|s| s.to_string()).collect(),
            })?;
        for (c, i) in self.channels().iter().zip(0..) {
            if let Some((sample, &value)) = self
                .column_at(i)
                .iter()
                .enumerate()
                .find(|(_, v)| !v.is_finite())
            {
                return Err(LogError::NonFinite {
                    channel: c.name.clone(),
                    sample,
                    value,
                });
            }
        }
        // The master first, then the other channels in log order.
        let order: Vec<usize> = std::iter::once(t)
            .chain((0..self.channels().len()).filter(|&i| i != t))
            .collect();
        let fail = |e: mdf4_rs::Error| LogError::MdfWrite(reason(&e));
        let mut w = MdfWriter::in_memory_with_capacity(self.len() * order.len() * 8 + 65536);
        w.init_mdf_file().map_err(fail)?;
        let cg = w.add_channel_group(None, |_| {}).map_err(fail)?;
        w.set_channel_group_name(&cg, "vestim").map_err(fail)?;
        let mut prev: Option<String> = None;
        for &i in &order {
            let info: &ChannelInfo = &self.channels()[i];
            let id = w
                .add_channel(&cg, prev.as_deref(), |ch| {
                    ch.data_type = DataType::FloatLE;
                    ch.name = Some(info.name.clone());
                    ch.bit_count = 64;
                })
                .map_err(fail)?;
            w.set_channel_unit(&id, &info.unit).map_err(fail)?;
            w.set_channel_comment(&id, &info.description)
                .map_err(fail)?;
            if i == t {
                w.set_time_channel(&id).map_err(fail)?;
            }
            prev = Some(id);
        }
        w.start_data_block_for_cg(&cg, 0).map_err(fail)?;
        let columns: Vec<&[f64]> = order.iter().map(|&i| self.column_at(i)).collect();
        let mut record = vec![DecodedValue::Float(0.0); order.len()];
        for r in 0..self.len() {
            for (slot, col) in record.iter_mut().zip(&columns) {
                *slot = DecodedValue::Float(col[r]);
            }
            w.write_record(&cg, &record).map_err(fail)?;
        }
        w.finish_data_block(&cg).map_err(fail)?;
        w.finalize().map_err(fail)?;
        Ok(w.into_inner().into_inner())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn xml_comments_give_their_text() {
        assert_eq!(
            strip_xml("<CNcomment>\n<TX>vehicle speed</TX>\n</CNcomment>"),
            "vehicle speed"
        );
        assert_eq!(strip_xml("plain\0"), "plain");
    }

    #[test]
    fn integers_at_bit_offsets_decode_signed_and_unsigned_in_both_byte_orders() {
        // Records of 3 bytes; a 12-bit field at bit 4 of bytes 0..2, raw 0xABC (2748 as
        // unsigned, -1348 as signed 12-bit); byte 2 is 0x7F.
        let le = [0xC0u8, 0xAB, 0x7F].repeat(3);
        let be = [0xAB, 0xC0, 0x7F].repeat(3);
        let int = |signed, be| Kind::Int {
            off: 0,
            width: 2,
            bit_off: 4,
            bits: 12,
            signed,
            be,
        };
        let mut out = [0.0; 3];
        decode_column(int(false, false), &le, 3, 0, &mut out);
        assert_eq!(out, [2748.0; 3]);
        decode_column(int(true, false), &le, 3, 0, &mut out);
        assert_eq!(out, [-1348.0; 3]);
        // Big-endian 0xABC0 >> 4 = 0xABC too.
        decode_column(int(true, true), &be, 3, 0, &mut out);
        assert_eq!(out, [-1348.0; 3]);
        decode_column(Kind::Virtual, &le, 3, 7, &mut out);
        assert_eq!(out, [7.0, 8.0, 9.0]);
    }

    #[test]
    fn written_mdf_reads_back_bit_for_bit() {
        let mut log = Log::new(vec![
            ChannelInfo::new("t", "s", "time"),
            ChannelInfo::new("vx", "m/s", "speed"),
        ]);
        // More records than one decoding task takes: the runs join up.
        let n = 3 * TASK_RECORDS + 17;
        for k in 0..n {
            log.push_row(&[k as f64 * 0.01, 20.0 + (k as f64 * 0.37).sin() / 3.0]);
        }
        let dir = std::env::temp_dir().join(format!("vestim-mdf-unit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.mf4");
        log.write_mdf(&path).unwrap();
        let all = read_signals(&path, None).unwrap();
        let sig = &all.signals;
        assert_eq!(sig.len(), 1);
        assert_eq!(sig[0].name, "vx");
        assert_eq!(sig[0].unit, "m/s");
        assert_eq!(sig[0].comment, "speed");
        assert_eq!(all.values(&sig[0]), log.column("vx").unwrap());
        assert_eq!(all.time(&sig[0]), log.column("t").unwrap());
        // The time master, then the channel: one buffer, column after column.
        assert_eq!(all.data.len(), 2 * n);
        // Every truncation is a clear error, never a panic.
        let bytes = std::fs::read(&path).unwrap();
        for cut in [0, 10, 63, 100, 200, 1000, bytes.len() / 2, bytes.len() - 8] {
            std::fs::write(&path, &bytes[..cut]).unwrap();
            let e = read_signals(&path, None).unwrap_err().to_string();
            assert!(e.contains("a.mf4"), "{cut}: {e}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// The byte offset of the data section of `bytes`' non-master channel block (`##CN`,
    /// cn_type 0): after the 24-byte header and the links.
    fn data_channel_section(bytes: &[u8]) -> usize {
        let mut at = 0;
        while let Some(k) = bytes[at..].windows(4).position(|w| w == b"##CN") {
            let b = at + k;
            let links = u64::from_le_bytes(bytes[b + 16..b + 24].try_into().unwrap()) as usize;
            let data = b + 24 + 8 * links;
            if bytes[data] == 0 {
                return data;
            }
            at = b + 4;
        }
        panic!("no data channel block");
    }

    #[test]
    fn a_channel_flagged_all_invalid_has_no_samples_and_a_0_bit_one_is_refused() {
        let mut log = Log::new(vec![
            ChannelInfo::new("t", "s", "time"),
            ChannelInfo::new("vx", "m/s", "speed"),
            ChannelInfo::new("ax", "m/s^2", "longitudinal acceleration"),
        ]);
        for k in 0..50 {
            log.push_row(&[k as f64 * 0.01, 20.0, 0.5]);
        }
        let dir = std::env::temp_dir().join(format!("vestim-mdf-flags-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("f.mf4");
        let clean = log.mdf_bytes().unwrap();
        let data = data_channel_section(&clean);
        // cn_flags (after type, sync, data type, bit offset, byte offset, bit count): bit 0.
        let mut bytes = clean.clone();
        bytes[data + 12] |= 1;
        std::fs::write(&path, &bytes).unwrap();
        let all = read_signals(&path, None).unwrap();
        let flagged: Vec<&Signal> = all
            .signals
            .iter()
            .filter(|s| all.values(s).is_empty())
            .collect();
        assert_eq!(flagged.len(), 1);
        let (name, other) = if flagged[0].name == "vx" {
            ("vx", "ax")
        } else {
            ("ax", "vx")
        };
        assert!(all.time(flagged[0]).is_empty());
        // Read without a map, the file is read without that channel (and says so).
        let (log, report) = crate::log::read_any_report(&path, None).unwrap();
        assert_eq!(log.names(), ["t", other]);
        assert!(
            report.notes[0].contains(&format!("`{name}` has no valid sample")),
            "{:?}",
            report.notes
        );
        // cn_bit_count 0.
        let mut bytes = clean;
        bytes[data + 8..data + 12].copy_from_slice(&0u32.to_le_bytes());
        std::fs::write(&path, &bytes).unwrap();
        let e = read_signals(&path, None).unwrap_err().to_string();
        assert!(e.contains("0-bit values") && e.contains(name), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
