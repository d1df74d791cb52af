//! Speed sweeps: gait optimisations over every (gait, knee, speed) of a [`SweepSpec`]
//! (the data of paper Figs. 13 and 18).
//!
//! Every (gait, knee) pair is a *series*, optimised along its speeds in the order given.
//! With warm starts each speed starts from the previous speed's optimum when that was
//! feasible, else from the built-in start, so a series is sequential; the series run in
//! parallel on a rayon pool of `jobs` threads (at most [`useful_threads`]: no more than
//! there is work for), which the starts and the SQP's finite differences share.
//! Nothing depends on the scheduling (the finite differences are deterministic, a series
//! shares nothing with the others), so the rows are bitwise identical whatever `jobs` is;
//! they are returned sorted by (gait, knee, speed).
//!
//! [`parse_speeds`] (from [`crate::speed`], re-exported here) reads the speeds of a sweep
//! from a range (`1.0:4.0:0.2km/h`) or a list (`2.0,2.2,2.4km/h`).

use std::collections::HashMap;

use rayon::prelude::*;
use serde::{Deserialize, Deserializer, Serialize};

use crate::error::{Error, Result};
use crate::gait::optimize::{optimize_interruptible, OptimizeResult, OptimizeSettings};
use crate::gait::problem::{CHART1, CHART2};
use crate::gait::{kmh_to_mps, Gait, GaitKind};
use crate::interrupt::Interrupt;
use crate::model::{KneeKind, Model};
use crate::optim::Status;
pub use crate::speed::{parse_speeds, SpeedsError, MAX_SPEEDS};

/// What to sweep and how.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepSpec {
    /// The gaits, each once.
    pub gaits: Vec<GaitKind>,
    /// The knee kinds, each once (each overrides `model.knee.kind`).
    pub knees: Vec<KneeKind>,
    /// The speeds (km/h), each once, in the order a series runs through them.
    pub speeds_kmh: Vec<f64>,
    /// The model (its knee kind is replaced by each of `knees`).
    pub model: Model,
    /// The optimiser's settings of every case (see also `starts_gait2`).
    pub settings: OptimizeSettings,
    /// Number of starts of gait-2 cases, when it differs from `settings.starts` (gait 2
    /// needs a multistart, SPEC §9).
    #[serde(default)]
    pub starts_gait2: Option<usize>,
    /// Start each speed from the previous speed's optimum when that was feasible.
    pub warm_start: bool,
}

/// One case of a sweep.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SweepCase {
    /// The gait.
    #[serde(with = "gait_number")]
    pub gait: GaitKind,
    /// The knee kind.
    pub knee: KneeKind,
    /// The speed (km/h).
    pub speed_kmh: f64,
}

/// What identifies a case: gait, knee and the speed to a nanometre per hour, so that a
/// speed read back from a file matches even if its last bit differs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct CaseKey {
    gait: u8,
    knee: usize,
    speed_nkmh: i64,
}

/// The key of a (gait, knee, speed) triple; rows sort by it.
pub fn case_key(gait: GaitKind, knee: KneeKind, speed_kmh: f64) -> CaseKey {
    CaseKey {
        gait: gait.number(),
        knee: KneeKind::ALL.iter().position(|&k| k == knee).unwrap_or(0),
        speed_nkmh: (speed_kmh * 1e9).round() as i64,
    }
}

impl SweepCase {
    /// The case's key.
    pub fn key(&self) -> CaseKey {
        case_key(self.gait, self.knee, self.speed_kmh)
    }
}

/// The outcome of one case: compact (no time series), one line of `results.jsonl`.
///
/// A case whose optimisation could not even start has status `evaluation_failed`, an
/// `error`, NaN numbers (written as `null`) and no parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepRow {
    /// The gait (1 or 2 in files).
    #[serde(with = "gait_number")]
    pub gait: GaitKind,
    /// The knee kind.
    pub knee: KneeKind,
    /// Speed (km/h).
    pub speed_kmh: f64,
    /// SQP status of the kept run.
    pub status: Status,
    /// Converged and feasible.
    pub success: bool,
    /// Every constraint within the feasibility tolerance.
    pub feasible: bool,
    /// `C_W` ((N m)² s / m).
    #[serde(deserialize_with = "number_or_nan")]
    pub criterion: f64,
    /// Double-support part of `C_W`.
    #[serde(deserialize_with = "number_or_nan")]
    pub criterion_ds: f64,
    /// Single-support part of `C_W`.
    #[serde(deserialize_with = "number_or_nan")]
    pub criterion_ss: f64,
    /// Step length (m), ankle to ankle.
    #[serde(deserialize_with = "number_or_nan")]
    pub step_length: f64,
    /// Step duration (s).
    #[serde(deserialize_with = "number_or_nan")]
    pub duration: f64,
    /// Double-support duration (s; 0 for gait 1).
    #[serde(deserialize_with = "number_or_nan")]
    pub duration_ds: f64,
    /// Largest constraint value (> 0 is a violation).
    #[serde(deserialize_with = "number_or_nan")]
    pub max_violation: f64,
    /// SQP iterations of the kept start.
    pub iterations: usize,
    /// Whether the case started from the previous speed's optimum.
    pub warm: bool,
    /// Wall time of the case (s); the only field that varies between identical runs.
    pub elapsed_s: f64,
    /// Public parameters of the kept point (SPEC §9).
    pub params: Vec<f64>,
    /// Joint-space chart of the kept point.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub chart: Option<Vec<f64>>,
    /// Why the case could not be optimised at all.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

impl SweepRow {
    /// The row's case key.
    pub fn key(&self) -> CaseKey {
        case_key(self.gait, self.knee, self.speed_kmh)
    }

    /// The row of an optimisation's outcome.
    pub fn from_result(case: &SweepCase, r: &OptimizeResult, warm: bool) -> SweepRow {
        let rec = &r.record;
        SweepRow {
            gait: case.gait,
            knee: case.knee,
            speed_kmh: case.speed_kmh,
            status: r.status,
            success: r.success,
            feasible: r.feasible,
            criterion: r.criterion,
            criterion_ds: rec.criterion_ds,
            criterion_ss: rec.criterion_ss,
            step_length: rec.step_length,
            duration: rec.duration,
            duration_ds: rec.duration_ds,
            max_violation: rec.max_violation,
            iterations: r.iterations,
            warm,
            elapsed_s: r.elapsed_s,
            params: r.params.clone(),
            chart: Some(r.chart.clone()),
            // The SQP reports this status, not an error, when its start point cannot be
            // evaluated: say so rather than leave the row without a reason.
            error: (r.status == Status::EvaluationFailed)
                .then(|| "the SQP could not evaluate (or differentiate) its start point".into()),
        }
    }

    /// The row of a case that could not be optimised.
    pub fn failed(case: &SweepCase, error: &Error, elapsed_s: f64) -> SweepRow {
        SweepRow {
            gait: case.gait,
            knee: case.knee,
            speed_kmh: case.speed_kmh,
            status: Status::EvaluationFailed,
            success: false,
            feasible: false,
            criterion: f64::NAN,
            criterion_ds: f64::NAN,
            criterion_ss: f64::NAN,
            step_length: f64::NAN,
            duration: f64::NAN,
            duration_ds: f64::NAN,
            max_violation: f64::NAN,
            iterations: 0,
            warm: false,
            elapsed_s,
            params: Vec::new(),
            chart: None,
            error: Some(error.to_string()),
        }
    }
}

mod gait_number {
    use super::GaitKind;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(g: &GaitKind, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_u8(g.number())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<GaitKind, D::Error> {
        let n = u8::deserialize(d)?;
        GaitKind::from_number(n).map_err(serde::de::Error::custom)
    }
}

/// A number, or `null` (how JSON writes NaN) read back as NaN.
fn number_or_nan<'de, D: Deserializer<'de>>(d: D) -> std::result::Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

impl SweepSpec {
    /// Checks the lists (non-empty, no duplicates, positive finite speeds), the model with
    /// every knee kind, and the settings.
    pub fn validate(&self) -> Result<()> {
        if self.gaits.is_empty() {
            return Err(Error::invalid("gaits", 0.0, "at least one gait"));
        }
        if self.knees.is_empty() {
            return Err(Error::invalid("knees", 0.0, "at least one knee kind"));
        }
        if self.speeds_kmh.is_empty() {
            return Err(Error::invalid("speeds_kmh", 0.0, "at least one speed"));
        }
        for (i, g) in self.gaits.iter().enumerate() {
            if self.gaits[..i].contains(g) {
                return Err(Error::invalid(
                    "gaits",
                    g.number() as f64,
                    "a gait is listed twice",
                ));
            }
        }
        for (i, k) in self.knees.iter().enumerate() {
            if self.knees[..i].contains(k) {
                return Err(Error::invalid(
                    "knees",
                    i as f64,
                    format!("the knee kind {k} is listed twice"),
                ));
            }
        }
        let models = self
            .knees
            .iter()
            .map(|&k| self.model_for(k))
            .collect::<Result<Vec<_>>>()?;
        for (i, &v) in self.speeds_kmh.iter().enumerate() {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::invalid(
                    format!("speeds_kmh[{i}]"),
                    v,
                    "a speed must be positive and finite",
                ));
            }
            // Every case's speed in the range its gait accepts, before any work (and
            // before the duplicate check, whose key is meaningless below that range).
            for m in &models {
                m.check_speed_kmh(&format!("speeds_kmh[{i}]"), v)?;
            }
            let key = (v * 1e9).round();
            if self.speeds_kmh[..i]
                .iter()
                .any(|&w| (w * 1e9).round() == key)
            {
                return Err(Error::invalid(
                    format!("speeds_kmh[{i}]"),
                    v,
                    "a speed is listed twice",
                ));
            }
        }
        for &g in &self.gaits {
            let s = self.settings_for(g);
            if s.starts == 0 {
                return Err(Error::invalid("starts", 0.0, "at least one start"));
            }
            s.sqp
                .validate()
                .map_err(|e| Error::invalid("sqp", f64::NAN, e.to_string()))?;
        }
        Ok(())
    }

    /// The model with knee kind `knee`, validated.
    pub fn model_for(&self, knee: KneeKind) -> Result<Model> {
        let mut m = self.model.clone();
        m.knee.kind = knee;
        m.validate()?;
        Ok(m)
    }

    /// The settings of a case of gait `gait`.
    pub fn settings_for(&self, gait: GaitKind) -> OptimizeSettings {
        let mut s = self.settings.clone();
        if gait == GaitKind::Two {
            if let Some(n) = self.starts_gait2 {
                s.starts = n;
            }
        }
        s
    }

    /// Every case, sorted by (gait, knee, speed).
    pub fn cases(&self) -> Vec<SweepCase> {
        let mut cases: Vec<SweepCase> = self
            .series()
            .into_iter()
            .flat_map(|(gait, knee)| {
                self.speeds_kmh.iter().map(move |&speed_kmh| SweepCase {
                    gait,
                    knee,
                    speed_kmh,
                })
            })
            .collect();
        cases.sort_by_key(SweepCase::key);
        cases
    }

    /// The (gait, knee) series in a fixed order.
    pub fn series(&self) -> Vec<(GaitKind, KneeKind)> {
        let mut s: Vec<(GaitKind, KneeKind)> = self
            .gaits
            .iter()
            .flat_map(|&g| self.knees.iter().map(move |&k| (g, k)))
            .collect();
        s.sort_by_key(|&(g, k)| case_key(g, k, 0.0));
        s
    }
}

/// The most threads a sweep can keep busy: the work that may run at once, summed over its
/// series (which run in parallel), is each series' starts (which run in parallel) times
/// the columns of its finite differences (one per chart variable, also in parallel).
/// [`run_sweep`] builds no larger pool, whatever `jobs` asks for.
pub fn useful_threads(spec: &SweepSpec) -> usize {
    spec.series()
        .iter()
        .map(|&(gait, _)| {
            let columns = match gait {
                GaitKind::One => CHART1.len(),
                GaitKind::Two => CHART2.len(),
            };
            spec.settings_for(gait)
                .starts
                .max(1)
                .saturating_mul(columns)
        })
        .fold(0usize, usize::saturating_add)
        .max(1)
}

/// Runs a sweep on a pool of `jobs` threads (at most [`useful_threads`]; the rows do not
/// depend on the number).
///
/// Cases whose key is among `done` (rows of an earlier, interrupted run) are not run
/// again: their row is taken as it is, and serves as the next speed's warm start. Every
/// newly finished row is passed to `on_row` at once (from the thread that computed it, in
/// no fixed order). Returns the rows of every case of `spec`, sorted by (gait, knee,
/// speed). A case whose optimisation cannot start (its warm start and the built-in start
/// both refused) is a row with an `error`, not an `Err`; an `Err` means a bad spec.
pub fn run_sweep(
    spec: &SweepSpec,
    jobs: usize,
    done: &[SweepRow],
    on_row: impl Fn(&SweepRow) + Sync,
) -> Result<Vec<SweepRow>> {
    run_sweep_interruptible(spec, jobs, done, on_row, None)
}

/// [`run_sweep`] that stops once `interrupt` is requested: each series ends within one
/// SQP iteration, the cases it was running are dropped (not passed to `on_row`, not
/// returned: a resumed sweep runs them again), and the rows finished before are returned.
pub fn run_sweep_interruptible(
    spec: &SweepSpec,
    jobs: usize,
    done: &[SweepRow],
    on_row: impl Fn(&SweepRow) + Sync,
    interrupt: Option<&Interrupt>,
) -> Result<Vec<SweepRow>> {
    spec.validate()?;
    if jobs == 0 {
        return Err(Error::invalid("jobs", 0.0, "at least one thread"));
    }
    let mut known: HashMap<CaseKey, &SweepRow> = HashMap::new();
    for r in done {
        known.entry(r.key()).or_insert(r);
    }
    let threads = jobs.min(useful_threads(spec));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("fbknee-sweep-{i}"))
        .build()
        .map_err(|e| Error::invalid("jobs", jobs as f64, e.to_string()))?;
    let series = spec.series();
    let on_row = &on_row;
    let known = &known;
    let per_series: Vec<Result<Vec<SweepRow>>> = pool.install(|| {
        series
            .par_iter()
            .map(|&(gait, knee)| run_series(spec, gait, knee, known, on_row, interrupt))
            .collect()
    });
    let mut rows = Vec::with_capacity(series.len() * spec.speeds_kmh.len());
    for s in per_series {
        rows.extend(s?);
    }
    rows.sort_by_key(SweepRow::key);
    Ok(rows)
}

/// One series, its speeds in the spec's order.
fn run_series(
    spec: &SweepSpec,
    gait_kind: GaitKind,
    knee: KneeKind,
    known: &HashMap<CaseKey, &SweepRow>,
    on_row: &(impl Fn(&SweepRow) + Sync),
    interrupt: Option<&Interrupt>,
) -> Result<Vec<SweepRow>> {
    let stopped = || interrupt.is_some_and(Interrupt::is_requested);
    let model = spec.model_for(knee)?;
    let settings = spec.settings_for(gait_kind);
    let mut rows: Vec<SweepRow> = Vec::with_capacity(spec.speeds_kmh.len());
    for &speed_kmh in &spec.speeds_kmh {
        let case = SweepCase {
            gait: gait_kind,
            knee,
            speed_kmh,
        };
        if let Some(r) = known.get(&case.key()) {
            rows.push((*r).clone());
            continue;
        }
        if stopped() {
            break;
        }
        let warm_start = rows
            .last()
            .filter(|p| spec.warm_start && p.feasible && !p.params.is_empty())
            .map(|p| p.params.clone());
        let t0 = std::time::Instant::now();
        let row = match Gait::new(&model, gait_kind, kmh_to_mps(speed_kmh)) {
            Err(e) => SweepRow::failed(&case, &e, t0.elapsed().as_secs_f64()),
            Ok(gait) => {
                let run = |start: Option<&[f64]>| {
                    optimize_interruptible(&gait, start, &settings, interrupt)
                };
                let warm = warm_start.as_deref().and_then(|p| run(Some(p)).ok());
                match warm {
                    Some(r) => SweepRow::from_result(&case, &r, true),
                    None if stopped() => break,
                    None => match run(None) {
                        Ok(r) => SweepRow::from_result(&case, &r, false),
                        Err(e) => SweepRow::failed(&case, &e, t0.elapsed().as_secs_f64()),
                    },
                }
            }
        };
        // An interrupted case is not a result: it is neither reported nor kept, so a
        // resumed sweep runs it again.
        if row.status == Status::Interrupted || stopped() {
            break;
        }
        on_row(&row);
        rows.push(row);
    }
    Ok(rows)
}
