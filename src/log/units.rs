//! Units of logged channels: one table from the units loggers write (km/h, deg, g, rpm, ...)
//! to the SI unit vestim keeps inside, and the check that a unit fits a channel's kind.
//!
//! Every conversion is `si = factor * value + offset`. The kind of a unit (speed, angle,
//! ...) is that of its SI unit, so `km/h` fits `vx` (m/s) and `deg` does not.
//!
//! ```
//! use vestim::log::units;
//! assert_eq!(units::to_si("km/h", 36.0, "m/s").unwrap(), 10.0);
//! assert!(units::to_si("deg", 1.0, "m/s").is_err());
//! ```

/// One row of the table: a unit as loggers spell it, its SI unit and the conversion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Unit {
    /// The spelling, e.g. `km/h`.
    pub name: &'static str,
    /// The SI unit vestim uses for this kind of quantity, spelled as in vestim's logs.
    pub si: &'static str,
    /// `si = factor * value + offset`.
    pub factor: f64,
    /// See `factor`.
    pub offset: f64,
}

const DEG: f64 = std::f64::consts::PI / 180.0;
const RPM: f64 = 2.0 * std::f64::consts::PI / 60.0;
/// Standard gravity (ISO 80000-3) [m/s^2].
pub const G0: f64 = 9.80665;

const fn u(name: &'static str, si: &'static str, factor: f64) -> Unit {
    Unit {
        name,
        si,
        factor,
        offset: 0.0,
    }
}

/// The table. The SI spellings are those of vestim's channel catalogue.
pub const TABLE: &[Unit] = &[
    // time
    u("s", "s", 1.0),
    u("ms", "s", 1e-3),
    u("us", "s", 1e-6),
    u("min", "s", 60.0),
    u("h", "s", 3600.0),
    // length
    u("m", "m", 1.0),
    u("mm", "m", 1e-3),
    u("cm", "m", 1e-2),
    u("km", "m", 1e3),
    u("in", "m", 0.0254),
    u("ft", "m", 0.3048),
    u("mi", "m", 1609.344),
    // speed
    u("m/s", "m/s", 1.0),
    u("km/h", "m/s", 1.0 / 3.6),
    u("kph", "m/s", 1.0 / 3.6),
    u("kmh", "m/s", 1.0 / 3.6),
    u("mph", "m/s", 0.44704),
    u("ft/s", "m/s", 0.3048),
    // acceleration
    u("m/s^2", "m/s^2", 1.0),
    u("m/s2", "m/s^2", 1.0),
    u("m/s²", "m/s^2", 1.0),
    u("g", "m/s^2", G0),
    u("ft/s^2", "m/s^2", 0.3048),
    // angle
    u("rad", "rad", 1.0),
    u("deg", "rad", DEG),
    u("°", "rad", DEG),
    u("mrad", "rad", 1e-3),
    // angular speed
    u("rad/s", "rad/s", 1.0),
    u("deg/s", "rad/s", DEG),
    u("°/s", "rad/s", DEG),
    u("rpm", "rad/s", RPM),
    u("1/min", "rad/s", RPM),
    u("rev/s", "rad/s", 2.0 * std::f64::consts::PI),
    // force
    u("N", "N", 1.0),
    u("kN", "N", 1e3),
    u("daN", "N", 10.0),
    u("lbf", "N", 4.448_221_615_260_5),
    // torque
    u("N m", "N m", 1.0),
    u("Nm", "N m", 1.0),
    u("N*m", "N m", 1.0),
    u("N.m", "N m", 1.0),
    u("kN m", "N m", 1e3),
    u("lbf ft", "N m", 1.355_817_948_331_400_4),
    // dimensionless ratios
    u("-", "-", 1.0),
    u("1", "-", 1.0),
    u("%", "-", 0.01),
    // mass, temperature (not among vestim's channels, but common in logs)
    u("kg", "kg", 1.0),
    u("t", "kg", 1e3),
    u("K", "K", 1.0),
    Unit {
        name: "degC",
        si: "K",
        factor: 1.0,
        offset: 273.15,
    },
    Unit {
        name: "°C",
        si: "K",
        factor: 1.0,
        offset: 273.15,
    },
];

/// Why a unit cannot be used for a channel.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UnitError {
    /// A unit the table does not know.
    #[error("unknown unit [{unit}]; known units: {}", known_units().join(", "))]
    Unknown {
        /// The unit.
        unit: String,
    },
    /// A known unit of another kind than the channel's.
    #[error("[{unit}] is a unit of {found_kind} but the channel is in [{expected}] ({expected_kind}); units of {expected_kind}: {}", units_of(expected).join(", "))]
    WrongKind {
        /// The unit given.
        unit: String,
        /// The quantity it measures.
        found_kind: &'static str,
        /// The channel's SI unit.
        expected: String,
        /// The quantity the channel measures.
        expected_kind: &'static str,
    },
}

/// The table row of a unit spelling (exact match, then ignoring ASCII case and spaces).
pub fn lookup(unit: &str) -> Option<&'static Unit> {
    let unit = unit.trim();
    TABLE.iter().find(|u| u.name == unit).or_else(|| {
        let squash = |s: &str| s.replace(' ', "").to_ascii_lowercase();
        let want = squash(unit);
        // Ignoring case only for spellings of three characters or more (`KM/H`, `Deg/s`,
        // `RPM`, `DEG` are common): in a short one the case is the unit (`mm` is not `Mm`,
        // `g` is not `G`, `ms` is not `MS`), so a short spelling must match exactly.
        if want.chars().count() < 3 {
            return None;
        }
        let hits: Vec<&Unit> = TABLE.iter().filter(|u| squash(u.name) == want).collect();
        (hits.len() == 1).then(|| hits[0])
    })
}

/// The kind of quantity an SI unit measures (for messages).
pub fn kind(si: &str) -> &'static str {
    match si {
        "s" => "time",
        "m" => "length",
        "m/s" => "speed",
        "m/s^2" => "acceleration",
        "rad" => "angle",
        "rad/s" => "angular speed",
        "N" => "force",
        "N m" => "torque",
        "-" => "a ratio (dimensionless)",
        "kg" => "mass",
        "K" => "temperature",
        _ => "an unknown quantity",
    }
}

/// Every unit spelling in the table.
pub fn known_units() -> Vec<&'static str> {
    TABLE.iter().map(|u| u.name).collect()
}

/// The spellings of the units that convert to `si`.
pub fn units_of(si: &str) -> Vec<&'static str> {
    TABLE
        .iter()
        .filter(|u| u.si == si)
        .map(|u| u.name)
        .collect()
}

/// The conversion `(factor, offset)` from `unit` to the SI unit `si` of a channel.
pub fn conversion(unit: &str, si: &str) -> Result<(f64, f64), UnitError> {
    let from = lookup(unit).ok_or_else(|| UnitError::Unknown {
        unit: unit.to_owned(),
    })?;
    let target = lookup(si).map_or(si, |t| t.si);
    if from.si != target {
        return Err(UnitError::WrongKind {
            unit: unit.to_owned(),
            found_kind: kind(from.si),
            expected: si.to_owned(),
            expected_kind: kind(target),
        });
    }
    Ok((from.factor, from.offset))
}

/// One value converted from `unit` to the SI unit `si`.
pub fn to_si(unit: &str, value: f64, si: &str) -> Result<f64, UnitError> {
    let (factor, offset) = conversion(unit, si)?;
    Ok(factor * value + offset)
}

/// Converts samples in place from `unit` to `si`; an identity conversion leaves them
/// untouched (bit for bit).
pub fn convert_in_place(values: &mut [f64], unit: &str, si: &str) -> Result<(), UnitError> {
    let (factor, offset) = conversion(unit, si)?;
    if factor != 1.0 || offset != 0.0 {
        for v in values {
            *v = factor * *v + offset;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn logger_units_convert_to_si() {
        assert_eq!(to_si("km/h", 36.0, "m/s").unwrap(), 10.0);
        assert!((to_si("mph", 1.0, "m/s").unwrap() - 0.44704).abs() < 1e-15);
        assert!((to_si("deg", 180.0, "rad").unwrap() - std::f64::consts::PI).abs() < 1e-15);
        assert!(
            (to_si("deg/s", 90.0, "rad/s").unwrap() - std::f64::consts::FRAC_PI_2).abs() < 1e-15
        );
        assert_eq!(to_si("g", 1.0, "m/s^2").unwrap(), 9.80665);
        assert!((to_si("rpm", 60.0, "rad/s").unwrap() - 2.0 * std::f64::consts::PI).abs() < 1e-15);
        assert_eq!(to_si("kN", 3.5, "N").unwrap(), 3500.0);
        assert_eq!(to_si("%", 50.0, "-").unwrap(), 0.5);
        assert_eq!(to_si("Nm", 2.0, "N m").unwrap(), 2.0);
        assert_eq!(to_si("KM/H", 3.6, "m/s").unwrap(), 1.0);
        assert_eq!(
            to_si("RPM", 60.0, "rad/s").unwrap(),
            to_si("rpm", 60.0, "rad/s").unwrap()
        );
        // In a short spelling the case is the unit: Mm (megametre) is not mm, G is not g.
        for short in ["Mm", "MM", "G", "MS", "KM", "nm", "NM", "n m"] {
            assert!(lookup(short).is_none(), "{short}");
        }
        assert_eq!(to_si("degC", 0.0, "K").unwrap(), 273.15);
    }

    #[test]
    fn every_table_unit_fits_its_own_si_unit_and_no_other_kind() {
        for u in TABLE {
            assert!(lookup(u.si).is_some(), "{} has no SI row", u.si);
            assert!(conversion(u.name, u.si).is_ok(), "{}", u.name);
            assert_ne!(kind(u.si), "an unknown quantity", "{}", u.si);
        }
        let e = conversion("deg", "m/s").unwrap_err().to_string();
        assert!(
            e.contains("angle") && e.contains("speed") && e.contains("km/h"),
            "{e}"
        );
        let e = conversion("furlong", "m").unwrap_err().to_string();
        assert!(e.contains("unknown unit [furlong]"), "{e}");
    }

    #[test]
    fn identity_conversion_keeps_bits() {
        let mut v = vec![0.1, -3.3e-7, 1e300];
        let before = v.clone();
        convert_in_place(&mut v, "m/s", "m/s").unwrap();
        assert_eq!(v, before);
    }
}
