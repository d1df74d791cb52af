//! The exception hierarchy of the Python package and the one mapping from the core's
//! [`fbknee_core::Error`] to it.
//!
//! Every exception derives from `FbkneeError`, itself a `ValueError`, so `except ValueError`
//! catches all bad input. Each core variant has its own subclass, and the variant's fields
//! are attached to the raised exception as attributes (`err.field`, `err.value`, ...).
//! `IoError` is also an `OSError`; having two bases, it is built with `type(...)` at first
//! use rather than by `create_exception!`, which takes one base.

use fbknee_core::Error;
use pyo3::create_exception;
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};

create_exception!(
    fbknee,
    FbkneeError,
    PyValueError,
    "Base class of every fbknee error (a ValueError): bad input, never a bug."
);
create_exception!(
    fbknee,
    InvalidParameterError,
    FbkneeError,
    "A parameter is out of its physical range. Attributes: field (dotted path), value, reason."
);
create_exception!(
    fbknee,
    ParseError,
    FbkneeError,
    "A model text could not be parsed (syntax, unknown field, wrong type). Attributes: format, message."
);
create_exception!(
    fbknee,
    CannotAssembleError,
    FbkneeError,
    "The four-bar knee cannot be assembled at this flexion. Attributes: what, theta (rad), theta_deg."
);
create_exception!(
    fbknee,
    OutOfReachError,
    FbkneeError,
    "A target (e.g. a motor angle) is out of reach. Attributes: what, value, lo, hi."
);
create_exception!(
    fbknee,
    DimensionError,
    FbkneeError,
    "An array has the wrong length, number of dimensions or dtype. Attributes: what (and expected, got for lengths)."
);
create_exception!(
    fbknee,
    NotFiniteError,
    FbkneeError,
    "An input is NaN or infinite. Attribute: what (the argument, with the index for arrays)."
);
create_exception!(
    fbknee,
    NotConvergedError,
    FbkneeError,
    "An iterative solve did not converge. Attributes: what, iterations, residual."
);
create_exception!(
    fbknee,
    SingularError,
    FbkneeError,
    "A system that must be regular is singular (a kinematic singularity). Attribute: what."
);
create_exception!(
    fbknee,
    UnknownOptionError,
    FbkneeError,
    "An option value is not one of the known ones. Attributes: what, value, expected."
);

create_exception!(
    fbknee,
    BadFileError,
    FbkneeError,
    "A file's content is not what it must be (a result file without its record, a sweep folder's journal line that is not a row, a sweep folder that cannot be started or resumed as asked). Attributes: path, message."
);

const IO_ERROR_DOC: &str = "Reading or writing a file failed; also an OSError (errno, strerror \
     and filename set when the operating system reported the failure). Attributes: path, message.";

static IO_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();

/// `fbknee.IoError`, a subclass of both `FbkneeError` and `OSError`.
pub fn io_error_type(py: Python<'_>) -> PyResult<Bound<'_, PyType>> {
    let ty = IO_ERROR.get_or_try_init(py, || -> PyResult<Py<PyType>> {
        let bases = PyTuple::new(
            py,
            [py.get_type::<FbkneeError>(), py.get_type::<PyOSError>()],
        )?;
        let namespace = PyDict::new(py);
        namespace.set_item("__doc__", IO_ERROR_DOC)?;
        namespace.set_item("__module__", "fbknee")?;
        let ty = py
            .get_type::<PyType>()
            .call1(("IoError", bases, namespace))?
            .cast_into::<PyType>()?;
        Ok(ty.unbind())
    })?;
    Ok(ty.bind(py).clone())
}

/// Builds an exception of type `$ty` with message `$msg` and the given local variables
/// attached as attributes of the same names.
macro_rules! exception {
    ($py:expr, $err:expr; $($attr:ident),*) => {{
        let err: PyErr = $err;
        let value = err.value($py);
        $( value.setattr(stringify!($attr), $attr)?; )*
        err
    }};
}
pub(crate) use exception;

fn build(py: Python<'_>, e: Error) -> PyResult<PyErr> {
    let msg = e.to_string();
    Ok(match e {
        Error::InvalidParameter {
            field,
            value,
            reason,
        } => exception!(py, InvalidParameterError::new_err(msg); field, value, reason),
        Error::Parse { format, message } => {
            exception!(py, ParseError::new_err(msg); format, message)
        }
        Error::Io {
            path,
            message,
            errno,
        } => {
            // OSError's fields as for any OSError (the base's constructor does not see
            // them: the message is the only argument).
            let err = PyErr::from_type(io_error_type(py)?, msg);
            match errno {
                Some(errno) => {
                    let strerror = message
                        .rsplit_once(" (os error")
                        .map_or(message.as_str(), |(text, _)| text)
                        .to_owned();
                    let filename = path.clone();
                    exception!(py, err; path, message, errno, strerror, filename)
                }
                // Not from the operating system (a file too large, a symbolic link where a
                // regular file must be): OSError's fields stay unset, since a `filename`
                // of None would make str() print "[Errno None] None: None".
                None => exception!(py, err; path, message),
            }
        }
        Error::CannotAssemble {
            what,
            theta,
            theta_deg,
        } => {
            exception!(py, CannotAssembleError::new_err(msg); what, theta, theta_deg)
        }
        Error::OutOfReach {
            what,
            value,
            lo,
            hi,
        } => exception!(py, OutOfReachError::new_err(msg); what, value, lo, hi),
        Error::DimensionMismatch {
            what,
            expected,
            got,
        } => exception!(py, DimensionError::new_err(msg); what, expected, got),
        Error::NotFinite { what } => exception!(py, NotFiniteError::new_err(msg); what),
        Error::NotConverged {
            what,
            iterations,
            residual,
        } => exception!(py, NotConvergedError::new_err(msg); what, iterations, residual),
        Error::Singular { what } => exception!(py, SingularError::new_err(msg); what),
        Error::UnknownOption {
            what,
            value,
            expected,
        } => exception!(py, UnknownOptionError::new_err(msg); what, value, expected),
        Error::BadFile { path, message } => {
            exception!(py, BadFileError::new_err(msg); path, message)
        }
    })
}

/// The typed Python exception of a core error, with the variant's fields as attributes.
/// (If building it fails, which it should not, the failure is raised instead.)
pub fn to_pyerr(e: Error) -> PyErr {
    Python::attach(|py| build(py, e).unwrap_or_else(|failure| failure))
}

/// Adds the exception classes to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("FbkneeError", py.get_type::<FbkneeError>())?;
    m.add(
        "InvalidParameterError",
        py.get_type::<InvalidParameterError>(),
    )?;
    m.add("ParseError", py.get_type::<ParseError>())?;
    m.add("IoError", io_error_type(py)?)?;
    m.add("CannotAssembleError", py.get_type::<CannotAssembleError>())?;
    m.add("OutOfReachError", py.get_type::<OutOfReachError>())?;
    m.add("DimensionError", py.get_type::<DimensionError>())?;
    m.add("NotFiniteError", py.get_type::<NotFiniteError>())?;
    m.add("NotConvergedError", py.get_type::<NotConvergedError>())?;
    m.add("SingularError", py.get_type::<SingularError>())?;
    m.add("UnknownOptionError", py.get_type::<UnknownOptionError>())?;
    m.add("BadFileError", py.get_type::<BadFileError>())?;
    Ok(())
}
