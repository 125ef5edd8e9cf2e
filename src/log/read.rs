//! One way in for every log: [`read_any`] reads a CSV or an MDF 4 file, through a channel map
//! or not, and gives a [`Log`] with vestim's names, SI units and one time grid.
//!
//! Rules (the same for every command that reads logs):
//! - The format is told by the file's first bytes (`MDF     ` is MDF, anything else CSV).
//! - With a map, the mapped channels are read, renamed to vestim's names and converted from
//!   the map's unit to SI; a unit written in the file must agree with the map's. A CSV's
//!   columns that the map does not name but that carry a vestim channel's name pass as they
//!   are (the map needs only the lines of what it renames or converts); an MDF file's other
//!   channels are not read.
//! - Without a map an MDF channel with no valid sample (flagged all invalid) is left out with
//!   a note.
//! - Without a map, channels keep their names; one named like a vestim channel must be in
//!   vestim's SI unit (or have no unit): `vx [km/h]` is an error that says how to map it.
//! - MDF channels at different rates, or on different time masters, are interpolated
//!   linearly onto `t0 + k / rate` (rate from the map, else 100 Hz) over the time that every
//!   channel covers; channels that share one time master already at that rate are taken as
//!   logged, bit for bit. A gap, an interval longer than twice a channel's median interval
//!   (invalid samples count as missing), is never interpolated across: the read fails and
//!   lists the gaps, or with `gaps = "drop"` in the map leaves out the grid rows inside gaps
//!   and reports them.
//! - CSV rows are taken as they are (one time base).

use super::map::{ChannelMap, GapPolicy};
use super::mdf::{self, Signal};
use super::{channels, units, ChannelInfo, Log, LogError};
use std::path::Path;

/// What a read did beyond reading: resampling, dropped gaps, text tables left as codes.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReadReport {
    /// One sentence per note, for a person.
    pub notes: Vec<String>,
}

/// Reads a CSV or MDF 4 log, through the channel map at `map` when given (see the module
/// documentation for the rules).
pub fn read_any(path: &Path, map: Option<&Path>) -> Result<Log, LogError> {
    read_any_report(path, map).map(|(log, _)| log)
}

/// [`read_any`], with the report of what was resampled or dropped.
pub fn read_any_report(path: &Path, map: Option<&Path>) -> Result<(Log, ReadReport), LogError> {
    let map = map.map(ChannelMap::load).transpose()?;
    read_with_map(path, map.as_ref())
}

/// [`read_any_report`] for a table whose columns are the user's own (`vestim train`,
/// `predict`, `scan --data`): the same reading and map, but a column that happens to share a
/// vestim channel's name (`y`, `t`) keeps its unit; the model records it and `predict` checks
/// it against the model's.
pub fn read_table_report(path: &Path, map: Option<&Path>) -> Result<(Log, ReadReport), LogError> {
    let map = map.map(ChannelMap::load).transpose()?;
    let (log, report) = read_raw(path, map.as_ref())?;
    Ok((log, report))
}

/// [`read_any_report`] with a parsed map.
pub fn read_with_map(path: &Path, map: Option<&ChannelMap>) -> Result<(Log, ReadReport), LogError> {
    let (log, report) = read_raw(path, map)?;
    check_catalogue_units(path, log, map.is_some()).map(|log| (log, report))
}

/// Reads and maps, without the catalogue's unit rule.
fn read_raw(path: &Path, map: Option<&ChannelMap>) -> Result<(Log, ReadReport), LogError> {
    let mut head = [0u8; 8];
    let n = {
        use std::io::Read;
        let mut f = std::fs::File::open(path).map_err(|source| LogError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        f.read(&mut head).map_err(|source| LogError::Read {
            path: path.to_path_buf(),
            source,
        })?
    };
    let is_mdf = mdf::looks_like_mdf(&head[..n])
        || path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("mf4") || e.eq_ignore_ascii_case("mdf"));
    let mut report = ReadReport::default();
    let log = if is_mdf {
        read_mdf(path, map, &mut report)?
    } else {
        let log = Log::read_csv(path)?;
        match map {
            Some(m) => map_csv(path, &log, m)?,
            None => log,
        }
    };
    Ok((log, report))
}

/// A channel named like a vestim channel must carry vestim's SI unit (or none).
fn check_catalogue_units(path: &Path, mut log: Log, mapped: bool) -> Result<Log, LogError> {
    for c in &mut log.channels {
        let Some(info) = channels::describe(&c.name) else {
            continue;
        };
        if c.unit.is_empty() || c.unit == info.unit {
            continue;
        }
        match units::conversion(&c.unit, &info.unit) {
            Ok((1.0, 0.0)) => c.unit = info.unit.clone(), // another spelling of the SI unit
            conversion => {
                return Err(LogError::Unit(Box::new(super::UnitMismatch {
                    path: path.to_path_buf(),
                    channel: c.name.clone(),
                    found: c.unit.clone(),
                    expected: info.unit.clone(),
                    hint: if let Err(units::UnitError::Unknown { .. }) = conversion {
                        format!(
                            "[{}] is not a unit vestim knows (units: {}); write the column's unit as one of them",
                            c.unit,
                            units::known_units().join(" ")
                        )
                    } else if let Err(e) = conversion {
                        // A unit of another quantity: no map line converts it.
                        format!("{e}; is the column the channel its name says?")
                    } else if mapped {
                        format!(
                            "the map must convert it: add the line `{0} = {{ vestim = \"{0}\", unit = \"{1}\" }}`",
                            c.name, c.unit
                        )
                    } else {
                        format!(
                            "nothing is converted without a map; pass --map FILE with the line `{0} = {{ vestim = \"{0}\", unit = \"{1}\" }}` (`vestim channels --map-template` prints a map)",
                            c.name, c.unit
                        )
                    },
                })));
            }
        }
    }
    Ok(log)
}

/// The unit in the file agrees with the map's (the same spelling, or both mean the same).
fn check_file_unit(
    path: &Path,
    logger: &str,
    file_unit: &str,
    map_unit: &str,
) -> Result<(), LogError> {
    if file_unit.is_empty() || file_unit == map_unit {
        return Ok(());
    }
    let same = match (units::lookup(file_unit), units::lookup(map_unit)) {
        (Some(a), Some(b)) => a.si == b.si && a.factor == b.factor && a.offset == b.offset,
        _ => false,
    };
    if same {
        return Ok(());
    }
    Err(LogError::Unit(Box::new(super::UnitMismatch {
        path: path.to_path_buf(),
        channel: logger.to_owned(),
        found: file_unit.to_owned(),
        expected: map_unit.to_owned(),
        hint: "the map says the logger writes it in that unit; correct the map's `unit`".into(),
    })))
}

fn mapped_info(e: &super::map::MapEntry) -> ChannelInfo {
    let info = channels::describe(&e.vestim).expect("the map checked the name");
    let description = if e.logger == e.vestim && e.unit == e.si {
        info.description.clone()
    } else {
        format!(
            "{} (logger channel {} [{}])",
            info.description, e.logger, e.unit
        )
    };
    ChannelInfo::new(&e.vestim, &info.unit, &description)
}

fn map_csv(path: &Path, log: &Log, map: &ChannelMap) -> Result<Log, LogError> {
    let mut infos = Vec::new();
    let mut cols = Vec::new();
    let has_t_entry = map.entries.iter().any(|e| e.vestim == channels::T);
    if !has_t_entry {
        if let Some(i) = log.index_of(channels::T) {
            infos.push(log.channels()[i].clone());
            cols.push(log.column_at(i).to_vec());
        }
    }
    for e in &map.entries {
        let Some(i) = log.index_of(&e.logger) else {
            return Err(missing(path, map, &e.logger, &e.vestim, log.names()));
        };
        check_file_unit(path, &e.logger, &log.channels()[i].unit, &e.unit)?;
        let mut v = log.column_at(i).to_vec();
        units::convert_in_place(&mut v, &e.unit, &e.si).expect("the map checked the unit");
        infos.push(mapped_info(e));
        cols.push(v);
    }
    // Columns the map does not name that already carry a vestim channel's name pass as they
    // are (their unit is checked like any vestim channel's): a map needs only the lines of
    // the channels it renames or converts.
    for (i, c) in log.channels().iter().enumerate() {
        let named = map
            .entries
            .iter()
            .any(|e| e.logger == c.name || e.vestim == c.name);
        if !named && c.name != channels::T && channels::describe(&c.name).is_some() {
            infos.push(c.clone());
            cols.push(log.column_at(i).to_vec());
        }
    }
    Log::from_columns(infos, cols)
}

fn missing(
    path: &Path,
    map: &ChannelMap,
    logger: &str,
    vestim: &str,
    available: Vec<&str>,
) -> LogError {
    LogError::MissingChannel(Box::new(super::MissingChannel {
        path: path.to_path_buf(),
        map: map.origin.clone(),
        logger: logger.to_owned(),
        vestim: vestim.to_owned(),
        available: available.iter().map(|s| s.to_string()).collect(),
    }))
}

fn read_mdf(
    path: &Path,
    map: Option<&ChannelMap>,
    report: &mut ReadReport,
) -> Result<Log, LogError> {
    let default_map = ChannelMap::default();
    let wanted: Option<Vec<&str>> = map.map(|m| {
        m.entries
            .iter()
            .filter(|e| e.vestim != channels::T)
            .map(|e| e.logger.as_str())
            .collect()
    });
    let mdf::Signals {
        mut data,
        signals: mut all,
    } = mdf::read_signals(path, wanted.as_deref())?;
    let (infos, signals): (Vec<ChannelInfo>, Vec<Signal>) = match map {
        Some(m) => {
            let mut infos = Vec::new();
            let mut picked = Vec::new();
            for e in m.entries.iter().filter(|e| e.vestim != channels::T) {
                let Some(k) = all.iter().position(|s| s.name == e.logger) else {
                    let names = mdf::channel_names(path)?;
                    return Err(missing(
                        path,
                        m,
                        &e.logger,
                        &e.vestim,
                        names.iter().map(String::as_str).collect(),
                    ));
                };
                let s = all.swap_remove(k);
                check_file_unit(path, &e.logger, &s.unit, &e.unit)?;
                units::convert_in_place(&mut data[s.values.clone()], &e.unit, &e.si)
                    .expect("the map checked the unit");
                if s.text_table {
                    report.notes.push(format!(
                        "`{}` has a value-to-text table; vestim uses its numeric codes",
                        e.logger
                    ));
                }
                infos.push(mapped_info(e));
                picked.push(s);
            }
            (infos, picked)
        }
        None => {
            // Without a map every channel is read: one without samples (flagged all values
            // invalid by the logger) is left out with a note instead of failing the file.
            all.retain(|s| {
                let empty = s.values.is_empty();
                if empty {
                    report.notes.push(format!(
                        "`{}` has no valid sample (the logger flagged every value invalid); left out",
                        s.name
                    ));
                }
                !empty
            });
            let infos = all
                .iter()
                .map(|s| match channels::describe(&s.name) {
                    Some(c) if s.comment.is_empty() => {
                        ChannelInfo::new(&s.name, &s.unit, &c.description)
                    }
                    _ => ChannelInfo::new(&s.name, &s.unit, &s.comment),
                })
                .collect();
            (infos, all)
        }
    };
    let m = map.unwrap_or(&default_map);
    let mut all_infos = vec![channels::describe(channels::T).expect("t is in the catalogue")];
    all_infos.extend(infos);
    fn time_of<'a>(data: &'a [f64], s: &'a Signal) -> &'a [f64] {
        match &s.own_time {
            Some(t) => t,
            None => &data[s.time.clone()],
        }
    }
    let series: Vec<(&str, &[f64], &[f64])> = signals
        .iter()
        .map(|s| (s.name.as_str(), time_of(&data, s), &data[s.values.clone()]))
        .collect();
    if !series.is_empty() && on_one_grid(&series, m.rate_hz) {
        // Taken as logged: the time and the values are columns of the decoded buffer
        // already; put in the log's order in place, or gathered into a new buffer when the
        // buffer holds other columns too (several groups on one grid).
        drop(series);
        let mut cols = vec![signals[0].time.clone()];
        cols.extend(signals.iter().map(|s| s.values.clone()));
        let data = match columns_in_place(&mut data, &cols) {
            true => data,
            false => {
                let mut out = Vec::with_capacity(cols.len() * cols[0].len());
                for c in &cols {
                    out.extend_from_slice(&data[c.clone()]);
                }
                out
            }
        };
        return Log::from_flat(all_infos, data, cols[0].len());
    }
    let aligned = align(path, &series, m.rate_hz, m.gaps, report)?;
    let mut cols = vec![aligned.0];
    cols.extend(aligned.1);
    Log::from_columns(all_infos, cols)
}

/// Reorders `data` in place so that its columns are `cols` (ranges of one length into it),
/// one after another, when they are distinct whole columns that make up all of `data`.
/// False (and `data` untouched) otherwise.
fn columns_in_place(data: &mut [f64], cols: &[std::ops::Range<usize>]) -> bool {
    let n = cols[0].len();
    if n == 0 || data.len() != n * cols.len() {
        return false;
    }
    // perm[i]: the column now at place perm[i] goes to place i.
    let mut perm = Vec::with_capacity(cols.len());
    let mut seen = vec![false; cols.len()];
    for c in cols {
        if c.len() != n || c.start % n != 0 || std::mem::replace(&mut seen[c.start / n], true) {
            return false;
        }
        perm.push(c.start / n);
    }
    for i in 0..perm.len() {
        let mut j = perm[i];
        while j < i {
            j = perm[j];
        }
        if j != i {
            let (a, b) = data.split_at_mut(j * n);
            a[i * n..(i + 1) * n].swap_with_slice(&mut b[..n]);
        }
    }
    true
}

/// True when every series has the same time axis, increasing at `rate_hz` (within 1 % of
/// the period): then the series are taken as logged.
fn on_one_grid(series: &[(&str, &[f64], &[f64])], rate_hz: f64) -> bool {
    let dt = 1.0 / rate_hz;
    let first = series[0].1;
    series
        .iter()
        .all(|(_, t, v)| (std::ptr::eq(*t, first) || *t == first) && v.len() == t.len())
        && all_finite(first)
        && series.iter().all(|(_, _, v)| all_finite(v))
        && first
            .windows(2)
            .all(|w| ((w[1] - w[0]) - dt).abs() <= 0.01 * dt)
}

/// True when every value is finite, checked 64 values at a time without an early exit inside
/// a run (on the 22 M values of BENCHMARKS.md's MDF file: 106 M instructions with
/// `on_one_grid`'s other checks, against 157 M with one exit per value; still not vectorised).
fn all_finite(v: &[f64]) -> bool {
    v.chunks(64)
        .all(|c| c.iter().fold(true, |ok, x| ok & x.is_finite()))
}

/// How many times more rows than its longest channel has (at least 1000 samples counted) the
/// grid of [`align`] may have.
pub const MAX_UPSAMPLING: usize = 1000;

/// Brings series `(name, time, values)` onto one time grid (module documentation).
/// Returns the grid and one column per series.
pub fn align(
    path: &Path,
    series: &[(&str, &[f64], &[f64])],
    rate_hz: f64,
    gaps: GapPolicy,
    report: &mut ReadReport,
) -> Result<(Vec<f64>, Vec<Vec<f64>>), LogError> {
    let fail = |message: String| LogError::Resample {
        path: path.to_path_buf(),
        message,
    };
    if series.is_empty() {
        return Err(fail("no channels to read".into()));
    }
    for (name, t, v) in series {
        if t.len() != v.len() {
            return Err(fail(format!(
                "`{name}` has {} values but {} time stamps",
                v.len(),
                t.len()
            )));
        }
        if t.is_empty() {
            return Err(fail(format!(
                "`{name}` has no samples (none logged, or every value flagged invalid)"
            )));
        }
        if let Some(k) = t
            .windows(2)
            .position(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater))
        {
            return Err(fail(format!(
                "`{name}`: time stamps do not increase at sample {} ({} s then {} s)",
                k + 1,
                t[k],
                t[k + 1]
            )));
        }
        if let Some(k) = v.iter().position(|x| !x.is_finite()) {
            return Err(fail(format!(
                "`{name}` sample {k} is {}; logs hold finite numbers only",
                v[k]
            )));
        }
        if let Some(k) = t.iter().position(|x| !x.is_finite()) {
            return Err(fail(format!(
                "`{name}` time stamp {k} is {}; logs hold finite times only",
                t[k]
            )));
        }
    }
    let dt = 1.0 / rate_hz;
    if on_one_grid(series, rate_hz) {
        let t = series[0].1.to_vec();
        return Ok((t, series.iter().map(|(_, _, v)| v.to_vec()).collect()));
    }
    let start = series
        .iter()
        .map(|(_, t, _)| t[0])
        .fold(f64::NEG_INFINITY, f64::max);
    let end = series
        .iter()
        .map(|(_, t, _)| t[t.len() - 1])
        .fold(f64::INFINITY, f64::min);
    if start > end {
        return Err(fail(format!(
            "the channels do not overlap in time (the latest starts at {start} s, the earliest ends at {end} s)"
        )));
    }
    // A grid far longer than any channel's samples is a unit or rate mistake (a time channel
    // in microseconds labelled seconds, a rate of 100 kHz for a 100 Hz logger), and would
    // only exhaust the memory.
    let rows = ((end - start) * rate_hz + 1e-9).floor() + 1.0;
    let most = series.iter().map(|(_, t, _)| t.len()).max().unwrap_or(0);
    let limit = (MAX_UPSAMPLING * most.max(1000)) as f64;
    if rows > limit {
        return Err(fail(format!(
            "resampling {:.6} s at {rate_hz} Hz would make {rows:.0} rows, more than {MAX_UPSAMPLING} times the longest channel's {most} samples; check the time channel's unit and the map's rate_hz",
            end - start
        )));
    }
    let n = rows as usize;
    let grid: Vec<f64> = (0..n).map(|k| start + k as f64 * dt).collect();
    let mut in_gap = vec![false; n];
    let mut gap_list: Vec<String> = Vec::new();
    let mut cols = Vec::with_capacity(series.len());
    let mut rates = Vec::new();
    for (name, t, v) in series {
        let mut diffs: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
        let period = if diffs.is_empty() {
            dt
        } else {
            let mid = diffs.len() / 2;
            *diffs.select_nth_unstable_by(mid, f64::total_cmp).1
        };
        rates.push(format!("{name} {:.4} Hz", 1.0 / period));
        let mut col = Vec::with_capacity(n);
        let mut j = 0usize;
        for (k, &tk) in grid.iter().enumerate() {
            while j + 1 < t.len() && t[j + 1] <= tk {
                j += 1;
            }
            if t[j] == tk || j + 1 == t.len() {
                col.push(v[j]);
                continue;
            }
            let (t0, t1) = (t[j], t[j + 1]);
            if t1 - t0 > 2.0 * period {
                if !in_gap[k] && gap_list.len() < 20 {
                    let note = format!(
                        "`{name}` has no sample from {t0} s to {t1} s ({:.3} s)",
                        t1 - t0
                    );
                    if gap_list.last() != Some(&note) {
                        gap_list.push(note);
                    }
                }
                in_gap[k] = true;
            }
            let w = (tk - t0) / (t1 - t0);
            col.push(v[j] + w * (v[j + 1] - v[j]));
        }
        cols.push(col);
    }
    let dropped = in_gap.iter().filter(|g| **g).count();
    if dropped > 0 {
        gap_list.dedup();
        match gaps {
            GapPolicy::Error => {
                return Err(LogError::Gaps {
                    path: path.to_path_buf(),
                    gaps: gap_list,
                })
            }
            GapPolicy::Drop => {
                report.notes.push(format!(
                    "left out {dropped} of {n} grid rows inside gaps: {}",
                    gap_list.join("; ")
                ));
                let keep = |c: Vec<f64>| -> Vec<f64> {
                    c.into_iter()
                        .zip(&in_gap)
                        .filter(|(_, g)| !**g)
                        .map(|(x, _)| x)
                        .collect()
                };
                let grid = keep(grid);
                let cols = cols.into_iter().map(keep).collect();
                return Ok((grid, cols));
            }
        }
    }
    report.notes.push(format!(
        "resampled {} channels onto {rate_hz} Hz from {start} s to {} s by linear interpolation (logged at {})",
        series.len(),
        grid[n - 1],
        rates.join(", ")
    ));
    Ok((grid, cols))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_are_put_in_order_in_place_only_when_they_fill_the_buffer() {
        // Four columns of 3: A B C D; wanted D A C B (every cycle length up to 3).
        let col = |k: usize| (0..3).map(move |i| (10 * k + i) as f64);
        let mut data: Vec<f64> = (0..4).flat_map(col).collect();
        let order = [3, 0, 2, 1];
        let cols: Vec<_> = order.iter().map(|&k| k * 3..k * 3 + 3).collect();
        assert!(columns_in_place(&mut data, &cols));
        let want: Vec<f64> = order.iter().flat_map(|&k| col(k)).collect();
        assert_eq!(data, want);
        for order in [[1, 2, 0, 3], [2, 0, 1, 3], [1, 0, 3, 2]] {
            let mut data: Vec<f64> = (0..4).flat_map(col).collect();
            let cols: Vec<_> = order.iter().map(|&k| k * 3..k * 3 + 3).collect();
            assert!(columns_in_place(&mut data, &cols));
            assert_eq!(data, order.iter().flat_map(|&k| col(k)).collect::<Vec<_>>());
        }
        // A column left out, a column twice, or a range off the column grid: untouched.
        let orig: Vec<f64> = (0..4).flat_map(col).collect();
        for cols in [
            vec![0..3, 3..6, 6..9],
            vec![0..3, 0..3, 6..9, 9..12],
            vec![1..4, 3..6, 6..9, 9..12],
        ] {
            let mut data = orig.clone();
            assert!(!columns_in_place(&mut data, &cols));
            assert_eq!(data, orig);
        }
    }

    #[test]
    fn slower_channels_are_interpolated_onto_the_grid() {
        let t100: Vec<f64> = (0..11).map(|k| k as f64 * 0.01).collect();
        let v100: Vec<f64> = t100.iter().map(|t| 3.0 * t).collect();
        let t50: Vec<f64> = (0..6).map(|k| k as f64 * 0.02).collect();
        let v50: Vec<f64> = t50.iter().map(|t| 1.0 - t).collect();
        let mut r = ReadReport::default();
        let (grid, cols) = align(
            Path::new("x"),
            &[("a", &t100, &v100), ("b", &t50, &v50)],
            100.0,
            GapPolicy::Error,
            &mut r,
        )
        .unwrap();
        assert_eq!(grid, t100);
        assert_eq!(cols[0], v100, "samples on the grid are taken bit for bit");
        for (t, b) in grid.iter().zip(&cols[1]) {
            assert!((b - (1.0 - t)).abs() < 1e-12);
        }
        assert!(r.notes[0].contains("b 50.0000 Hz"), "{:?}", r.notes);
    }

    #[test]
    fn gaps_are_errors_or_dropped_never_filled() {
        let t: Vec<f64> = (0..20)
            .filter(|k| !(8..12).contains(k))
            .map(|k| k as f64 * 0.01)
            .collect();
        let v: Vec<f64> = t.iter().map(|t| t * t).collect();
        let tf: Vec<f64> = (0..20).map(|k| k as f64 * 0.01).collect();
        let vf = tf.clone();
        let series = [("full", &tf[..], &vf[..]), ("holey", &t[..], &v[..])];
        let mut r = ReadReport::default();
        let e = align(Path::new("x.mf4"), &series, 100.0, GapPolicy::Error, &mut r)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`holey` has no sample from 0.07 s to 0.12 s"),
            "{e}"
        );
        let (grid, cols) =
            align(Path::new("x.mf4"), &series, 100.0, GapPolicy::Drop, &mut r).unwrap();
        assert_eq!(grid.len(), 16);
        assert!(!grid.iter().any(|&g| g > 0.075 && g < 0.115));
        assert_eq!(cols[1].len(), 16);
        assert!(r.notes[0].contains("left out 4 of 20"), "{:?}", r.notes);
    }

    #[test]
    fn infinite_times_and_absurd_grids_are_errors_not_panics() {
        let t: Vec<f64> = vec![0.0, 0.01, f64::INFINITY];
        let v = vec![1.0, 2.0, 3.0];
        let tb: Vec<f64> = vec![0.0, 0.02];
        let vb = vec![1.0, 2.0];
        let mut r = ReadReport::default();
        let e = align(
            Path::new("x.mf4"),
            &[("a", &t, &v), ("b", &tb, &vb)],
            100.0,
            GapPolicy::Error,
            &mut r,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("`a` time stamp 2 is inf"), "{e}");
        // Microseconds read as seconds: 2 s of a 100 Hz log becomes 2e6 s.
        let t: Vec<f64> = (0..200).map(|k| k as f64 * 1e4).collect();
        let t2: Vec<f64> = (0..100).map(|k| k as f64 * 2e4).collect();
        let (v, v2) = (vec![0.0; 200], vec![0.0; 100]);
        let e = align(
            Path::new("x.mf4"),
            &[("a", &t, &v), ("b", &t2, &v2)],
            100.0,
            GapPolicy::Error,
            &mut r,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("check the time channel's unit"), "{e}");
    }

    #[test]
    fn a_csv_map_needs_only_the_lines_of_what_it_converts() {
        let dir = std::env::temp_dir().join(format!("vestim-read-map-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let csv = dir.join("g.csv");
        std::fs::write(
            &csv,
            "t [s],ax [m/s^2],ay [g],note [-]\n0,1.5,0.5,3\n0.01,1.5,1,3\n",
        )
        .unwrap();
        // Without a map the hint's line is all the map needs.
        let e = read_any(&csv, None).unwrap_err().to_string();
        assert!(e.contains("ay = { vestim = \"ay\", unit = \"g\" }"), "{e}");
        let map = dir.join("map.toml");
        std::fs::write(&map, "[channels]\nay = { vestim = \"ay\", unit = \"g\" }\n").unwrap();
        let log = read_any(&csv, Some(&map)).unwrap();
        assert_eq!(log.names(), ["t", "ay", "ax"]);
        assert_eq!(log.column("ax").unwrap(), [1.5, 1.5]);
        assert_eq!(log.column("ay").unwrap(), [0.5 * 9.80665, 9.80665]);
        // An unknown unit, or one of another quantity, says so, instead of a map line that
        // would fail too.
        std::fs::write(&csv, "t [s],ay [furlongs]\n0,1\n0.01,1\n").unwrap();
        let e = read_any(&csv, None).unwrap_err().to_string();
        assert!(e.contains("[furlongs] is not a unit vestim knows"), "{e}");
        std::fs::write(&csv, "t [s],ay [deg]\n0,1\n0.01,1\n").unwrap();
        let e = read_any(&csv, None).unwrap_err().to_string();
        assert!(e.contains("angle") && !e.contains("--map"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
