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
//! Then the *sharing pass* ([`SweepSpec::share_basins`], default on; [`run_sweep`] says
//! how): every row is re-optimised from its neighbours' optima (the series' next lower
//! and higher speeds, the other knees at the same gait and speed), in rounds, until no
//! row improves; each row says which start won (`origin`) and in which round. It exists
//! because some basins are reached only from another case's optimum (gait 1's open knee
//! from the revolute knee's, docs/SEARCH.md). Each case's own run is `optimize`, or the
//! search with [`SweepSpec::search`].
//!
//! A sweep may run in a folder (the report layer's journal, one format for every front end):
//! [`SweepPlan`] / [`SweepFolder`] / [`run_sweep_in_folder`] write `sweep.json`, append each
//! finished row to `results.jsonl` at once and resume from it, so a sweep started by the
//! CLI resumes from Python and the other way round.
//!
//! [`parse_speeds`] (from [`crate::speed`], re-exported here) reads the speeds of a sweep
//! from a range (`1.0:4.0:0.2km/h`) or a list (`2.0,2.2,2.4km/h`).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Deserializer, Serialize};

use crate::error::{Error, Result};
use crate::gait::optimize::{
    optimize_chart_interruptible, optimize_interruptible, OptimizeResult, OptimizeSettings,
};
use crate::gait::problem::{GaitProblem, CHART1, CHART2};
use crate::gait::search::{search_interruptible, SearchSettings, StartOrigin};
use crate::gait::{kmh_to_mps, Gait, GaitKind};
use crate::interrupt::Interrupt;
use crate::model::{KneeKind, Model};
use crate::optim::Status;
pub use crate::speed::{parse_speeds, SpeedsError, MAX_SPEEDS};

/// Starts per gait-2 case of a sweep whose caller chose no starts (gait 2 needs a
/// multistart, SPEC §9; gait 1 then runs one).
pub const DEFAULT_STARTS_GAIT2: usize = 4;

/// `(settings.starts, starts_gait2)` of a sweep from its caller's choices, the one rule of
/// the CLI (`--starts`) and Python (`starts=`, `starts_gait2=`): starts not chosen run one
/// start per gait-1 case and `starts_gait2` (default [`DEFAULT_STARTS_GAIT2`]) per gait-2
/// case; chosen starts run that many for every case unless `starts_gait2` is also given.
pub fn sweep_starts(starts: Option<usize>, starts_gait2: Option<usize>) -> (usize, Option<usize>) {
    match starts {
        None => (1, Some(starts_gait2.unwrap_or(DEFAULT_STARTS_GAIT2))),
        Some(s) => (s, starts_gait2),
    }
}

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
    /// After the rows are computed, the sharing pass ([`run_sweep`]): re-optimise every
    /// row from its neighbours' feasible optima (the same series at the neighbouring
    /// speeds, the other knees of the sweep at the same gait and speed), keeping a
    /// result that is feasible and lower, until no row improves (at most `share_rounds`
    /// rounds). Default true (also for a `sweep.json` without the field: the pass only
    /// adds rows on top of the series' own, so an older folder resumed gains it).
    #[serde(default = "default_share_basins")]
    pub share_basins: bool,
    /// Most rounds of the sharing pass (at least 1 with `share_basins`). Default
    /// [`DEFAULT_SHARE_ROUNDS`].
    #[serde(default = "default_share_rounds")]
    pub share_rounds: usize,
    /// Each case's own run is the basin-aware multistart
    /// ([`crate::gait::search::search_with_charts`]; its start 0 is the case's settings
    /// run, the previous speed's optimum in its pool when `warm_start`) instead of
    /// [`crate::gait::optimize::optimize`]. Default false: gait 2's search costs 20-100 s
    /// a case (docs/SEARCH.md, "Sweeps"); folders without the field ran without it.
    #[serde(default)]
    pub search: bool,
}

/// Rounds of the sharing pass a spec runs at most unless it says otherwise
/// ([`SweepSpec::share_rounds`]): each round after the first re-optimises only from rows
/// the round before improved, so the pass usually ends after two or three.
pub const DEFAULT_SHARE_ROUNDS: usize = 8;

/// A row found by the sharing pass replaces the row it improves only if it is feasible
/// and its `C_W` lower by more than this fraction (or the row it replaces is infeasible):
/// one optimum reached from two starts agrees to about 1e-6 (docs/SEARCH.md), and below
/// that the pass would trade round-off between neighbours round after round.
pub const SHARE_MIN_GAIN: f64 = 1e-6;

fn default_share_basins() -> bool {
    true
}

fn default_share_rounds() -> usize {
    DEFAULT_SHARE_ROUNDS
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

/// A speed (km/h) as the integer that names its case: nano-km/h, rounded. Two speeds
/// name the same case when their keys are equal (the one rule of sweeps, their
/// duplicate check and the reproduction's claims).
pub fn speed_key(speed_kmh: f64) -> i64 {
    (speed_kmh * 1e9).round() as i64
}

/// The key of a (gait, knee, speed) triple; rows sort by it.
pub fn case_key(gait: GaitKind, knee: KneeKind, speed_kmh: f64) -> CaseKey {
    CaseKey {
        gait: gait.number(),
        knee: KneeKind::ALL.iter().position(|&k| k == knee).unwrap_or(0),
        speed_nkmh: speed_key(speed_kmh),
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
    /// Wall time of the case (s; of the whole search with [`SweepSpec::search`], of the
    /// winning re-optimisation for a row of the sharing pass); the only field that varies
    /// between identical runs.
    pub elapsed_s: f64,
    /// Public parameters of the kept point (SPEC §9).
    pub params: Vec<f64>,
    /// Joint-space chart of the kept point.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub chart: Option<Vec<f64>>,
    /// Why the case could not be optimised at all.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// Where the kept point's run started: `own` (the case's own run, from the built-in
    /// start or the previous speed's optimum, see `warm`; `own, search: ...` with the
    /// search's winning start), or a start of the sharing pass, `from 2.4 km/h` (this
    /// series' optimum at that speed) or `from revolute 2.2 km/h` (another knee's
    /// optimum at this speed). Rows written before the pass read as `own`.
    #[serde(default = "own_origin")]
    pub origin: String,
    /// The round of the sharing pass that found the row (0: the case's own run; rows
    /// written before the pass read as 0).
    #[serde(default)]
    pub round: usize,
    /// The kept point's record proves its physics (continuity at every phase boundary,
    /// the step's energy balance; [`OptimizeResult::physical`]). Rows written before the
    /// proof existed read as false.
    #[serde(default)]
    pub physical: bool,
    /// Largest constraint value on the grid 4 times finer (between the samples; `None`
    /// where unknown: a failed case, a row written before it was kept, or a step that
    /// cannot be assembled on that grid).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_violation_fine: Option<f64>,
}

/// The origin of a case's own run.
pub const OWN_ORIGIN: &str = "own";

fn own_origin() -> String {
    OWN_ORIGIN.to_string()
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
            origin: own_origin(),
            round: 0,
            physical: r.physical,
            max_violation_fine: Some(rec.max_violation_fine).filter(|v| v.is_finite()),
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
            origin: own_origin(),
            round: 0,
            physical: false,
            max_violation_fine: None,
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
            let key = speed_key(v);
            if self.speeds_kmh[..i].iter().any(|&w| speed_key(w) == key) {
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
        if self.share_basins && self.share_rounds == 0 {
            return Err(Error::invalid(
                "share_rounds",
                0.0,
                "at least one round (share_basins = false: no sharing pass)",
            ));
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
/// First every series runs through its speeds (the case's own run: `optimize`, or the
/// search with [`SweepSpec::search`]). Then, with [`SweepSpec::share_basins`], the
/// sharing pass: in rounds, every row is re-optimised (one start,
/// [`optimize_chart_interruptible`]) from the chart of each neighbour's feasible optimum,
/// cut to this case's bounds (same gait, so the same chart layout), its neighbours being
/// the same series at the next lower and next higher speed and the other knees of the
/// sweep at the same gait and speed; a row takes the best of its results (feasible,
/// then lowest `C_W`, ties to the lowest neighbour index) if that is feasible and lower
/// than the row by more than [`SHARE_MIN_GAIN`] relative (or the row is infeasible). A
/// round starts only from the rows the round before improved (the first from every row),
/// and the pass ends after a round that improves nothing, or after
/// [`SweepSpec::share_rounds`]. Every decision reads the rows as the round before left
/// them, so a round's re-optimisations run in parallel and nothing depends on the
/// scheduling. Why every neighbour and not only those with a lower `C_W`: `C_W` grows
/// about 15-fold from 1.5 to 3.5 km/h and differs between knees, so across cases it
/// does not say which start is better (docs/SEARCH.md, "Sweeps").
///
/// Cases whose key is among `done` (rows of an earlier, interrupted run, in the order of
/// its journal) are not run again: its own-run rows (`round` 0, the first of a case)
/// are taken as they are and serve as the next speed's warm start; its sharing rows
/// (`round` > 0, the first of a case and round) are the decisions of their rounds, so
/// a resumed sweep repeats no finished round and ends with the same rows. Every newly
/// finished row (own run or improvement) is passed to `on_row` at once (from the thread
/// that computed it, in no fixed order; an improvement after its round's
/// re-optimisations of that row). Returns the rows of every case of `spec` as the pass
/// left them, sorted by (gait, knee, speed). A case whose optimisation cannot start (its
/// warm start and the built-in start both refused) is a row with an `error`, not an
/// `Err`; an `Err` means a bad spec.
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
/// In the sharing pass, the rows whose re-optimisations were cut short keep their value
/// (a resumed sweep runs that round's again); the improvements already reported stay.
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
    let mut shared: HashMap<(CaseKey, usize), &SweepRow> = HashMap::new();
    for r in done {
        if r.round == 0 {
            known.entry(r.key()).or_insert(r);
        } else {
            shared.entry((r.key(), r.round)).or_insert(r);
        }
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
    let stopped = interrupt.is_some_and(Interrupt::is_requested);
    // The pass needs every case's row (an interrupted first part has not all of them).
    if spec.share_basins && !stopped && rows.len() == spec.cases().len() {
        pool.install(|| share_basins(spec, &mut rows, &shared, on_row, interrupt))?;
    }
    Ok(rows)
}

/// One (gait, knee) series, its speeds in the spec's order.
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
        let previous = rows
            .last()
            .filter(|p| spec.warm_start && p.feasible && !p.params.is_empty());
        let t0 = std::time::Instant::now();
        let row = match Gait::new(&model, gait_kind, kmh_to_mps(speed_kmh)) {
            Err(e) => SweepRow::failed(&case, &e, t0.elapsed().as_secs_f64()),
            Ok(gait) if spec.search => {
                let pool: Vec<Vec<f64>> =
                    previous.and_then(|p| p.chart.clone()).into_iter().collect();
                match search_case(&gait, &settings, &pool, interrupt) {
                    Ok((r, origin, warm)) => SweepRow {
                        origin: format!(
                            "{OWN_ORIGIN}, search: {}",
                            match (warm, previous) {
                                (true, Some(p)) => format!("from {} km/h", p.speed_kmh),
                                _ => origin,
                            }
                        ),
                        // the whole search's time, not its best start's
                        elapsed_s: t0.elapsed().as_secs_f64(),
                        ..SweepRow::from_result(&case, &r, warm)
                    },
                    Err(e) => SweepRow::failed(&case, &e, t0.elapsed().as_secs_f64()),
                }
            }
            Ok(gait) => {
                let run = |start: Option<&[f64]>| {
                    optimize_interruptible(&gait, start, &settings, interrupt)
                };
                let warm = previous.and_then(|p| run(Some(&p.params)).ok());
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

/// A case's own run by the search: its best result, the winning start (as the search
/// names it) and whether that was the chart of `pool` (the previous speed's optimum).
/// The search runs `settings` as its start 0 (its `starts` perturbation starts); once
/// `interrupt` is requested the result's status is `interrupted` (the case is then
/// dropped, as an interrupted run is).
fn search_case(
    gait: &Gait,
    settings: &OptimizeSettings,
    pool: &[Vec<f64>],
    interrupt: Option<&Interrupt>,
) -> Result<(OptimizeResult, String, bool)> {
    let ss = SearchSettings {
        optimize: settings.clone(),
        builtin_starts: settings.starts,
        builtin_starts_gait2: settings.starts,
        ..SearchSettings::default()
    };
    let r = search_interruptible(gait, &ss, &[], pool, interrupt)?;
    let origin = r
        .starts
        .get(r.best_start)
        .map(|s| s.origin.clone())
        .unwrap_or(StartOrigin::Builtin);
    let warm = matches!(origin, StartOrigin::PoolChart(_));
    let mut best = r.best;
    if r.interrupted {
        // cut short: not the search's result, whatever its best start's status
        best.status = Status::Interrupted;
    }
    Ok((best, origin.to_string(), warm))
}

/// Whether `new` replaces `old` in the sharing pass: `new` feasible and `old` not, or
/// both feasible and `new`'s `C_W` lower by more than [`SHARE_MIN_GAIN`] relative.
fn improves(new: &SweepRow, old: &SweepRow) -> bool {
    new.feasible
        && new.criterion.is_finite()
        && (!old.feasible
            || !old.criterion.is_finite()
            || new.criterion < old.criterion - SHARE_MIN_GAIN * old.criterion.abs())
}

/// The neighbours of row `i` of `rows` (sorted by key, every case once): the same series
/// at the next lower and next higher speed, then the other knees of the sweep at the
/// same gait and speed, as indices into `rows`, ascending.
fn neighbours(rows: &[SweepRow], i: usize) -> Vec<usize> {
    let r = &rows[i];
    let same_speed = |o: &SweepRow| o.key().speed_nkmh == r.key().speed_nkmh;
    let mut out: Vec<usize> = rows
        .iter()
        .enumerate()
        .filter(|&(j, o)| {
            j != i
                && o.gait == r.gait
                && ((o.knee != r.knee && same_speed(o))
                    || (o.knee == r.knee && (j + 1 == i || i + 1 == j)))
        })
        .map(|(j, _)| j)
        .collect();
    out.sort_unstable();
    out
}

/// The sharing pass on `rows` (sorted by key, every case of `spec` once), in place; see
/// [`run_sweep`]. `done` holds a resumed sweep's sharing rows by (case, round).
fn share_basins(
    spec: &SweepSpec,
    rows: &mut [SweepRow],
    done: &HashMap<(CaseKey, usize), &SweepRow>,
    on_row: &(impl Fn(&SweepRow) + Sync),
    interrupt: Option<&Interrupt>,
) -> Result<()> {
    let stopped = || interrupt.is_some_and(Interrupt::is_requested);
    let last_done = done.keys().map(|&(_, r)| r).max().unwrap_or(0);
    let n = rows.len();
    let near: Vec<Vec<usize>> = (0..n).map(|i| neighbours(rows, i)).collect();
    // One gait per (gait, knee, speed), built once (a case that cannot be built has a
    // failed row and is neither improved nor a source).
    let mut models = HashMap::new();
    for &k in &spec.knees {
        models.insert(k, spec.model_for(k)?);
    }
    let gaits: Vec<Option<Gait>> = rows
        .iter()
        .map(|r| {
            let m = models.get(&r.knee)?;
            Gait::new(m, r.gait, kmh_to_mps(r.speed_kmh)).ok()
        })
        .collect();
    let mut sources: Vec<bool> = vec![true; n];
    for round in 1..=spec.share_rounds {
        if !sources.iter().any(|&s| s) || stopped() {
            break;
        }
        let before: Vec<SweepRow> = rows.to_vec();
        // Rows decided by the journal of a resumed sweep; a round before its last is
        // complete there (the next round started only after it ended).
        let decided: Vec<Option<SweepRow>> = before
            .iter()
            .map(|r| done.get(&(r.key(), round)).map(|d| (*d).clone()))
            .collect();
        let replay = round < last_done;
        let work: Vec<(usize, Vec<usize>)> = (0..n)
            .filter(|&i| !replay && decided[i].is_none() && gaits[i].is_some())
            .map(|i| {
                let from: Vec<usize> = near[i]
                    .iter()
                    .copied()
                    .filter(|&j| sources[j] && before[j].feasible && before[j].chart.is_some())
                    .collect();
                (i, from)
            })
            .filter(|(_, from)| !from.is_empty())
            .collect();
        let found: Vec<Option<SweepRow>> = work
            .par_iter()
            .map(|(i, from)| {
                let row = reoptimise(
                    spec,
                    &before,
                    *i,
                    from,
                    gaits[*i].as_ref()?,
                    round,
                    interrupt,
                )?;
                on_row(&row);
                Some(row)
            })
            .collect();
        let mut next = vec![false; n];
        for (i, d) in decided.into_iter().enumerate() {
            if let Some(d) = d {
                rows[i] = d;
                next[i] = true;
            }
        }
        for ((i, _), f) in work.iter().zip(found) {
            if let Some(f) = f {
                rows[*i] = f;
                next[*i] = true;
            }
        }
        sources = next;
    }
    Ok(())
}

/// Row `i` re-optimised from the chart of each row of `from` (indices into `before`),
/// the best result if it improves the row ([`improves`]), as a row of round `round`;
/// `None` if nothing improves it, or if a run was interrupted (the row's decision is
/// then not complete).
fn reoptimise(
    spec: &SweepSpec,
    before: &[SweepRow],
    i: usize,
    from: &[usize],
    gait: &Gait,
    round: usize,
    interrupt: Option<&Interrupt>,
) -> Option<SweepRow> {
    let row = &before[i];
    let case = SweepCase {
        gait: row.gait,
        knee: row.knee,
        speed_kmh: row.speed_kmh,
    };
    let settings = OptimizeSettings {
        starts: 1,
        ..spec.settings_for(row.gait)
    };
    let prob = GaitProblem::new(gait.clone()).ok()?;
    let (lo, hi) = prob.chart_bounds();
    let results: Vec<Option<SweepRow>> = from
        .par_iter()
        .map(|&j| {
            let src = &before[j];
            let z: Vec<f64> = src
                .chart
                .as_ref()?
                .iter()
                .zip(lo.iter().zip(hi))
                .map(|(v, (l, h))| v.clamp(*l, *h))
                .collect();
            let r = optimize_chart_interruptible(gait, &z, &settings, interrupt).ok()?;
            let origin = if src.knee == row.knee {
                format!("from {} km/h", src.speed_kmh)
            } else {
                format!("from {} {} km/h", src.knee, src.speed_kmh)
            };
            Some(SweepRow {
                origin,
                round,
                ..SweepRow::from_result(&case, &r, false)
            })
        })
        .collect();
    if results
        .iter()
        .flatten()
        .any(|r| r.status == Status::Interrupted)
        || interrupt.is_some_and(Interrupt::is_requested)
    {
        return None;
    }
    // optimize's rule among the results: feasible ones only, the lowest C_W, the first
    // (lowest neighbour index) on a tie.
    let mut best: Option<SweepRow> = None;
    for r in results.into_iter().flatten() {
        if r.feasible && best.as_ref().is_none_or(|b| r.criterion < b.criterion) {
            best = Some(r);
        }
    }
    best.filter(|b| improves(b, row))
}

// ---------------------------------------------------------------------------------------
// The sweep folder: journal and resume (one format for the CLI and Python).

/// The spec of a sweep folder, written atomically at the start.
pub const SPEC_FILE: &str = "sweep.json";
/// The journal of a sweep folder: one JSON row per finished case, appended at once.
pub const JOURNAL_FILE: &str = "results.jsonl";
/// The summary of a sweep folder: every case as CSV, written atomically at the end.
pub const SUMMARY_FILE: &str = "summary.csv";

/// `sweep.json`: the spec, flattened, with the tool's version and the cases.
#[derive(Debug, Serialize)]
struct SweepFile<'a> {
    fbknee_version: &'static str,
    #[serde(flatten)]
    spec: &'a SweepSpec,
    cases: Vec<SweepCase>,
}

/// A sweep folder checked and read, nothing written yet ([`SweepPlan::prepare`]); its
/// [`SweepPlan::start`] writes the spec, repairs the journal and opens it.
///
/// The folder holds [`SPEC_FILE`], [`JOURNAL_FILE`] (rows in the order they finished; a
/// killed sweep loses no finished case) and, at the end, [`SUMMARY_FILE`]. Resuming keeps
/// the journal's rows of the spec's cases (each case's own run once and each sharing
/// round's improvement of a case once, the first row wins) and runs only the others, so
/// the journal ends with every case's own run exactly once (and the improvements after
/// it, `round` > 0), whichever front end started the sweep and whichever resumes it.
#[derive(Debug)]
pub struct SweepPlan {
    dir: PathBuf,
    spec: SweepSpec,
    done: Vec<SweepRow>,
    /// The repair the journal needs, if any.
    keep: Option<JournalRepair>,
}

/// How to repair a journal left by a killed run ([`read_journal`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct JournalRepair {
    /// Bytes of the file to keep (its complete rows).
    pub keep: u64,
    /// The last row lacks its newline.
    pub add_newline: bool,
    /// The file's length.
    pub len: u64,
}

/// A started sweep folder: the journal open for appending ([`SweepFolder::append`], from
/// any thread), the summary written by [`SweepFolder::finish`].
#[derive(Debug)]
pub struct SweepFolder {
    dir: PathBuf,
    done: Vec<SweepRow>,
    note: Option<String>,
    journal: std::sync::Mutex<Journal>,
    /// Held while the folder is written; released (removed) when the folder is dropped.
    _lock: FolderLock,
}

/// The advisory lock of a sweep folder ([`LOCK_FILE`], holding the writer's process id):
/// a second sweep (or `--resume`) in the same folder while one runs is refused by name;
/// a lock whose process no longer runs (a killed sweep) is taken over.
#[derive(Debug)]
struct FolderLock {
    path: PathBuf,
}

/// The lock file of a sweep folder ([`SweepPlan::start`]).
pub const LOCK_FILE: &str = ".fbknee-sweep.lock";

impl FolderLock {
    fn acquire(dir: &Path) -> Result<FolderLock> {
        let path = dir.join(LOCK_FILE);
        let me = std::process::id();
        for _ in 0..2 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    use std::io::Write;
                    f.write_all(format!("{me}\n").as_bytes())
                        .map_err(|e| Error::io(&path, &e))?;
                    return Ok(FolderLock { path });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let owner = std::fs::read_to_string(&path)
                        .ok()
                        .and_then(|t| t.trim().parse::<u32>().ok());
                    match owner {
                        Some(pid) if pid == me || process_runs(pid) => {
                            return Err(Error::bad_file(
                                &path,
                                format!(
                                    "another sweep (process {pid}) is writing this folder: \
                                     wait for it to end, or choose another folder"
                                ),
                            ));
                        }
                        // stale (its process is gone) or unreadable: taken over
                        _ => {
                            std::fs::remove_file(&path).map_err(|e| Error::io(&path, &e))?;
                        }
                    }
                }
                Err(e) => return Err(Error::io(&path, &e)),
            }
        }
        Err(Error::bad_file(
            &path,
            "could not be taken (it came back at once)",
        ))
    }
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Whether process `pid` runs (Linux: its /proc entry; elsewhere a lock is never stale by
/// this test, so it is taken over only once removed by hand).
fn process_runs(pid: u32) -> bool {
    if cfg!(target_os = "linux") {
        Path::new("/proc").join(pid.to_string()).exists()
    } else {
        true
    }
}

/// The journal file and the first error writing it.
#[derive(Debug)]
struct Journal {
    file: std::fs::File,
    error: Option<std::io::Error>,
}

impl SweepPlan {
    /// Refuses to resume a folder that holds no sweep: an [`Error::BadFile`] on `dir`
    /// unless it has a [`SPEC_FILE`]. Nothing is created.
    pub fn check_resumable(dir: &Path) -> Result<()> {
        if dir.join(SPEC_FILE).is_file() {
            return Ok(());
        }
        Err(Error::bad_file(
            dir,
            "nothing to resume: no sweep.json; start the sweep without --resume \
             (resume=False in Python) to start one",
        ))
    }

    /// Checks and reads the folder `dir` for `spec` (validated here), writing nothing:
    /// - `resume`: the folder must hold a sweep ([`SweepPlan::check_resumable`]) run with
    ///   the same model (but for its knee kind), settings, `starts_gait2` and warm-start
    ///   rule (the gaits, knees and speeds may differ: only the cases asked for now are run
    ///   and returned); its journal is read (a missing one is an empty sweep; a last line
    ///   cut short by a killed run is dropped when the plan starts);
    /// - not `resume`: the folder must not hold a journal with rows already.
    ///
    /// Refusals are [`Error::BadFile`] (or the spec's own error); a file that cannot be
    /// read is an [`Error::Io`]. The folder itself is created by [`SweepPlan::start`].
    pub fn prepare(dir: &Path, spec: &SweepSpec, resume: bool) -> Result<SweepPlan> {
        spec.validate()?;
        // Every file the folder will hold is a regular file or not there yet, checked
        // before any work (issue 28: a FIFO journal hung, a symbolic link to /dev/null lost
        // every row, one to a file elsewhere got the rows appended).
        for name in [SPEC_FILE, JOURNAL_FILE, SUMMARY_FILE] {
            let path = dir.join(name);
            if let Some(why) = crate::model::not_replaceable(&path) {
                return Err(Error::bad_file(&path, why));
            }
        }
        let results = dir.join(JOURNAL_FILE);
        let mut keep = None;
        let done = if resume {
            Self::check_resumable(dir)?;
            check_same_sweep(&dir.join(SPEC_FILE), spec)?;
            let (rows, k) = read_journal(&results)?;
            keep = k;
            rows
        } else {
            if std::fs::metadata(&results).is_ok_and(|m| m.len() > 0) {
                return Err(Error::bad_file(
                    &results,
                    "already exists: add --resume (resume=True in Python) to continue \
                     that sweep, or choose another folder",
                ));
            }
            Vec::new()
        };
        // Rows of this sweep's cases, each (case, sharing round) once (the first wins).
        let wanted: std::collections::HashSet<CaseKey> =
            spec.cases().iter().map(SweepCase::key).collect();
        let mut seen = std::collections::HashSet::new();
        let done = done
            .into_iter()
            .filter(|r| wanted.contains(&r.key()) && seen.insert((r.key(), r.round)))
            .collect();
        Ok(SweepPlan {
            dir: dir.to_path_buf(),
            spec: spec.clone(),
            done,
            keep,
        })
    }

    /// The rows already done (of the spec's cases, each case's own run once, and each
    /// sharing round's improvement of a case once), in the journal's order.
    pub fn done(&self) -> &[SweepRow] {
        &self.done
    }

    /// Creates the folder if needed, takes its lock ([`LOCK_FILE`]: a second writer is an
    /// [`Error::BadFile`]), writes [`SPEC_FILE`] atomically, repairs a journal
    /// left by a killed run (a truncated last line dropped, a missing last newline added)
    /// and opens the journal for appending. The repair is said in
    /// [`SweepFolder::note`]. Failures are [`Error::Io`].
    pub fn start(self) -> Result<SweepFolder> {
        let io = |p: &Path, e: std::io::Error| Error::io(p, &e);
        std::fs::create_dir_all(&self.dir).map_err(|e| io(&self.dir, e))?;
        let lock = FolderLock::acquire(&self.dir)?;
        let results = self.dir.join(JOURNAL_FILE);
        let file = SweepFile {
            fbknee_version: env!("CARGO_PKG_VERSION"),
            spec: &self.spec,
            cases: self.spec.cases(),
        };
        let spec_path = self.dir.join(SPEC_FILE);
        let mut text = serde_json::to_vec_pretty(&file)
            .map_err(|e| Error::io(&spec_path, &std::io::Error::other(e)))?;
        text.push(b'\n');
        crate::model::write_atomic(&spec_path, &text)?;
        let mut note = None;
        if let Some(JournalRepair {
            keep,
            add_newline,
            len,
        }) = self.keep
        {
            use std::io::{Seek, SeekFrom, Write};
            let mut f = std::fs::OpenOptions::new()
                .write(true)
                .open(&results)
                .map_err(|e| io(&results, e))?;
            f.set_len(keep).map_err(|e| io(&results, e))?;
            if add_newline {
                f.seek(SeekFrom::End(0))
                    .and_then(|_| f.write_all(b"\n"))
                    .map_err(|e| io(&results, e))?;
            }
            f.sync_all().map_err(|e| io(&results, e))?;
            note = Some(format!(
                "{}: {}",
                results.display(),
                if add_newline {
                    "ended without a newline; added it".to_string()
                } else {
                    format!(
                        "dropped a truncated last line ({} bytes) left by an interrupted run",
                        len - keep
                    )
                }
            ));
        }
        let journal = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&results)
            .map_err(|e| io(&results, e))?;
        Ok(SweepFolder {
            dir: self.dir,
            done: self.done,
            note,
            journal: std::sync::Mutex::new(Journal {
                file: journal,
                error: None,
            }),
            _lock: lock,
        })
    }
}

impl SweepFolder {
    /// The rows already done when the sweep started (pass them to [`run_sweep`] as `done`):
    /// the cases' own runs and the sharing pass's improvements.
    pub fn done(&self) -> &[SweepRow] {
        &self.done
    }

    /// How many cases have their own run done already (the rows of `done` of round 0).
    pub fn done_cases(&self) -> usize {
        self.done.iter().filter(|r| r.round == 0).count()
    }

    /// What the start repaired in the journal, if anything (for the user).
    pub fn note(&self) -> Option<&str> {
        self.note.as_deref()
    }

    /// The journal's path.
    pub fn journal_path(&self) -> PathBuf {
        self.dir.join(JOURNAL_FILE)
    }

    /// Appends `row` to the journal as one line, flushed and fsync'd (from any thread, one
    /// line at a time). The first failure is kept for [`SweepFolder::finish`], and nothing
    /// is written after it.
    pub fn append(&self, row: &SweepRow) {
        use std::io::Write;
        let Ok(mut j) = self.journal.lock() else {
            return;
        };
        if j.error.is_some() {
            return;
        }
        let line = match serde_json::to_string(row) {
            Ok(mut s) => {
                s.push('\n');
                s
            }
            Err(e) => {
                j.error = Some(std::io::Error::other(e));
                return;
            }
        };
        let r = j
            .file
            .write_all(line.as_bytes())
            .and_then(|()| j.file.flush())
            .and_then(|()| j.file.sync_all());
        if let Err(e) = r {
            j.error = Some(e);
        }
    }

    /// Writes [`SUMMARY_FILE`] of `rows` atomically and returns its path; then reports
    /// the journal's first write failure, if any, as an [`Error::Io`] (the summary is
    /// written either way).
    pub fn finish(self, rows: &[SweepRow]) -> Result<PathBuf> {
        let csv = self.dir.join(SUMMARY_FILE);
        crate::model::write_atomic(&csv, summary_csv(rows).as_bytes())?;
        let journal = self.journal_path();
        let error = self
            .journal
            .into_inner()
            .map_err(|_| Error::bad_file(&journal, "the journal's lock was poisoned"))?
            .error;
        match error {
            Some(e) => Err(Error::io(&journal, &e)),
            None => Ok(csv),
        }
    }
}

/// Runs `spec` in the folder `dir` (the whole journal cycle, as both front ends do):
/// [`SweepPlan::prepare`], [`SweepPlan::start`], [`run_sweep_interruptible`] with the
/// journal's rows as done and every new row appended at once (then passed to `on_row`),
/// and [`SweepFolder::finish`]. Returns the rows of every case of `spec` and the start's
/// note.
pub fn run_sweep_in_folder(
    spec: &SweepSpec,
    jobs: usize,
    dir: &Path,
    resume: bool,
    on_row: impl Fn(&SweepRow) + Sync,
    interrupt: Option<&Interrupt>,
) -> Result<(Vec<SweepRow>, Option<String>)> {
    let folder = SweepPlan::prepare(dir, spec, resume)?.start()?;
    let rows = run_sweep_interruptible(
        spec,
        jobs,
        folder.done(),
        |r| {
            folder.append(r);
            on_row(r);
        },
        interrupt,
    )?;
    let note = folder.note().map(str::to_string);
    folder.finish(&rows)?;
    Ok((rows, note))
}

/// Reads a journal: every complete line is a row; a last line cut short by a killed run
/// is not (and the [`JournalRepair`] says how to repair the file, `None` when nothing is
/// due). A missing file is an empty sweep; a complete
/// line that is not a row is an [`Error::BadFile`] naming the line.
pub fn read_journal(path: &Path) -> Result<(Vec<SweepRow>, Option<JournalRepair>)> {
    if std::fs::symlink_metadata(path).is_err() {
        return Ok((Vec::new(), None));
    }
    let bytes = crate::model::read_input(path)?.into_bytes();
    let mut rows = Vec::new();
    let mut keep = 0; // bytes of the file to keep
    let mut add_newline = false;
    let mut pos = 0;
    let mut line_no = 0;
    while pos < bytes.len() {
        line_no += 1;
        let (line, next, terminated) = match bytes[pos..].iter().position(|&b| b == b'\n') {
            Some(i) => (&bytes[pos..pos + i], pos + i + 1, true),
            None => (&bytes[pos..], bytes.len(), false),
        };
        if line.iter().all(u8::is_ascii_whitespace) {
            if terminated {
                keep = next;
            }
        } else {
            match serde_json::from_slice::<SweepRow>(line) {
                Ok(r) => {
                    rows.push(r);
                    keep = next;
                    add_newline = !terminated;
                }
                Err(_) if !terminated => {}
                Err(e) => {
                    return Err(Error::BadFile {
                        path: format!("{}:{line_no}", path.display()),
                        message: format!("not a sweep result: {e}"),
                    })
                }
            }
        }
        pos = next;
    }
    let repair = (keep < bytes.len() || add_newline).then_some(JournalRepair {
        keep: keep as u64,
        add_newline,
        len: bytes.len() as u64,
    });
    Ok((rows, repair))
}

/// On resume, the folder's sweep must have been run with the same model (but for its
/// knee kind, which each of the sweep's knees overrides), settings, `starts_gait2` and
/// warm-start rule. A `sweep.json` that cannot be parsed, or is not a sweep's (as this
/// version reads it, fields added since taking their defaults), is an [`Error::BadFile`].
fn check_same_sweep(path: &Path, spec: &SweepSpec) -> Result<()> {
    use serde_json::Value;
    let text = crate::model::read_input(path)?;
    let old: Value = serde_json::from_str(&text)
        .map_err(|e| Error::bad_file(path, format!("not valid JSON: {e}")))?;
    if let Err(e) = crate::model::parse_json_value::<SweepSpec>(&old) {
        return Err(Error::bad_file(
            path,
            format!(
                "not the sweep.json of a sweep ({e}): nothing to resume; choose another \
                 folder"
            ),
        ));
    }
    let new = serde_json::to_value(spec).map_err(|e| Error::bad_file(path, e.to_string()))?;
    // `search` changes the rows of the series; the sharing pass only adds rows on top of
    // them, so `share_basins` and `share_rounds` may change on resume.
    for field in ["model", "settings", "starts_gait2", "warm_start", "search"] {
        let (mut a, mut b) = (with_defaults(field, &old[field]), new[field].clone());
        if field == "model" {
            for v in [&mut a, &mut b] {
                if let Some(k) = v.get_mut("knee").and_then(Value::as_object_mut) {
                    k.remove("kind");
                }
            }
        }
        if !same_json(&a, &b) {
            return Err(Error::bad_file(
                path,
                format!(
                    "the sweep in this folder was run with another `{field}`; resume it \
                     with the same flags and model, or choose another folder"
                ),
            ));
        }
    }
    Ok(())
}

/// A folder's `model` or `settings` read as this version reads them and written back: a
/// field added since with a serde default (`run.heel_strike`, `at_rest_first`,
/// `sqp.least_norm_multipliers`) takes the value that describes how the folder's sweep
/// ran, instead of making every older folder differ. Other fields (and JSON these types
/// do not read) are compared as they are.
fn with_defaults(field: &str, v: &serde_json::Value) -> serde_json::Value {
    fn round_trip<T: serde::de::DeserializeOwned + Serialize>(
        v: &serde_json::Value,
    ) -> Option<serde_json::Value> {
        serde_json::to_value(serde_json::from_value::<T>(v.clone()).ok()?).ok()
    }
    match field {
        "model" => round_trip::<Model>(v),
        "settings" => round_trip::<OptimizeSettings>(v),
        // folders written before the field ran without the search
        "search" if v.is_null() => Some(serde_json::Value::Bool(false)),
        _ => None,
    }
    .unwrap_or_else(|| v.clone())
}

/// JSON equality, numbers equal to 1e-12 relative (a float read back may differ in its
/// last bit).
fn same_json(a: &serde_json::Value, b: &serde_json::Value) -> bool {
    use serde_json::Value;
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => match (x.as_f64(), y.as_f64()) {
            (Some(x), Some(y)) => x == y || (x - y).abs() <= 1e-12 * x.abs().max(y.abs()),
            _ => x == y,
        },
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(a, b)| same_json(a, b))
        }
        (Value::Object(x), Value::Object(y)) => {
            x.len() == y.len()
                && x.iter()
                    .all(|(k, v)| y.get(k).is_some_and(|w| same_json(v, w)))
        }
        _ => a == b,
    }
}

/// A CSV field: quoted when it holds a comma, a quote or a line break.
fn csv_text(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// [`SUMMARY_FILE`]'s text: one line per case, full precision, empty fields for missing
/// numbers.
pub fn summary_csv(rows: &[SweepRow]) -> String {
    let num = |x: f64| {
        if x.is_finite() {
            format!("{x}")
        } else {
            String::new()
        }
    };
    let mut s = String::from(
        "gait,knee,speed_kmh,status,success,feasible,criterion,criterion_ds,criterion_ss,\
         step_length,duration,duration_ds,max_violation,iterations,warm,elapsed_s,origin,round,\
         physical,max_violation_fine\n",
    );
    for r in rows {
        let fields = [
            r.gait.number().to_string(),
            r.knee.to_string(),
            num(r.speed_kmh),
            r.status.to_string(),
            r.success.to_string(),
            r.feasible.to_string(),
            num(r.criterion),
            num(r.criterion_ds),
            num(r.criterion_ss),
            num(r.step_length),
            num(r.duration),
            num(r.duration_ds),
            num(r.max_violation),
            r.iterations.to_string(),
            r.warm.to_string(),
            num(r.elapsed_s),
            csv_text(&r.origin),
            r.round.to_string(),
            r.physical.to_string(),
            num(r.max_violation_fine.unwrap_or(f64::NAN)),
        ];
        s.push_str(&fields.join(","));
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_comparison_forgives_the_last_bit_only() {
        let a = serde_json::json!({"x": [1.0, 2.0], "y": "s"});
        let b = serde_json::json!({"x": [1.0, 2.0000000000000004], "y": "s"});
        let c = serde_json::json!({"x": [1.0, 2.001], "y": "s"});
        assert!(same_json(&a, &b));
        assert!(!same_json(&a, &c));
    }

    #[test]
    fn a_journal_cut_short_is_read_up_to_its_last_complete_row() {
        let dir = std::env::temp_dir().join(format!("fbknee-journal-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(JOURNAL_FILE);
        std::fs::write(&path, "\n{\"gait\": 1, \"kn").unwrap();
        let (rows, repair) = read_journal(&path).unwrap();
        assert!(rows.is_empty());
        let cut = JournalRepair {
            keep: 1,
            add_newline: false,
            len: 16,
        };
        assert_eq!(repair, Some(cut));
        std::fs::write(&path, "{}\n").unwrap();
        assert!(matches!(read_journal(&path), Err(Error::BadFile { .. })));
        std::fs::remove_dir_all(&dir).ok();
    }
}
