//! `fbknee.Model`, mirroring `fbknee_core::model`: the robot model as data, loaded from and
//! saved to TOML, JSON, Python dicts and files, always validated by the core.

use std::path::PathBuf;

use fbknee_core::error::Num;
use fbknee_core::model::Format;
use fbknee_core::{Error, KneeKind, Model};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyList, PyString, PyTuple};
use serde_json::Value;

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

/// Deepest nesting `Model.from_dict` reads (a model dict is three levels deep): deeper is
/// refused, which also stops a dict that contains itself.
const MAX_DICT_DEPTH: usize = 32;

/// A model dict as JSON, built here rather than by `json.dumps` so that every refusal
/// names its dotted path: NaN or infinity (JSON has neither), a value of a type JSON does
/// not hold, a non-string key, nesting deeper than [`MAX_DICT_DEPTH`] (or a cycle).
/// numpy scalars are read as the Python numbers they stand for.
fn dict_to_json(obj: &Bound<'_, PyAny>, path: &str, depth: usize) -> PyResult<Value> {
    let bad = |reason: String| to_pyerr(Error::invalid(path_or_root(path), f64::NAN, reason));
    if depth > MAX_DICT_DEPTH {
        return Err(bad(format!(
            "nested deeper than {MAX_DICT_DEPTH} levels (does the dict contain itself?)"
        )));
    }
    let child = |key: &str| {
        if path.is_empty() {
            key.to_owned()
        } else {
            format!("{path}.{key}")
        }
    };
    if obj.is_none() {
        Ok(Value::Null)
    } else if let Ok(b) = obj.cast::<PyBool>() {
        Ok(Value::Bool(b.is_true()))
    } else if let Ok(text) = obj.cast::<PyString>() {
        Ok(Value::String(text.to_cow()?.into_owned()))
    } else if let Ok(dict) = obj.cast::<PyDict>() {
        let mut map = serde_json::Map::new();
        for (key, value) in dict.iter() {
            let Ok(key) = key.cast::<PyString>() else {
                return Err(bad(format!(
                    "has a key of type {} (keys are strings)",
                    key.get_type().name()?
                )));
            };
            let key = key.to_cow()?.into_owned();
            let v = dict_to_json(&value, &child(&key), depth + 1)?;
            map.insert(key, v);
        }
        Ok(Value::Object(map))
    } else if obj.cast::<PyList>().is_ok() || obj.cast::<PyTuple>().is_ok() {
        let mut out = Vec::new();
        for (i, value) in obj.try_iter()?.enumerate() {
            out.push(dict_to_json(&value?, &format!("{path}[{i}]"), depth + 1)?);
        }
        Ok(Value::Array(out))
    } else if obj.cast::<PyFloat>().is_err() && obj.hasattr("__index__")? {
        // int, numpy integers
        let i = obj.call_method0("__index__")?;
        if let Ok(v) = i.extract::<i64>() {
            Ok(Value::from(v))
        } else if let Ok(v) = i.extract::<u64>() {
            Ok(Value::from(v))
        } else {
            Err(bad(format!("= {} does not fit in 64 bits", i.str()?)))
        }
    } else if obj.cast::<PyFloat>().is_ok() || obj.hasattr("__float__")? {
        // float, numpy floating scalars
        let x: f64 = obj.call_method0("__float__")?.extract()?;
        if !x.is_finite() {
            return Err(to_pyerr(Error::invalid(
                path_or_root(path),
                x,
                "must be a finite number",
            )));
        }
        Ok(serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number))
    } else {
        Err(bad(format!(
            "has type {}, which a model file cannot hold",
            obj.get_type().name()?
        )))
    }
}

fn path_or_root(path: &str) -> &str {
    if path.is_empty() {
        "(the dict)"
    } else {
        path
    }
}

#[pymethods]
impl PyModel {
    /// Pickle (and `copy`) support: rebuilt from its JSON text, bit for bit (JSON numbers
    /// round-trip exactly).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let from_json = py.get_type::<PyModel>().getattr("from_json")?;
        Ok((from_json, (self.to_json()?,)))
    }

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
    /// through JSON; numpy scalars count as the numbers they hold). A NaN or infinite
    /// float, a value JSON cannot hold, a non-string key or nesting deeper than 32 levels
    /// (a dict that contains itself) raises InvalidParameterError naming its dotted path.
    #[staticmethod]
    fn from_dict(py: Python<'_>, d: &Bound<'_, PyDict>) -> PyResult<Self> {
        let text = dict_to_json(d.as_any(), "", 0)?.to_string();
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
            Num(self.total_mass())
        )
    }
}

/// Adds the classes of this file to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyModel>()
}
