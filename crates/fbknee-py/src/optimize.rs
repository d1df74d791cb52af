//! Gait optimisation, mirroring `fbknee_core::gait::optimize`, `fbknee_core::gait::search`,
//! `fbknee_core::report::{params_file, pool}` and `fbknee_core::gait::problem`:
//! - `fbknee.optimize(...)`: the core's basin-aware search by default (`search=False`: the
//!   SQP with multistart from one start), returning an `OptimizeResult` (with the search's
//!   certificate and basins);
//! - `fbknee.read_params(path, gait)`: a parameter or result file read by the core's
//!   reader (the CLI's `--params` / `--start`);
//! - `fbknee.GaitNlp`: the very NLP the SQP solves (scaled chart variables, bounds,
//!   objective `C_W / criterion_scale`, constraints `g <= 0`, finite-difference
//!   derivatives), so that other solvers (scipy, IPOPT) run on exactly the same problem.
//!
//! Every evaluation runs with the GIL released ([`detach`]); derivatives use the core's
//! `Nlp::derivatives` (central differences, columns in parallel on rayon's pool).

use std::path::PathBuf;
use std::sync::Mutex;

use fbknee_core::error::Num;
use fbknee_core::error::{check_finite, check_len};
use fbknee_core::gait::initial::initial_guess;
use fbknee_core::gait::optimize::{optimize_interruptible, OptimizeResult, OptimizeSettings};
use fbknee_core::gait::problem::{DerivativeMethod, GaitProblem};
use fbknee_core::gait::search::{
    default_starts, search_interruptible, Basin, SearchResult, SearchSettings,
};
use fbknee_core::optim::fd::DEFAULT_FD_STEP;
use fbknee_core::optim::{Derivatives, EvalError, IterationRecord, Nlp, Values};
use fbknee_core::report::params_file::read_params as core_read_params;
use fbknee_core::report::pool::Pool;
use fbknee_core::{Error, ModelParam};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::errors::to_pyerr;
use crate::gait::{build_gait, json_error, record_dict, resolve_model, PyGait};
use crate::model::PyModel;
use crate::util::{array1_f64, detach, int_arg, run_interruptible, FloatArg, IntArg};

/// A count argument that must be at least 1 (InvalidParameterError otherwise).
fn at_least_one(what: &str, n: i64) -> fbknee_core::Result<usize> {
    usize::try_from(n)
        .ok()
        .filter(|&n| n >= 1)
        .ok_or_else(|| Error::invalid(what, n as f64, "must be at least 1"))
}

/// Most starts of one optimisation (as the CLI's `--starts`): a bound on its work.
pub const MAX_STARTS: usize = 1000;

/// A number of starts: 1 to [`MAX_STARTS`] (InvalidParameterError otherwise).
pub fn starts_count(what: &str, n: i64) -> fbknee_core::Result<usize> {
    let s = at_least_one(what, n)?;
    if s > MAX_STARTS {
        return Err(Error::invalid(
            what,
            n as f64,
            format!("at most {MAX_STARTS} starts"),
        ));
    }
    Ok(s)
}

fn log_dict<'py>(py: Python<'py>, r: &IterationRecord) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("iteration", r.iteration)?;
    d.set_item("objective", r.objective)?;
    d.set_item("max_violation", r.max_violation)?;
    d.set_item("step_norm", r.step_norm)?;
    d.set_item("kkt", r.kkt)?;
    d.set_item("merit", r.merit)?;
    d.set_item("penalty", r.penalty)?;
    d.set_item("alpha", r.alpha)?;
    d.set_item("hessian_reset", r.hessian_reset)?;
    d.set_item("elapsed_s", r.elapsed_s)?;
    Ok(d)
}

/// The outcome of `fbknee.optimize`: the kept run's status and point (public parameters
/// and chart), its iteration log, one summary per start, and the full evaluation there.
///
/// Non-convergence is a status, never an exception: a failed run still returns its final
/// point, `feasible` says whether every constraint holds there, and `worst_constraints`
/// names the most violated ones.
#[pyclass(name = "OptimizeResult", module = "fbknee", frozen)]
pub struct PyOptimizeResult {
    inner: OptimizeResult,
    /// The search behind it (None for `search=False`) and its pool.
    search: Option<(SearchResult, Pool)>,
}

impl PyOptimizeResult {
    /// The result of a run from one start (`search=False`).
    fn local(inner: OptimizeResult) -> Self {
        PyOptimizeResult {
            inner,
            search: None,
        }
    }

    /// The result of a search: its best start's run, with the search.
    fn searched(found: SearchResult, pool: Pool) -> Self {
        PyOptimizeResult {
            inner: found.best.clone(),
            search: Some((found, pool)),
        }
    }
}

fn basin_dict<'py>(py: Python<'py>, b: &Basin) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("criterion", b.criterion)?;
    d.set_item("feasible", b.feasible)?;
    d.set_item("physical", b.physical)?;
    d.set_item("max_violation", b.max_violation)?;
    d.set_item("status", b.status.name())?;
    d.set_item(
        "branches",
        b.branches.iter().map(|s| s.name()).collect::<Vec<_>>(),
    )?;
    d.set_item("t_ds", b.t_ds)?;
    d.set_item("step_length", b.step_length)?;
    d.set_item("reached", b.reached)?;
    d.set_item("members", b.members.clone())?;
    d.set_item("best_start", b.best_start)?;
    d.set_item("chart", PyArray1::from_slice(py, &b.chart))?;
    d.set_item("params", PyArray1::from_slice(py, &b.params))?;
    d.set_item("refined_criterion", b.refined_criterion)?;
    Ok(d)
}

#[pymethods]
impl PyOptimizeResult {
    /// Why the kept run stopped: `"converged"`, `"infeasible"`, `"max_iterations"`,
    /// `"step_too_small"`, `"qp_failure"` or `"evaluation_failed"`.
    #[getter]
    fn status(&self) -> &'static str {
        self.inner.status.name()
    }

    /// Converged and feasible.
    #[getter]
    fn success(&self) -> bool {
        self.inner.success
    }

    /// Every constraint within the feasibility tolerance (1e-6) at the returned point, and
    /// its physics proven (`physical`).
    #[getter]
    fn feasible(&self) -> bool {
        self.inner.feasible
    }

    /// What the refinement between the samples did (None: off, or the 4x finer grid held
    /// already): a dict with `rounds`, `points_added` (single, double support),
    /// `rows_added`, `iterations` (of the re-solves), `criterion_before`, `max_violation_fine_before`, `criterion_after`,
    /// `max_violation_fine_after`, `holds` (the finer grid holds at the returned point),
    /// `points_ss`, `points_ds` (fractions of each phase).
    #[getter]
    fn refinement<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        let Some(f) = &self.inner.refinement else {
            return Ok(None);
        };
        // the result file's `refinement`, read by Python's json: one source for both
        let text = serde_json::to_string(f)
            .map_err(|e| to_pyerr(crate::gait::json_error("refinement", e)))?;
        Ok(Some(py.import("json")?.call_method1("loads", (text,))?))
    }

    /// The returned point's record proves its physics: the state continuous at every phase
    /// boundary, the step's energy balanced (`physics`; docs/MODEL.md).
    #[getter]
    fn physical(&self) -> bool {
        self.inner.physical
    }

    /// The returned point's physics as a dict (`boundaries`, `max_position_jump`,
    /// `max_velocity_jump`, `energy_start`, `energy_end`, `work`, `positive_work`,
    /// `impact_losses`, `energy_residual`, `closure_gap`, `energy_residual_relative`, `phases`,
    /// `grid_factor`, `criterion_fine`, `physical`, `failures`): the result file's
    /// `record.physics`.
    #[getter]
    fn physics<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.inner
            .record
            .physics
            .as_ref()
            .map(|p| crate::gait::physics_dict(py, p))
            .transpose()
    }

    /// `C_W` at the returned point ((N m)² s / m).
    #[getter]
    fn criterion(&self) -> f64 {
        self.inner.criterion
    }

    /// Public parameters of the returned point (a new array; `Gait.evaluate` takes them).
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.params)
    }

    /// Whether `params` evaluate to this gait: false when a knee ends just beyond its
    /// flexion of maximum reach, where the public parameters mean the smaller flexion
    /// of the same leg length (SPEC §9) and only `chart` describes the gait.
    #[getter]
    fn params_reproduce(&self) -> bool {
        self.inner.params_reproduce
    }

    /// Joint-space chart values of the returned point (unscaled; see `chart_names`).
    #[getter]
    fn chart<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.chart)
    }

    /// Names of the chart variables (a new list of str).
    #[getter]
    fn chart_names(&self) -> Vec<String> {
        self.inner.chart_names.clone()
    }

    /// SQP steps taken by the kept run (with a restart, see `restart_iteration`, those of
    /// both runs and one for the projection).
    #[getter]
    fn iterations(&self) -> usize {
        self.inner.iterations
    }

    /// `None`, or the iteration from which the log's records are those of a restart of the
    /// SQP at the projection of the kept run's nearly feasible last iterate (kept because
    /// it converged no worse or found a lower feasible point).
    #[getter]
    fn restart_iteration(&self) -> Option<usize> {
        self.inner.restart_iteration
    }

    /// Gait evaluations over all starts (line searches; finite differences not counted).
    #[getter]
    fn evaluations(&self) -> usize {
        self.inner.evaluations
    }

    /// Derivative passes over all starts (the objective's gradient and the constraints'
    /// Jacobian at one point each: one dual pass with exact derivatives, `2 n` gait
    /// evaluations with `"fd"`, `n` the parameter count; not counted in `evaluations`).
    #[getter]
    fn derivative_evaluations(&self) -> usize {
        self.inner.derivative_evaluations
    }

    /// Where the SQP runs' time went, summed over every start (s): a dict with
    /// `derivatives`, `evaluations`, `qp` and `other`.
    #[getter]
    fn time_split(&self) -> std::collections::BTreeMap<&'static str, f64> {
        let t = &self.inner.time;
        [
            ("derivatives", t.derivatives_s),
            ("evaluations", t.evaluations_s),
            ("qp", t.qp_s),
            ("other", t.other_s),
        ]
        .into_iter()
        .collect()
    }

    /// Wall time of the whole optimisation (s).
    #[getter]
    fn elapsed_s(&self) -> f64 {
        self.inner.elapsed_s
    }

    /// With `at_rest_first` on gait 2's impact rows: `"certified"` (the at-rest optimum
    /// was kept: it satisfies the impact rows, which admit only a landing at rest there;
    /// `evaluation` and `criterion` are judged on the impact rows, `log` and `starts` are
    /// the at-rest runs') or `"continued"` (the SQP continued on the impact rows from it);
    /// None otherwise.
    #[getter]
    fn at_rest_first(&self) -> Option<&'static str> {
        self.inner.at_rest_first.map(|a| a.name())
    }

    /// One dict per start: `start` (index), `status`, `criterion` (`C_W` at its returned
    /// point), `max_violation`, `iterations`.
    #[getter]
    fn starts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for s in &self.inner.starts {
            let d = PyDict::new(py);
            d.set_item("start", s.start)?;
            d.set_item("status", s.status.name())?;
            d.set_item("criterion", s.criterion)?;
            d.set_item("max_violation", s.max_violation)?;
            d.set_item("iterations", s.iterations)?;
            out.append(d)?;
        }
        Ok(out)
    }

    /// The kept run's iteration log: one dict per pass with `iteration`, `objective` (the
    /// scaled objective `C_W / criterion_scale`), `max_violation` (max(0, g)), `step_norm`,
    /// `kkt` (largest scaled KKT residual), `merit`, `penalty`, `alpha` (0 when no step was
    /// taken), `hessian_reset` and `elapsed_s` (seconds from the solver's start until the
    /// iterate was reached; timing, varies run to run).
    #[getter]
    fn log<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for r in &self.inner.log {
            out.append(log_dict(py, r)?)?;
        }
        Ok(out)
    }

    /// The evaluation at the returned point: the same dict as `Gait.evaluate` (a fresh one
    /// on every access).
    #[getter]
    fn evaluation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        record_dict(py, &self.inner.record)
    }

    /// The `k` largest constraint values at the returned point, largest first: a list of
    /// `(name, phase, time, value)`.
    #[pyo3(signature = (k = 5))]
    fn worst_constraints(&self, k: usize) -> Vec<(String, &'static str, f64, f64)> {
        self.inner
            .record
            .worst_constraints(k)
            .into_iter()
            .map(|(c, v)| (c.name, c.phase, c.time, v))
            .collect()
    }

    /// The search's certificate (None for `search=False`): a dict with `starts_run`,
    /// `starts_finished`, `starts_cut`, `starts_failed`, `starts_unphysical` (ran to a
    /// point that does not prove its physics: in no basin), `starts_skipped`,
    /// `design_screened`, `distinct_optima`, `best_reached`, `best_reached_once` (the
    /// warning: only one start reached the best), `best_start` (the index of the start
    /// this result is the run of), `interrupted`, `evaluations`, `elapsed_s` (the whole
    /// search), `theta_star` (rad) and `flexion_names` (the order of a basin's
    /// `branches`); the numbers are those of `fbknee optimize`'s `search` section.
    #[getter]
    fn certificate<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some((f, _)) = &self.search else {
            return Ok(None);
        };
        let c = &f.certificate;
        let d = PyDict::new(py);
        d.set_item("starts_run", c.starts_run)?;
        d.set_item("starts_finished", c.starts_finished)?;
        d.set_item("starts_cut", c.starts_cut)?;
        d.set_item("starts_failed", c.starts_failed)?;
        d.set_item("starts_unphysical", c.starts_unphysical)?;
        d.set_item("starts_skipped", c.starts_skipped)?;
        d.set_item("design_screened", c.design_screened)?;
        d.set_item("distinct_optima", c.distinct_optima)?;
        d.set_item("best_reached", c.best_reached)?;
        d.set_item("best_reached_once", c.best_reached_once)?;
        d.set_item("best_start", f.best_start)?;
        d.set_item("interrupted", f.interrupted)?;
        d.set_item("evaluations", f.evaluations)?;
        d.set_item("elapsed_s", f.elapsed_s)?;
        d.set_item("theta_star", f.theta_star)?;
        d.set_item("flexion_names", f.flexion_names.clone())?;
        Ok(Some(d))
    }

    /// The search's distinct optima, best first (None for `search=False`): one dict per
    /// basin with `criterion`, `feasible`, `max_violation`, `status`, `branches`
    /// (`"extended"` or `"flexed"` per knee flexion of the chart, against the flexion of
    /// maximum reach, in the order of `certificate["flexion_names"]`),
    /// `t_ds` (gait 2's double support, s; None for gait 1), `step_length` (m), `reached`
    /// (how many starts), `members` (their indices), `best_start`, and `chart` and
    /// `params` (new arrays: a warm start for `pool=` or `start=`).
    #[getter]
    fn basins<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyList>>> {
        let Some((f, _)) = &self.search else {
            return Ok(None);
        };
        let out = PyList::empty(py);
        for b in &f.basins {
            out.append(basin_dict(py, b)?)?;
        }
        Ok(Some(out))
    }

    /// Every start of the search, in order (None for `search=False`): dicts with `index`,
    /// `origin` (text: `"built-in"`, `"knees 0.000 ext/0.211 flex"`, `"pool 0"`, ...),
    /// `pool_source` (the file or object of a pool start, else None), `outcome`
    /// (`"finished"`, `"cut"`, `"failed"`, `"unphysical"`), `criterion`, `max_violation`, `feasible`,
    /// `iterations`, `basin` (index into `basins`, or None) and `error`.
    #[getter]
    fn search_starts<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyList>>> {
        let Some((f, pool)) = &self.search else {
            return Ok(None);
        };
        let out = PyList::empty(py);
        for s in &f.starts {
            let d = PyDict::new(py);
            d.set_item("index", s.index)?;
            d.set_item("origin", s.origin.to_string())?;
            let source = match s.origin {
                fbknee_core::gait::search::StartOrigin::Pool(k) => {
                    pool.entry(fbknee_core::report::pool::PoolKind::Params, k)
                }
                fbknee_core::gait::search::StartOrigin::PoolChart(k) => {
                    pool.entry(fbknee_core::report::pool::PoolKind::Chart, k)
                }
                _ => None,
            };
            d.set_item("pool_source", source.map(|e| e.source.clone()))?;
            d.set_item("outcome", s.outcome.name())?;
            d.set_item("criterion", s.criterion)?;
            d.set_item("max_violation", s.max_violation)?;
            d.set_item("feasible", s.feasible)?;
            d.set_item("iterations", s.iterations)?;
            d.set_item("basin", s.basin)?;
            d.set_item("error", s.error.clone())?;
            out.append(d)?;
        }
        Ok(Some(out))
    }

    /// What the pool left out (files of another gait, not parameter files, ...): a list
    /// of `(source, reason)`; empty without a pool or for `search=False`.
    #[getter]
    fn pool_skipped(&self) -> Vec<(String, String)> {
        self.search.as_ref().map_or_else(Vec::new, |(_, p)| {
            p.skipped
                .iter()
                .map(|s| (s.source.clone(), s.reason.clone()))
                .collect()
        })
    }

    /// The whole result as JSON text (the core's `OptimizeResult` through serde; its
    /// statuses are the same snake_case words as `status`, e.g. `"max_iterations"`).
    fn to_json(&self, py: Python<'_>) -> PyResult<String> {
        let r = &self.inner;
        detach(py, || {
            serde_json::to_string(r).map_err(|e| json_error("optimize result", e))
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "OptimizeResult(status='{}', success={}, feasible={}, criterion={}, iterations={})",
            self.status(),
            if self.success() { "True" } else { "False" },
            if self.feasible() { "True" } else { "False" },
            Num(self.criterion()),
            self.iterations()
        )
    }
}

/// A `pool=` entry: a file or folder, or an `OptimizeResult` (its chart).
enum PoolArg {
    Path(PathBuf),
    Result(Vec<f64>),
}

/// Optimises a gait (SPEC §10): minimises `C_W` subject to every constraint `g <= 0`
/// with the core's SQP in the joint-space chart. By default (`search=True`) the core's
/// basin-aware search (docs/SEARCH.md), as `fbknee optimize` runs it: start 0 is the
/// built-in start run with `starts` perturbation starts (so the search never ends above
/// `search=False`), then starts on either side of the knees' flexion of maximum reach,
/// other step lengths, gait 2's `T_DS` spread, a screened design, `start` and the `pool`;
/// each is probed, cut if clearly worse, else run to its end, and the optima are grouped
/// into basins (`OptimizeResult.basins`, `.certificate`). `search=False`: the SQP from
/// `start` (public parameters; default the built-in start) and `starts - 1`
/// deterministic perturbations of it, keeping the best feasible run (or the least
/// violating one), as `fbknee optimize --local`.
///
/// - `gait`: 1 or 2; `knee`: the knee kind (None: the model's); `speed_kmh`: walking
///   speed (None: the model's `run.speed_kmh`); `model`: a `Model` (default built-in);
///   `samples`: intervals per single-support phase (None: the model's; double support
///   gets a quarter rounded up to even, as `--samples`);
/// - `starts`: starts of the run from the start (None: 1 for gait 1, 4 for gait 2, as the
///   CLI); with the search those of its start 0;
/// - `search`: the basin-aware search (default) or one start's multistart (False);
///   `pool`: warm starts for the search, a list of paths (result files, folders of them,
///   sweep folders; as `--pool`) and `OptimizeResult`s (their charts); `start` joins the
///   search as the first pool entry; `siblings`: the search also starts from the optima
///   of the model's other knee variants (gait 1: knee kinds, motor places, mass rules;
///   gait 2: knee kinds; as `fbknee optimize` without `--no-siblings`);
/// - `max_iterations`: SQP iterations per start; `verbose`: print the SQP's iteration log
///   to the process's stderr;
/// - `screening`: constraint screening threshold of the QPs for both gaits (`inf`: every
///   constraint in every QP; None: the defaults, 0.05 for gait 1 and 0.5 for gait 2);
/// - `at_rest_first`: gait 2 with the impact heel-strike rows: optimise with the heel
///   landing at rest first and keep that optimum where the impact rows admit only such a
///   landing, else continue on the impact rows from it (see
///   `OptimizeResult.at_rest_first`); False: the SQP on the impact rows from the start;
/// - `derivatives`: `"exact"` (forward-mode automatic differentiation through the model,
///   the default) or `"fd"` (central finite differences, for comparison);
/// - `refine`: where the optimum violates a row between the samples (on the 4x finer
///   grid), add those points as rows and re-solve until that grid holds (default True;
///   `OptimizeResult.refinement` says what was done; the CLI's `--no-refine` is False).
///
/// Returns an `OptimizeResult` whatever the outcome (see its `status`). Raises the typed
/// errors for bad input (UnknownOptionError, InvalidParameterError, DimensionError,
/// IoError for a pool path that cannot be read, ...) or a start that cannot be evaluated.
/// Runs with the GIL released. Ctrl-C (any signal whose handler raises) stops every start
/// within one SQP iteration and raises that exception (KeyboardInterrupt) with the partial
/// `OptimizeResult` as its `result` attribute (the best point met; with the search its
/// `certificate["interrupted"]` is True).
#[pyfunction]
#[pyo3(
    signature = (
        gait = IntArg::Small(2),
        knee = None,
        speed_kmh = None,
        model = None,
        start = None,
        starts = None,
        max_iterations = IntArg::Small(300),
        verbose = false,
        screening = None,
        at_rest_first = true,
        derivatives = "exact",
        search = true,
        pool = None,
        samples = None,
        siblings = true,
        refine = true
    ),
    text_signature = "(gait=2, knee=None, speed_kmh=None, model=None, start=None, \
                      starts=None, max_iterations=300, verbose=False, screening=None, \
                      at_rest_first=True, derivatives='exact', search=True, pool=None, \
                      samples=None, siblings=True, refine=True)"
)]
#[allow(clippy::too_many_arguments)]
fn optimize(
    py: Python<'_>,
    gait: IntArg,
    knee: Option<&str>,
    speed_kmh: Option<FloatArg>,
    model: Option<PyRef<'_, PyModel>>,
    start: Option<&Bound<'_, PyAny>>,
    starts: Option<IntArg>,
    max_iterations: IntArg,
    verbose: bool,
    screening: Option<FloatArg>,
    at_rest_first: bool,
    derivatives: &str,
    search: bool,
    pool: Option<&Bound<'_, PyAny>>,
    samples: Option<IntArg>,
    siblings: bool,
    refine: bool,
) -> PyResult<PyOptimizeResult> {
    let derivatives: DerivativeMethod = derivatives.parse().map_err(to_pyerr)?;
    let gait = int_arg(&gait, "gait")?;
    // Non-finite speeds (an int beyond the float range too) are refused by build_gait as
    // InvalidParameterError on `speed_kmh`, as NaN always was.
    let speed_kmh = speed_kmh.map(|v| v.0);
    let starts = starts
        .map(|s| int_arg(&s, "starts").and_then(|n| starts_count("starts", n).map_err(to_pyerr)))
        .transpose()?;
    let samples = samples.map(|s| int_arg(&s, "samples")).transpose()?;
    let max_iterations = int_arg(&max_iterations, "max_iterations")?;
    // `inf` screens nothing out: only NaN is refused here (by the settings' check).
    let screening = screening.map(|t| t.0);
    let m = resolve_model(model.as_deref(), knee).map_err(to_pyerr)?;
    let start = start.map(|s| array1_f64(s, "start")).transpose()?;
    let pool: Vec<PoolArg> = match pool {
        None => Vec::new(),
        Some(list) => {
            if list.is_instance_of::<pyo3::types::PyString>() {
                return Err(to_pyerr(Error::invalid(
                    "pool",
                    f64::NAN,
                    "must be a list of paths and OptimizeResults (a single path: [path])",
                )));
            }
            let mut out = Vec::new();
            for item in list.try_iter()? {
                let item = item?;
                if let Ok(r) = item.cast::<PyOptimizeResult>() {
                    out.push(PoolArg::Result(r.get().inner.chart.clone()));
                } else {
                    out.push(PoolArg::Path(item.extract::<PathBuf>()?));
                }
            }
            out
        }
    };
    if !search && !pool.is_empty() {
        return Err(to_pyerr(Error::invalid(
            "pool",
            pool.len() as f64,
            "a pool needs search=True",
        )));
    }
    let mut settings = OptimizeSettings::default();
    settings.sqp.max_iterations =
        at_least_one("max_iterations", max_iterations).map_err(to_pyerr)?;
    settings.sqp.verbose = verbose;
    settings.at_rest_first = at_rest_first;
    settings.refine = refine;
    settings.derivatives = derivatives;
    if let Some(t) = screening {
        settings = settings.with_screening(t).map_err(to_pyerr)?;
    }
    let run = move |stop: &fbknee_core::interrupt::Interrupt| {
        let g = build_gait(gait, m, speed_kmh, samples)?;
        if let Some(s) = &start {
            check_len("start", s, g.n_params())?;
            check_finite("start", s)?;
        }
        let starts = starts.unwrap_or_else(|| default_starts(g.kind()));
        let settings = OptimizeSettings { starts, ..settings };
        if !search {
            let r = optimize_interruptible(&g, start.as_deref(), &settings, Some(stop))?;
            return Ok(PyOptimizeResult::local(r));
        }
        let mut p = Pool::new();
        if let Some(s) = start {
            p.push_start("start", &g, &s, None)?;
        }
        let kmh = g.settings().speed * 3.6;
        for (k, entry) in pool.into_iter().enumerate() {
            match entry {
                PoolArg::Path(path) => p.read(&path, &g, kmh)?,
                PoolArg::Result(chart) => {
                    check_len(&format!("pool[{k}].chart"), &chart, g.n_params())?;
                    p.push(
                        format!("pool[{k}] (OptimizeResult)"),
                        Vec::new(),
                        Some(chart),
                    );
                }
            }
        }
        let ss = SearchSettings {
            optimize: settings,
            builtin_starts: starts,
            builtin_starts_gait2: starts,
            siblings,
            ..SearchSettings::default()
        };
        let found = search_interruptible(&g, &ss, &p.params, &p.charts, Some(stop))?;
        Ok(PyOptimizeResult::searched(found, p))
    };
    run_interruptible(
        py,
        run,
        // Ctrl-C: what the optimisation had when it stopped
        ("result", |r| Ok(Bound::new(py, r)?.into_any())),
    )
}

/// Reads a parameter file for `gait` (a `Gait`) as `fbknee evaluate --params` and
/// `fbknee optimize --start` read it (the core's reader): a JSON array of numbers in the
/// gait's parameter order, or an object with a `params` array such as a result file of
/// `fbknee optimize` / `evaluate --out` / `OptimizeResult.to_json`-based files. Returns
/// `(params, chart)`: two new arrays, `chart` None when the file has no joint-space
/// chart (`chart` or `result.chart`; where there is one it describes the gait exactly,
/// SPEC §9: start from it with `pool=[path]`). Raises BadFileError (the message starts
/// with the file's name) or IoError.
#[pyfunction]
#[allow(clippy::type_complexity)]
fn read_params<'py>(
    py: Python<'py>,
    path: PathBuf,
    gait: PyRef<'_, PyGait>,
) -> PyResult<(Bound<'py, PyArray1<f64>>, Option<Bound<'py, PyArray1<f64>>>)> {
    let g = gait.inner.clone();
    let (params, source) = detach(py, move || core_read_params(&path, &g))?;
    Ok((
        PyArray1::from_vec(py, params),
        source.chart.map(|c| PyArray1::from_vec(py, c)),
    ))
}

/// A point and its values, remembered to answer the next call at the same point.
type Cached<T> = Mutex<Option<(Vec<f64>, T)>>;

fn cached<T: Clone>(cache: &Cached<T>, x: &[f64]) -> Option<T> {
    let guard = cache.lock().ok()?;
    match guard.as_ref() {
        Some((cx, v))
            if cx.len() == x.len() && cx.iter().zip(x).all(|(a, b)| a.to_bits() == b.to_bits()) =>
        {
            Some(v.clone())
        }
        _ => None,
    }
}

fn remember<T>(cache: &Cached<T>, x: Vec<f64>, v: T) {
    if let Ok(mut guard) = cache.lock() {
        *guard = Some((x, v));
    }
}

/// Derivatives at a point: the gradient and the row-major `(n_ineq, n)` Jacobian.
type Gradients = (Vec<f64>, Vec<f64>);

/// The gait optimisation problem exactly as the SQP of `fbknee.optimize` sees it:
///
/// `min f(x) = C_W / criterion_scale  s.t.  g(x) <= 0,  lower <= x <= upper`
///
/// over the `n` **scaled chart variables** `x` (joint-space chart of SPEC §9, each
/// variable divided by a fixed scale so that all are O(1); `chart_names` lists them, and
/// `params(x)` maps a point to the public parameters that `Gait.evaluate` takes). `g` holds
/// the `n_ineq` constraints of SPEC §10 in the order of `Gait.evaluate`'s `constraints`.
///
/// For scipy: `scipy.optimize.minimize(nlp.objective, nlp.x0, jac=nlp.gradient,
/// method="SLSQP", bounds=scipy.optimize.Bounds(*nlp.bounds()), constraints=[{"type":
/// "ineq", "fun": lambda x: -nlp.constraints(x), "jac": lambda x: -nlp.jacobian(x)}])`:
/// SLSQP's inequalities are `c(x) >= 0`, so pass `-g` and its Jacobian.
///
/// Points are 1-D float64 arrays of length `n` (DimensionError otherwise, NotFiniteError
/// for NaN). A point where the gait cannot be evaluated (e.g. a knee that cannot be
/// assembled) raises the core's typed exception (CannotAssembleError, OutOfReachError,
/// InvalidParameterError, ...; all FbkneeError, hence ValueError): solvers that probe
/// such points should catch `fbknee.FbkneeError` and return, e.g., a large value.
/// The last point's values and derivatives are cached, so `objective` then `constraints`
/// (or `gradient` then `jacobian`) at one point evaluate once. Evaluations release the
/// GIL; derivatives are exact (forward-mode automatic differentiation through the model)
/// unless the NLP is built with `derivatives="fd"` (central finite differences, in
/// parallel).
#[pyclass(name = "GaitNlp", module = "fbknee", frozen)]
pub struct PyGaitNlp {
    inner: GaitProblem,
    x0: Vec<f64>,
    values: Cached<(f64, Vec<f64>)>,
    derivatives: Cached<Gradients>,
}

impl PyGaitNlp {
    fn point(&self, x: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
        let x = array1_f64(x, "x")?;
        check_len("x", &x, self.inner.n()).map_err(to_pyerr)?;
        check_finite("x", &x).map_err(to_pyerr)?;
        Ok(x)
    }

    /// The typed core error behind a failed NLP evaluation at `x`.
    fn typed(&self, x: &[f64], e: EvalError) -> Error {
        let p = &self.inner;
        match p.evaluate_chart(&p.from_scaled(x), false) {
            Err(core) => core,
            Ok(v) if v.constraints.len() != p.n_ineq() => Error::DimensionMismatch {
                what: "constraints (their number changed)".into(),
                expected: p.n_ineq(),
                got: v.constraints.len(),
            },
            Ok(_) => Error::NotFinite {
                what: format!("gait NLP at x: {e}"),
            },
        }
    }

    fn values(&self, py: Python<'_>, x: &Bound<'_, PyAny>) -> PyResult<(f64, Vec<f64>)> {
        let x = self.point(x)?;
        if let Some(v) = cached(&self.values, &x) {
            return Ok(v);
        }
        let v = detach(py, || {
            let p = &self.inner;
            let mut out = Values::new(0, p.n_ineq());
            match p.evaluate(&x, &mut out) {
                Ok(()) => Ok((out.f, out.ineq.iter().copied().collect::<Vec<_>>())),
                Err(e) => Err(self.typed(&x, e)),
            }
        })?;
        remember(&self.values, x, v.clone());
        Ok(v)
    }

    fn gradients(&self, py: Python<'_>, x: &Bound<'_, PyAny>) -> PyResult<Gradients> {
        let x = self.point(x)?;
        if let Some(v) = cached(&self.derivatives, &x) {
            return Ok(v);
        }
        let v = detach(py, || {
            let p = &self.inner;
            let (n, m) = (p.n(), p.n_ineq());
            let mut d = Derivatives::new(n, 0, m);
            match p.derivatives(&x, &mut d) {
                Ok(()) => {
                    let jac: Vec<f64> = (0..m)
                        .flat_map(|i| (0..n).map(move |j| (i, j)))
                        .map(|ij| d.jac_ineq[ij])
                        .collect();
                    Ok((d.grad.iter().copied().collect(), jac))
                }
                Err(EvalError::FiniteDifference { index, .. }) => {
                    // The point itself, or both sides of one variable, cannot be
                    // evaluated: raise the gait's own typed error, with the column named.
                    let ctx = format!(
                        "finite-difference column {index} ({}) of the gait NLP",
                        p.variable_name(index)
                    );
                    let err = match p.evaluate_chart(&p.from_scaled(&x), false) {
                        Err(core) => core,
                        Ok(_) => {
                            let mut moved = x.clone();
                            let h = DEFAULT_FD_STEP * moved[index].abs().max(1.0);
                            moved[index] += h;
                            match p.evaluate_chart(&p.from_scaled(&moved), false) {
                                Err(core) => with_context(core, &ctx),
                                Ok(_) => Error::NotFinite { what: ctx },
                            }
                        }
                    };
                    Err(err)
                }
                Err(e) => Err(self.typed(&x, e)),
            }
        })?;
        remember(&self.derivatives, x, v.clone());
        Ok(v)
    }

    fn jacobian_array<'py>(
        &self,
        py: Python<'py>,
        jac: Vec<f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let shape = (self.inner.n_ineq(), self.inner.n());
        let a = Array2::from_shape_vec(shape, jac)
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
        Ok(a.into_pyarray(py))
    }
}

#[pymethods]
impl PyGaitNlp {
    /// Pickle (and `copy`) support: rebuilt from its gait (the start and bounds follow).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (PyGait, String))> {
        let cls = py.get_type::<PyGaitNlp>().into_any();
        Ok((
            cls,
            (
                PyGait::new(self.inner.gait().clone()),
                self.inner.derivative_method().to_string(),
            ),
        ))
    }

    /// The NLP of a `Gait`; builds the chart and evaluates the built-in start once (which
    /// fixes `criterion_scale` and `n_ineq`). Raises the start's error if it cannot be
    /// evaluated. `derivatives`: `"exact"` (default) or `"fd"`.
    #[new]
    #[pyo3(signature = (gait, derivatives = "exact"))]
    fn py_new(py: Python<'_>, gait: PyRef<'_, PyGait>, derivatives: &str) -> PyResult<Self> {
        let method: DerivativeMethod = derivatives.parse().map_err(to_pyerr)?;
        let g = gait.inner.clone();
        let (inner, x0) = detach(py, move || {
            let p = GaitProblem::new(g)?.with_derivatives(method);
            let z = p.chart_from_params(&initial_guess(p.gait())?)?;
            let x0 = p.to_scaled(&z);
            Ok((p, x0))
        })?;
        Ok(PyGaitNlp {
            inner,
            x0,
            values: Mutex::new(None),
            derivatives: Mutex::new(None),
        })
    }

    /// How derivatives are computed: `"exact"` or `"fd"`.
    #[getter]
    fn derivative_method(&self) -> String {
        self.inner.derivative_method().to_string()
    }

    /// The gait (a new `Gait`).
    #[getter]
    fn gait(&self) -> PyGait {
        PyGait::new(self.inner.gait().clone())
    }

    /// Number of variables (16 for gait 1, 30 for gait 2).
    #[getter]
    fn n(&self) -> usize {
        self.inner.n()
    }

    /// Number of inequality constraints `g(x) <= 0`.
    #[getter]
    fn n_ineq(&self) -> usize {
        self.inner.n_ineq()
    }

    /// The built-in start (the gait's `initial_guess`) in scaled chart variables (a new
    /// array), the SQP's default starting point.
    #[getter]
    fn x0<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.x0)
    }

    /// Names of the chart variables, in the order of `x` (a new list of str).
    #[getter]
    fn chart_names(&self) -> Vec<&'static str> {
        self.inner.chart_names().to_vec()
    }

    /// The objective's scale: `C_W = objective(x) * criterion_scale` (`C_W` of the built-in
    /// start, at least 1).
    #[getter]
    fn criterion_scale(&self) -> f64 {
        self.inner.criterion_scale()
    }

    /// The bounds of the scaled variables: `(lower, upper)`, two new (n,) arrays.
    fn bounds<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        let (lo, hi) = self.inner.bounds();
        (PyArray1::from_vec(py, lo), PyArray1::from_vec(py, hi))
    }

    /// The objective `f(x) = C_W / criterion_scale` at `x`.
    fn objective(&self, py: Python<'_>, x: &Bound<'_, PyAny>) -> PyResult<f64> {
        Ok(self.values(py, x)?.0)
    }

    /// The constraint values `g(x)` at `x`, a new (n_ineq,) array, feasible when every
    /// entry is `<= 0` (scipy's SLSQP wants `c(x) >= 0`: pass `-g`).
    fn constraints<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(PyArray1::from_vec(py, self.values(py, x)?.1))
    }

    /// `(f(x), g(x))`: the objective and a new (n_ineq,) array of constraint values
    /// (`g <= 0` feasible), from one gait evaluation.
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<(f64, Bound<'py, PyArray1<f64>>)> {
        let (f, g) = self.values(py, x)?;
        Ok((f, PyArray1::from_vec(py, g)))
    }

    /// The gradient of the objective at `x`, a new (n,) array (exact, or central finite
    /// differences with `derivatives="fd"`: the SQP's own; computed with the Jacobian in one
    /// pass).
    fn gradient<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(PyArray1::from_vec(py, self.gradients(py, x)?.0))
    }

    /// The Jacobian of the constraints at `x`, a new (n_ineq, n) array (exact, or central
    /// finite differences in parallel; scipy's SLSQP wants the Jacobian of `-g`: negate it).
    fn jacobian<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (_, jac) = self.gradients(py, x)?;
        self.jacobian_array(py, jac)
    }

    /// `(gradient, jacobian)` at `x` from one derivative pass: a new (n,) and a new
    /// (n_ineq, n) array.
    #[allow(clippy::type_complexity)]
    fn derivatives<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>)> {
        let (grad, jac) = self.gradients(py, x)?;
        Ok((PyArray1::from_vec(py, grad), self.jacobian_array(py, jac)?))
    }

    /// Exact derivatives with respect to the model's parameters at the point `x` (scaled
    /// chart variables), the chart held fixed: the same joint-space step on a changed robot.
    /// `params`: names as in a model file (`"knee.a"`, `"knee.b"`, `"knee.c"`, `"knee.d"`,
    /// `"knee.mass_b"`, `"knee.mass_d"`, `"foot.mass"`, `"shin.mass"`, `"thigh.mass"`,
    /// `"trunk.mass"`; default: all that the knee has). Returns a dict: `params` (list),
    /// `criterion` (C_W), `criterion_gradient` (p,), `constraints` (n_ineq,),
    /// `constraint_jacobian` (n_ineq, p), `residuals` (r,), `residual_jacobian` (r, p), all
    /// unscaled (C_W itself, not the objective `C_W / criterion_scale`).
    #[pyo3(signature = (x, params = None))]
    fn model_sensitivity<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        params: Option<Vec<String>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let x = self.point(x)?;
        let p = &self.inner;
        let four_bar = p.gait().biped().knee().four_bar().is_some();
        let names: Vec<ModelParam> = match params {
            Some(v) => v
                .iter()
                .map(|s| s.parse::<ModelParam>())
                .collect::<fbknee_core::Result<_>>()
                .map_err(to_pyerr)?,
            None => ModelParam::ALL
                .into_iter()
                .filter(|m| four_bar || !m.is_four_bar())
                .collect(),
        };
        let s = detach(py, || p.model_sensitivity(&p.from_scaled(&x), &names))?;
        let d = PyDict::new(py);
        let matrix = |m: &nalgebra::DMatrix<f64>| -> PyResult<Bound<'py, PyArray2<f64>>> {
            let a = Array2::from_shape_fn((m.nrows(), m.ncols()), |(i, j)| m[(i, j)]);
            Ok(a.into_pyarray(py))
        };
        d.set_item(
            "params",
            s.params.iter().map(|m| m.name()).collect::<Vec<_>>(),
        )?;
        d.set_item("criterion", s.criterion)?;
        d.set_item(
            "criterion_gradient",
            PyArray1::from_vec(py, s.criterion_gradient.clone()),
        )?;
        d.set_item("constraints", PyArray1::from_vec(py, s.constraints.clone()))?;
        d.set_item("constraint_jacobian", matrix(&s.constraint_jacobian)?)?;
        d.set_item("residuals", PyArray1::from_vec(py, s.residuals.clone()))?;
        d.set_item("residual_jacobian", matrix(&s.residual_jacobian)?)?;
        Ok(d)
    }

    /// The public parameters (as `Gait.evaluate` takes them) of the point `x`.
    fn params<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = self.point(x)?;
        let p = &self.inner;
        let params = detach(py, || p.params_from_chart(&p.from_scaled(&x)))?;
        Ok(PyArray1::from_vec(py, params))
    }

    /// The point `x` (scaled chart variables) of public parameters `params`, e.g. to start
    /// another solver from an `OptimizeResult.params`.
    fn x_from_params<'py>(
        &self,
        py: Python<'py>,
        params: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let params = array1_f64(params, "params")?;
        let p = &self.inner;
        let x = detach(py, || Ok(p.to_scaled(&p.chart_from_params(&params)?)))?;
        Ok(PyArray1::from_vec(py, x))
    }

    fn __repr__(&self) -> String {
        let g = self.inner.gait();
        format!(
            "GaitNlp(gait={}, knee='{}', n={}, n_ineq={})",
            g.kind().number(),
            g.biped().knee().kind().name(),
            self.n(),
            self.n_ineq()
        )
    }
}

/// Adds the classes and functions of this file to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyOptimizeResult>()?;
    m.add_class::<PyGaitNlp>()?;
    m.add_function(wrap_pyfunction!(optimize, m)?)?;
    m.add_function(wrap_pyfunction!(read_params, m)?)
}

/// `e` with `ctx` in front of what it names (`what`, or an invalid parameter's reason).
fn with_context(e: Error, ctx: &str) -> Error {
    let pre = |w: String| format!("{ctx}: {w}");
    match e {
        Error::InvalidParameter {
            field,
            value,
            reason,
        } => Error::InvalidParameter {
            field,
            value,
            reason: pre(reason),
        },
        Error::CannotAssemble {
            what,
            theta,
            theta_deg,
        } => Error::CannotAssemble {
            what: pre(what),
            theta,
            theta_deg,
        },
        Error::OutOfReach {
            what,
            value,
            lo,
            hi,
        } => Error::OutOfReach {
            what: pre(what),
            value,
            lo,
            hi,
        },
        Error::NotFinite { what } => Error::NotFinite { what: pre(what) },
        Error::NotConverged {
            what,
            iterations,
            residual,
        } => Error::NotConverged {
            what: pre(what),
            iterations,
            residual,
        },
        Error::Singular { what } => Error::Singular { what: pre(what) },
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_must_be_positive() {
        assert_eq!(at_least_one("starts", 3).unwrap(), 3);
        for bad in [0, -1, i64::MIN] {
            assert!(matches!(
                at_least_one("starts", bad),
                Err(Error::InvalidParameter { .. })
            ));
        }
    }

    #[test]
    fn the_cache_answers_only_the_same_point() {
        let c: Cached<f64> = Mutex::new(None);
        assert_eq!(cached(&c, &[1.0]), None);
        remember(&c, vec![1.0, 2.0], 5.0);
        assert_eq!(cached(&c, &[1.0, 2.0]), Some(5.0));
        assert_eq!(cached(&c, &[1.0, 2.0 + 1e-16 * 4.0]), None);
        assert_eq!(cached(&c, &[1.0]), None);
    }
}
