//! `fbknee.simulate`: the core's hybrid simulation of a result file's gait
//! (`fbknee_core::simulate::simulate`, the one entry `fbknee simulate` uses too), returned
//! as the dict the CLI writes with `--out`, its trajectory as numpy arrays.

use std::path::PathBuf;

use fbknee_core::model::read_input;
use fbknee_core::report::record::result_from_json;
use fbknee_core::simulate::{simulate as core_simulate, Integrator, SimRequest};
use pyo3::prelude::*;

use crate::util::{detach, FloatArg, IntArg};

/// Simulates the gait of a result file (``fbknee optimize``'s or ``evaluate --out``'s),
/// as ``fbknee simulate`` does: ``steps`` steps from the optimum's post-impact state under
/// feed-forward + PD (``kp`` N m/rad, ``kd`` N m s/rad) or ``computed_torque`` (``kp``
/// 1/s², ``kd`` 1/s), the motor template as saturation unless ``motor_limits=False``;
/// ``integrator`` ``"rk4"`` (step ``dt``) or ``"adaptive"`` (``tol``, largest step
/// ``dt``); ``stability=True`` adds the Poincaré map's fixed point and Floquet multipliers,
/// ``push=True`` the push test. Returns a dict with the numbers of the CLI's ``--out``
/// JSON (``steps_walked``, ``fall``, ``steps``, ``tracking_rms``, ``criterion_measured``,
/// ``stability``, ``push``, ...); ``trajectory`` holds numpy arrays (``t``, ``step``,
/// ``offset`` 1-D; ``x``, ``xd``, ``torques``, ``errors`` 2-D, one row per sample,
/// C order). Raises the core's typed errors (``InvalidParameterError`` for a bad gain or
/// step count, ``BadFileError`` for a file that is not a result or does not fit its model).
/// The GIL is released while it runs.
#[pyfunction]
#[pyo3(
    signature = (
        result,
        steps = IntArg::Small(20),
        kp = FloatArg(200.0),
        kd = FloatArg(20.0),
        computed_torque = false,
        motor_limits = true,
        integrator = "rk4",
        dt = None,
        tol = None,
        stability = false,
        push = false
    ),
    text_signature = "(result, steps=20, kp=200.0, kd=20.0, computed_torque=False, \
                      motor_limits=True, integrator='rk4', dt=None, tol=None, \
                      stability=False, push=False)"
)]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    result: PathBuf,
    steps: IntArg,
    kp: FloatArg,
    kd: FloatArg,
    computed_torque: bool,
    motor_limits: bool,
    integrator: &str,
    dt: Option<FloatArg>,
    tol: Option<FloatArg>,
    stability: bool,
    push: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let integrator = integrator.to_string();
    let steps = steps.get("steps").map_err(crate::errors::to_pyerr)?;
    if steps < 0 {
        return Err(crate::errors::to_pyerr(fbknee_core::Error::invalid(
            "steps",
            steps as f64,
            "at least 1 step",
        )));
    }
    let text = detach(py, move || {
        let mut request = SimRequest {
            // A negative count is refused by the core as 0 is.
            steps: usize::try_from(steps).unwrap_or(0),
            stability,
            push,
            ..SimRequest::default()
        };
        let c = &mut request.settings.controller;
        c.kp = kp.0;
        c.kd = kd.0;
        c.computed_torque = computed_torque;
        c.motor_limits = motor_limits;
        request.settings.integrator =
            Integrator::from_name(&integrator, dt.map(|v| v.0), tol.map(|v| v.0))?;
        let name = result.display().to_string();
        let r = result_from_json(&name, &read_input(&result)?)?;
        let report = core_simulate(&r, &request)?;
        serde_json::to_string(&report).map_err(|e| crate::gait::json_error("report", e))
    })?;
    let dict = py.import("json")?.call_method1("loads", (text,))?;
    let np = py.import("numpy")?;
    let traj = dict.get_item("trajectory")?;
    for key in ["t", "step", "offset", "x", "xd", "torques", "errors"] {
        let v = traj.get_item(key)?;
        traj.set_item(key, np.call_method1("asarray", (v,))?)?;
    }
    Ok(dict)
}

/// Adds the functions of this file to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(simulate, m)?)
}
