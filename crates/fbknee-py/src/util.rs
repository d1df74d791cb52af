//! Helpers shared by every binding file: the one way heavy calls release the GIL
//! ([`detach`]), checks of scalar and array inputs, and numpy outputs.
//!
//! Arrays returned to Python are always new, writeable, 1-D, C-contiguous `float64` arrays,
//! shared with nothing else (each wraps a Rust `Vec` handed over without copying).

use fbknee_core::interrupt::Interrupt;
use fbknee_core::math::Vec2;
use fbknee_core::Error;
use numpy::{
    dtype, PyArray1, PyArrayDescrMethods, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::marker::Ungil;
use pyo3::panic::PanicException;
use pyo3::prelude::*;

use crate::errors::{exception, to_pyerr, DimensionError};

/// Runs a core computation with the GIL released and maps its error to the typed Python
/// exception. Convert every Python input to an owned Rust value first: the closure cannot
/// touch Python objects. Used by every binding for anything heavier than a few flops.
pub fn detach<T, F>(py: Python<'_>, f: F) -> PyResult<T>
where
    F: Ungil + FnOnce() -> fbknee_core::Result<T>,
    fbknee_core::Result<T>: Ungil,
{
    py.detach(f).map_err(to_pyerr)
}

/// Runs a core computation on a worker thread, with the GIL released, while the calling
/// thread waits for it and checks for signals every 50 ms. A signal whose handler raises
/// (`KeyboardInterrupt` from Ctrl-C) requests the computation's [`Interrupt`] (it checks it
/// once per SQP iteration); once the computation has stopped that exception is raised,
/// with `partial.1` of what it returned attached as attribute `partial.0`. Without a
/// signal this is [`detach`] with a thread hop. The computation must not touch Python.
pub fn run_interruptible<'py, T, F, P>(py: Python<'py>, f: F, partial: (&str, P)) -> PyResult<T>
where
    T: Send,
    F: Send + FnOnce(&Interrupt) -> fbknee_core::Result<T>,
    P: FnOnce(T) -> PyResult<Bound<'py, PyAny>>,
{
    let interrupt = Interrupt::new();
    let flag = interrupt.clone();
    let (result, signal) = wait_checking_signals(py, &interrupt, move || f(&flag));
    match signal {
        None => result,
        Some(signal) => {
            if let Ok(done) = result {
                signal.value(py).setattr(partial.0, (partial.1)(done)?)?;
            }
            Err(signal)
        }
    }
}

/// [`run_interruptible`]'s wait: `f`'s result, and the exception of a signal that arrived
/// meanwhile (it requested `interrupt`).
fn wait_checking_signals<T, F>(
    py: Python<'_>,
    interrupt: &Interrupt,
    f: F,
) -> (PyResult<T>, Option<PyErr>)
where
    T: Send,
    F: Send + FnOnce() -> fbknee_core::Result<T>,
{
    use std::sync::mpsc::{channel, RecvTimeoutError};
    use std::time::Duration;
    std::thread::scope(|scope| {
        let (tx, mut rx) = channel();
        let worker = scope.spawn(move || {
            // a send fails only if the receiver is gone, which it is not before join
            let _ = tx.send(f());
        });
        let mut signal = None;
        let outcome = loop {
            // (the receiver is Send, not Sync: it goes in and comes back)
            let (received, back) = py.detach(move || {
                let r = rx.recv_timeout(Duration::from_millis(50));
                (r, rx)
            });
            rx = back;
            match received {
                Ok(r) => break Some(r),
                Err(RecvTimeoutError::Disconnected) => break None,
                Err(RecvTimeoutError::Timeout) => {
                    if signal.is_none() {
                        if let Err(e) = py.check_signals() {
                            interrupt.request();
                            signal = Some(e);
                        }
                    }
                }
            }
        };
        let panicked = worker.join().is_err();
        let result = match outcome {
            Some(r) if !panicked => r.map_err(to_pyerr),
            _ => Err(PanicException::new_err(
                "fbknee: the computation's thread panicked (a bug: please report it)",
            )),
        };
        (result, signal)
    })
}

/// `x` if it is finite, else `NotFiniteError` naming `what`.
pub fn finite(what: &str, x: f64) -> PyResult<f64> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(to_pyerr(Error::NotFinite { what: what.into() }))
    }
}

/// Copies a 1-D `float64` numpy array (any strides) into a `Vec`. Anything else (a list,
/// another dtype, another number of dimensions) is a `DimensionError` naming `what` (with
/// `expected` and `got` numbers of dimensions for the last, None for the others).
pub fn array1_f64(x: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f64>> {
    let py = x.py();
    let Ok(array) = x.cast::<PyUntypedArray>() else {
        let ty = x.get_type().name()?;
        let msg = format!(
            "{what}: expected a 1-D numpy.ndarray of float64, got {ty} \
             (use numpy.asarray({what}, dtype=numpy.float64))"
        );
        let (expected, got): (Option<usize>, Option<usize>) = (None, None);
        return Err(exception!(py, DimensionError::new_err(msg); what, expected, got));
    };
    let (expected, got) = (1_usize, array.ndim());
    if got != expected {
        let msg = format!(
            "{what}: expected a 1-D array, got {got}-D with shape {:?}",
            array.shape()
        );
        return Err(exception!(py, DimensionError::new_err(msg); what, expected, got));
    }
    let dt = array.dtype();
    if !dt.is_equiv_to(&dtype::<f64>(py)) {
        let msg =
            format!("{what}: expected dtype float64, got {dt} (use {what}.astype(numpy.float64))");
        let (expected, got): (Option<usize>, Option<usize>) = (None, None);
        return Err(exception!(py, DimensionError::new_err(msg); what, expected, got));
    }
    let array = x.cast::<PyArray1<f64>>()?.readonly();
    Ok(array.as_array().iter().copied().collect())
}

/// A point or vector as a new `float64` array `[x, y]`.
pub fn vec2<'py>(py: Python<'py>, p: &Vec2) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_vec(py, vec![p.x, p.y])
}

/// A pair as a new `float64` array.
pub fn pair<'py>(py: Python<'py>, p: [f64; 2]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_vec(py, p.to_vec())
}

/// An integer argument as Python gave it: a Python `int` or anything with `__index__`
/// (numpy integers), but not a `bool` (TypeError: booleans are not integers, so
/// `Gait(gait=True)` is refused rather than read as gait 1), nor a float or a string
/// (TypeError, as for any wrong type). A value beyond 64 bits is kept as text so that
/// [`IntArg::get`] refuses it with the package's own error, naming the argument, instead
/// of a bare `OverflowError`.
#[derive(Debug, Clone)]
pub enum IntArg {
    /// A value that fits `i64`.
    Small(i64),
    /// A value beyond `i64` (its decimal text).
    Huge(String),
}

impl IntArg {
    /// The value, or `InvalidParameterError` naming `what` for one beyond 64 bits.
    pub fn get(&self, what: &str) -> fbknee_core::Result<i64> {
        match self {
            IntArg::Small(n) => Ok(*n),
            IntArg::Huge(text) => Err(Error::invalid(
                what,
                text.parse::<f64>().unwrap_or(f64::NAN),
                format!(
                    "{} does not fit a 64-bit integer",
                    fbknee_core::error::Cut(text)
                ),
            )),
        }
    }
}

/// A `TypeError` for a `bool` given where a number is expected.
fn bool_refused(kind: &str) -> PyErr {
    pyo3::exceptions::PyTypeError::new_err(format!(
        "expected {kind}, got bool (booleans are not numbers here)"
    ))
}

/// Whether `obj` is a Python or numpy boolean.
fn is_bool(obj: &Bound<'_, PyAny>) -> bool {
    if obj.is_instance_of::<pyo3::types::PyBool>() {
        return true;
    }
    let ty = obj.get_type();
    ty.module().is_ok_and(|m| m == "numpy") && ty.name().is_ok_and(|n| n == "bool_" || n == "bool")
}

impl<'a, 'py> FromPyObject<'a, 'py> for IntArg {
    type Error = PyErr;

    fn extract(obj: pyo3::Borrowed<'a, 'py, PyAny>) -> Result<Self, Self::Error> {
        let obj = obj.to_owned();
        if is_bool(&obj) {
            return Err(bool_refused("an integer"));
        }
        let index = pyo3::types::PyAnyMethods::call_method0(&obj, "__index__").map_err(|_| {
            pyo3::exceptions::PyTypeError::new_err(format!(
                "expected an integer, got {}",
                obj.get_type()
                    .name()
                    .map_or_else(|_| "?".into(), |n| n.to_string())
            ))
        })?;
        match index.extract::<i64>() {
            Ok(n) => Ok(IntArg::Small(n)),
            Err(_) => Ok(IntArg::Huge(index.str()?.to_string())),
        }
    }
}

/// A float argument as Python gave it: a `float`, an `int` or anything with `__float__`,
/// but not a `bool` (TypeError) nor a string (TypeError). An integer too large for a float
/// (`10**400`) is kept as "too large" so that [`FloatArg::get`] refuses it with
/// `NotFiniteError` naming the argument, instead of a bare `OverflowError`.
#[derive(Debug, Clone, Copy)]
pub struct FloatArg(pub f64);

impl FloatArg {
    /// The value, or `NotFiniteError` naming `what` when it is NaN or infinite (an integer
    /// beyond the float range included).
    pub fn get(self, what: &str) -> fbknee_core::Result<f64> {
        if self.0.is_finite() {
            Ok(self.0)
        } else {
            Err(Error::NotFinite { what: what.into() })
        }
    }
}

impl<'a, 'py> FromPyObject<'a, 'py> for FloatArg {
    type Error = PyErr;

    fn extract(obj: pyo3::Borrowed<'a, 'py, PyAny>) -> Result<Self, Self::Error> {
        let obj = obj.to_owned();
        if is_bool(&obj) {
            return Err(bool_refused("a number"));
        }
        if obj.is_instance_of::<pyo3::types::PyString>()
            || obj.is_instance_of::<pyo3::types::PyBytes>()
        {
            return Err(pyo3::exceptions::PyTypeError::new_err(
                "expected a number, got str",
            ));
        }
        match obj.extract::<f64>() {
            Ok(x) => Ok(FloatArg(x)),
            // An int beyond the float range: refused by `get` with the argument's name.
            Err(e) if e.is_instance_of::<pyo3::exceptions::PyOverflowError>(obj.py()) => {
                Ok(FloatArg(f64::INFINITY))
            }
            Err(e) => Err(e),
        }
    }
}

/// `IntArg::get` and [`to_pyerr`] in one.
pub fn int_arg(x: &IntArg, what: &str) -> PyResult<i64> {
    x.get(what).map_err(to_pyerr)
}

/// `FloatArg::get` and [`to_pyerr`] in one.
pub fn float_arg(x: FloatArg, what: &str) -> PyResult<f64> {
    x.get(what).map_err(to_pyerr)
}

/// A non-finite result of finite inputs (an overflow: the inputs are too large) as
/// `InvalidParameterError` naming the input with the largest magnitude among `inputs`
/// (name, values), `result` naming what overflowed. `Ok` when every value is finite.
pub fn check_result(result: &str, values: &[f64], inputs: &[(&str, &[f64])]) -> PyResult<()> {
    if values.iter().all(|v| v.is_finite()) {
        return Ok(());
    }
    let mut worst = ("the input", 0usize, 0.0f64);
    for (name, xs) in inputs {
        for (i, x) in xs.iter().enumerate() {
            if x.abs() >= worst.2 {
                worst = (name, i, x.abs());
            }
        }
    }
    let (name, i, _) = worst;
    let value = inputs
        .iter()
        .find(|(n, _)| *n == name)
        .map_or(f64::NAN, |(_, xs)| xs[i]);
    Err(to_pyerr(Error::invalid(
        format!("{name}[{i}]"),
        value,
        format!("too large: {result} overflows (is not finite) for these inputs"),
    )))
}
