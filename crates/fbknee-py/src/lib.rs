//! # fbknee-py
//!
//! Python bindings of `fbknee-core` (pyo3, numpy), built by maturin as the private native
//! module `fbknee._fbknee` under the pure-Python package `fbknee` (`python/fbknee/`, with
//! `.pyi` stubs that `tests/python/test_stubs.py` checks against this module).
//!
//! The crate is thin and its files mirror the core's modules; each wrapper is `PyX` in
//! Rust, exported under the clean name `X`, and each file adds its classes through its own
//! `register`:
//! - [`errors`]: the exception hierarchy and the one mapping from `fbknee_core::Error`;
//! - [`util`]: the one GIL-release helper ([`util::detach`]) and input/output conversions;
//! - [`model`]: `Model` (`fbknee_core::model`);
//! - [`fourbar`]: `FourBar` (`fbknee_core::kinematics::fourbar`);
//! - [`biped`]: `Biped` (`fbknee_core::dynamics`, `fbknee_core::impact`);
//! - [`gait`]: `Gait` (`fbknee_core::gait`, `fbknee_core::gait::initial`);
//! - [`optimize`]: `optimize`, `OptimizeResult` and `GaitNlp`
//!   (`fbknee_core::gait::optimize`, `fbknee_core::gait::problem`);
//! - [`simulate`]: `simulate` (`fbknee_core::simulate`);
//! - [`speed`]: `parse_speed`, `parse_speeds` (`fbknee_core::speed`);
//! - [`sweep`]: `run_sweep_cases` (`fbknee_core::sweep`, its journal and resume), under the
//!   pure-Python `fbknee.sweep`.
//!
//! pyo3's `extension-module` feature is off by default (maturin turns it on), so
//! `cargo test --workspace` and clippy link this crate.

pub mod biped;
pub mod claims;
pub mod codesign;
pub mod errors;
pub mod export;
pub mod fourbar;
pub mod gait;
pub mod model;
pub mod optimize;
pub mod simulate;
pub mod speed;
pub mod sweep;
pub mod util;

use pyo3::prelude::*;

/// Native module of the `fbknee` package; import from `fbknee` instead.
#[pymodule]
fn _fbknee(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    errors::register(m)?;
    model::register(m)?;
    fourbar::register(m)?;
    claims::register(m)?;
    codesign::register(m)?;
    biped::register(m)?;
    gait::register(m)?;
    optimize::register(m)?;
    speed::register(m)?;
    sweep::register(m)?;
    export::register(m)?;
    simulate::register(m)?;
    Ok(())
}
