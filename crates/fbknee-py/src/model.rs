//! `fbknee.Model`, mirroring `fbknee_core::model`: the robot model as data, loaded from and
//! saved to TOML, JSON, Python dicts and files, always validated by the core.

use std::path::PathBuf;

use fbknee_core::model::Format;
use fbknee_core::{Error, KneeKind, Model};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyFloat, PyList};

use crate::errors::to_pyerr;
use crate::util::detach;

/// The robot model: gravity, feet, shins, thighs, trunk, knee and run defaults (paper
/// Table 1 with SPEC's reading by default). Immutable; every constructor validates it, so a
/// `Model` always holds a physical, assemblable robot.
///
/// To change parameters, edit the dict: `Model.from_dict({**m.to_dict(), ...})`.
/// Models compare equal when every parameter is equal.
#[pyclass(name = "Model", module = "fbknee", frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct PyModel {
    pub(crate) inner: Model,
}

impl From<Model> for PyModel {
    fn from(inner: Model) -> Self {
        PyModel { inner }
    }
}

fn parse(text: String, format: Format) -> impl FnOnce() -> fbknee_core::Result<PyModel> {
    move || Model::from_str_format(&text, format).map(PyModel::from)
}

/// JSON has no NaN or infinity, so a dict holding one would fail to parse without naming
/// the field: refuse it here as the core's validation would, by its dotted path.
fn check_dict_finite(obj: &Bound<'_, PyAny>, path: &str) -> PyResult<()> {
    let child = |key: &str| {
        if path.is_empty() {
            key.to_owned()
        } else {
            format!("{path}.{key}")
        }
    };
    if let Ok(dict) = obj.cast::<PyDict>() {
        for (key, value) in dict.iter() {
            check_dict_finite(&value, &child(&key.str()?.to_cow()?))?;
        }
    } else if let Ok(list) = obj.cast::<PyList>() {
        for (i, value) in list.iter().enumerate() {
            check_dict_finite(&value, &format!("{path}[{i}]"))?;
        }
    } else if let Ok(x) = obj.cast::<PyFloat>() {
        let x = x.value();
        if !x.is_finite() {
            return Err(to_pyerr(Error::invalid(path, x, "must be a finite number")));
        }
    }
    Ok(())
}

#[pymethods]
impl PyModel {
    /// The built-in model (paper Table 1, SPEC defaults) with the given knee kind:
    /// `"crossed"` (the paper's design), `"open"` or `"revolute"`.
    ///
    /// Raises UnknownOptionError for any other kind.
    #[staticmethod]
    #[pyo3(signature = (knee = "crossed"))]
    fn default(knee: &str) -> PyResult<Self> {
        let kind: KneeKind = knee.parse().map_err(to_pyerr)?;
        Ok(Model::with_knee(kind).into())
    }

    /// Loads and validates a model file (str or os.PathLike). The format follows the
    /// extension (`.toml`, `.json`); without one, text starting with `{` is JSON.
    ///
    /// Raises IoError, ParseError or InvalidParameterError (and CannotAssembleError for a
    /// four-bar that does not assemble over the knee's range).
    #[staticmethod]
    fn from_file(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        detach(py, move || Model::from_file(&path).map(PyModel::from))
    }

    /// Parses and validates a model from TOML text. Unknown fields are refused.
    #[staticmethod]
    fn from_toml(py: Python<'_>, text: String) -> PyResult<Self> {
        detach(py, parse(text, Format::Toml))
    }

    /// Parses and validates a model from JSON text. Unknown fields are refused.
    #[staticmethod]
    fn from_json(py: Python<'_>, text: String) -> PyResult<Self> {
        detach(py, parse(text, Format::Json))
    }

    /// Builds and validates a model from a nested dict shaped like `to_dict()` (it goes
    /// through JSON). A NaN or infinite float raises InvalidParameterError naming its
    /// dotted path.
    #[staticmethod]
    fn from_dict(py: Python<'_>, d: &Bound<'_, PyDict>) -> PyResult<Self> {
        check_dict_finite(d.as_any(), "")?;
        let text: String = py.import("json")?.call_method1("dumps", (d,))?.extract()?;
        Self::from_json(py, text)
    }

    /// Writes the model to a file atomically (a temporary file renamed into place). The
    /// format follows the extension: `.json` is JSON, anything else TOML.
    fn to_file(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let model = self.inner.clone();
        detach(py, move || model.to_file(&path))
    }

    /// The model as TOML text (reads back with `Model.from_toml`).
    fn to_toml(&self) -> PyResult<String> {
        self.inner.to_string_format(Format::Toml).map_err(to_pyerr)
    }

    /// The model as pretty-printed JSON text (reads back with `Model.from_json`).
    fn to_json(&self) -> PyResult<String> {
        self.inner.to_string_format(Format::Json).map_err(to_pyerr)
    }

    /// The model as a nested dict of plain Python values (through JSON); a fresh copy on
    /// every call, which `Model.from_dict` reads back.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        py.import("json")?.call_method1("loads", (self.to_json()?,))
    }

    /// The knee's kind: `"crossed"`, `"open"` or `"revolute"`.
    #[getter]
    fn knee_kind(&self) -> &'static str {
        self.inner.knee.kind.name()
    }

    /// The knee motor's place: `"shin_b"`, `"shin_a"`, `"thigh_c"`, `"thigh_d"` or
    /// `"flexion"` (ignored by revolute knees).
    #[getter]
    fn motor(&self) -> &'static str {
        self.inner.knee.motor.name()
    }

    /// Total mass (kg): both legs, the trunk, and the knee bars of four-bar knees.
    #[getter]
    fn total_mass(&self) -> f64 {
        self.inner.total_mass()
    }

    fn __repr__(&self) -> String {
        format!(
            "Model(knee_kind='{}', motor='{}', total_mass={})",
            self.knee_kind(),
            self.motor(),
            self.total_mass()
        )
    }
}

/// Adds the classes of this file to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyModel>()
}
