//! `fbknee.codesign(...)`: the co-design of the four-bar knee with its gait (the core's
//! `codesign` module, the rules of `fbknee codesign`; docs/CODESIGN.md).

use std::path::PathBuf;

use fbknee_core::codesign::{
    codesign_threads, read_report, write_outputs, CodesignSettings, CodesignSpec,
};
use fbknee_core::speed::parse_speeds;
use fbknee_core::{Error, MotorPlace};
use pyo3::prelude::*;

use crate::gait::resolve_model;
use crate::model::PyModel;
use crate::sweep::{count, gait_kind};
use crate::util::{run_interruptible, FloatArg, IntArg};

/// Speeds as Python gives them: a string (`"1.5,2.2,2.9km/h"`, `"1.5:2.9:0.7"`, the CLI's
/// `--speeds`) or a sequence of numbers (km/h).
fn speeds_of(x: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    if let Ok(s) = x.extract::<String>() {
        return parse_speeds(&s).map_err(|e| {
            crate::errors::to_pyerr(Error::invalid("speeds", f64::NAN, e.to_string()))
        });
    }
    if let Ok(v) = x.extract::<f64>() {
        return Ok(vec![v]);
    }
    let v: Vec<FloatArg> = x.extract()?;
    v.into_iter()
        .map(|f| f.get("speeds").map_err(crate::errors::to_pyerr))
        .collect()
}

/// Co-designs the four-bar knee with its gait, as `fbknee codesign`: minimises `C_W` at one
/// speed, or the weighted mean over `speeds` (one gait per speed, one linkage for all),
/// over the lengths `a, b, c, d` and every speed's gait parameters together.
///
/// `gait` 1 or 2; `knee` "crossed" or "open" (default: the model's); `motor` a motor place
/// or "all" (each co-designed on its own; default: the model's); `speeds` km/h as numbers
/// or the CLI's text (default: the model's run speed); `weights` one per speed (default
/// equal); `model` a `Model` (its `[codesign]` table: bounds, mass per metre); `samples`
/// single-support samples; `quick` the small design of `--quick`; `design_points`;
/// `references` (Table 1 crossed and open, the revolute knee plain and mass-matched, at
/// the same speeds); `jobs` threads (the result does not depend on it); `out` a folder to
/// write `winner.toml` and `codesign.json` into (figures are the CLI's).
///
/// Returns the report as a dict (`codesign.json`'s content; with `out`, also `written`,
/// the paths). Raises the model's errors, InvalidParameterError for bounds that admit no
/// linkage (before any optimisation), UnknownOptionError. The GIL is released; Ctrl-C
/// stops within one SQP iteration and raises KeyboardInterrupt.
#[pyfunction]
#[pyo3(signature = (
    gait = IntArg::Small(1),
    knee = None,
    motor = None,
    speeds = None,
    weights = None,
    model = None,
    out = None,
    samples = None,
    quick = false,
    design_points = None,
    references = true,
    jobs = None
))]
#[allow(clippy::too_many_arguments)]
fn codesign<'py>(
    py: Python<'py>,
    gait: IntArg,
    knee: Option<String>,
    motor: Option<String>,
    speeds: Option<Bound<'py, PyAny>>,
    weights: Option<Vec<FloatArg>>,
    model: Option<PyRef<'py, PyModel>>,
    out: Option<PathBuf>,
    samples: Option<IntArg>,
    quick: bool,
    design_points: Option<IntArg>,
    references: bool,
    jobs: Option<IntArg>,
) -> PyResult<Bound<'py, PyAny>> {
    let err = crate::errors::to_pyerr;
    let kind = gait_kind(gait.get("gait").map_err(err)?).map_err(err)?;
    let mut m = resolve_model(model.as_deref(), knee.as_deref()).map_err(err)?;
    if !m.knee.kind.is_four_bar() {
        return Err(err(Error::invalid(
            "knee",
            f64::NAN,
            "a co-design needs a four-bar knee: knee=\"crossed\" or \"open\"",
        )));
    }
    let motors = match motor.as_deref() {
        None => vec![m.knee.motor],
        Some(s) if s.trim().eq_ignore_ascii_case("all") => MotorPlace::ALL.to_vec(),
        Some(s) => vec![s.parse::<MotorPlace>().map_err(err)?],
    };
    m.knee.motor = motors[0];
    let speeds_kmh = match &speeds {
        Some(x) => speeds_of(x)?,
        None => vec![m.run.speed_kmh],
    };
    let weights: Vec<f64> = weights
        .unwrap_or_default()
        .into_iter()
        .map(|w| w.get("weights").map_err(err))
        .collect::<PyResult<_>>()?;
    let count = |x: Option<IntArg>, what: &str| -> PyResult<Option<usize>> {
        x.map(|n| count(what, n.get(what).map_err(err)?).map_err(err))
            .transpose()
    };
    let samples = count(samples, "samples")?;
    let jobs = fbknee_core::model::check_jobs("jobs", count(jobs, "jobs")?).map_err(err)?;
    let mut settings = if quick {
        CodesignSettings::quick()
    } else {
        CodesignSettings::default()
    };
    if let Some(n) = count(design_points, "design_points")? {
        settings.design_points = n;
    }
    settings.references = references;
    let spec = CodesignSpec {
        model: m,
        gait: kind,
        motors,
        speeds_kmh,
        weights,
        samples,
        settings,
    };
    let (json, written) = run_interruptible(
        py,
        move |stop| {
            let r = codesign_threads(&spec, jobs, Some(stop))?;
            let written = match &out {
                Some(dir) => write_outputs(&r, dir)?
                    .into_iter()
                    .map(|p| p.display().to_string())
                    .collect(),
                None => Vec::new(),
            };
            Ok((r.to_json()?, written))
        },
        ("partial", |_| Ok(py.None().into_bound(py))),
    )?;
    let d = py.import("json")?.call_method1("loads", (json,))?;
    if !written.is_empty() {
        d.set_item("written", written)?;
    }
    Ok(d)
}

/// Reads a `codesign.json` (written by `fbknee codesign` or `fbknee.codesign(out=...)`)
/// back as the dict `fbknee.codesign` returns; BadFileError when it is not one.
#[pyfunction]
fn read_codesign<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyAny>> {
    let file = if path.is_dir() {
        path.join("codesign.json")
    } else {
        path
    };
    let json = crate::util::detach(py, move || read_report(&file)?.to_json())?;
    py.import("json")?.call_method1("loads", (json,))
}

/// Registers the functions.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(codesign, m)?)?;
    m.add_function(wrap_pyfunction!(read_codesign, m)?)
}
