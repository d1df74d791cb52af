//! The paper's claims read back from a reproduction: `fbknee.paper_claims(path)` assesses
//! the `results.json` of `fbknee reproduce` with the core's `report::claims`, the same
//! rules that wrote its REPORT.md.

use std::path::PathBuf;

use fbknee_core::report::claims::{Assessment, ReproductionResults};
use pyo3::prelude::*;

use crate::util::detach;

/// The assessment of a reproduction (`fbknee reproduce --out DIR` writes
/// `DIR/results.json`): a dict with `reference_kmh`, `series_speeds`, `claims` (one dict
/// per claim of SPEC §11: id, text, holds (True/False/None), verdict, numbers, figures,
/// line as `fbknee reproduce` prints it), `knee_verdicts` (the four-bar against the
/// revolute knee per knee variant, gait and speed on the best optimum found: gait,
/// speed_kmh, variant, criterion, plain, matched, cheaper_than_plain,
/// cheaper_than_matched), `comparison` (the knee variants at 2.2 km/h) and
/// `comparison_sentence`.
///
/// `path` is the `results.json` file or the folder holding it. Raises BadFileError when it
/// is not such a file, FbkneeIOError when it cannot be read. The GIL is released while the
/// optima are re-evaluated.
#[pyfunction]
#[pyo3(signature = (path))]
fn paper_claims<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyAny>> {
    let file = if path.is_dir() {
        path.join("results.json")
    } else {
        path
    };
    let value = detach(py, move || {
        let results = ReproductionResults::read(&file)?;
        Ok(Assessment::new(&results)?.summary())
    })?;
    py.import("json")?
        .call_method1("loads", (value.to_string(),))
}

/// Adds the functions of this file to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(paper_claims, m)?)
}
