//! Channel maps: which logger channel is which vestim channel, in which unit, and how
//! channels at different rates are brought onto one time grid.
//!
//! A map is a TOML file (`vestim channels --map-template` prints one to fill in):
//!
//! ```toml
//! [resample]
//! rate_hz = 100      # the time grid for channels logged at other rates
//! gaps = "error"     # or "drop": leave out the grid rows inside a gap (and say so)
//!
//! [channels]
//! VehSpd = { vestim = "vx", unit = "km/h" }
//! YawRate = { vestim = "yaw_rate", unit = "deg/s" }
//! ```
//!
//! The left side is the channel's name in the logger's file (quote it when it has dots or
//! spaces: `"Body.AccLat"`), `vestim` one of vestim's channels (`vestim channels` lists them)
//! and `unit` the logger's unit, converted to vestim's SI unit by [`super::units`].
//! A unit that does not fit the channel's kind, a vestim channel named twice, an unknown
//! vestim channel or key: an error when the map is read.

use super::{channels, units, LogError};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// What to do with the grid times where a channel has a gap (no sample for longer than
/// twice its usual interval).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GapPolicy {
    /// Refuse the log and list the gaps (the default).
    #[default]
    Error,
    /// Leave out the grid rows inside gaps; the read report lists them.
    Drop,
}

/// One map entry.
#[derive(Debug, Clone, PartialEq)]
pub struct MapEntry {
    /// The channel's name in the logger's file.
    pub logger: String,
    /// vestim's channel name.
    pub vestim: String,
    /// The logger's unit.
    pub unit: String,
    /// vestim's SI unit for the channel.
    pub si: String,
}

/// A channel map (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelMap {
    /// Entries in the file's order (sorted by logger name).
    pub entries: Vec<MapEntry>,
    /// The time grid \[Hz\] (default 100, vestim's rate).
    pub rate_hz: f64,
    /// What to do with gaps.
    pub gaps: GapPolicy,
    /// Where the map came from (for messages).
    pub origin: PathBuf,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMap {
    #[serde(default)]
    resample: RawResample,
    #[serde(default)]
    channels: BTreeMap<String, RawEntry>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawResample {
    rate_hz: Option<f64>,
    #[serde(default)]
    gaps: GapPolicy,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEntry {
    vestim: String,
    unit: String,
}

/// The default time grid \[Hz\]: vestim's simulator and estimators run at 100 Hz.
pub const DEFAULT_RATE_HZ: f64 = 100.0;

impl Default for ChannelMap {
    fn default() -> Self {
        ChannelMap {
            entries: Vec::new(),
            rate_hz: DEFAULT_RATE_HZ,
            gaps: GapPolicy::Error,
            origin: PathBuf::new(),
        }
    }
}

impl ChannelMap {
    /// Reads a map file.
    pub fn load(path: &Path) -> Result<ChannelMap, LogError> {
        let text = std::fs::read_to_string(path).map_err(|source| LogError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        ChannelMap::parse(&text, path)
    }

    /// Parses map text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &Path) -> Result<ChannelMap, LogError> {
        let err = |message: String| LogError::Map {
            path: origin.to_path_buf(),
            message,
        };
        let raw: RawMap = toml::from_str(text).map_err(|e| err(e.to_string()))?;
        let rate_hz = raw.resample.rate_hz.unwrap_or(DEFAULT_RATE_HZ);
        if !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= 100_000.0) {
            return Err(err(format!(
                "[resample] rate_hz = {rate_hz}: give a rate in Hz between 0 and 100000, e.g. 100"
            )));
        }
        let mut entries = Vec::new();
        let mut by_vestim: BTreeMap<String, String> = BTreeMap::new();
        for (logger, e) in raw.channels {
            let Some(info) = channels::describe(&e.vestim) else {
                return Err(err(format!(
                    "[channels] `{logger}`: `{}` is not a vestim channel; `vestim channels` lists them",
                    e.vestim
                )));
            };
            if let Some(first) = by_vestim.insert(e.vestim.clone(), logger.clone()) {
                return Err(err(format!(
                    "[channels] vestim channel `{}` is named twice, by `{first}` and by `{logger}`; keep one",
                    e.vestim
                )));
            }
            units::conversion(&e.unit, &info.unit).map_err(|u| {
                err(format!(
                    "[channels] `{logger}` (vestim `{}`): {u}",
                    e.vestim
                ))
            })?;
            entries.push(MapEntry {
                logger,
                vestim: e.vestim,
                unit: e.unit,
                si: info.unit,
            });
        }
        Ok(ChannelMap {
            entries,
            rate_hz,
            gaps: raw.resample.gaps,
            origin: origin.to_path_buf(),
        })
    }

    /// The entry of a logger channel.
    pub fn by_logger(&self, logger: &str) -> Option<&MapEntry> {
        self.entries.iter().find(|e| e.logger == logger)
    }

    /// The logger names of the entries.
    pub fn logger_names(&self) -> Vec<&str> {
        self.entries.iter().map(|e| e.logger.as_str()).collect()
    }
}

/// The channels the integrated estimator reads (written uncommented in the template).
const ESTIMATOR_INPUTS: &[&str] = &[
    channels::AX,
    channels::AY,
    channels::DELTA_SW,
    channels::VX,
    channels::YAW_RATE,
    channels::OMEGA_FL,
    channels::OMEGA_FR,
    channels::OMEGA_RL,
    channels::OMEGA_RR,
];

/// A map to fill in: every vestim channel, those the estimators read as entries that map a
/// channel to itself in SI units (a valid map as it is), the others commented out.
pub fn template() -> String {
    let mut s = String::from(
        "# vestim channel map: the logger's channel name = { vestim channel, the logger's unit }.\n\
         # Replace each left-hand name by the channel's name in your log (quote names with dots\n\
         # or spaces) and the unit by the one your logger writes; vestim converts it to SI.\n\
         # Units: ",
    );
    s.push_str(&units::known_units().join(" "));
    s.push_str(
        "\n# Use it with --map FILE on train, predict, train-estimators, evaluate, estimate, diagnose, scan.\n\n\
         [resample]\n\
         # Channels logged at other rates are interpolated linearly onto a grid at this rate\n\
         # over the time that all mapped channels cover.\n\
         rate_hz = 100\n\
         # A gap (no sample for more than twice a channel's usual interval): \"error\" refuses\n\
         # the log, \"drop\" leaves out the grid rows inside gaps and reports them.\n\
         gaps = \"error\"\n\n\
         [channels]\n\
         # MDF files: time comes from each channel group's time master, so no entry for `t`.\n\
         # CSV files: map the time column too, e.g. Time = { vestim = \"t\", unit = \"s\" }.\n",
    );
    for c in channels::catalogue() {
        let line = format!(
            "{:<22} = {{ vestim = {:<18} unit = {:<9} }}  # {}\n",
            toml_key(&c.name),
            format!("\"{}\",", c.name),
            format!("\"{}\"", c.unit),
            c.description
        );
        if ESTIMATOR_INPUTS.contains(&c.name.as_str()) {
            s.push_str(&line);
        } else {
            s.push_str("# ");
            s.push_str(&line);
        }
    }
    s
}

fn toml_key(name: &str) -> String {
    if name
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        name.to_owned()
    } else {
        format!("\"{name}\"")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<ChannelMap, LogError> {
        ChannelMap::parse(s, Path::new("m.toml"))
    }

    #[test]
    fn template_is_a_valid_map_of_the_estimator_inputs() {
        let m = parse(&template()).unwrap();
        assert_eq!(m.entries.len(), ESTIMATOR_INPUTS.len());
        assert_eq!(m.rate_hz, 100.0);
        assert_eq!(m.gaps, GapPolicy::Error);
        assert_eq!(m.by_logger("vx").unwrap().unit, "m/s");
    }

    #[test]
    fn bad_maps_are_clear_errors() {
        let e = parse("[channels]\nA = { vestim = \"vx\", unit = \"km/h\" }\nA = { vestim = \"ax\", unit = \"g\" }\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("m.toml") && e.to_lowercase().contains("duplicate"),
            "{e}"
        );
        let e = parse("[channels]\nA = { vestim = \"vx\", unit = \"km/h\" }\nB = { vestim = \"vx\", unit = \"mph\" }\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`vx` is named twice") && e.contains("`A`") && e.contains("`B`"),
            "{e}"
        );
        let e = parse("[channels]\nA = { vestim = \"vx\", unit = \"deg\" }\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("[deg] is a unit of angle") && e.contains("speed"),
            "{e}"
        );
        let e = parse("[channels]\nA = { vestim = \"speedo\", unit = \"m/s\" }\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("`speedo` is not a vestim channel"), "{e}");
        let e = parse("[resample]\nrate_hz = -5\n").unwrap_err().to_string();
        assert!(e.contains("rate_hz"), "{e}");
        let e = parse("[resample]\ngaps = \"fill\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("gaps") || e.contains("fill"), "{e}");
        let e = parse("[channels]\nA = { vestim = \"vx\", units = \"m/s\" }\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("units"), "{e}");
    }
}
