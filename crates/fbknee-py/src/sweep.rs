//! Speed sweeps, mirroring `fbknee_core::sweep`: `fbknee._fbknee.run_sweep_cases(...)` runs
//! the core's `run_sweep` (every (gait, knee) series sequential along its speeds, the series
//! in parallel on `jobs` threads) with the GIL released and returns one dict per row.
//! The pure-Python `fbknee.sweep` builds on the private `_sweep_spec` (the spec, validated
//! by the core, as JSON) and `_run_sweep_spec` (runs a spec: locally, one series on a Dask
//! worker, or the sharing pass over a cluster's rows).

use fbknee_core::gait::optimize::OptimizeSettings;
use fbknee_core::gait::GaitKind;
use fbknee_core::model::KneeKind;
use fbknee_core::sweep::{run_sweep_in_folder, run_sweep_interruptible, SweepRow, SweepSpec};
use fbknee_core::Error;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::errors::to_pyerr;
use crate::gait::resolve_model;
use crate::model::PyModel;
use crate::optimize::starts_count;
use crate::util::{run_interruptible, FloatArg, IntArg};

/// A count argument that must be at least 1 (InvalidParameterError otherwise).
pub(crate) fn count(what: &str, n: i64) -> fbknee_core::Result<usize> {
    usize::try_from(n)
        .ok()
        .filter(|&n| n >= 1)
        .ok_or_else(|| Error::invalid(what, n as f64, "must be at least 1"))
}

/// A gait number as a gait kind (UnknownOptionError for anything but 1 and 2).
pub(crate) fn gait_kind(n: i64) -> fbknee_core::Result<GaitKind> {
    u8::try_from(n)
        .ok()
        .and_then(|n| GaitKind::from_number(n).ok())
        .ok_or_else(|| Error::UnknownOption {
            what: "gait".into(),
            value: n.to_string(),
            expected: "1, 2".into(),
        })
}

fn row_dict<'py>(py: Python<'py>, r: &SweepRow) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("gait", r.gait.number())?;
    d.set_item("knee", r.knee.name())?;
    d.set_item("speed_kmh", r.speed_kmh)?;
    d.set_item("status", r.status.name())?;
    d.set_item("success", r.success)?;
    d.set_item("feasible", r.feasible)?;
    d.set_item("criterion", r.criterion)?;
    d.set_item("criterion_ds", r.criterion_ds)?;
    d.set_item("criterion_ss", r.criterion_ss)?;
    d.set_item("step_length", r.step_length)?;
    d.set_item("duration", r.duration)?;
    d.set_item("duration_ds", r.duration_ds)?;
    d.set_item("max_violation", r.max_violation)?;
    d.set_item("iterations", r.iterations)?;
    d.set_item("warm", r.warm)?;
    d.set_item("origin", &r.origin)?;
    d.set_item("round", r.round)?;
    d.set_item("physical", r.physical)?;
    d.set_item(
        "max_violation_fine",
        r.max_violation_fine.unwrap_or(f64::NAN),
    )?;
    d.set_item("error", r.error.as_deref())?;
    d.set_item("params", PyArray1::from_slice(py, &r.params))?;
    Ok(d)
}

/// Runs the gait optimisations of every (gait, knee, speed) of `gaits` x `knees` x
/// `speeds_kmh` (the core's `run_sweep`, SPEC §10), with the GIL released.
///
/// - `gaits`: gait numbers (1, 2); `knees`: knee kinds (`"crossed"`, `"open"`,
///   `"revolute"`), each overriding the model's; `speeds_kmh`: positive speeds, in the
///   order each (gait, knee) series runs through them;
/// - `model`: a `Model` (default built-in); `starts`: starts per case (`starts_gait2`
///   for gait-2 cases when given; neither given: 1 for gait 1, 4 for gait 2, the core's
///   `sweep_starts`, as `fbknee sweep`); `max_iterations`: SQP iterations per start;
/// - `warm_start`: start each speed from the previous speed's optimum when feasible;
/// - `at_rest_first`: gait 2 with the impact heel-strike rows: optimise each case with the
///   heel landing at rest first (as `optimize`'s `at_rest_first`);
/// - `derivatives`: `"exact"` (default) or `"fd"` (as `optimize`'s);
/// - `jobs`: threads (default: every core). The rows do not depend on it;
/// - `journal`: a sweep folder (created if needed) for the core's journal, the CLI's
///   `--out` format:
///   `sweep.json`, `results.jsonl` (each row appended as it finishes), `summary.csv` at
///   the end; `resume`: continue the sweep in `journal` (started by `fbknee sweep --out` or
///   here), running only the cases its journal lacks; it must have run with the same
///   model, settings, `starts_gait2`, `warm_start` and `search`. Without `resume` a
///   folder whose journal has rows is refused (BadFileError).
///
/// The series are followed by the core's sharing pass (rows re-optimised from their
/// neighbours' optima until none improves; `fbknee.sweep(share_basins=False)` runs
/// without it), each case's own run is `optimize` (`fbknee.sweep(search=True)`: the
/// search).
///
/// Returns one dict per case, sorted by (gait, knee in the order crossed/open/revolute,
/// speed), as the sharing pass left it, with gait, knee, speed_kmh, status, success,
/// feasible, criterion, criterion_ds, criterion_ss, step_length, duration, duration_ds,
/// max_violation, iterations, warm, origin (`"own"`, `"from 2.4 km/h"`, `"from revolute
/// 2.2 km/h"`: the start that won), round (the sharing round that found it, 0: the
/// case's own run), physical (the record proves its physics), max_violation_fine (on
/// the 4x finer grid), error (None, or why the case could not start) and params (a new
/// float64 array); with `journal`, the rows of the journal's earlier cases too. Raises
/// UnknownOptionError / InvalidParameterError for bad input (unknown gait or knee, empty
/// or repeated lists, speeds <= 0). Ctrl-C stops every
/// series within one SQP iteration and raises KeyboardInterrupt with the rows finished
/// before as its `rows` attribute (the cases under way are dropped).
#[pyfunction]
#[pyo3(
    signature = (
        gaits,
        knees,
        speeds_kmh,
        model = None,
        starts = None,
        starts_gait2 = None,
        max_iterations = IntArg::Small(300),
        warm_start = true,
        jobs = None,
        at_rest_first = true,
        derivatives = "exact",
        journal = None,
        resume = false
    ),
    text_signature = "(gaits, knees, speeds_kmh, model=None, starts=None, starts_gait2=None, \
                      max_iterations=300, warm_start=True, jobs=None, at_rest_first=True, \
                      derivatives='exact', journal=None, resume=False)"
)]
#[allow(clippy::too_many_arguments)]
fn run_sweep_cases<'py>(
    py: Python<'py>,
    gaits: Vec<IntArg>,
    knees: Vec<String>,
    speeds_kmh: Vec<FloatArg>,
    model: Option<PyRef<'_, PyModel>>,
    starts: Option<IntArg>,
    starts_gait2: Option<IntArg>,
    max_iterations: IntArg,
    warm_start: bool,
    jobs: Option<IntArg>,
    at_rest_first: bool,
    derivatives: &str,
    journal: Option<std::path::PathBuf>,
    resume: bool,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let (spec, jobs) = build_spec(SpecArgs {
        gaits,
        knees,
        speeds_kmh,
        model: model.as_deref(),
        starts,
        starts_gait2,
        max_iterations,
        warm_start,
        jobs,
        at_rest_first,
        derivatives,
        share_basins: true,
        search: false,
    })
    .map_err(to_pyerr)?;
    run_spec(py, spec, jobs, Vec::new(), journal, resume)
}

/// The rows of a run as dicts (`row_dict`).
fn rows_out<'py>(py: Python<'py>, rows: &[SweepRow]) -> PyResult<Vec<Bound<'py, PyDict>>> {
    rows.iter().map(|r| row_dict(py, r)).collect()
}

/// Runs `spec` on `jobs` threads with the GIL released, `done` rows taken as done, in
/// the folder `journal` if given; Ctrl-C raises KeyboardInterrupt with the rows finished
/// before as its `rows`.
fn run_spec<'py>(
    py: Python<'py>,
    spec: SweepSpec,
    jobs: usize,
    done: Vec<SweepRow>,
    journal: Option<std::path::PathBuf>,
    resume: bool,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let rows = run_interruptible(
        py,
        move |stop| match &journal {
            None => run_sweep_interruptible(&spec, jobs, &done, |_| {}, Some(stop)),
            Some(dir) => run_sweep_in_folder(&spec, jobs, dir, resume, |_| {}, Some(stop))
                .map(|(rows, _note)| rows),
        },
        // Ctrl-C: the rows finished before (the cases under way are dropped)
        ("rows", |rows: Vec<SweepRow>| {
            Ok(PyList::new(py, rows_out(py, &rows)?)?.into_any())
        }),
    )?;
    rows_out(py, &rows)
}

/// The arguments of a sweep as Python passes them, before the core's checks.
struct SpecArgs<'a> {
    gaits: Vec<IntArg>,
    knees: Vec<String>,
    speeds_kmh: Vec<FloatArg>,
    model: Option<&'a PyModel>,
    starts: Option<IntArg>,
    starts_gait2: Option<IntArg>,
    max_iterations: IntArg,
    warm_start: bool,
    jobs: Option<IntArg>,
    at_rest_first: bool,
    derivatives: &'a str,
    share_basins: bool,
    search: bool,
}

/// The sweep's spec, validated by the core ([`SweepSpec::validate`]: typed errors naming
/// the field), and the thread count.
fn build_spec(a: SpecArgs<'_>) -> fbknee_core::Result<(SweepSpec, usize)> {
    let SpecArgs {
        gaits,
        knees,
        speeds_kmh,
        model,
        starts,
        starts_gait2,
        max_iterations,
        warm_start,
        jobs,
        at_rest_first,
        derivatives,
        share_basins,
        search,
    } = a;
    let gaits = gaits
        .iter()
        .enumerate()
        .map(|(i, g)| g.get(&format!("gaits[{i}]")))
        .collect::<fbknee_core::Result<Vec<_>>>()?;
    // Non-finite speeds (an int beyond the float range) are refused by the spec's check.
    let speeds_kmh: Vec<f64> = speeds_kmh.iter().map(|v| v.0).collect();
    let starts = starts.map(|n| n.get("starts")).transpose()?;
    let starts_gait2 = starts_gait2.map(|n| n.get("starts_gait2")).transpose()?;
    let max_iterations = max_iterations.get("max_iterations")?;
    let jobs = jobs.map(|n| n.get("jobs")).transpose()?;
    let model = resolve_model(model, None)?;
    let gaits = gaits
        .into_iter()
        .map(gait_kind)
        .collect::<fbknee_core::Result<Vec<_>>>()?;
    let knees = knees
        .iter()
        .map(|k| k.parse::<KneeKind>())
        .collect::<fbknee_core::Result<Vec<_>>>()?;
    let starts = starts.map(|n| starts_count("starts", n)).transpose()?;
    let starts_gait2 = starts_gait2
        .map(|n| starts_count("starts_gait2", n))
        .transpose()?;
    // The CLI's rule: starts not chosen run 1 (gait 1) and 4 (gait 2).
    let (starts, starts_gait2) = fbknee_core::sweep::sweep_starts(starts, starts_gait2);
    let mut settings = OptimizeSettings {
        starts,
        ..OptimizeSettings::default()
    };
    settings.sqp.max_iterations = count("max_iterations", max_iterations)?;
    settings.at_rest_first = at_rest_first;
    settings.derivatives = derivatives.parse()?;
    let jobs = fbknee_core::model::check_jobs("jobs", jobs.map(|n| count("jobs", n)).transpose()?)?;
    let spec = SweepSpec {
        gaits,
        knees,
        speeds_kmh,
        model,
        settings,
        starts_gait2,
        warm_start,
        share_basins,
        share_rounds: fbknee_core::sweep::DEFAULT_SHARE_ROUNDS,
        search,
    };
    spec.validate()?;
    Ok((spec, jobs))
}

/// `fbknee.sweep`'s spec (private): the arguments of `run_sweep_cases` (but `journal`,
/// `resume`) and `share_basins`, `search`, checked by the core, as `(spec JSON, jobs)`:
/// the one validation of a sweep, also before any task goes to a cluster. Raises what
/// `run_sweep_cases` raises for bad input.
#[pyfunction]
#[pyo3(
    name = "_sweep_spec",
    signature = (
        gaits,
        knees,
        speeds_kmh,
        model = None,
        starts = None,
        starts_gait2 = None,
        max_iterations = IntArg::Small(300),
        warm_start = true,
        jobs = None,
        at_rest_first = true,
        derivatives = "exact",
        share_basins = true,
        search = false
    )
)]
#[allow(clippy::too_many_arguments)]
fn sweep_spec(
    gaits: Vec<IntArg>,
    knees: Vec<String>,
    speeds_kmh: Vec<FloatArg>,
    model: Option<PyRef<'_, PyModel>>,
    starts: Option<IntArg>,
    starts_gait2: Option<IntArg>,
    max_iterations: IntArg,
    warm_start: bool,
    jobs: Option<IntArg>,
    at_rest_first: bool,
    derivatives: &str,
    share_basins: bool,
    search: bool,
) -> PyResult<(String, usize)> {
    let (spec, jobs) = build_spec(SpecArgs {
        gaits,
        knees,
        speeds_kmh,
        model: model.as_deref(),
        starts,
        starts_gait2,
        max_iterations,
        warm_start,
        jobs,
        at_rest_first,
        derivatives,
        share_basins,
        search,
    })
    .map_err(to_pyerr)?;
    let json = serde_json::to_string(&spec)
        .map_err(|e| to_pyerr(Error::invalid("spec", f64::NAN, e.to_string())))?;
    Ok((json, jobs))
}

/// Runs a spec of `_sweep_spec` (private) on `jobs` threads, the GIL released: `done`,
/// rows as journal lines (a cluster's series) taken as done; `journal` / `resume` as
/// `run_sweep_cases`'s. Returns the rows as dicts, or with `rows_json` as journal lines
/// (what a Dask worker sends back: the chart the sharing pass starts from included).
#[pyfunction]
#[pyo3(
    name = "_run_sweep_spec",
    signature = (
        spec_json,
        jobs,
        done = Vec::new(),
        journal = None,
        resume = false,
        rows_json = false
    )
)]
fn run_sweep_spec<'py>(
    py: Python<'py>,
    spec_json: &str,
    jobs: usize,
    done: Vec<String>,
    journal: Option<std::path::PathBuf>,
    resume: bool,
    rows_json: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let parsed = (|| -> fbknee_core::Result<(SweepSpec, Vec<SweepRow>)> {
        let spec: SweepSpec = serde_json::from_str(spec_json)
            .map_err(|e| Error::invalid("spec", f64::NAN, e.to_string()))?;
        let done = done
            .iter()
            .enumerate()
            .map(|(i, l)| {
                serde_json::from_str(l)
                    .map_err(|e| Error::invalid(format!("done[{i}]"), f64::NAN, e.to_string()))
            })
            .collect::<fbknee_core::Result<Vec<SweepRow>>>()?;
        count("jobs", jobs as i64)?;
        Ok((spec, done))
    })();
    let (spec, done) = parsed.map_err(to_pyerr)?;
    if !rows_json {
        return Ok(PyList::new(py, run_spec(py, spec, jobs, done, journal, resume)?)?.into_any());
    }
    let rows = run_interruptible(
        py,
        move |stop| run_sweep_interruptible(&spec, jobs, &done, |_| {}, Some(stop)),
        ("rows", |_rows: Vec<SweepRow>| Ok(py.None().into_bound(py))),
    )?;
    let lines = rows
        .iter()
        .map(|r| {
            serde_json::to_string(r)
                .map_err(|e| to_pyerr(Error::invalid("row", f64::NAN, e.to_string())))
        })
        .collect::<PyResult<Vec<String>>>()?;
    Ok(PyList::new(py, lines)?.into_any())
}

/// Adds the functions of this file to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(run_sweep_cases, m)?)?;
    m.add_function(wrap_pyfunction!(sweep_spec, m)?)?;
    m.add_function(wrap_pyfunction!(run_sweep_spec, m)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gait_numbers_and_counts_are_checked() {
        assert_eq!(gait_kind(1).unwrap(), GaitKind::One);
        assert!(matches!(gait_kind(3), Err(Error::UnknownOption { .. })));
        assert!(matches!(
            count("jobs", 0),
            Err(Error::InvalidParameter { .. })
        ));
        assert_eq!(count("jobs", 2).unwrap(), 2);
    }
}
