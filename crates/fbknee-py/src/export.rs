//! Bindings of the core's `export` module: `fbknee.export_mjcf` and `fbknee.export_urdf`,
//! the files `fbknee export` writes (docs/EXPORT.md).

use std::path::PathBuf;

use fbknee_core::export::{mjcf, urdf, Written};
use fbknee_core::model::read_input;
use fbknee_core::report::record::result_from_json;
use fbknee_core::{Error, Model};
use pyo3::prelude::*;

use crate::model::PyModel;
use crate::util::detach;

/// The paths a writer wrote, main file first, as strings.
fn paths(w: Written) -> Vec<String> {
    std::iter::once(w.main)
        .chain(w.beside)
        .map(|p| p.display().to_string())
        .collect()
}

/// The model to export: the result file's if one is given (then `model`, if given too,
/// must equal it), else `model`, else the built-in default.
fn resolve(
    model: Option<Model>,
    result: Option<PathBuf>,
) -> fbknee_core::Result<(Model, Option<fbknee_core::gait::GaitRecord>)> {
    match result {
        Some(path) => {
            let name = path.display().to_string();
            let r = result_from_json(&name, &read_input(&path)?)?;
            if model.as_ref().is_some_and(|m| *m != r.model) {
                return Err(Error::BadFile {
                    path: name,
                    message: "the model given is not the model of the result file (leave \
                              model out to export the result's model)"
                        .into(),
                });
            }
            Ok((r.model, Some(r.record)))
        }
        None => Ok((model.unwrap_or_default(), None)),
    }
}

/// The two formats' writers behind one signature.
#[derive(Clone, Copy)]
enum Format {
    Mjcf,
    Urdf,
}

/// Resolves the model and writes `format` to `path` with the GIL released.
fn export(
    py: Python<'_>,
    format: Format,
    path: PathBuf,
    model: Option<PyRef<'_, PyModel>>,
    result: Option<PathBuf>,
) -> PyResult<Vec<String>> {
    let model = model.map(|m| m.inner.clone());
    detach(py, move || {
        let (model, record) = resolve(model, result)?;
        match format {
            Format::Mjcf => mjcf::write_mjcf(&path, &model, record.as_ref()),
            Format::Urdf => urdf::write_urdf(&path, &model),
        }
        .map(paths)
    })
}

/// Writes the biped as MuJoCo MJCF to `path` (atomically), as `fbknee export --format
/// mjcf`: `model` (default: the built-in one) or, with `result` (a result file of
/// `fbknee optimize` or `evaluate --out`), the result's model, its initial state as the
/// keyframe `initial` and its trajectory as `<stem>.trajectory.csv` beside the XML.
/// Returns the paths written, the XML first. Raises the model's errors, BadFileError (a
/// result that does not fit), IoError.
#[pyfunction]
#[pyo3(signature = (path, model = None, result = None))]
fn export_mjcf(
    py: Python<'_>,
    path: PathBuf,
    model: Option<PyRef<'_, PyModel>>,
    result: Option<PathBuf>,
) -> PyResult<Vec<String>> {
    export(py, Format::Mjcf, path, model, result)
}

/// Writes the biped's spanning tree as URDF to `path` and its loop closures to
/// `<stem>.loops.json` beside it (URDF cannot hold closed loops), as `fbknee export
/// --format urdf`. `model` as for `export_mjcf`, or the model of the result file
/// `result`. Returns the paths written, the URDF first.
#[pyfunction]
#[pyo3(signature = (path, model = None, result = None))]
fn export_urdf(
    py: Python<'_>,
    path: PathBuf,
    model: Option<PyRef<'_, PyModel>>,
    result: Option<PathBuf>,
) -> PyResult<Vec<String>> {
    export(py, Format::Urdf, path, model, result)
}

/// Registers the export functions.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(export_mjcf, m)?)?;
    m.add_function(wrap_pyfunction!(export_urdf, m)?)
}
