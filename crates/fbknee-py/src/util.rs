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
