//! Gait optimisation (SPEC §10): our SQP ([`crate::optim`]) on the [`GaitProblem`], from
//! the built-in start or a given one, with deterministic multistart; the best feasible run
//! is kept (or, if none is feasible, the least violating one), and a failed run still
//! returns its best point, status and worst constraints. A run that did not converge has
//! its nearly feasible last iterate projected onto the constraints first (its best point
//! may be that projection), and the SQP restarted from the projection (kept if it
//! converges no worse or finds a lower feasible point). Gait 2 on SPEC's heel-strike rows
//! is optimised with the heel landing at rest first and judged on SPEC's rows
//! ([`OptimizeSettings::at_rest_first`]).

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::problem::{DerivativeMethod, GaitProblem};
use super::{initial::initial_guess, Gait, GaitEvaluation, GaitKind, GaitRecord};
use crate::interrupt::Interrupt;
use crate::model::HeelStrike;
use nalgebra::DMatrix;

use crate::error::{Error, Result};
use crate::optim::{
    BestPoint, Derivatives, EvalError, IterationRecord, Nlp, ResidualsResult, Solver, SqpSettings,
    SqpSolution, Status, Values,
};

/// Settings of [`optimize`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OptimizeSettings {
    /// Number of starts: the first is the given (or built-in) start, the others its
    /// deterministic perturbations; they run in parallel (in sequence with `sqp.verbose`)
    /// and the result does not depend on the thread count. Default 1.
    pub starts: usize,
    /// Relative size of the perturbations (in scaled chart units). Default 0.1.
    pub perturbation: f64,
    /// Feasibility tolerance on the constraints. Default 1e-6.
    pub feasibility_tolerance: f64,
    /// The SQP's settings (default: 300 iterations, constraint screening at 0.5).
    pub sqp: SqpSettings,
    /// Constraint screening for gait 1, replacing `sqp.screening` there (`None`: use
    /// `sqp.screening`). Default 0.05: on gait 1 a QP with the nearly active rows only
    /// reaches the same optimum 1.5-2.5x faster (benches/peers/RESULTS.md); gait 2 keeps
    /// the wider 0.5, with which its multistart finds better optima.
    #[serde(default = "default_screening_gait1")]
    pub screening_gait1: Option<f64>,
    /// Gait 2 with SPEC's heel-strike rows (`run.heel_strike = "impact"`): optimise first
    /// with the heel landing at rest (`"at_rest"`, whose four rows describe `v = 0` without
    /// the degeneracy of SPEC's seven; docs/MODEL.md), then judge that optimum on SPEC's
    /// rows. It is kept when it satisfies them and their cone of admissible landing
    /// velocities there is `{0}` ([`super::HeelStrikeCone::only_at_rest`]): near such a
    /// point both sets of rows admit the same gaits, so a local optimum of one is a local
    /// optimum of the other. Otherwise the SQP continues on SPEC's rows from it (one
    /// start). See [`OptimizeResult::at_rest_first`]. No effect on gait 1 or with
    /// `"at_rest"`. Default true: on the 16 gait-2 rows of docs/MODEL.md every optimum was
    /// kept, and with four starts each row's C_W is lower than the SQP's on SPEC's rows
    /// alone (geometric mean 213.5 instead of 226.0). Settings files without the field
    /// (written before it existed, when the SQP ran on SPEC's rows only) read as false.
    #[serde(default)]
    pub at_rest_first: bool,
    /// How the SQP's derivatives are computed: exactly, by forward-mode automatic
    /// differentiation through the kernel (default), or by central finite differences
    /// (`fd`, for comparison). Settings files without the field (written when every run
    /// used finite differences) read as `fd`.
    #[serde(default = "fd_derivatives")]
    pub derivatives: DerivativeMethod,
    /// Feasible between the samples too: where the optimum violates a row on the grid
    /// [`super::physics::CHECK_FACTOR`] times finer (the record's `max_violation_fine`),
    /// those points are added as rows ([`Gait::with_points_between`]) and the SQP
    /// re-solved from the optimum, until the finer grid holds to the feasibility tolerance
    /// (at most [`REFINE_ROUNDS`] rounds; a round's optimum is kept only if its SQP
    /// converged and the finer grid holds there; [`OptimizeResult::refinement`] reports
    /// them).
    /// Default true; settings files without the field (written before it existed) read
    /// as false.
    #[serde(default)]
    pub refine: bool,
}

/// Most rounds of [`OptimizeSettings::refine`].
pub const REFINE_ROUNDS: usize = 6;

/// What the refinement between the samples did ([`OptimizeSettings::refine`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Refinement {
    /// Rounds run (each: points added, the SQP re-solved).
    pub rounds: usize,
    /// Points between the samples added, single and double support.
    pub points_added: [usize; 2],
    /// Rows those points added to the NLP.
    pub rows_added: usize,
    /// SQP iterations of the rounds' re-solves (the result's `iterations` are the original
    /// run's; its `evaluations` and `derivative_evaluations` include the rounds').
    pub iterations: usize,
    /// `C_W` and the finer grid's largest violation before.
    pub criterion_before: f64,
    /// The finer grid's largest violation before.
    pub max_violation_fine_before: f64,
    /// `C_W` after (the returned point's).
    pub criterion_after: f64,
    /// The finer grid's largest violation after.
    pub max_violation_fine_after: f64,
    /// The finer grid holds to the feasibility tolerance at the returned point.
    pub holds: bool,
    /// The points (fractions of each phase) that were added: single support, then double.
    pub points_ss: Vec<f64>,
    /// Double support's points.
    pub points_ds: Vec<f64>,
}

fn fd_derivatives() -> DerivativeMethod {
    DerivativeMethod::Fd
}

/// How [`OptimizeSettings::at_rest_first`] ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AtRestFirst {
    /// The at-rest optimum was kept: it satisfies SPEC's heel-strike rows, which admit only
    /// a landing at rest there.
    Certified,
    /// It was not (it violates SPEC's rows, or their cone admits a moving landing): the
    /// result is the SQP's continuation on SPEC's rows from it.
    Continued,
}

impl AtRestFirst {
    /// `certified` or `continued`.
    pub fn name(self) -> &'static str {
        match self {
            AtRestFirst::Certified => "certified",
            AtRestFirst::Continued => "continued",
        }
    }
}

fn default_screening_gait1() -> Option<f64> {
    Some(0.05)
}

impl OptimizeSettings {
    /// The same constraint screening for both gaits: threshold `t` (`+inf`: every row
    /// enters every QP). Refuses a threshold that is NaN or not positive.
    pub fn with_screening(mut self, t: f64) -> Result<Self> {
        if t.is_nan() || t <= 0.0 {
            return Err(Error::invalid(
                "screening",
                t,
                "must be > 0 (inf: every constraint in every QP)",
            ));
        }
        self.sqp.screening = if t.is_finite() { Some(t) } else { None };
        self.screening_gait1 = None;
        Ok(self)
    }
}

impl Default for OptimizeSettings {
    fn default() -> Self {
        OptimizeSettings {
            starts: 1,
            perturbation: 0.1,
            feasibility_tolerance: super::FEASIBILITY_TOLERANCE,
            sqp: SqpSettings {
                max_iterations: 300,
                screening: Some(0.5),
                ..SqpSettings::default()
            },
            screening_gait1: default_screening_gait1(),
            at_rest_first: true,
            derivatives: DerivativeMethod::Exact,
            refine: true,
        }
    }
}

/// One start of a multistart run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StartSummary {
    /// Start index.
    pub start: usize,
    /// SQP status.
    pub status: Status,
    /// `C_W` at the returned point.
    pub criterion: f64,
    /// Largest constraint value there.
    pub max_violation: f64,
    /// SQP iterations.
    pub iterations: usize,
    /// Whether its returned point proved its physics ([`super::physics`]); checked only
    /// where it could have been kept (feasible and better than the starts before it),
    /// `None` elsewhere.
    #[serde(default)]
    pub physical: Option<bool>,
}

/// The outcome of [`optimize`].
#[derive(Debug, Clone, Serialize)]
pub struct OptimizeResult {
    /// Status of the kept run.
    pub status: Status,
    /// Converged and every constraint within tolerance.
    pub success: bool,
    /// Every constraint within tolerance, and the record proves its physics (`physical`):
    /// an unphysical point is never a feasible answer.
    pub feasible: bool,
    /// The record's continuity at every phase boundary and energy balance hold
    /// ([`GaitRecord::is_physical`]).
    pub physical: bool,
    /// `C_W` of the kept point.
    pub criterion: f64,
    /// Public parameters of the kept point.
    pub params: Vec<f64>,
    /// Whether `params` evaluate to this gait. False when a knee flexion at the step's
    /// end lies just beyond the flexion of maximum reach (crossed: 0.32°-0.64°): the
    /// public parameters mean the smaller non-negative flexion of the same leg length
    /// (SPEC §9), so only `chart` describes the gait; `fbknee evaluate --params` and
    /// `optimize --start` read the chart of a result file.
    pub params_reproduce: bool,
    /// Chart values of the kept point.
    pub chart: Vec<f64>,
    /// Chart variable names.
    pub chart_names: Vec<String>,
    /// Full evaluation record of the kept point.
    pub record: GaitRecord,
    /// The kept run's iteration log.
    pub log: Vec<IterationRecord>,
    /// Index of the kept start.
    pub kept_start: usize,
    /// SQP iterations of the kept start (with a restart, see `restart_iteration`, those of
    /// both runs and one for the projection).
    pub iterations: usize,
    /// `Some(k)`: the kept run used up its iterations (or stalled), its nearly feasible
    /// last iterate was projected onto the constraints and the SQP restarted there; the
    /// log's records from iteration `k` on are the restart's (the first is the projected
    /// point). `None`: no restart was kept.
    pub restart_iteration: Option<usize>,
    /// One line per start.
    pub starts: Vec<StartSummary>,
    /// Gait evaluations over all starts (line searches; finite differences not counted).
    pub evaluations: usize,
    /// Derivative passes over all starts (each is the objective's gradient and the
    /// constraints' Jacobian at one point: one pass of the kernel on dual numbers with exact
    /// derivatives, `2 n` gait evaluations with central differences; `n` the parameter
    /// count).
    pub derivative_evaluations: usize,
    /// Where the SQP runs' time went, summed over every start (and projection, restart and
    /// at-rest run): derivatives, evaluations, QPs and the rest. With starts in parallel the
    /// sum can exceed `elapsed_s`. Result files without it read as zeros.
    #[serde(default)]
    pub time: crate::optim::TimeSplit,
    /// Wall time (s).
    pub elapsed_s: f64,
    /// With [`OptimizeSettings::at_rest_first`] on gait 2's SPEC rows: whether the at-rest
    /// optimum was kept. `Certified`: `record`, `criterion`, `feasible` and `success` are
    /// judged on SPEC's rows at it, while `log`, `starts`, `status` and the counts are the
    /// at-rest runs'. `Continued`: everything is the continuation's, `evaluations`,
    /// `derivative_evaluations` and `elapsed_s` include the at-rest runs. None otherwise.
    pub at_rest_first: Option<AtRestFirst>,
    /// What the refinement between the samples did ([`OptimizeSettings::refine`]); `None`
    /// when it was off, or had nothing to do (the finer grid already held).
    #[serde(default)]
    pub refinement: Option<Refinement>,
}

fn xorshift(state: &mut u64) -> f64 {
    *state ^= *state >> 12;
    *state ^= *state << 25;
    *state ^= *state >> 27;
    let x = state.wrapping_mul(0x2545_F491_4F6C_DD1D);
    (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
}

/// Largest violation of a non-converged run's last iterate that is still projected.
const PROJECT_MAX_VIOLATION: f64 = 1e-2;
/// Iteration limit of that projection.
const PROJECT_ITERATIONS: usize = 50;

/// The nearest feasible point to `y0` (scaled chart variables): `min |y - y0|^2` under
/// the gait's constraints and bounds. Its residuals are `y - y0`, so the structured
/// Hessian model starts from the objective's exact Hessian `2 I`.
struct Projection<'a> {
    prob: &'a GaitProblem,
    y0: Vec<f64>,
}

impl Nlp for Projection<'_> {
    fn n(&self) -> usize {
        self.prob.n()
    }

    fn n_eq(&self) -> usize {
        0
    }

    fn n_ineq(&self) -> usize {
        self.prob.n_ineq()
    }

    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.prob.bounds()
    }

    fn evaluate(&self, y: &[f64], out: &mut Values) -> std::result::Result<(), EvalError> {
        self.prob.evaluate(y, out)?;
        out.f = y.iter().zip(&self.y0).map(|(a, b)| (a - b) * (a - b)).sum();
        Ok(())
    }

    fn derivatives(&self, y: &[f64], out: &mut Derivatives) -> std::result::Result<(), EvalError> {
        self.prob.derivatives(y, out)?;
        for (j, g) in out.grad.iter_mut().enumerate() {
            *g = 2.0 * (y[j] - self.y0[j]);
        }
        Ok(())
    }

    fn residuals(&self, y: &[f64]) -> Option<ResidualsResult> {
        let r = y.iter().zip(&self.y0).map(|(a, b)| a - b).collect();
        Some(Ok((r, DMatrix::identity(y.len(), y.len()))))
    }

    fn interrupted(&self) -> bool {
        self.prob.interrupted()
    }
}

/// A run that did not converge often ends with its iterates hovering just outside the
/// feasible set at a C_W far below that of the best feasible point it met (gait 2
/// revolute at 2.2 km/h: last iterate 160.9 at a violation of 6e-6, best feasible point
/// 349.7). If the last iterate is within [`PROJECT_MAX_VIOLATION`] and below the best
/// feasible objective, project it onto the feasible set ([`Projection`]); a feasible
/// projection with a lower C_W becomes the run's best feasible point (its status stays
/// what the SQP said). The projection's evaluations, derivative passes and QP solves are
/// added to the run's.
fn project_last_iterate(p: &GaitProblem, sol: &mut SqpSolution, sqp: &SqpSettings) -> bool {
    let best_f = sol.best_feasible.as_ref().map_or(f64::INFINITY, |b| b.f);
    let worth_it = !matches!(sol.status, Status::Converged | Status::Interrupted)
        && sol.max_violation > sqp.tol_feasibility
        && sol.max_violation <= PROJECT_MAX_VIOLATION
        && sol.f < best_f;
    if !worth_it {
        return false;
    }
    let nlp = Projection {
        prob: p,
        y0: sol.x.clone(),
    };
    let settings = SqpSettings {
        max_iterations: PROJECT_ITERATIONS,
        verbose: false,
        ..sqp.clone()
    };
    let Ok(proj) = Solver::solve(&nlp, &sol.x, &settings) else {
        return false;
    };
    sol.evaluations += proj.evaluations;
    sol.derivative_evaluations += proj.derivative_evaluations;
    sol.qp_solves += proj.qp_solves;
    sol.time = sol.time.plus(&proj.time);
    let Some(point) = proj.best_feasible else {
        return false;
    };
    // C_W there (the projection's own values hold the distance instead)
    sol.evaluations += 1;
    let mut v = Values::new(0, p.n_ineq());
    // (evaluate fails on a non-finite value, so `v.f` compares)
    if p.evaluate(&point.x, &mut v).is_err() || v.f >= best_f {
        return false;
    }
    sol.best_feasible = Some(BestPoint {
        x: point.x,
        f: v.f,
        max_violation: v.max_violation(),
        iteration: sol.iterations,
    });
    true
}

/// Iteration limit of the SQP restarted from a projected point ([`polish`]), and no more
/// than the run's own `max_iterations`.
const POLISH_ITERATIONS: usize = 100;

/// Restarts the SQP from the projected point of a run that did not converge (mostly: that
/// used up its iterations; a fresh Hessian model there often converges within a few
/// iterations, where the old one crawled). The restart is kept if the point it returns
/// is feasible and either below the projection's C_W or converged no worse than it (to a
/// relative 1e-6): the run then continues in the restart (its status, multipliers and
/// last iterate), its log goes on with the restart's records (the first is the projected
/// point, numbered one after the main run's iteration count; their `elapsed_s` counts
/// from the main run's start), and the counts add up, so the run's iterations may exceed
/// `max_iterations` by up to `min(POLISH_ITERATIONS, max_iterations) + 1`. A restart not
/// kept still adds its evaluations. Returns the projected point's iteration number in the
/// log if the restart is kept.
fn polish(
    p: &GaitProblem,
    sol: &mut SqpSolution,
    sqp: &SqpSettings,
    offset_s: f64,
) -> Option<usize> {
    let start = sol.best_feasible.clone()?;
    let settings = SqpSettings {
        max_iterations: POLISH_ITERATIONS.min(sqp.max_iterations),
        ..sqp.clone()
    };
    let mut re = Solver::solve(p, &start.x, &settings).ok()?;
    sol.evaluations += re.evaluations;
    sol.derivative_evaluations += re.derivative_evaluations;
    sol.qp_solves += re.qp_solves;
    sol.time = sol.time.plus(&re.time);
    // judged at the point the restart returns (its last iterate if it converged)
    let (_, f, viol) = returned_point(&re);
    let keep = viol <= sqp.tol_feasibility
        && (f < start.f || (re.status == Status::Converged && f <= start.f + 1e-6 * start.f.abs()));
    if !keep {
        return None;
    }
    let base = sol.iterations + 1;
    for rec in &mut re.log {
        rec.iteration += base;
        rec.elapsed_s += offset_s;
    }
    for b in [&mut re.best_feasible, &mut re.least_violation]
        .into_iter()
        .flatten()
    {
        b.iteration += base;
    }
    // (`re.best_feasible` is at or below the projected point: it is the restart's first
    // iterate, feasible)
    if let (Some(a), Some(b)) = (&sol.least_violation, &re.least_violation) {
        if a.max_violation < b.max_violation {
            re.least_violation = Some(a.clone());
        }
    }
    let mut log = std::mem::take(&mut sol.log);
    log.append(&mut re.log);
    re.log = log;
    re.iterations += base;
    re.evaluations = sol.evaluations;
    re.derivative_evaluations = sol.derivative_evaluations;
    re.qp_solves = sol.qp_solves;
    re.time = sol.time;
    *sol = re;
    Some(base)
}

/// The point a run returns, with its objective and largest violation: the last iterate
/// if it converged, else the best one it saw (the best feasible, or the least violating).
fn returned_point(sol: &SqpSolution) -> (&[f64], f64, f64) {
    match sol.best() {
        Some(b) if sol.status != Status::Converged => (&b.x, b.f, b.max_violation),
        _ => (&sol.x, sol.f, sol.max_violation),
    }
}

/// Optimises a gait from `start` (public parameters; the built-in start if `None`).
pub fn optimize(
    gait: &Gait,
    start: Option<&[f64]>,
    settings: &OptimizeSettings,
) -> Result<OptimizeResult> {
    optimize_interruptible(gait, start, settings, None)
}

/// [`optimize`] that stops within one SQP iteration of every start once `interrupt` is
/// requested: the result then has status [`Status::Interrupted`] and the best point met
/// (no projection, restart or at-rest continuation is started after the request).
pub fn optimize_interruptible(
    gait: &Gait,
    start: Option<&[f64]>,
    settings: &OptimizeSettings,
    interrupt: Option<&Interrupt>,
) -> Result<OptimizeResult> {
    let sqp = sqp_settings(gait, settings)?;
    let t0 = std::time::Instant::now();
    let prob = GaitProblem::new(gait.clone())?
        .with_interrupt(interrupt.cloned())
        .with_derivatives(settings.derivatives);
    let p0 = match start {
        Some(p) => p.to_vec(),
        None => initial_guess(gait)?,
    };
    let z0 = prob.chart_from_params(&p0)?;
    let r = run_gait(gait, prob, &z0, &sqp, settings, t0)?;
    refine_between_samples(gait, r, settings, interrupt)
}

/// Optimises a gait from a start in the joint-space chart (an
/// [`OptimizeResult::chart`], which public parameters cannot always carry: SPEC §9,
/// docs/MODEL.md).
pub fn optimize_chart(
    gait: &Gait,
    start_chart: &[f64],
    settings: &OptimizeSettings,
) -> Result<OptimizeResult> {
    optimize_chart_interruptible(gait, start_chart, settings, None)
}

/// [`optimize_chart`] with an interruption flag, as [`optimize_interruptible`].
pub fn optimize_chart_interruptible(
    gait: &Gait,
    start_chart: &[f64],
    settings: &OptimizeSettings,
    interrupt: Option<&Interrupt>,
) -> Result<OptimizeResult> {
    let sqp = sqp_settings(gait, settings)?;
    let t0 = std::time::Instant::now();
    let prob = GaitProblem::new(gait.clone())?
        .with_interrupt(interrupt.cloned())
        .with_derivatives(settings.derivatives);
    let r = run_gait(gait, prob, start_chart, &sqp, settings, t0)?;
    refine_between_samples(gait, r, settings, interrupt)
}

/// The points between the samples where the finer grid's rows at `chart` exceed `tol`, as
/// fractions of their phase: `(single support, double support)`.
fn violated_between(gait: &Gait, chart: &[f64], tol: f64) -> Result<(Vec<f64>, Vec<f64>)> {
    let fine = GaitProblem::new(gait.refined(super::physics::CHECK_FACTOR)?)?;
    let rec = fine
        .evaluate_chart(chart, true)?
        .record
        .ok_or_else(|| Error::invalid("record", 0.0, "missing"))?;
    let (mut ss, mut ds) = (Vec::new(), Vec::new());
    let t_ds = rec.duration_ds;
    for (info, &v) in rec.constraint_info.iter().zip(&rec.constraints) {
        if v <= tol {
            continue;
        }
        let u = match info.phase {
            "ss" if rec.duration_ss > 0.0 => (info.time - t_ds) / rec.duration_ss,
            "ds" if t_ds > 0.0 => info.time / t_ds,
            _ => continue,
        };
        // only points between the samples: the samples' own rows are the NLP's already
        let (list, n) = if info.phase == "ss" {
            (&mut ss, gait.settings().samples_ss)
        } else {
            (&mut ds, gait.settings().samples_ds)
        };
        let k = u * n as f64;
        if u > 0.0 && u < 1.0 && (k - k.round()).abs() > 1e-9 {
            list.push(u);
        }
    }
    Ok((ss, ds))
}

/// [`OptimizeSettings::refine`]: `r` re-solved with the rows of the points between the
/// samples where it violates the finer grid, until that grid holds (or the rounds run
/// out, or a re-solve does not converge feasible: `r` then stands). The returned result's
/// record is the plain
/// gait's (its rows at the samples; the added points only constrained the re-solve), so
/// it reads and re-evaluates as any other result; `refinement` says what was done.
pub(crate) fn refine_between_samples(
    gait: &Gait,
    r: OptimizeResult,
    settings: &OptimizeSettings,
    interrupt: Option<&Interrupt>,
) -> Result<OptimizeResult> {
    let tol = settings.feasibility_tolerance;
    if !settings.refine
        || r.status == Status::Interrupted
        || !r.feasible
        || r.record.max_violation_fine <= tol
        || interrupt.is_some_and(|i| i.is_requested())
    {
        return Ok(r);
    }
    let t0 = std::time::Instant::now();
    let plain = GaitProblem::new(gait.clone())?.with_derivatives(settings.derivatives);
    let one = OptimizeSettings {
        starts: 1,
        refine: false,
        ..settings.clone()
    };
    let sqp = sqp_settings(gait, &one)?;
    let mut info = Refinement {
        rounds: 0,
        points_added: [0, 0],
        rows_added: 0,
        iterations: 0,
        criterion_before: r.criterion,
        max_violation_fine_before: r.record.max_violation_fine,
        criterion_after: r.criterion,
        max_violation_fine_after: r.record.max_violation_fine,
        holds: false,
        points_ss: Vec::new(),
        points_ds: Vec::new(),
    };
    let (mut evaluations, mut derivative_evaluations) = (0, 0);
    let (elapsed0, ev0, dev0) = (r.elapsed_s, r.evaluations, r.derivative_evaluations);
    let mut best = r;
    let rows0 = best.record.constraints.len();
    let (mut pts_ss, mut pts_ds) = (Vec::<f64>::new(), Vec::<f64>::new());
    // Each round adds the points the latest re-solve violates (the points accumulate) and
    // re-solves from it. A round's optimum replaces the original only where its SQP
    // converged, it is feasible and physical at the samples (the plain gait's rows) and the
    // finer grid holds there; a round that does not converge ends the refinement (the
    // original stands, `holds` false). A converged round that still misses goes on to the
    // next round from its point.
    let mut cur_chart = best.chart.clone();
    let iterations0 = best.iterations;
    let mut cur_iterations = best.iterations;
    let mut cur_time = best.time;
    for _ in 0..REFINE_ROUNDS {
        let Ok((ss, ds)) = violated_between(gait, &cur_chart, tol) else {
            break;
        };
        if ss.is_empty() && ds.is_empty() {
            break;
        }
        pts_ss.extend(ss);
        pts_ds.extend(ds);
        let g = gait.clone().with_points_between(&pts_ss, &pts_ds)?;
        let prob = GaitProblem::new(g.clone())?
            .with_interrupt(interrupt.cloned())
            .with_derivatives(settings.derivatives);
        info.rounds += 1;
        let Ok(next) = run_gait(&g, prob, &cur_chart, &sqp, &one, t0) else {
            break;
        };
        evaluations += next.evaluations;
        derivative_evaluations += next.derivative_evaluations;
        cur_iterations += next.iterations;
        cur_time = cur_time.plus(&next.time);
        info.rows_added = next.record.constraints.len().saturating_sub(rows0);
        // judged on the plain gait: its rows at the samples, its finer grid, its physics
        let Ok(e) = plain.evaluate_chart(&next.chart, true) else {
            break;
        };
        let Some(record) = e.record else {
            break;
        };
        let physical = record.is_physical();
        let feasible = record.max_violation <= tol && e.criterion.is_finite() && physical;
        if !feasible || next.status != Status::Converged {
            break;
        }
        cur_chart = next.chart.clone();
        // the multistart's account (starts, kept start, log) stays the original run's;
        // the point, its status and record are the re-solve's
        let candidate = OptimizeResult {
            status: next.status,
            success: next.status == Status::Converged,
            feasible,
            physical,
            criterion: e.criterion,
            params: e.params,
            params_reproduce: next.params_reproduce,
            chart: next.chart,
            record,
            time: cur_time,
            ..best.clone()
        };
        if candidate.record.max_violation_fine <= tol {
            best = candidate;
            break;
        }
        if interrupt.is_some_and(|i| i.is_requested()) {
            break;
        }
    }
    pts_ss.sort_by(f64::total_cmp);
    pts_ss.dedup();
    pts_ds.sort_by(f64::total_cmp);
    pts_ds.dedup();
    info.points_added = [pts_ss.len(), pts_ds.len()];
    info.points_ss = pts_ss;
    info.points_ds = pts_ds;
    info.criterion_after = best.criterion;
    info.max_violation_fine_after = best.record.max_violation_fine;
    info.holds = best.record.max_violation_fine <= tol;
    // the rounds' own account: their SQP iterations, kept or not (as their evaluations)
    info.iterations = cur_iterations - iterations0;
    best.iterations = iterations0;
    best.evaluations = ev0 + evaluations;
    best.derivative_evaluations = dev0 + derivative_evaluations;
    best.elapsed_s = elapsed0 + t0.elapsed().as_secs_f64();
    best.refinement = Some(info);
    Ok(best)
}

/// The SQP settings for `gait` (gait-1 screening applied), validated with the start count.
fn sqp_settings(gait: &Gait, settings: &OptimizeSettings) -> Result<SqpSettings> {
    if settings.starts == 0 {
        return Err(Error::invalid("starts", 0.0, "at least one start"));
    }
    let mut sqp = settings.sqp.clone();
    if gait.kind() == GaitKind::One {
        if let Some(t) = settings.screening_gait1 {
            sqp.screening = Some(t);
        }
    }
    sqp.validate()
        .map_err(|e| Error::invalid("sqp", f64::NAN, e.to_string()))?;
    Ok(sqp)
}

/// One start's outcome: its solution and where a kept restart begins in its log.
type StartRun = (SqpSolution, Option<usize>);

/// The multistart from `start_chart` on `prob` (the problem of start 0), timed from `t0`.
fn run_starts(
    gait: &Gait,
    prob: GaitProblem,
    start_chart: &[f64],
    sqp: &SqpSettings,
    settings: &OptimizeSettings,
    t0: std::time::Instant,
) -> Result<OptimizeResult> {
    if start_chart.len() != gait.n_params() || start_chart.iter().any(|v| !v.is_finite()) {
        return Err(Error::invalid(
            "start chart",
            f64::NAN,
            format!("needs {} finite values", gait.n_params()),
        ));
    }
    let y0 = prob.to_scaled(start_chart);
    let (lo, hi) = prob.bounds();
    let mut kept_start = 0;
    let mut starts = Vec::new();
    let mut evaluations = 0;
    let mut derivative_evaluations = 0;
    let mut time = crate::optim::TimeSplit::default();
    // One start: its own problem (each has its own residual cache), the same arithmetic
    // whichever thread runs it, so the outcome does not depend on the thread count.
    let run_start = |k: usize| -> Result<StartRun> {
        let mut y = y0.clone();
        if k > 0 {
            let mut state =
                0x9E37_79B9_7F4A_7C15u64 ^ (k as u64).wrapping_mul(0xD1B5_4A32_D192_ED03);
            for (j, v) in y.iter_mut().enumerate() {
                *v = (*v + settings.perturbation * xorshift(&mut state)).clamp(lo[j], hi[j]);
            }
            if gait.kind() == GaitKind::Two {
                // Spread the double-support durations: the good basin is short (SPEC §9).
                let t_ds = [0.02, 0.04, 0.08, 0.12][k % 4];
                y[9] = t_ds / 0.05;
            }
        }
        let own;
        let p = if k == 0 {
            &prob
        } else {
            // a copy with a fresh residual cache (rebuilding it would evaluate the
            // built-in start again)
            own = prob.clone();
            &own
        };
        let t = std::time::Instant::now();
        let mut sol = Solver::solve(p, &y, sqp)
            .map_err(|e| Error::invalid("sqp", f64::NAN, e.to_string()))?;
        let restart = if project_last_iterate(p, &mut sol, sqp) {
            polish(p, &mut sol, sqp, t.elapsed().as_secs_f64())
        } else {
            None
        };
        Ok((sol, restart))
    };
    // Starts run in parallel (a verbose log stays readable only in sequence); they are
    // compared in index order below.
    let solutions: Vec<Result<StartRun>> = if sqp.verbose || settings.starts == 1 {
        (0..settings.starts).map(run_start).collect()
    } else {
        (0..settings.starts)
            .into_par_iter()
            .map(run_start)
            .collect()
    };
    // Starts are compared, summarised and judged feasible at the point each returns; a
    // feasible point that would be kept must also prove its physics (continuity at every
    // phase boundary, the step's energy balance: `super::physics`), or it counts as
    // infeasible.
    let mut best: Option<(f64, f64, bool, StartRun, Option<GaitEvaluation>)> = None;
    for (k, run) in solutions.into_iter().enumerate() {
        let run = run?;
        let sol = &run.0;
        evaluations += sol.evaluations;
        derivative_evaluations += sol.derivative_evaluations;
        time = time.plus(&sol.time);
        let (y, f, viol) = returned_point(sol);
        let mut feasible = viol <= settings.feasibility_tolerance && f.is_finite();
        let beats = |feasible: bool, best: &Option<(f64, f64, bool, StartRun, _)>| match best {
            None => true,
            Some((bf, bviol, bfeas, _, _)) => match (feasible, *bfeas) {
                (true, false) => true,
                (false, true) => false,
                (true, true) => f < *bf,
                (false, false) => viol < *bviol,
            },
        };
        let mut physical = None;
        let mut eval = None;
        if feasible && beats(true, &best) {
            let e = prob.evaluate_chart(&prob.from_scaled(y), true).ok();
            let ok = e
                .as_ref()
                .and_then(|e| e.record.as_ref())
                .is_some_and(GaitRecord::is_physical);
            physical = Some(ok);
            feasible = ok;
            eval = e.filter(|_| ok);
        }
        starts.push(StartSummary {
            start: k,
            status: sol.status,
            criterion: f * prob.criterion_scale(),
            max_violation: viol,
            iterations: sol.iterations,
            physical,
        });
        if beats(feasible, &best) {
            kept_start = k;
            best = Some((f, viol, feasible, run, eval));
        }
    }
    let (_, _, feasible, (sol, restart_iteration), kept_eval) =
        best.ok_or_else(|| Error::invalid("starts", 0.0, "no start ran"))?;
    let chart = prob.from_scaled(returned_point(&sol).0);
    let eval = match kept_eval {
        Some(e) => e,
        None => prob.evaluate_chart(&chart, true)?,
    };
    let record = eval
        .record
        .ok_or_else(|| Error::invalid("record", 0.0, "missing"))?;
    let physical = record.is_physical();
    let feasible = feasible && physical;
    // Public parameters mean the smaller non-negative knee flexion (SPEC §9): a knee just
    // beyond the flexion of maximum reach is read back on the other side.
    let params_reproduce = gait.evaluate(&eval.params, false).is_ok_and(|e| {
        (e.criterion - eval.criterion).abs() <= 1e-6 * eval.criterion.abs().max(1e-12)
    });
    Ok(OptimizeResult {
        status: sol.status,
        success: feasible && sol.status == Status::Converged,
        feasible,
        physical,
        criterion: eval.criterion,
        params: eval.params,
        params_reproduce,
        chart,
        chart_names: prob.chart_names().iter().map(|s| s.to_string()).collect(),
        record,
        iterations: sol.iterations,
        restart_iteration,
        kept_start,
        log: sol.log,
        starts,
        evaluations,
        derivative_evaluations,
        time,
        elapsed_s: t0.elapsed().as_secs_f64(),
        at_rest_first: None,
        refinement: None,
    })
}

/// The multistart on `gait` (its problem `prob`) from `start_chart`, first with the heel
/// landing at rest if [`OptimizeSettings::at_rest_first`] applies.
fn run_gait(
    gait: &Gait,
    prob: GaitProblem,
    start_chart: &[f64],
    sqp: &SqpSettings,
    settings: &OptimizeSettings,
    t0: std::time::Instant,
) -> Result<OptimizeResult> {
    let spec_rows =
        gait.kind() == GaitKind::Two && gait.biped().model().run.heel_strike == HeelStrike::Impact;
    if !(settings.at_rest_first && spec_rows) {
        return run_starts(gait, prob, start_chart, sqp, settings, t0);
    }
    let rest = gait.with_heel_strike(HeelStrike::AtRest)?;
    let at_rest = run_starts(
        &rest,
        GaitProblem::new(rest.clone())?
            .with_interrupt(prob.interrupt().cloned())
            .with_derivatives(settings.derivatives),
        start_chart,
        sqp,
        settings,
        t0,
    )?;
    let interrupted = at_rest.status == Status::Interrupted;
    let (judged, kept) = judge_on_spec_rows(&prob, at_rest, settings);
    if kept || interrupted {
        return Ok(OptimizeResult {
            elapsed_s: t0.elapsed().as_secs_f64(),
            ..judged
        });
    }
    let one = OptimizeSettings {
        starts: 1,
        ..settings.clone()
    };
    let mut r = run_starts(gait, prob, &judged.chart, sqp, &one, t0)?;
    r.evaluations += judged.evaluations;
    r.derivative_evaluations += judged.derivative_evaluations;
    r.time = r.time.plus(&judged.time);
    r.at_rest_first = Some(AtRestFirst::Continued);
    Ok(r)
}

/// An at-rest optimum judged on SPEC's heel-strike rows (`prob`): `(result, true)` with
/// the record, criterion and feasibility of SPEC's rows if it satisfies them and their
/// landing cone is `{0}` there, else `(at_rest, false)` unchanged (also when SPEC's rows
/// cannot be evaluated there: the continuation then reports why).
fn judge_on_spec_rows(
    prob: &GaitProblem,
    at_rest: OptimizeResult,
    settings: &OptimizeSettings,
) -> (OptimizeResult, bool) {
    let Ok(eval) = prob.evaluate_chart(&at_rest.chart, true) else {
        return (at_rest, false);
    };
    let Some(record) = eval.record else {
        return (at_rest, false);
    };
    let physical = record.is_physical();
    let feasible = record.max_violation <= settings.feasibility_tolerance
        && eval.criterion.is_finite()
        && physical;
    let only_at_rest = record
        .heel_strike_cone
        .as_ref()
        .is_some_and(|c| c.only_at_rest);
    if !(feasible && only_at_rest) {
        return (at_rest, false);
    }
    let kept = OptimizeResult {
        success: at_rest.status == Status::Converged,
        feasible,
        physical,
        criterion: eval.criterion,
        params: eval.params,
        record,
        at_rest_first: Some(AtRestFirst::Certified),
        ..at_rest
    };
    (kept, true)
}
