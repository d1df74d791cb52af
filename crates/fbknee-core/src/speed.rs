//! Walking speeds as text, the one home of their units (`km/h`, `m/s`) for every front end:
//! a single speed with its unit ([`Speed`], `2.2km/h`, `0.61m/s`, spaces allowed between the
//! two) and the speeds of a sweep ([`parse_speeds`]: a range `1.0:4.0:0.2km/h` or a list
//! `2.0,2.2,2.4km/h`). A bare number, any other unit, a non-finite or non-positive value is
//! refused with a message that shows the accepted forms. km/h become m/s by
//! [`kmh_to_mps`] only, so a speed given as text and the same speed given as a number in
//! km/h are the same float.

use std::fmt;

use crate::error::{Cut, Error};
use crate::gait::kmh_to_mps;

/// The units a speed may carry, with their factor to km/h.
const UNITS: [(&str, f64); 2] = [("km/h", 1.0), ("m/s", 3.6)];

/// A positive, finite walking speed, stored in m/s.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd)]
pub struct Speed {
    mps: f64,
}

impl Speed {
    /// A speed in m/s (positive and finite).
    pub fn from_mps(mps: f64) -> Result<Speed, SpeedError> {
        if mps.is_finite() && mps > 0.0 {
            Ok(Speed { mps })
        } else {
            Err(SpeedError::NotPositive(format!(
                "{} m/s",
                crate::error::Num(mps)
            )))
        }
    }

    /// A speed in km/h (positive and finite).
    pub fn from_kmh(kmh: f64) -> Result<Speed, SpeedError> {
        if kmh.is_finite() && kmh > 0.0 {
            Ok(Speed {
                mps: kmh_to_mps(kmh),
            })
        } else {
            Err(SpeedError::NotPositive(format!(
                "{} km/h",
                crate::error::Num(kmh)
            )))
        }
    }

    /// The speed in m/s.
    pub fn mps(self) -> f64 {
        self.mps
    }

    /// The speed in km/h.
    pub fn kmh(self) -> f64 {
        self.mps * 3.6
    }
}

impl fmt::Display for Speed {
    /// `2.200 km/h (0.6111 m/s)`; in exponent form outside 0.001 to 1e6 km/h
    /// (`1.000e300 km/h (2.778e299 m/s)`, not 301 digits).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if (1e-3..1e6).contains(&self.kmh()) {
            write!(f, "{:.3} km/h ({:.4} m/s)", self.kmh(), self.mps)
        } else {
            write!(f, "{:.3e} km/h ({:.3e} m/s)", self.kmh(), self.mps)
        }
    }
}

/// Why a speed was refused.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SpeedError {
    /// No unit after the number.
    NoUnit,
    /// A unit that is not `km/h` or `m/s`.
    UnknownUnit(String),
    /// The part before the unit is not a number.
    NotANumber(String),
    /// Zero, negative, NaN or infinite.
    NotPositive(String),
}

impl fmt::Display for SpeedError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        const FORMS: &str = "write it with its unit, e.g. 2.2km/h or 0.61m/s";
        match self {
            SpeedError::NoUnit => write!(f, "a speed needs a unit: {FORMS}"),
            SpeedError::UnknownUnit(u) => {
                write!(f, "unknown speed unit `{}` (km/h or m/s): {FORMS}", Cut(u))
            }
            SpeedError::NotANumber(s) if s.is_empty() => {
                write!(f, "no number before the unit: {FORMS}")
            }
            SpeedError::NotANumber(s) => write!(f, "`{}` is not a number: {FORMS}", Cut(s)),
            SpeedError::NotPositive(s) => {
                write!(f, "the speed must be positive and finite, got {}", Cut(s))
            }
        }
    }
}

impl std::error::Error for SpeedError {}

impl std::str::FromStr for Speed {
    type Err = SpeedError;

    /// Parses `NUMBER UNIT` with UNIT `km/h` or `m/s` (optionally separated by spaces).
    fn from_str(s: &str) -> Result<Speed, SpeedError> {
        let s = s.trim();
        // The unit is what follows the last digit (or point); the number what precedes it.
        let cut = s
            .rfind(|c: char| c.is_ascii_digit() || c == '.')
            .map_or(0, |i| i + 1);
        let (mut number, mut unit) = (s[..cut].trim(), s[cut..].trim());
        if unit.is_empty() {
            return Err(if number.parse::<f64>().is_ok() {
                SpeedError::NoUnit
            } else {
                SpeedError::NotANumber(number.to_string())
            });
        }
        if number.is_empty() {
            // No digit at all: a word before a known unit (`fastkm/h`, `nanm/s`).
            let Some(&(name, _)) = UNITS.iter().find(|(name, _)| unit.ends_with(name)) else {
                return Err(SpeedError::NotANumber(s.to_string()));
            };
            number = unit[..unit.len() - name.len()].trim();
            unit = name;
        }
        let Some(&(name, _)) = UNITS.iter().find(|(name, _)| *name == unit) else {
            return Err(SpeedError::UnknownUnit(unit.to_string()));
        };
        let value: f64 = number
            .parse()
            .map_err(|_| SpeedError::NotANumber(number.to_string()))?;
        if !(value.is_finite() && value > 0.0) {
            return Err(SpeedError::NotPositive(s.to_string()));
        }
        // km/h is converted as everywhere else (`kmh_to_mps`), so `2.2km/h` is the very
        // speed a caller passing 2.2 km/h gets.
        if name == "km/h" {
            Speed::from_kmh(value)
        } else {
            Speed::from_mps(value)
        }
    }
}

/// Why a speed list was refused.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SpeedsError(String);

impl std::fmt::Display for SpeedsError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: write a range START:STOP:STEP or a list, with a unit (km/h or m/s), e.g. \
             1.0:4.0:0.2km/h or 2.0,2.2,2.4km/h",
            self.0
        )
    }
}

impl std::error::Error for SpeedsError {}

/// Most speeds a range may give.
pub const MAX_SPEEDS: usize = 10_000;

/// Rounds to 12 significant digits: `2.0 + 0.2` is 2.2, not 2.2000000000000002.
fn snap(v: f64) -> f64 {
    format!("{v:.11e}").parse().unwrap_or(v)
}

/// A unit: its name and its factor to km/h.
type Unit = (&'static str, f64);

/// Splits a trailing unit off `s`: (number text, the unit) or no unit. Text after the
/// last digit of something that is not a number is an unknown unit (`2.2mph`).
fn split_unit(s: &str) -> std::result::Result<(&str, Option<Unit>), SpeedsError> {
    let s = s.trim();
    for (name, factor) in UNITS {
        if let Some(n) = s.strip_suffix(name) {
            // `2.2km/s` ends in `m/s` but its unit is `km/s`.
            let glued = n.ends_with(|c: char| c.is_ascii_alphabetic())
                && n.contains(|c: char| c.is_ascii_digit());
            if !glued {
                return Ok((n.trim(), Some((name, factor))));
            }
        }
    }
    if s.parse::<f64>().is_err() {
        if let Some(i) = s.rfind(|c: char| c.is_ascii_digit() || c == '.') {
            let unit = s[i + 1..].trim();
            if !unit.is_empty() {
                return Err(SpeedsError(format!(
                    "unknown speed unit `{unit}` (km/h or m/s)"
                )));
            }
        }
    }
    Ok((s, None))
}

fn number(s: &str, what: &str) -> std::result::Result<f64, SpeedsError> {
    if s.is_empty() {
        return Err(SpeedsError(format!("the {what} is missing")));
    }
    let v: f64 = s
        .parse()
        .map_err(|_| SpeedsError(format!("the {what} `{s}` is not a number")))?;
    if !v.is_finite() {
        return Err(SpeedsError(format!("the {what} `{s}` is not finite")));
    }
    Ok(v)
}

/// Parses the speeds of a sweep, in km/h.
///
/// - A range `START:STOP:STEP UNIT` (`1.0:4.0:0.2km/h`): `START + i STEP` for
///   `i = 0, 1, ..., floor((STOP - START) / STEP + 1e-9)` (each computed from `i`, so no
///   drift accumulates): never past `STOP`, and `STOP` included when it lies on the grid
///   up to round-off. `STEP > 0`, `STOP >= START`, at most [`MAX_SPEEDS`] speeds.
/// - A list `2.0,2.2,2.4km/h`: each element may carry its own unit; one without takes the
///   unit of the elements that have one, which must all have the same (with mixed units
///   every element needs its own), and at least one must.
///
/// The unit is `km/h` or `m/s`; every value is rounded to 12 significant digits (so
/// `1.0:4.0:0.2km/h` gives 1.6, not 1.6000000000000001), must be positive and appear once.
pub fn parse_speeds(s: &str) -> std::result::Result<Vec<f64>, SpeedsError> {
    let s = s.trim();
    if s.is_empty() {
        return Err(SpeedsError("no speeds given".into()));
    }
    let out: Vec<f64> = if s.contains(':') {
        let (body, unit) = split_unit(s)?;
        let (_, factor) = unit.ok_or_else(|| SpeedsError(format!("`{s}` has no unit")))?;
        let parts: Vec<&str> = body.split(':').map(str::trim).collect();
        if parts.len() != 3 {
            return Err(SpeedsError(format!(
                "`{s}`: a range has three parts START:STOP:STEP, got {}",
                parts.len()
            )));
        }
        let start = number(parts[0], "range start")?;
        let stop = number(parts[1], "range stop")?;
        let step = number(parts[2], "range step")?;
        if start <= 0.0 {
            return Err(SpeedsError(format!(
                "`{s}`: the start must be positive, got {start}"
            )));
        }
        if step <= 0.0 {
            return Err(SpeedsError(format!(
                "`{s}`: the step must be positive, got {step}"
            )));
        }
        if stop < start {
            return Err(SpeedsError(format!(
                "`{s}`: the stop {stop} is below the start {start}"
            )));
        }
        let x = (stop - start) / step;
        if x.is_nan() || x >= MAX_SPEEDS as f64 {
            return Err(SpeedsError(format!("`{s}`: more than {MAX_SPEEDS} speeds")));
        }
        // Never past the stop; a stop on the grid up to round-off is included.
        let n = (x + 1e-9).floor().max(0.0) as usize;
        (0..=n)
            .map(|i| snap(snap(start + i as f64 * step) * factor))
            .collect()
    } else {
        let items: Vec<&str> = s.split(',').map(str::trim).collect();
        let split: Vec<(&str, &str, Option<Unit>)> = items
            .iter()
            .map(|item| split_unit(item).map(|(n, u)| (*item, n, u)))
            .collect::<std::result::Result<_, _>>()?;
        let mut units = split.iter().filter_map(|(_, _, u)| *u);
        let first = units.next().ok_or_else(|| {
            SpeedsError(format!("`{s}` has no unit (put it after the last speed)"))
        })?;
        // Bare elements take the unit only when it is unambiguous.
        let shared = units.all(|u| u.0 == first.0).then_some(first);
        let mut v = Vec::with_capacity(items.len());
        for (item, n, unit) in split {
            let x = number(n, "speed")?;
            if x <= 0.0 {
                return Err(SpeedsError(format!("the speed `{item}` is not positive")));
            }
            let (_, factor) = unit.or(shared).ok_or_else(|| {
                SpeedsError(format!(
                    "`{s}` mixes units and `{item}` has none: give every speed its unit"
                ))
            })?;
            v.push(snap(x * factor));
        }
        v
    };
    for (i, &v) in out.iter().enumerate() {
        if !(v.is_finite() && v > 0.0) {
            return Err(SpeedsError(format!("the speed {v} km/h is not positive")));
        }
        if out[..i].contains(&v) {
            return Err(SpeedsError(format!("the speed {v} km/h is listed twice")));
        }
    }
    Ok(out)
}

impl From<SpeedError> for Error {
    /// A refused speed as the crate's error: an invalid `speed` with the reason.
    fn from(e: SpeedError) -> Error {
        Error::invalid("speed", f64::NAN, e.to_string())
    }
}

impl From<SpeedsError> for Error {
    /// A refused speed list as the crate's error: an invalid `speeds` with the reason.
    fn from(e: SpeedsError) -> Error {
        Error::invalid("speeds", f64::NAN, e.to_string())
    }
}

/// Parses one speed with its unit (see [`Speed`]'s `FromStr`) into km/h, as the crate's
/// error when refused: what the Python front end calls.
pub fn parse_speed_kmh(s: &str) -> crate::Result<f64> {
    Ok(s.parse::<Speed>()?.kmh())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speeds_with_a_unit_parse() {
        let v: Speed = "2.2km/h".parse().unwrap();
        assert!((v.mps() - 2.2 / 3.6).abs() < 1e-15);
        assert!((v.kmh() - 2.2).abs() < 1e-12);
        let v: Speed = " 0.61 m/s ".parse().unwrap();
        assert_eq!(v.mps(), 0.61);
        let v: Speed = "1e-1m/s".parse().unwrap();
        assert!((v.mps() - 0.1).abs() < 1e-15);
        let v: Speed = "+3km/h".parse().unwrap();
        assert!((v.kmh() - 3.0).abs() < 1e-12);
    }

    #[test]
    fn bad_speeds_are_refused_with_their_reason() {
        use SpeedError as E;
        let err = |s: &str| s.parse::<Speed>().unwrap_err();
        assert_eq!(err("2.2"), E::NoUnit);
        assert!(matches!(err(""), E::NotANumber(_)));
        assert_eq!(err("2.2mph"), E::UnknownUnit("mph".into()));
        assert_eq!(err("2.2 km/s"), E::UnknownUnit("km/s".into()));
        assert_eq!(err("2.2kmh"), E::UnknownUnit("kmh".into()));
        assert!(matches!(err("fastkm/h"), E::NotANumber(_)));
        assert!(matches!(err("km/h"), E::NotANumber(_)));
        assert!(matches!(err("1.2.3km/h"), E::NotANumber(_)));
        assert!(matches!(err("-1km/h"), E::NotPositive(_)));
        assert!(matches!(err("0m/s"), E::NotPositive(_)));
        assert!(matches!(err("nankm/h"), E::NotPositive(_)));
        assert!(matches!(err("infm/s"), E::NotPositive(_)));
        assert!(matches!(err("1e999m/s"), E::NotPositive(_)));
        assert!(Speed::from_kmh(f64::NAN).is_err());
        assert!(Speed::from_mps(-0.5).is_err());
    }

    #[test]
    fn speeds_print_both_units() {
        let v = Speed::from_kmh(2.2).unwrap();
        assert_eq!(v.to_string(), "2.200 km/h (0.6111 m/s)");
    }

    #[test]
    fn ranges_snap_and_include_their_stop() {
        let v = parse_speeds("1.0:4.0:0.2km/h").unwrap();
        assert_eq!(v.len(), 16);
        assert_eq!(v[3], 1.6);
        assert_eq!(v[15], 4.0);
        assert_eq!(
            parse_speeds("0.5:0.7:0.1m/s").unwrap(),
            vec![1.8, 2.16, 2.52]
        );
        assert_eq!(parse_speeds("2km/h").unwrap(), vec![2.0]);
        assert_eq!(
            parse_speeds("2, 0.5m/s,3 m/s").unwrap(),
            vec![7.2, 1.8, 10.8]
        );
        assert_eq!(
            parse_speeds("2km/h, 0.5m/s,3 km/h").unwrap(),
            vec![2.0, 1.8, 3.0]
        );
        assert!(parse_speeds("2, 0.5m/s,3 km/h").is_err());
    }
}
