//! `fbknee.Gait`, mirroring `fbknee_core::gait` (and `gait::initial`): a cyclic gait of
//! SPEC §9 (kind, model, speed, samples), its built-in starting point, and the evaluation
//! of a parameter vector into the criterion `C_W`, the constraint vector `g(P) <= 0` of
//! SPEC §10 and the full record (time series as numpy arrays, impacts, constraint names).
//!
//! The record's conversion to Python ([`record_dict`]) is shared with `fbknee.optimize`,
//! whose `evaluation` is the same dict at the optimum.

use std::sync::OnceLock;

use fbknee_core::error::Num;
use fbknee_core::gait::initial::initial_guess;
use fbknee_core::gait::paper::paper_params;
use fbknee_core::gait::problem::GaitProblem;
use fbknee_core::gait::{
    kmh_to_mps, Gait, GaitEvaluation, GaitImpact, GaitKind, GaitRecord, Sample,
};
use fbknee_core::{Error, KneeKind, Model};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::errors::to_pyerr;
use crate::model::PyModel;
use crate::util::{array1_f64, detach, int_arg, FloatArg, IntArg};

use fbknee_core::gait::FEASIBILITY_TOLERANCE;

/// A new C-contiguous `(rows, cols)` float64 array with rows `row(sample)`.
fn rows<'py, const C: usize>(
    py: Python<'py>,
    samples: &[Sample],
    row: impl Fn(&Sample) -> [f64; C],
) -> Bound<'py, PyArray2<f64>> {
    let data: Vec<[f64; C]> = samples.iter().map(row).collect();
    Array2::from_shape_fn((samples.len(), C), |(r, c)| data[r][c]).into_pyarray(py)
}

/// A new `(len(samples), width)` float64 array of a per-sample vector.
fn matrix_of<'py>(
    py: Python<'py>,
    samples: &[Sample],
    width: usize,
    v: impl Fn(&Sample) -> &[f64],
) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((samples.len(), width), |(r, c)| v(&samples[r])[c]).into_pyarray(py)
}

/// A new 1-D float64 array of a per-sample scalar.
fn column<'py>(
    py: Python<'py>,
    samples: &[Sample],
    v: impl Fn(&Sample) -> f64,
) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_vec(py, samples.iter().map(v).collect())
}

/// The total ground force `[fx, fy]` of a sample: the flat stance foot's in single support
/// (`reaction = [fx, fy, m]`), the sum of the front heel's and the rear toe's in double
/// support (`reaction = [fx_heel1, fy_heel1, fx_toe2, fy_toe2]`).
fn ground_force(s: &Sample) -> [f64; 2] {
    match s.reaction.as_slice() {
        [fx, fy, _] => [*fx, *fy],
        [fx1, fy1, fx2, fy2] => [fx1 + fx2, fy1 + fy2],
        _ => [f64::NAN, f64::NAN],
    }
}

fn impact_dict<'py>(py: Python<'py>, i: &GaitImpact) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("name", i.name)?;
    d.set_item("t", i.t)?;
    d.set_item("x", PyArray1::from_slice(py, &i.x))?;
    d.set_item("xd_minus", PyArray1::from_slice(py, &i.xd_minus))?;
    d.set_item("xd_plus", PyArray1::from_slice(py, &i.impact.xd_plus))?;
    let contacts = PyList::empty(py);
    for c in &i.impact.contacts {
        let cd = PyDict::new(py);
        cd.set_item("kind", c.kind)?;
        cd.set_item("leg", c.leg + 1)?;
        cd.set_item("impulse", PyArray1::from_slice(py, &c.impulse))?;
        cd.set_item("cop_x", c.cop_x)?;
        contacts.append(cd)?;
    }
    d.set_item("contacts", contacts)?;
    d.set_item("kinetic", (i.impact.kinetic[0], i.impact.kinetic[1]))?;
    let v = &i.impact.validity;
    let vd = PyDict::new(py);
    vd.set_item("normal_impulse_positive", v.normal_impulse_positive)?;
    vd.set_item("friction_cone", v.friction_cone)?;
    vd.set_item("cop_inside_foot", v.cop_inside_foot)?;
    vd.set_item("leaving_upwards", v.leaving_upwards)?;
    d.set_item("validity", vd)?;
    Ok(d)
}

/// A gait record as the dict of `Gait.evaluate` (see its docstring).
pub fn record_dict<'py>(py: Python<'py>, r: &GaitRecord) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let s = r.samples.as_slice();
    let n = s.first().map_or(0, |s| s.x.len());
    d.set_item("gait", r.gait)?;
    d.set_item("knee", &r.knee)?;
    d.set_item("speed_kmh", r.speed * 3.6)?;
    d.set_item("criterion", r.criterion)?;
    d.set_item("constraints", PyArray1::from_slice(py, &r.constraints))?;
    d.set_item("max_violation", r.max_violation)?;
    d.set_item("feasible", r.max_violation <= FEASIBILITY_TOLERANCE)?;
    d.set_item("t", column(py, s, |s| s.t))?;
    d.set_item("phase", s.iter().map(|s| s.phase).collect::<Vec<_>>())?;
    d.set_item("x", matrix_of(py, s, n, |s| &s.x))?;
    d.set_item("xd", matrix_of(py, s, n, |s| &s.xd))?;
    d.set_item("xdd", matrix_of(py, s, n, |s| &s.xdd))?;
    d.set_item("torques", rows(py, s, |s| s.torques))?;
    d.set_item("joint_speeds", rows(py, s, |s| s.joint_speeds))?;
    let reaction = PyList::empty(py);
    for sample in s {
        reaction.append(PyArray1::from_slice(py, &sample.reaction))?;
    }
    d.set_item("reaction", reaction)?;
    d.set_item("ground_force", rows(py, s, ground_force))?;
    d.set_item("zmp_x", column(py, s, |s| s.zmp_x.unwrap_or(f64::NAN)))?;
    d.set_item("com", rows(py, s, |s| s.com))?;
    d.set_item("hip", rows(py, s, |s| s.hip))?;
    d.set_item("kinetic", column(py, s, |s| s.kinetic))?;
    d.set_item("potential", column(py, s, |s| s.potential))?;
    d.set_item("step_length", r.step_length)?;
    d.set_item("duration", r.duration)?;
    d.set_item("duration_ds", r.duration_ds)?;
    d.set_item("duration_ss", r.duration_ss)?;
    d.set_item("criterion_ds", r.criterion_ds)?;
    d.set_item("criterion_ss", r.criterion_ss)?;
    let impacts = PyList::empty(py);
    for i in &r.impacts {
        impacts.append(impact_dict(py, i)?)?;
    }
    d.set_item("impacts", impacts)?;
    if let Some(c) = &r.heel_strike_cone {
        let h = PyDict::new(py);
        h.set_item("heel_velocity", PyArray1::from_slice(py, &c.heel_velocity))?;
        h.set_item(
            "normal_directions_deg",
            PyArray1::from_slice(py, &c.normal_directions_deg),
        )?;
        h.set_item("largest_gap_deg", c.largest_gap_deg)?;
        h.set_item("only_at_rest", c.only_at_rest)?;
        d.set_item("heel_strike_cone", h)?;
    }
    d.set_item("params", PyArray1::from_slice(py, &r.params))?;
    d.set_item("param_names", r.param_names.clone())?;
    d.set_item("physical", r.is_physical())?;
    match &r.physics {
        Some(p) => d.set_item("physics", physics_dict(py, p)?)?,
        None => d.set_item("physics", py.None())?,
    }
    Ok(d)
}

/// A record's physics ([`fbknee_core::gait::physics::StepPhysics`]) as a dict: the result
/// file's `record.physics` read by Python's `json` (the same keys and numbers, one source).
pub fn physics_dict<'py>(
    py: Python<'py>,
    p: &fbknee_core::gait::physics::StepPhysics,
) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(p).map_err(|e| to_pyerr(json_error("physics", e)))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// A failure to write `what` as JSON, as a core error.
pub fn json_error(what: &str, e: serde_json::Error) -> Error {
    Error::Parse {
        format: "json",
        message: format!("{what}: {e}"),
    }
}

/// The model of a gait: `model` (default: the built-in one) with its knee kind replaced by
/// `knee` when given (and validated again).
pub fn resolve_model(model: Option<&PyModel>, knee: Option<&str>) -> fbknee_core::Result<Model> {
    let mut m = model.map_or_else(Model::default, |m| m.inner.clone());
    if let Some(knee) = knee {
        let kind: KneeKind = knee.parse()?;
        if kind != m.knee.kind {
            m.knee.kind = kind;
            m.validate()?;
        }
    }
    Ok(m)
}

/// Builds a core gait: kind 1 or 2, the resolved model, the speed in km/h (default: the
/// model's `run.speed_kmh`), intervals per single-support phase (default: the model's).
pub fn build_gait(
    gait: i64,
    model: Model,
    speed_kmh: Option<f64>,
    samples: Option<i64>,
) -> fbknee_core::Result<Gait> {
    let kind = u8::try_from(gait)
        .ok()
        .and_then(|n| GaitKind::from_number(n).ok())
        .ok_or_else(|| Error::UnknownOption {
            what: "gait".into(),
            value: gait.to_string(),
            expected: "1, 2".into(),
        })?;
    let kmh = speed_kmh.unwrap_or(model.run.speed_kmh);
    if !(kmh.is_finite() && kmh > 0.0) {
        return Err(Error::invalid(
            "speed_kmh",
            kmh,
            "the walking speed must be positive and finite",
        ));
    }
    let g = Gait::new(&model, kind, kmh_to_mps(kmh))?;
    match samples {
        None => Ok(g),
        // The core's rule (`Gait::with_ss_samples`): double support gets a quarter,
        // rounded up to even, as the CLI's `--samples`.
        Some(n) => match usize::try_from(n) {
            Ok(ss) => g.with_ss_samples(ss),
            Err(_) => Err(Error::invalid(
                "samples",
                n as f64,
                "must be a positive multiple of 4 (intervals per single-support phase)",
            )),
        },
    }
}

/// A cyclic gait (SPEC §9): gait 1 (single support on a flat foot, flat-foot impact) or
/// gait 2 (double support with the front heel and rear toe pivoting, toe impact, single
/// support, heel impact), on a model at a walking speed.
///
/// - `gait`: 1 or 2 (else UnknownOptionError);
/// - `model`: a `Model` (default: the built-in one);
/// - `knee`: `"crossed"`, `"open"` or `"revolute"`, replacing the model's knee kind;
/// - `speed_kmh`: walking speed in km/h (default: the model's `run.speed_kmh`; must be
///   positive, else InvalidParameterError);
/// - `samples`: intervals per single-support phase, a multiple of 4 up to 1024 (default:
///   the model's `run.samples_single_support`); double support then gets a quarter of
///   that, rounded up to an even number (32 and 8 by default; 12 and 4), the rule of the
///   CLI's `--samples`.
///
/// `gait` and `samples` are integers (a bool, float or string is a TypeError; one beyond
/// 64 bits an InvalidParameterError), `speed_kmh` a number.
///
/// Parameters are the public, paper-like vector of SPEC §9 (`parameter_names`: 16 for
/// gait 1, 30 for gait 2). Immutable and thread-safe; evaluations release the GIL.
#[pyclass(name = "Gait", module = "fbknee", frozen)]
pub struct PyGait {
    pub(crate) inner: Gait,
    n_constraints: OnceLock<usize>,
}

/// The record of an evaluation made with `record = true`.
fn record_of(e: GaitEvaluation) -> Result<GaitRecord, Error> {
    e.record
        .ok_or_else(|| Error::invalid("record", f64::NAN, "the core returned no record"))
}

impl PyGait {
    pub fn new(inner: Gait) -> Self {
        PyGait {
            inner,
            n_constraints: OnceLock::new(),
        }
    }

    fn params(&self, params: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
        array1_f64(params, "params")
    }

    fn record(&self, py: Python<'_>, p: Vec<f64>) -> PyResult<GaitRecord> {
        let g = &self.inner;
        detach(py, move || record_of(g.evaluate(&p, true)?))
    }
}

#[pymethods]
impl PyGait {
    /// Pickle (and `copy`) support: rebuilt from its model, kind, speed (m/s, exactly)
    /// and samples.
    #[allow(clippy::type_complexity)]
    fn __reduce__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, (u8, PyModel, f64, usize, usize))> {
        let rebuild = py.import("fbknee._fbknee")?.getattr("_gait_from_state")?;
        let g = &self.inner;
        let s = g.settings();
        Ok((
            rebuild,
            (
                g.kind().number(),
                PyModel::from(g.biped().model().clone()),
                s.speed,
                s.samples_ss,
                s.samples_ds,
            ),
        ))
    }

    #[new]
    #[pyo3(signature = (gait, model = None, knee = None, speed_kmh = None, samples = None))]
    fn py_new(
        py: Python<'_>,
        gait: IntArg,
        model: Option<PyRef<'_, PyModel>>,
        knee: Option<&str>,
        speed_kmh: Option<FloatArg>,
        samples: Option<IntArg>,
    ) -> PyResult<Self> {
        let gait = int_arg(&gait, "gait")?;
        // Non-finite speeds (an int beyond the float range too) are refused by build_gait as
        // InvalidParameterError on `speed_kmh`, as NaN always was.
        let speed_kmh = speed_kmh.map(|v| v.0);
        let samples = samples.map(|n| int_arg(&n, "samples")).transpose()?;
        let m = resolve_model(model.as_deref(), knee).map_err(to_pyerr)?;
        let g = detach(py, move || build_gait(gait, m, speed_kmh, samples))?;
        Ok(PyGait::new(g))
    }

    /// The gait's number: 1 or 2.
    #[getter]
    fn gait(&self) -> u8 {
        self.inner.kind().number()
    }

    /// The knee's kind: `"crossed"`, `"open"` or `"revolute"`.
    #[getter]
    fn knee(&self) -> &'static str {
        self.inner.biped().knee().kind().name()
    }

    /// Walking speed (km/h).
    #[getter]
    fn speed_kmh(&self) -> f64 {
        self.inner.settings().speed * 3.6
    }

    /// Intervals per single-support phase (a multiple of 4).
    #[getter]
    fn samples(&self) -> usize {
        self.inner.settings().samples_ss
    }

    /// Intervals per double-support phase (even; unused by gait 1).
    #[getter]
    fn samples_ds(&self) -> usize {
        self.inner.settings().samples_ds
    }

    /// The model of this gait (a new `Model`, with the knee kind actually used).
    #[getter]
    fn model(&self) -> PyModel {
        self.inner.biped().model().clone().into()
    }

    /// Number of public parameters: 16 (gait 1) or 30 (gait 2).
    #[getter]
    fn n_params(&self) -> usize {
        self.inner.n_params()
    }

    /// The public parameter names in order (a new list of str, SPEC §9).
    #[getter]
    fn parameter_names(&self) -> Vec<&'static str> {
        self.inner.parameter_names().to_vec()
    }

    /// Number of constraints `g(P) <= 0` (fixed by the gait and its samples; computed once
    /// from the built-in start, releasing the GIL).
    #[getter]
    fn n_constraints(&self, py: Python<'_>) -> PyResult<usize> {
        if let Some(n) = self.n_constraints.get() {
            return Ok(*n);
        }
        let g = &self.inner;
        let n = detach(py, || {
            Ok(g.evaluate(&initial_guess(g)?, false)?.constraints.len())
        })?;
        Ok(*self.n_constraints.get_or_init(|| n))
    }

    /// The built-in starting point (public parameters, a new (n_params,) array): a posture
    /// heuristic, cyclic and assemblable, meant to start the optimiser rather than to be
    /// feasible.
    fn initial_guess<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let g = &self.inner;
        let p = detach(py, || initial_guess(g))?;
        Ok(PyArray1::from_vec(py, p))
    }

    /// The paper's published vector for this gait (its §6, at 2.2 km/h; a new
    /// (n_params,) array): gait 1 as published; gait 2 read in the paper's Eq. (38) order
    /// with its unreadable hip, step length and landing-foot angle replaced (docs/MODEL.md,
    /// "The paper's vectors"). Raises `OutOfReachError` when no step length assembles.
    fn paper_params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let g = &self.inner;
        let p = detach(py, || paper_params(g))?;
        Ok(PyArray1::from_vec(py, p))
    }

    /// Evaluates public parameters `params` (1-D float64 array of length n_params). Returns
    /// a dict:
    ///
    /// - `criterion` (`C_W`, (N m)² s / m), `constraints` (n_constraints,), `max_violation`
    ///   (largest constraint value), `feasible` (max_violation <= 1e-6);
    /// - per sample (N samples of every phase in time order): `t` (N,), `phase` (list of
    ///   `"ds"`/`"ss"`), `x`, `xd`, `xdd` (N, n), `torques` and `joint_speeds` (N, 6, SPEC
    ///   §5 order), `reaction` (list of arrays: `[fx, fy, m]` of the flat stance foot in
    ///   single support, `[fx_heel1, fy_heel1, fx_toe2, fy_toe2]` in double support),
    ///   `ground_force` (N, 2: their total force), `zmp_x` (N,; CoP from the stance ankle,
    ///   NaN outside single support), `com` and `hip` (N, 2), `kinetic`, `potential` (N,);
    /// - `step_length`, `duration`, `duration_ds`, `duration_ss`, `criterion_ds`,
    ///   `criterion_ss`, `gait`, `knee`, `speed_kmh`, `params`, `param_names`;
    /// - `impacts`: list of dicts `name` (`"flat"`, `"toe"`, `"heel"`), `t`, `x`,
    ///   `xd_minus`, `xd_plus`, `contacts` (kind, leg, impulse, cop_x), `kinetic`
    ///   (before, after) and `validity` (dict of bools);
    /// - gait 2 only, `heel_strike_cone`: its heel strike as a cone of landing velocities
    ///   (docs/MODEL.md): `heel_velocity` (2,), `normal_directions_deg` (7,) of the seven
    ///   impact rows, `largest_gap_deg` and `only_at_rest` (no nonzero landing velocity
    ///   satisfies them).
    ///
    /// Raises DimensionError (wrong length or not a float64 array), NotFiniteError (NaN),
    /// and CannotAssembleError, OutOfReachError, InvalidParameterError, ... for parameters
    /// that cannot be assembled. Runs with the GIL released.
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        params: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let p = self.params(params)?;
        let r = self.record(py, p)?;
        record_dict(py, &r)
    }

    /// Evaluates joint-space chart values `chart` (1-D float64 array of length n_params,
    /// unscaled, in the order of `GaitNlp.chart_names`), such as `OptimizeResult.chart`.
    /// Returns the same dict as `evaluate`, whose `params` are the chart's public
    /// parameters. Use it for a result whose `params_reproduce` is False: its knee ends
    /// beyond the flexion of maximum reach, the public parameters mean the other flexion of
    /// the same leg length (SPEC §9) and `evaluate(result.params)` evaluates another gait.
    /// Raises the same errors as `evaluate` (the chart's bounds are not checked: a chart
    /// outside them is evaluated as it is). Runs with the GIL released.
    fn evaluate_chart<'py>(
        &self,
        py: Python<'py>,
        chart: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let z = array1_f64(chart, "chart")?;
        let g = self.inner.clone();
        let r = detach(py, move || {
            record_of(GaitProblem::new(g)?.evaluate_chart(&z, true)?)
        })?;
        record_dict(py, &r)
    }

    /// The constraints of an evaluation at `params`, in the order of `constraints`: a list
    /// of `(name, phase, time)` with phase `"ds"`, `"ss"`, `"toe_impact"`,
    /// `"heel_impact"`, `"impact"` or `"gait"` and time in the step (s).
    fn constraint_names(
        &self,
        py: Python<'_>,
        params: &Bound<'_, PyAny>,
    ) -> PyResult<Vec<(String, &'static str, f64)>> {
        let p = self.params(params)?;
        let r = self.record(py, p)?;
        Ok(r.constraint_info
            .into_iter()
            .map(|c| (c.name, c.phase, c.time))
            .collect())
    }

    /// The full record of an evaluation at `params` as JSON text (the core's `GaitRecord`
    /// through serde: samples, impacts, constraint values and names).
    fn record_json(&self, py: Python<'_>, params: &Bound<'_, PyAny>) -> PyResult<String> {
        let p = self.params(params)?;
        let g = &self.inner;
        detach(py, move || {
            let r = g.evaluate(&p, true)?.record;
            serde_json::to_string(&r).map_err(|e| json_error("gait record", e))
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "Gait(gait={}, knee='{}', speed_kmh={}, samples={})",
            self.gait(),
            self.knee(),
            Num(self.speed_kmh()),
            self.samples()
        )
    }
}

/// Adds the classes of this file to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyGait>()?;
    m.add_function(wrap_pyfunction!(_gait_from_state, m)?)
}

/// Unpickles a `Gait` (see `Gait.__reduce__`): the speed in m/s, as the gait holds it, so
/// the copy evaluates bit for bit like the original.
#[pyfunction]
fn _gait_from_state(
    py: Python<'_>,
    gait: u8,
    model: PyRef<'_, PyModel>,
    speed: f64,
    samples_ss: usize,
    samples_ds: usize,
) -> PyResult<PyGait> {
    let model = model.inner.clone();
    let g = detach(py, move || {
        Gait::new(&model, GaitKind::from_number(gait)?, speed)?.with_samples(samples_ss, samples_ds)
    })?;
    Ok(PyGait::new(g))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gait_numbers_and_speeds_are_checked() {
        let m = Model::default();
        assert!(matches!(
            build_gait(3, m.clone(), None, None),
            Err(Error::UnknownOption { .. })
        ));
        assert!(matches!(
            build_gait(-1, m.clone(), None, None),
            Err(Error::UnknownOption { .. })
        ));
        assert!(matches!(
            build_gait(1, m.clone(), Some(0.0), None),
            Err(Error::InvalidParameter { .. })
        ));
        for bad in [-4, 0, 2, 6] {
            assert!(matches!(
                build_gait(1, m.clone(), None, Some(bad)),
                Err(Error::InvalidParameter { field, .. }) if field == "samples"
            ));
        }
        let g = build_gait(2, m, None, Some(12)).unwrap();
        assert_eq!(g.settings().samples_ss, 12);
        assert_eq!(g.settings().samples_ds, 4, "as the CLI's --samples 12");
    }
}
