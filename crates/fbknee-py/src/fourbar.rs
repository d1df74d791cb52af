//! `fbknee.FourBar`, mirroring `fbknee_core::kinematics::fourbar`: the four-bar knee in
//! closed form, one pose at a time (`pose`) or vectorised over numpy arrays (`curve`).
//!
//! Everything is in the shin frame (origin K_s, axes `u(q_shin)`, `v(q_shin)`), angles in
//! rad; see SPEC §3.

use fbknee_core::error::Num;
use fbknee_core::kinematics::fourbar::{FourBar, FourBarKind, Grashof, SingularityKind};
use fbknee_core::{error::check_finite, Error, KneeKind, Model, MotorPlace};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::to_pyerr;
use crate::model::PyModel;
use crate::util::{array1_f64, detach, float_arg, pair, vec2, FloatArg};

/// A four-bar knee (SPEC §3): shin bar AB (`a`), the moving bar at B (`b`), thigh bar CD
/// (`c`), the moving bar at A (`d`), crossed or open, on the branch with the thigh bar
/// above AB at full extension, with its motor's place.
///
/// `FourBar(knee="crossed", motor="shin_b")` is the paper's Table 1 linkage;
/// `FourBar.from_model(model)` takes a model's knee. Angles are in rad; points and
/// vectors are 1-D float64 arrays `[x, y]` in the shin frame relative to K_s.
#[pyclass(name = "FourBar", module = "fbknee", frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct PyFourBar {
    inner: FourBar,
}

/// The columns of `FourBar.curve`, in order; [`curve_row`] fills them.
const CURVE_KEYS: [&str; 13] = [
    "theta",
    "alpha",
    "dalpha_dtheta",
    "dtheta_dalpha",
    "d2theta_dalpha2",
    "mu",
    "beta",
    "phi_b",
    "phi_d",
    "icr_x",
    "icr_y",
    "k_t_x",
    "k_t_y",
];

/// One row of `FourBar.curve` at flexion `theta`, in the order of [`CURVE_KEYS`].
fn curve_row(fb: &FourBar, theta: f64) -> fbknee_core::Result<[f64; 13]> {
    let p = fb.pose(theta)?;
    let m = fb.motor_of_pose(&p);
    let icr = p.icr_rel_a();
    Ok([
        theta,
        m.angle,
        m.d1,
        m.dtheta(),
        m.ddtheta(),
        p.mu(),
        p.beta(),
        p.phi_b,
        p.phi_d,
        icr.map_or(f64::NAN, |c| c.x),
        icr.map_or(f64::NAN, |c| c.y),
        p.k_t.x,
        p.k_t.y,
    ])
}

/// The columns of `FourBar.curve` over `theta`; the first flexion that does not assemble
/// (or is not finite) is the error.
fn curve_columns(fb: &FourBar, theta: &[f64]) -> fbknee_core::Result<Vec<Vec<f64>>> {
    check_finite("theta", theta)?;
    let mut columns = vec![Vec::with_capacity(theta.len()); CURVE_KEYS.len()];
    for &t in theta {
        for (column, x) in columns.iter_mut().zip(curve_row(fb, t)?) {
            column.push(x);
        }
    }
    Ok(columns)
}

fn kind_name(kind: FourBarKind) -> &'static str {
    match kind {
        FourBarKind::Crossed => "crossed",
        FourBarKind::Open => "open",
    }
}

/// The snake_case names of the core's serde representation.
fn grashof_name(g: Grashof) -> &'static str {
    match g {
        Grashof::DoubleCrank => "double_crank",
        Grashof::CrankRocker => "crank_rocker",
        Grashof::RockerCrank => "rocker_crank",
        Grashof::DoubleRocker => "double_rocker",
        Grashof::ChangePoint => "change_point",
        Grashof::TripleRocker => "triple_rocker",
    }
}

fn singularity_name(kind: SingularityKind) -> &'static str {
    match kind {
        SingularityKind::MotorDeadPoint => "motor_dead_point",
        SingularityKind::AssemblyLimit => "assembly_limit",
    }
}

#[pymethods]
impl PyFourBar {
    /// Pickle (and `copy`) support: rebuilt from its lengths, kind, motor and branch.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let rebuild = py.import("fbknee._fbknee")?.getattr("_fourbar_from_json")?;
        let text = serde_json::to_string(&self.inner)
            .map_err(|e| to_pyerr(Error::invalid("four-bar", f64::NAN, e.to_string())))?;
        Ok((rebuild, (text,)))
    }

    /// The Table 1 linkage (a, b, c, d = 0.029, 0.035, 0.015, 0.025 m) of the given kind,
    /// `"crossed"` or `"open"`, with the motor at `motor`: `"shin_b"` (default),
    /// `"shin_a"`, `"thigh_c"`, `"thigh_d"` or `"flexion"`.
    ///
    /// Raises UnknownOptionError for another kind (including `"revolute"`) or place.
    #[new]
    #[pyo3(signature = (knee = "crossed", motor = "shin_b"))]
    fn new(knee: &str, motor: &str) -> PyResult<Self> {
        let mut model = Model::with_knee(knee.parse::<KneeKind>().map_err(to_pyerr)?);
        model.knee.motor = motor.parse::<MotorPlace>().map_err(to_pyerr)?;
        Self::from_knee(&model)
    }

    /// The four-bar of a model's knee (lengths, kind and motor). Raises UnknownOptionError
    /// for a revolute knee.
    #[staticmethod]
    fn from_model(model: &PyModel) -> PyResult<Self> {
        Self::from_knee(&model.inner)
    }

    /// Shin bar AB (m).
    #[getter]
    fn a(&self) -> f64 {
        self.inner.a
    }

    /// The moving bar at B (m).
    #[getter]
    fn b(&self) -> f64 {
        self.inner.b
    }

    /// Thigh bar CD (m).
    #[getter]
    fn c(&self) -> f64 {
        self.inner.c
    }

    /// The moving bar at A (m).
    #[getter]
    fn d(&self) -> f64 {
        self.inner.d
    }

    /// Topology: `"crossed"` or `"open"`.
    #[getter]
    fn kind(&self) -> &'static str {
        kind_name(self.inner.kind)
    }

    /// The motor's place (see the constructor).
    #[getter]
    fn motor(&self) -> &'static str {
        self.inner.motor.name()
    }

    /// The assembly branch, +1.0 or -1.0: the sign of `cross(v(phi_b), v(phi_d))`.
    #[getter]
    fn branch(&self) -> f64 {
        self.inner.branch
    }

    /// Solves the knee at flexion `theta` (rad). Returns a dict:
    ///
    /// - `theta`, `phi_b`, `phi_d`: flexion and bar angles relative to the shin (float);
    /// - `dphi`, `ddphi`: `[d phi_b, d phi_d]` per `d theta`, first and second (arrays);
    /// - `A`, `B`, `C`, `D`, `K_t`: points relative to K_s (arrays `[x, y]`);
    /// - `dk_t`, `ddk_t`: first and second `theta`-derivatives of K_t (arrays);
    /// - `beta`: transmission angle (rad), `mu = |sin beta|` (floats);
    /// - `icr`: the instantaneous centre of rotation relative to A (array), or None when
    ///   the bars are parallel.
    ///
    /// Every array is a new 1-D C-contiguous float64 array of length 2. Raises
    /// NotFiniteError, CannotAssembleError or SingularError.
    fn pose<'py>(&self, py: Python<'py>, theta: FloatArg) -> PyResult<Bound<'py, PyDict>> {
        let theta = float_arg(theta, "theta")?;
        let p = self.inner.pose(theta).map_err(to_pyerr)?;
        let d = PyDict::new(py);
        d.set_item("theta", p.theta)?;
        d.set_item("phi_b", p.phi_b)?;
        d.set_item("phi_d", p.phi_d)?;
        d.set_item("dphi", pair(py, p.dphi))?;
        d.set_item("ddphi", pair(py, p.ddphi))?;
        d.set_item("A", vec2(py, &p.a_point))?;
        d.set_item("B", vec2(py, &p.b_point))?;
        d.set_item("C", vec2(py, &p.c_point))?;
        d.set_item("D", vec2(py, &p.d_point))?;
        d.set_item("K_t", vec2(py, &p.k_t))?;
        d.set_item("dk_t", vec2(py, &p.dk_t))?;
        d.set_item("ddk_t", vec2(py, &p.ddk_t))?;
        d.set_item("beta", p.beta())?;
        d.set_item("mu", p.mu())?;
        d.set_item("icr", p.icr_rel_a().map(|c| vec2(py, &c)))?;
        Ok(d)
    }

    /// The knee over many flexions at once, computed with the GIL released. `theta` must
    /// be a 1-D float64 numpy array (any strides), else DimensionError. Returns a dict of
    /// new 1-D C-contiguous float64 arrays, each of `theta`'s length:
    ///
    /// `theta`; `alpha` (motor angle) and `dalpha_dtheta`; `dtheta_dalpha`,
    /// `d2theta_dalpha2` (of the inverse map, infinite at a dead point); `mu`, `beta`;
    /// `phi_b`, `phi_d`; `icr_x`, `icr_y` (NaN where the ICR is at infinity);
    /// `k_t_x`, `k_t_y`.
    ///
    /// The first entry that is not finite or does not assemble raises NotFiniteError or
    /// CannotAssembleError (naming it).
    fn curve<'py>(
        &self,
        py: Python<'py>,
        theta: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let theta = array1_f64(theta, "theta")?;
        let fb = self.inner;
        let columns = detach(py, move || curve_columns(&fb, &theta))?;
        let d = PyDict::new(py);
        for (key, column) in CURVE_KEYS.into_iter().zip(columns) {
            d.set_item(key, PyArray1::from_vec(py, column))?;
        }
        Ok(d)
    }

    /// The motor's joint variable at flexion `theta`: `(angle, d angle/d theta,
    /// d² angle/d theta²)`. The motor torque is the flexion torque divided by the first
    /// derivative. (Named `motor_state` because `motor` is the place.)
    fn motor_state(&self, theta: FloatArg) -> PyResult<(f64, f64, f64)> {
        let theta = float_arg(theta, "theta")?;
        let m = self.inner.motor(theta).map_err(to_pyerr)?;
        Ok((m.angle, m.d1, m.d2))
    }

    /// The flexion (rad) at which the motor angle equals `alpha`, inside the usable range
    /// where the motor angle is monotone. Raises NotFiniteError or OutOfReachError (with
    /// the reachable interval as `lo`, `hi`). Runs with the GIL released.
    fn theta_from_motor(&self, py: Python<'_>, alpha: FloatArg) -> PyResult<f64> {
        let alpha = float_arg(alpha, "alpha")?;
        let fb = self.inner;
        detach(py, move || fb.theta_from_motor(alpha))
    }

    /// Absolute bar angles `(q_bc, q_ad)` (rad) from the absolute shin and thigh angles.
    fn bar_angles(&self, q_shin: FloatArg, q_thigh: FloatArg) -> PyResult<(f64, f64)> {
        let q_shin = float_arg(q_shin, "q_shin")?;
        let q_thigh = float_arg(q_thigh, "q_thigh")?;
        self.inner.bar_angles(q_shin, q_thigh).map_err(to_pyerr)
    }

    /// Singular flexions over a full turn `(-pi, pi]`, sorted: a list of `(theta, kind)`
    /// with kind `"motor_dead_point"` (`d alpha/d theta = 0`, `mu = 0` for the default
    /// motor) or `"assembly_limit"` (the bars are parallel, the branch ends). Runs with the
    /// GIL released.
    fn singularities(&self, py: Python<'_>) -> PyResult<Vec<(f64, &'static str)>> {
        let fb = self.inner;
        let s = detach(py, move || Ok(fb.singularities()))?;
        Ok(s.iter()
            .map(|x| (x.theta, singularity_name(x.kind)))
            .collect())
    }

    /// The usable flexion range `(lo, hi)` (rad) around full extension: between the
    /// nearest singular flexions below and above 0 (`(-pi, pi)` if none). Runs with the GIL
    /// released.
    fn usable_range(&self, py: Python<'_>) -> PyResult<(f64, f64)> {
        let fb = self.inner;
        detach(py, move || Ok(fb.usable_range()))
    }

    /// Grashof class (ground AB, input `b`, coupler `c`, follower `d`): one of
    /// `"double_crank"`, `"crank_rocker"`, `"rocker_crank"`, `"double_rocker"`,
    /// `"change_point"`, `"triple_rocker"`.
    fn grashof(&self) -> &'static str {
        grashof_name(self.inner.grashof())
    }

    /// The Freudenstein relation `F(phi_b, theta)` derived from the loop (SPEC §3), zero
    /// on the linkage: `a² + b² + c² - d² - 2ab sin phi_b + 2 s ac cos theta
    /// + 2 s bc sin(theta - phi_b)` with `s = +1` crossed, `-1` open.
    fn freudenstein(&self, phi_b: FloatArg, theta: FloatArg) -> PyResult<f64> {
        let phi_b = float_arg(phi_b, "phi_b")?;
        let theta = float_arg(theta, "theta")?;
        Ok(self.inner.freudenstein(phi_b, theta))
    }

    fn __repr__(&self) -> String {
        let f = &self.inner;
        format!(
            "FourBar(kind='{}', motor='{}', a={}, b={}, c={}, d={}, branch={})",
            self.kind(),
            self.motor(),
            Num(f.a),
            Num(f.b),
            Num(f.c),
            Num(f.d),
            f.branch
        )
    }
}

impl PyFourBar {
    fn from_knee(model: &Model) -> PyResult<Self> {
        let inner = FourBar::from_params(&model.knee).map_err(to_pyerr)?;
        Ok(PyFourBar { inner })
    }
}

/// Unpickles a `FourBar` (see `FourBar.__reduce__`): validated again by the core's
/// constructor, then given the pickled branch.
#[pyfunction]
fn _fourbar_from_json(text: &str) -> PyResult<PyFourBar> {
    let f: FourBar = serde_json::from_str(text)
        .map_err(|e| to_pyerr(Error::invalid("four-bar", f64::NAN, e.to_string())))?;
    let mut inner = FourBar::new(f.a, f.b, f.c, f.d, f.kind, f.motor).map_err(to_pyerr)?;
    inner.branch = f.branch;
    Ok(PyFourBar { inner })
}

/// Adds the classes of this file to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyFourBar>()?;
    m.add_function(wrap_pyfunction!(fourbar_report, m)?)?;
    m.add_function(wrap_pyfunction!(_fourbar_from_json, m)?)
}

/// The four-bar knee's analysis tables, as `fbknee fourbar --format json` prints them (the
/// core's `report::fourbar`): a dict with `summary` (knee, motor, lengths_m, grashof,
/// singularities with the motor angle there, usable_range, dalpha_dtheta_at_extension,
/// mu_min, mu_at_least_mu_min, joint_range, joint_range_is_usable, curve_range, step_deg;
/// intervals in deg and rad) and `curve` (a list of dicts, one per flexion, keyed
/// theta_deg, theta_rad, alpha_deg, alpha_rad, dalpha_dtheta, dtheta_dalpha, mu,
/// beta_deg, beta_rad, icr_x_m, icr_y_m, k_t_x_m, k_t_y_m; None where a value does not
/// exist).
///
/// - `model`: a `Model` (default built-in); `knee`: `"crossed"` or `"open"`, replacing
///   its knee kind; `motor`: the motor place, replacing the model's;
/// - `range`: `"usable"` (between the singular angles nearest full extension) or
///   `"full"` (-180..180 degrees, where the knee assembles); `step_deg`: the curve's
///   flexion step in degrees, in [0.001, 90].
///
/// Raises UnknownOptionError, InvalidParameterError (a revolute knee, a bad step).
#[pyfunction]
#[pyo3(signature = (model = None, knee = None, motor = None, range = "usable", step_deg = FloatArg(1.0)))]
fn fourbar_report<'py>(
    py: Python<'py>,
    model: Option<PyRef<'_, PyModel>>,
    knee: Option<&str>,
    motor: Option<&str>,
    range: &str,
    step_deg: FloatArg,
) -> PyResult<Bound<'py, PyAny>> {
    use fbknee_core::report::fourbar::{fourbar_report as report, CurveRange};
    let mut m = crate::gait::resolve_model(model.as_deref(), knee).map_err(to_pyerr)?;
    let range: CurveRange = range.parse().map_err(to_pyerr)?;
    if let Some(place) = motor {
        m.knee.motor = place.parse::<MotorPlace>().map_err(to_pyerr)?;
    }
    let step = step_deg.0;
    let value = detach(py, move || report(&m, range, step))?;
    let text = serde_json::to_string(&value)
        .map_err(|e| to_pyerr(crate::gait::json_error("four-bar report", e)))?;
    py.import("json")?.call_method1("loads", (text,))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curve_columns_match_single_poses() {
        let fb = FourBar::table1(FourBarKind::Crossed);
        let theta = [0.0, 0.3, 1.2];
        let columns = curve_columns(&fb, &theta).expect("Table 1 assembles");
        assert_eq!(columns.len(), CURVE_KEYS.len());
        for (i, &t) in theta.iter().enumerate() {
            let row = curve_row(&fb, t).expect("assembles");
            for (column, x) in columns.iter().zip(row) {
                assert_eq!(column[i].to_bits(), x.to_bits());
            }
            let p = fb.pose(t).expect("assembles");
            assert_eq!(columns[7][i], p.phi_b);
            assert_eq!(columns[12][i], p.k_t.y);
        }
    }

    #[test]
    fn curve_columns_name_the_bad_entry() {
        let fb = FourBar::table1(FourBarKind::Crossed);
        let err = curve_columns(&fb, &[0.0, f64::NAN]).unwrap_err();
        assert_eq!(
            err,
            fbknee_core::Error::NotFinite {
                what: "theta[1]".into()
            }
        );
    }
}
