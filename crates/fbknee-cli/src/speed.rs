//! Walking speeds on the command line: a number with its unit, `2.2km/h` or `0.61m/s`
//! (spaces between the two allowed when quoted). A bare number, any other unit, a
//! non-finite or non-positive value is refused with a message that shows the accepted
//! forms. One parser for every subcommand that takes a speed (`evaluate`, `optimize`,
//! `sweep`).

use std::fmt;

use clap::builder::TypedValueParser;
use fbknee_core::error::Cut;

/// A positive, finite walking speed, stored in m/s.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd)]
pub struct Speed {
    mps: f64,
}

/// The units a speed may carry, with their factor to m/s.
const UNITS: [(&str, f64); 2] = [("km/h", 1.0 / 3.6), ("m/s", 1.0)];

impl Speed {
    /// A speed in m/s (positive and finite).
    pub fn from_mps(mps: f64) -> Result<Speed, SpeedError> {
        if mps.is_finite() && mps > 0.0 {
            Ok(Speed { mps })
        } else {
            Err(SpeedError::NotPositive(format!(
                "{} m/s",
                fbknee_core::error::Num(mps)
            )))
        }
    }

    /// A speed in km/h (positive and finite).
    pub fn from_kmh(kmh: f64) -> Result<Speed, SpeedError> {
        if kmh.is_finite() && kmh > 0.0 {
            Ok(Speed {
                mps: fbknee_core::gait::kmh_to_mps(kmh),
            })
        } else {
            Err(SpeedError::NotPositive(format!(
                "{} km/h",
                fbknee_core::error::Num(kmh)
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
        let Some(&(_, factor)) = UNITS.iter().find(|(name, _)| *name == unit) else {
            return Err(SpeedError::UnknownUnit(unit.to_string()));
        };
        let value: f64 = number
            .parse()
            .map_err(|_| SpeedError::NotANumber(number.to_string()))?;
        if !(value.is_finite() && value > 0.0) {
            return Err(SpeedError::NotPositive(s.to_string()));
        }
        Speed::from_mps(value * factor)
    }
}

/// The clap parser of a speed flag: an error is a clap usage error (exit code 2) naming
/// the flag and the accepted forms.
pub fn speed_parser() -> impl TypedValueParser<Value = Speed> {
    clap::builder::StringValueParser::new().try_map(|s| s.parse::<Speed>())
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
}
