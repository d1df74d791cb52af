//! Speeds as text, mirroring `fbknee_core::speed` (the one home of the units): the same
//! strings the CLI's `--speed` and `--speeds` take, read into km/h for `Gait(speed_kmh=...)`
//! and `sweep(speeds_kmh=...)`.

use fbknee_core::speed::{parse_speed_kmh, parse_speeds as core_parse_speeds};
use fbknee_core::Error;
use pyo3::prelude::*;

use crate::errors::to_pyerr;

/// One walking speed with its unit (`"2.2km/h"`, `"0.61 m/s"`), as the CLI's `--speed`
/// reads it, in km/h. Raises InvalidParameterError (field `speed`) for a bare number,
/// another unit, or a speed that is not positive and finite.
#[pyfunction]
fn parse_speed(text: &str) -> PyResult<f64> {
    parse_speed_kmh(text).map_err(to_pyerr)
}

/// The speeds of a sweep, as the CLI's `--speeds` reads them, in km/h (a new list): a
/// range `"START:STOP:STEP UNIT"` (stop included when on the grid, e.g.
/// `"1.0:4.0:0.2km/h"`) or a list `"2.0,2.2,2.4km/h"`. Raises InvalidParameterError
/// (field `speeds`) when refused.
#[pyfunction]
fn parse_speeds(text: &str) -> PyResult<Vec<f64>> {
    core_parse_speeds(text).map_err(|e| to_pyerr(Error::from(e)))
}

/// Adds the functions of this file to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(parse_speed, m)?)?;
    m.add_function(wrap_pyfunction!(parse_speeds, m)?)
}
