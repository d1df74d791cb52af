//! The SQP iteration (Nocedal & Wright, ch. 18): input validation, the main
//! loop (QP step, elastic fallback, infeasibility detection, ℓ1-merit line
//! search with second-order correction, quasi-Newton update), constraint
//! screening, best-point tracking and the verbose log.

use nalgebra::{DMatrix, DVector};

use super::bfgs::{BfgsUpdate, DampedBfgs, HessianApprox};
use super::error::{EvalError, SqpError};
use super::merit::{armijo_ok, directional_derivative, merit, update_penalty};
use super::problem::{ConstraintKind, Derivatives, FdOptions, Nlp, Values};
use super::qp::{
    least_norm_multipliers, row_dot, QpOutcome, QpProblem, QpResult, QpStatus, QpWorkspace,
    INF_BOUND,
};
use super::settings::{HessianMode, LineSearchMode, SqpSettings};
use super::solution::{
    BestPoint, ConstraintViolation, IterationRecord, KktResiduals, SqpSolution, Status, TimeSplit,
};

/// Entry point of the SQP solver.
///
/// Example (marked `ignore` because the crate path differs between the
/// scratch crate and `fbknee_core`; the same code runs as the integration
/// test `doc_example_min_norm_on_line`):
///
/// ```ignore
/// use fbknee_core::optim::{EvalError, Nlp, Solver, SqpSettings, Status, Values};
///
/// /// min x^2 + y^2  s.t.  x + y = 1
/// struct P;
/// impl Nlp for P {
///     fn n(&self) -> usize { 2 }
///     fn n_eq(&self) -> usize { 1 }
///     fn n_ineq(&self) -> usize { 0 }
///     fn bounds(&self) -> (Vec<f64>, Vec<f64>) { (vec![f64::NEG_INFINITY; 2], vec![f64::INFINITY; 2]) }
///     fn evaluate(&self, x: &[f64], out: &mut Values) -> Result<(), EvalError> {
///         out.f = x[0] * x[0] + x[1] * x[1];
///         out.eq[0] = x[0] + x[1] - 1.0;
///         Ok(())
///     }
/// }
/// let sol = Solver::solve(&P, &[3.0, -1.0], &SqpSettings::default()).unwrap();
/// assert_eq!(sol.status, Status::Converged);
/// assert!((sol.x[0] - 0.5).abs() < 1e-6);
/// ```
#[derive(Debug, Clone, Copy, Default)]
pub struct Solver;

impl Solver {
    /// Minimises `nlp` from `x0` (projected into the bounds first).
    ///
    /// Returns `Err` only for invalid input (sizes, NaN, inconsistent bounds,
    /// invalid settings); every other outcome, including failure to converge
    /// or to evaluate the start point, is a [`Status`] on the solution.
    /// Works with `&dyn Nlp` as well as concrete types.
    pub fn solve<P: Nlp + ?Sized>(
        nlp: &P,
        x0: &[f64],
        settings: &SqpSettings,
    ) -> Result<SqpSolution, SqpError> {
        let run = Run::new(nlp, x0, settings)?;
        run.execute()
    }
}

/// Shorthand for [`Solver::solve`].
pub fn solve<P: Nlp + ?Sized>(
    nlp: &P,
    x0: &[f64],
    settings: &SqpSettings,
) -> Result<SqpSolution, SqpError> {
    Solver::solve(nlp, x0, settings)
}

/// Away from feasibility the filter search leaves to the merit search any trial
/// point whose violation exceeds both the current one and this multiple of the
/// least violation of an iterate so far.
const FILTER_GROWTH: f64 = 100.0;

/// Wächter & Biegler's filter margins (`gamma_theta`, `gamma_f`) and switching
/// exponents (`s_theta`, `s_f`).
const FILTER_GAMMA_T: f64 = 1e-5;
const FILTER_GAMMA_F: f64 = 1e-5;
const FILTER_S_T: f64 = 1.1;
const FILTER_S_F: f64 = 2.3;

/// Clarabel solves of one working-set QP before it is solved with all its rows.
const WORKING_SET_ROUNDS: usize = 8;

/// A step cut below this fraction of the QP step counts towards a crawl.
const CRAWL_ALPHA: f64 = 0.01;
/// Consecutive crawling steps after which the Hessian approximation is reset.
const CRAWL_STEPS: usize = 10;

/// Iterate data: point, values, derivatives (and residual Jacobian in Gauss–Newton mode).
struct Point {
    x: DVector<f64>,
    v: Values,
    d: Derivatives,
    jr: Option<DMatrix<f64>>,
}

impl Point {
    fn new(n: usize, me: usize, mi: usize) -> Self {
        Point {
            x: DVector::zeros(n),
            v: Values::new(me, mi),
            d: Derivatives::new(n, me, mi),
            jr: None,
        }
    }
}

/// Why one evaluation failed.
enum Fail {
    Eval,
    Shape(&'static str, usize, usize),
}

/// A computed step with its multipliers.
struct Step {
    qp: QpResult,
    elastic: bool,
    status: QpStatus,
}

/// What the filter says of a trial point.
enum FilterVerdict {
    /// Acceptable; `f_type` when by the switching condition and Armijo on `f`
    /// (such a step adds no filter entry).
    Accept {
        f_type: bool,
    },
    Reject,
    /// The violation would grow past the cap: the ℓ1 merit search decides this step.
    ToMerit,
}

enum LineSearch {
    Accepted { alpha: f64, soc: bool },
    Screened(Vec<usize>),
    Failed,
}

enum Outcome {
    Accepted { alpha: f64, soc: bool },
    Converged,
    Infeasible,
    MaxIterations,
    QpFailed,
    LineSearchFailed,
}

struct Run<'a, P: ?Sized> {
    nlp: &'a P,
    s: &'a SqpSettings,
    n: usize,
    me: usize,
    mi: usize,
    lower: Vec<f64>,
    upper: Vec<f64>,
    fd: FdOptions,
    cur: Point,
    trial: Point,
    hess: Option<HessianApprox>,
    h: DMatrix<f64>,
    qp: QpWorkspace,
    mu: f64,
    rho: f64,
    lam_eq: DVector<f64>,
    lam_ineq: DVector<f64>,
    mu_b: DVector<f64>,
    step_lo: Vec<f64>,
    step_hi: Vec<f64>,
    rows: Vec<usize>,
    in_qp: Vec<bool>,
    /// Working set of the current QP (a subset of `rows`) and its membership marks.
    work: Vec<usize>,
    in_work: Vec<bool>,
    forced: Vec<bool>,
    soc_eq: DVector<f64>,
    soc_ineq: DVector<f64>,
    gl: DVector<f64>,
    y: DVector<f64>,
    yc: DVector<f64>,
    sv: DVector<f64>,
    n_eval: usize,
    /// Seconds in evaluations, derivatives and QPs ([`TimeSplit`]).
    t_eval: f64,
    t_deriv: f64,
    t_qp: f64,
    n_deriv: usize,
    log: Vec<IterationRecord>,
    best_feasible: Option<BestPoint>,
    least_violation: Option<BestPoint>,
    iterations: usize,
    /// The previous iterate was a stationary point of the violation.
    prev_critical: bool,
    /// Filter entries `(theta, f)` of the filter line search.
    filter: Vec<(f64, f64)>,
    /// Upper bound on the violation of a trial point, and the violation below
    /// which the switching condition may make a step an f-type one (W&B's
    /// `theta_max = 1e4 max(1, theta_0)`, `theta_min = 1e-4 max(1, theta_0)`).
    theta_max: f64,
    theta_min: f64,
    /// Least violation of an iterate so far (filter search).
    theta_best: f64,
    /// When the solver started, and when `cur` was reached (seconds after).
    started: std::time::Instant,
    cur_reached_s: f64,
}

fn check_len(what: &'static str, expected: usize, found: usize) -> Result<(), SqpError> {
    if expected == found {
        Ok(())
    } else {
        Err(SqpError::DimensionMismatch {
            what,
            expected,
            found,
        })
    }
}

fn inf_norm(v: &DVector<f64>) -> f64 {
    v.iter().fold(0.0_f64, |a, x| a.max(x.abs()))
}

impl<'a, P: Nlp + ?Sized> Run<'a, P> {
    fn new(nlp: &'a P, x0: &[f64], s: &'a SqpSettings) -> Result<Self, SqpError> {
        s.validate()?;
        let (n, me, mi) = (nlp.n(), nlp.n_eq(), nlp.n_ineq());
        check_len("x0", n, x0.len())?;
        let (lower, upper) = nlp.bounds();
        check_len("lower bounds", n, lower.len())?;
        check_len("upper bounds", n, upper.len())?;
        for j in 0..n {
            let (l, u) = (lower[j], upper[j]);
            if l.is_nan() || u.is_nan() {
                return Err(SqpError::NanBound { index: j });
            }
            if l > u || l == f64::INFINITY || u == f64::NEG_INFINITY {
                return Err(SqpError::InvertedBounds {
                    index: j,
                    lower: l,
                    upper: u,
                });
            }
        }
        if let Some((index, &value)) = x0.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(SqpError::NonFiniteStart { index, value });
        }
        let mut cur = Point::new(n, me, mi);
        for j in 0..n {
            cur.x[j] = x0[j].clamp(lower[j], upper[j]);
        }
        let fd = FdOptions {
            step: s.fd_step,
            parallel: s.fd_parallel,
            respect_bounds: s.fd_respect_bounds,
        };
        Ok(Run {
            nlp,
            s,
            n,
            me,
            mi,
            lower,
            upper,
            fd,
            cur,
            trial: Point::new(n, me, mi),
            hess: None,
            h: DMatrix::zeros(n, n),
            qp: QpWorkspace::new(n, s.qp_tolerance, s.qp_max_iterations),
            mu: s.penalty_initial,
            rho: s.elastic_penalty_initial,
            lam_eq: DVector::zeros(me),
            lam_ineq: DVector::zeros(mi),
            mu_b: DVector::zeros(n),
            step_lo: vec![0.0; n],
            step_hi: vec![0.0; n],
            rows: Vec::with_capacity(mi),
            in_qp: vec![false; mi],
            work: Vec::with_capacity(mi),
            in_work: vec![false; mi],
            forced: vec![false; mi],
            soc_eq: DVector::zeros(me),
            soc_ineq: DVector::zeros(mi),
            gl: DVector::zeros(n),
            y: DVector::zeros(n),
            yc: DVector::zeros(n),
            sv: DVector::zeros(n),
            n_eval: 0,
            t_eval: 0.0,
            t_deriv: 0.0,
            t_qp: 0.0,
            n_deriv: 0,
            log: Vec::new(),
            best_feasible: None,
            least_violation: None,
            iterations: 0,
            prev_critical: false,
            filter: Vec::new(),
            theta_max: f64::NAN,
            theta_min: f64::NAN,
            theta_best: f64::INFINITY,
            started: std::time::Instant::now(),
            cur_reached_s: 0.0,
        })
    }

    // ------------------------------------------------------------------ evaluation

    fn eval_values(
        nlp: &P,
        x: &DVector<f64>,
        v: &mut Values,
        me: usize,
        mi: usize,
    ) -> Result<(), Fail> {
        nlp.evaluate(x.as_slice(), v)
            .map_err(|_: EvalError| Fail::Eval)?;
        if v.eq.len() != me {
            return Err(Fail::Shape(
                "Values::eq written by evaluate",
                me,
                v.eq.len(),
            ));
        }
        if v.ineq.len() != mi {
            return Err(Fail::Shape(
                "Values::ineq written by evaluate",
                mi,
                v.ineq.len(),
            ));
        }
        if !v.is_finite() {
            return Err(Fail::Eval);
        }
        Ok(())
    }

    fn eval_derivs(
        nlp: &P,
        pt: &mut Point,
        fd: FdOptions,
        gauss_newton: bool,
        n: usize,
        me: usize,
        mi: usize,
    ) -> Result<(), Fail> {
        pt.d.fd = fd;
        nlp.derivatives(pt.x.as_slice(), &mut pt.d)
            .map_err(|_| Fail::Eval)?;
        if pt.d.grad.len() != n {
            return Err(Fail::Shape("Derivatives::grad", n, pt.d.grad.len()));
        }
        if pt.d.jac_eq.shape() != (me, n) {
            return Err(Fail::Shape(
                "Derivatives::jac_eq rows",
                me,
                pt.d.jac_eq.nrows(),
            ));
        }
        if pt.d.jac_ineq.shape() != (mi, n) {
            return Err(Fail::Shape(
                "Derivatives::jac_ineq rows",
                mi,
                pt.d.jac_ineq.nrows(),
            ));
        }
        if !pt.d.is_finite() {
            return Err(Fail::Eval);
        }
        if gauss_newton {
            match nlp.residuals(pt.x.as_slice()) {
                Some(Ok((_, jr))) if jr.ncols() == n && jr.iter().all(|v| v.is_finite()) => {
                    pt.jr = Some(jr)
                }
                Some(Ok((_, jr))) if jr.ncols() != n => {
                    return Err(Fail::Shape("residual Jacobian columns", n, jr.ncols()));
                }
                _ => return Err(Fail::Eval),
            }
        }
        Ok(())
    }

    /// Evaluates values and derivatives at `self.trial.x`.
    fn eval_trial_values(&mut self) -> bool {
        self.n_eval += 1;
        let t = std::time::Instant::now();
        let ok =
            Self::eval_values(self.nlp, &self.trial.x, &mut self.trial.v, self.me, self.mi).is_ok();
        self.t_eval += t.elapsed().as_secs_f64();
        ok
    }

    fn eval_trial_derivs(&mut self) -> bool {
        self.n_deriv += 1;
        let gn = self.hess.as_ref().is_some_and(|h| h.is_gauss_newton());
        let t = std::time::Instant::now();
        let ok = Self::eval_derivs(
            self.nlp,
            &mut self.trial,
            self.fd,
            gn,
            self.n,
            self.me,
            self.mi,
        )
        .is_ok();
        self.t_deriv += t.elapsed().as_secs_f64();
        ok
    }

    // ------------------------------------------------------------------ main loop

    fn execute(mut self) -> Result<SqpSolution, SqpError> {
        // start point
        self.n_eval += 1;
        let t = std::time::Instant::now();
        let start = Self::eval_values(self.nlp, &self.cur.x, &mut self.cur.v, self.me, self.mi);
        self.t_eval += t.elapsed().as_secs_f64();
        match start {
            Ok(()) => {}
            Err(Fail::Shape(what, e, f)) => {
                return Err(SqpError::DimensionMismatch {
                    what,
                    expected: e,
                    found: f,
                })
            }
            Err(Fail::Eval) => return Ok(self.finish(Status::EvaluationFailed, false)),
        }
        // None: plain BFGS; Some(structured): a model built on the residuals.
        let residual_model = match self.s.hessian {
            HessianMode::Bfgs => None,
            mode @ (HessianMode::GaussNewton | HessianMode::Structured) => {
                if self.nlp.residuals(self.cur.x.as_slice()).is_none() {
                    return Err(SqpError::InvalidSetting {
                        name: "hessian",
                        reason: format!("{mode:?} requires Nlp::residuals to return Some"),
                    });
                }
                Some(mode == HessianMode::Structured)
            }
            HessianMode::Auto => self
                .nlp
                .residuals(self.cur.x.as_slice())
                .is_some()
                .then_some(true),
        };
        let gauss_newton = residual_model.is_some();
        self.n_deriv += 1;
        let t = std::time::Instant::now();
        let first = Self::eval_derivs(
            self.nlp,
            &mut self.cur,
            self.fd,
            gauss_newton,
            self.n,
            self.me,
            self.mi,
        );
        self.t_deriv += t.elapsed().as_secs_f64();
        match first {
            Ok(()) => {}
            Err(Fail::Shape(what, e, f)) => {
                return Err(SqpError::DimensionMismatch {
                    what,
                    expected: e,
                    found: f,
                })
            }
            Err(Fail::Eval) => return Ok(self.finish(Status::EvaluationFailed, true)),
        }
        let mut hess = if let Some(structured) = residual_model {
            let mut jtj = DMatrix::zeros(self.n, self.n);
            if let Some(jr) = &self.cur.jr {
                jtj.gemm_tr(2.0, jr, jr, 0.0);
            }
            if structured {
                HessianApprox::structured(jtj, self.s.bfgs_damping)
            } else {
                let scale = 1e-4 * (jtj.trace() / self.n.max(1) as f64).max(1.0);
                HessianApprox::GaussNewton {
                    jtj,
                    bc: DampedBfgs::new(self.n, scale, self.s.bfgs_damping),
                }
            }
        } else {
            HessianApprox::Bfgs(DampedBfgs::new(self.n, 1.0, self.s.bfgs_damping))
        };
        if let (Some(jr), true) = (&self.cur.jr, gauss_newton) {
            hess.set_residual_jacobian(jr);
        }
        self.hess = Some(hess);
        self.cur_reached_s = self.started.elapsed().as_secs_f64();
        self.track_best();
        if self.s.verbose {
            eprintln!(
                "{:>5} {:>15} {:>9} {:>9} {:>9} {:>15} {:>9} {:>9} {:>10} {:>5} {:>5}  most violated",
                "iter",
                "objective",
                "viol",
                "step",
                "kkt",
                "merit",
                "penalty",
                "alpha",
                "qp",
                "nI",
                "flags",
            );
        }

        let mut reset_without_progress = false;
        let mut stalls = 0usize;
        // Consecutive accepted steps cut to a sliver (alpha < CRAWL_ALPHA): a Hessian whose
        // curvature no longer matches the constraints' makes the QP step where they curve
        // hard; a reset after CRAWL_STEPS of them breaks such a crawl.
        let mut crawl = 0usize;
        let mut passes = 0usize;
        // Saturating: `max_iterations` may be as large as `usize::MAX` (no limit).
        let max_passes = self.s.max_iterations.saturating_mul(4).saturating_add(20);
        let status = loop {
            if self.nlp.interrupted() {
                break Status::Interrupted;
            }
            passes += 1;
            if let Some(h) = &self.hess {
                h.assemble(&mut self.h);
            }
            for j in 0..self.n {
                self.step_lo[j] = if self.lower[j] > -INF_BOUND {
                    self.lower[j] - self.cur.x[j]
                } else {
                    f64::NEG_INFINITY
                };
                self.step_hi[j] = if self.upper[j] < INF_BOUND {
                    self.upper[j] - self.cur.x[j]
                } else {
                    f64::INFINITY
                };
            }
            self.select_rows();
            let (outcome, qp_status, kkt) = self.iterate();
            let mut rec = IterationRecord {
                iteration: self.iterations,
                objective: self.cur.v.f,
                max_violation: self.cur.v.max_violation(),
                step_norm: 0.0,
                kkt: kkt.max(),
                merit: merit(&self.cur.v, self.mu),
                penalty: self.mu,
                alpha: 0.0,
                qp_status,
                soc: false,
                qp_inequalities: self.rows.len(),
                hessian_reset: false,
                elapsed_s: self.cur_reached_s,
            };
            let done = match outcome {
                Outcome::Converged => Some(Status::Converged),
                Outcome::Infeasible => Some(Status::Infeasible),
                Outcome::MaxIterations => Some(Status::MaxIterations),
                Outcome::QpFailed | Outcome::LineSearchFailed => {
                    if reset_without_progress {
                        Some(if matches!(outcome, Outcome::QpFailed) {
                            Status::QpFailure
                        } else {
                            Status::StepTooSmall
                        })
                    } else {
                        if let Some(h) = self.hess.as_mut() {
                            h.reset();
                        }
                        rec.hessian_reset = true;
                        reset_without_progress = true;
                        None
                    }
                }
                Outcome::Accepted { alpha, soc } => {
                    let step = self.accept_trial();
                    rec.alpha = alpha;
                    rec.soc = soc;
                    rec.step_norm = step;
                    // the new point's 2 J_r'J_r first: the structured update needs it
                    if let (Some(h), Some(jr)) = (self.hess.as_mut(), self.trial.jr.as_ref()) {
                        h.set_residual_jacobian(jr);
                    }
                    if self.hessian_update() {
                        rec.hessian_reset = true;
                    }
                    std::mem::swap(&mut self.cur, &mut self.trial);
                    self.cur_reached_s = self.started.elapsed().as_secs_f64();
                    self.iterations += 1;
                    self.track_best();
                    if step <= 1e-15 * inf_norm(&self.cur.x).max(1.0) {
                        stalls += 1;
                    } else {
                        stalls = 0;
                        reset_without_progress = false;
                    }
                    crawl = if alpha < CRAWL_ALPHA { crawl + 1 } else { 0 };
                    if crawl >= CRAWL_STEPS {
                        if let Some(h) = self.hess.as_mut() {
                            h.reset();
                            rec.hessian_reset = true;
                        }
                        crawl = 0;
                    }
                    if stalls >= 3 {
                        if reset_without_progress {
                            Some(Status::StepTooSmall)
                        } else {
                            if let Some(h) = self.hess.as_mut() {
                                h.reset();
                            }
                            reset_without_progress = true;
                            stalls = 0;
                            None
                        }
                    } else {
                        None
                    }
                }
            };
            if self.s.verbose {
                print_record(&rec, self.most_violated().as_ref());
            }
            self.log.push(rec);
            if let Some(st) = done {
                break st;
            }
            if passes >= max_passes {
                break Status::MaxIterations;
            }
        };
        Ok(self.finish(status, true))
    }

    /// One iteration at `self.cur`: QP (with elastic fallback and screening
    /// re-solves), convergence and infeasibility tests, line search.
    fn iterate(&mut self) -> (Outcome, QpStatus, KktResiduals) {
        let mut resolves = 0usize;
        loop {
            let Some(step) = self.compute_step() else {
                let kkt = self.kkt();
                return (Outcome::QpFailed, QpStatus::Failed, kkt);
            };
            self.lam_eq.copy_from(&step.qp.lam_eq);
            self.lam_ineq.copy_from(&step.qp.lam_ineq);
            self.mu_b.copy_from(&step.qp.mu_bounds);
            let kkt = self.kkt();
            // The scaled residuals alone are not enough: with multipliers of 1e5-1e6 (gait
            // 2's degenerate friction and impact rows, when the interior-point ones are
            // kept) they pass at |grad L| ~ 0.1-3 while the QP still steps 0.02-0.7
            // (docs/MODEL.md). At a KKT point the QP step vanishes, so it must be small too.
            let step_small =
                inf_norm(&step.qp.p) <= self.s.tol_step * inf_norm(&self.cur.x).max(1.0);
            // SLSQP's test, once the multipliers no longer inflate the scale: no
            // first-order decrease left along the step
            let flat = self.s.least_norm_multipliers
                && self.cur.d.grad.dot(&step.qp.p).abs()
                    <= self.s.tol_stationarity * self.cur.v.f.abs().max(1.0);
            if step_small
                && (kkt.stationarity <= self.s.tol_stationarity || flat)
                && kkt.feasibility <= self.s.tol_feasibility
                && kkt.complementarity <= self.s.tol_complementarity
            {
                return (Outcome::Converged, step.status, kkt);
            }
            let mut critical = false;
            if step.elastic && kkt.feasibility > self.s.tol_feasibility {
                // A first-order stationary point of the violation may also be a
                // maximum of it (zero constraint gradients): declare infeasibility
                // only if the elastic step cannot move, or if the next iterate is
                // stationary as well.
                critical = self.violation_is_stationary();
                let tiny = inf_norm(&step.qp.p) <= 1e-10 * inf_norm(&self.cur.x).max(1.0);
                if critical && (self.prev_critical || tiny) {
                    return (Outcome::Infeasible, step.status, kkt);
                }
                if kkt.stationarity <= self.s.tol_stationarity {
                    // stationary for the elastic problem at this rho, still infeasible
                    if self.rho < self.s.elastic_penalty_max && resolves < 50 {
                        self.rho = (self.rho * self.s.elastic_penalty_growth)
                            .min(self.s.elastic_penalty_max);
                        resolves += 1;
                        continue;
                    }
                    return (Outcome::Infeasible, step.status, kkt);
                }
            }
            self.prev_critical = critical;
            if self.iterations >= self.s.max_iterations {
                return (Outcome::MaxIterations, step.status, kkt);
            }
            // penalty update
            let p = &step.qp.p;
            let gp = self.cur.d.grad.dot(p);
            self.sv.gemv(1.0, &self.h, p, 0.0);
            let php = p.dot(&self.sv);
            let viol = self.cur.v.l1_violation();
            let vlin = if step.elastic {
                step.qp.lin_violation
            } else {
                0.0
            };
            let lam_inf = inf_norm(&step.qp.lam_eq).max(inf_norm(&step.qp.lam_ineq));
            self.mu = update_penalty(self.mu, lam_inf, gp, php, viol, vlin, self.s.penalty_margin);
            let filter = self.s.line_search == LineSearchMode::Filter;
            let ls = if filter && !step.elastic {
                match self.filter_search(&step, gp, viol) {
                    LineSearch::Failed => self.line_search(&step, gp, viol, vlin),
                    other => other,
                }
            } else {
                self.line_search(&step, gp, viol, vlin)
            };
            match ls {
                LineSearch::Accepted { alpha, soc } => {
                    return (Outcome::Accepted { alpha, soc }, step.status, kkt)
                }
                LineSearch::Failed => return (Outcome::LineSearchFailed, step.status, kkt),
                LineSearch::Screened(idx) => {
                    resolves += 1;
                    for i in idx {
                        self.forced[i] = true;
                    }
                    if resolves > 20 {
                        self.forced.iter_mut().for_each(|f| *f = true);
                    }
                    self.select_rows();
                }
            }
        }
    }

    /// Inequality rows that enter the QP (all of them unless screening is on).
    fn select_rows(&mut self) {
        self.rows.clear();
        self.in_qp.iter_mut().for_each(|b| *b = false);
        let lam_tol = 1e-8 * inf_norm(&self.lam_ineq).max(1.0);
        for i in 0..self.mi {
            let keep = match self.s.screening {
                None => true,
                Some(thr) => {
                    self.forced[i] || self.near_active(i, self.cur.v.ineq[i], thr, lam_tol)
                }
            };
            if keep {
                self.rows.push(i);
                self.in_qp[i] = true;
            }
        }
    }

    /// Row `i` with value `c` is within `thr` of active (absolutely, or scaled by its
    /// gradient's norm) or has a multiplier above `lam_tol`.
    fn near_active(&self, i: usize, c: f64, thr: f64, lam_tol: f64) -> bool {
        self.lam_ineq[i] > lam_tol
            || c > -thr
            || c / self.cur.d.jac_ineq.row(i).norm().max(1.0) > -thr
    }

    fn problem<'b>(
        &'b self,
        c_eq: &'b DVector<f64>,
        c_ineq: &'b DVector<f64>,
        elastic: Option<f64>,
    ) -> QpProblem<'b> {
        self.problem_on(c_eq, c_ineq, elastic, &self.rows)
    }

    fn problem_on<'b>(
        &'b self,
        c_eq: &'b DVector<f64>,
        c_ineq: &'b DVector<f64>,
        elastic: Option<f64>,
        rows: &'b [usize],
    ) -> QpProblem<'b> {
        QpProblem {
            h: Some(&self.h),
            g: Some(&self.cur.d.grad),
            c_eq,
            jac_eq: &self.cur.d.jac_eq,
            c_ineq,
            jac_ineq: &self.cur.d.jac_ineq,
            rows,
            lower: &self.step_lo,
            upper: &self.step_hi,
            elastic,
        }
    }

    /// QP step; elastic QP if the linearisation is inconsistent (or the QP fails). Its time
    /// counts as QP time.
    fn compute_step(&mut self) -> Option<Step> {
        let t = std::time::Instant::now();
        let step = self.compute_step_untimed();
        self.t_qp += t.elapsed().as_secs_f64();
        step
    }

    fn compute_step_untimed(&mut self) -> Option<Step> {
        let mut normal = self.working_set_solve(None);
        if self.s.least_norm_multipliers
            && matches!(normal.outcome, QpOutcome::Solved | QpOutcome::Inaccurate)
        {
            self.qp.solves += 1;
            let qp = self.problem(&self.cur.v.eq, &self.cur.v.ineq, None);
            least_norm_multipliers(&qp, &mut normal, self.s.qp_tolerance);
        }
        match normal.outcome {
            QpOutcome::Solved => {
                return Some(Step {
                    qp: normal,
                    elastic: false,
                    status: QpStatus::Solved,
                })
            }
            QpOutcome::Inaccurate => {
                return Some(Step {
                    qp: normal,
                    elastic: false,
                    status: QpStatus::Inaccurate,
                })
            }
            QpOutcome::Infeasible | QpOutcome::Failed => {}
        }
        let v = self.cur.v.l1_violation();
        let mut best: Option<(QpResult, f64)> = None;
        loop {
            let mut ws = std::mem::replace(&mut self.qp, QpWorkspace::new(0, 1e-8, 1));
            let r = ws.solve(&self.problem(&self.cur.v.eq, &self.cur.v.ineq, Some(self.rho)));
            self.qp = ws;
            if !matches!(r.outcome, QpOutcome::Solved | QpOutcome::Inaccurate) {
                break;
            }
            if let Some((b, brho)) = &best {
                if r.lin_violation >= 0.99 * b.lin_violation {
                    // more weight on feasibility does not help: keep the previous rho
                    self.rho = *brho;
                    break;
                }
            }
            let enough = r.lin_violation <= 0.1 * v
                || r.lin_violation <= self.s.tol_feasibility
                || self.rho >= self.s.elastic_penalty_max;
            best = Some((r, self.rho));
            if enough {
                break;
            }
            self.rho = (self.rho * self.s.elastic_penalty_growth).min(self.s.elastic_penalty_max);
        }
        best.map(|(qp, _)| Step {
            qp,
            elastic: true,
            status: QpStatus::Elastic,
        })
    }

    /// The (non-elastic) QP over `self.rows`, with constants `c` (the current
    /// values if `None`), solved on a working set: the rows near activity or with a
    /// positive multiplier first (not the rows forced into `self.rows` by earlier
    /// trial points: once far from active they would only cost), then the rows its
    /// step violates, until the step satisfies every row of
    /// `self.rows`. That step solves the QP over all of them (its KKT conditions
    /// hold with zero multipliers on the rows left out), for a fraction of the
    /// cost of handing Clarabel every row. Falls back to all rows when the loop
    /// does not settle or a subproblem fails.
    fn working_set_solve(&mut self, c: Option<(&DVector<f64>, &DVector<f64>)>) -> QpResult {
        let mut ws = std::mem::replace(&mut self.qp, QpWorkspace::new(0, 1e-8, 1));
        let mut work = std::mem::take(&mut self.work);
        let mut in_work = std::mem::take(&mut self.in_work);
        let (c_eq, c_ineq) = c.unwrap_or((&self.cur.v.eq, &self.cur.v.ineq));
        let full = self.problem(c_eq, c_ineq, None);
        let result = match self.s.qp_working_set {
            Some(thr) if self.rows.len() > 2 * self.n => {
                let lam_tol = 1e-8 * inf_norm(&self.lam_ineq).max(1.0);
                work.clear();
                work.extend(
                    self.rows
                        .iter()
                        .copied()
                        .filter(|&r| self.near_active(r, c_ineq[r], thr, lam_tol)),
                );
                ws.solve_working_set(&full, &mut work, &mut in_work, WORKING_SET_ROUNDS)
                    .0
            }
            _ => ws.solve(&full),
        };
        self.qp = ws;
        self.work = work;
        self.in_work = in_work;
        result
    }

    /// Is the current (infeasible) point stationary for the ℓ1 violation?
    /// Solves the LP `min V_lin(p)` over a box trust region `|p_j| <= max(1, |x_j|)`
    /// and compares the best first-order decrease with the violation.
    fn violation_is_stationary(&mut self) -> bool {
        let v = self.cur.v.l1_violation();
        let mut lo = self.step_lo.clone();
        let mut hi = self.step_hi.clone();
        for j in 0..self.n {
            let d = self.cur.x[j].abs().max(1.0);
            lo[j] = lo[j].max(-d);
            hi[j] = hi[j].min(d);
        }
        let lp = QpProblem {
            h: None,
            g: None,
            c_eq: &self.cur.v.eq,
            jac_eq: &self.cur.d.jac_eq,
            c_ineq: &self.cur.v.ineq,
            jac_ineq: &self.cur.d.jac_ineq,
            rows: &self.rows,
            lower: &lo,
            upper: &hi,
            elastic: Some(1.0),
        };
        let mut ws = std::mem::replace(&mut self.qp, QpWorkspace::new(0, 1e-8, 1));
        let r = ws.solve(&lp);
        self.qp = ws;
        if !matches!(r.outcome, QpOutcome::Solved | QpOutcome::Inaccurate) {
            return false;
        }
        v - r.lin_violation <= self.s.tol_infeasibility * v.max(1.0)
    }

    /// Scaled KKT residuals at `self.cur` with the stored multipliers.
    fn kkt(&mut self) -> KktResiduals {
        let d = &self.cur.d;
        self.gl.copy_from(&d.grad);
        self.gl.gemv_tr(1.0, &d.jac_eq, &self.lam_eq, 1.0);
        self.gl.gemv_tr(1.0, &d.jac_ineq, &self.lam_ineq, 1.0);
        self.gl += &self.mu_b;
        let scale = inf_norm(&self.lam_eq)
            .max(inf_norm(&self.lam_ineq))
            .max(inf_norm(&self.mu_b))
            .max(1.0);
        let mut comp = 0.0_f64;
        for i in 0..self.mi {
            comp = comp.max((self.lam_ineq[i] * self.cur.v.ineq[i]).abs());
        }
        for j in 0..self.n {
            let m = self.mu_b[j];
            let gap = if m > 0.0 {
                self.upper[j] - self.cur.x[j]
            } else {
                self.cur.x[j] - self.lower[j]
            };
            if m != 0.0 && gap.is_finite() {
                comp = comp.max(m.abs() * gap);
            }
        }
        KktResiduals {
            stationarity: inf_norm(&self.gl) / scale,
            feasibility: self.cur.v.max_violation(),
            complementarity: comp / scale,
        }
    }

    /// Backtracking on the ℓ1 merit (N&W Algorithm 18.3) with a
    /// second-order correction when the full step is rejected.
    fn line_search(&mut self, step: &Step, gp: f64, viol: f64, vlin: f64) -> LineSearch {
        let d = directional_derivative(gp, self.mu, viol, vlin);
        let phi0 = merit(&self.cur.v, self.mu);
        let mut alpha = 1.0_f64;
        let mut soc_tried = !self.s.second_order_correction || step.elastic;
        loop {
            self.set_trial(&step.qp.p, alpha);
            if self.eval_trial_values() {
                if let Some(idx) = self.screened_violations() {
                    return LineSearch::Screened(idx);
                }
                let phi = merit(&self.trial.v, self.mu);
                if armijo_ok(phi, phi0, alpha, d, self.s.armijo) {
                    if self.eval_trial_derivs() {
                        return LineSearch::Accepted { alpha, soc: false };
                    }
                } else if alpha == 1.0 && !soc_tried {
                    soc_tried = true;
                    if self.trial.v.max_violation() > 0.0 {
                        if let Some(q) = self.soc_step(&step.qp.p) {
                            self.set_trial(&q, 1.0);
                            if self.eval_trial_values() && self.screened_violations().is_none() {
                                let phi_s = merit(&self.trial.v, self.mu);
                                if armijo_ok(phi_s, phi0, 1.0, d, self.s.armijo)
                                    && self.eval_trial_derivs()
                                {
                                    return LineSearch::Accepted {
                                        alpha: 1.0,
                                        soc: true,
                                    };
                                }
                            }
                        }
                    }
                }
            }
            alpha *= self.s.backtrack_factor;
            if alpha < self.s.min_step {
                return LineSearch::Failed;
            }
        }
    }

    /// Filter line search (Wächter & Biegler 2005, with their switching
    /// condition and second-order correction) on `(theta, f)`, `theta` the ℓ1
    /// violation: a trial point is acceptable if the filter does not dominate
    /// it and it reduces `theta` or `f` enough; near feasibility, when the step
    /// promises enough decrease of `f`, the Armijo condition on `f` alone.
    fn filter_search(&mut self, step: &Step, gp: f64, theta: f64) -> LineSearch {
        let f0 = self.cur.v.f;
        if self.theta_max.is_nan() {
            self.theta_max = 1e4 * theta.max(1.0);
            self.theta_min = 1e-4 * theta.max(1.0);
        }
        self.theta_best = self.theta_best.min(theta);
        let mut alpha = 1.0_f64;
        let mut soc_tried = !self.s.second_order_correction;
        loop {
            self.set_trial(&step.qp.p, alpha);
            if self.eval_trial_values() {
                if let Some(idx) = self.screened_violations() {
                    return LineSearch::Screened(idx);
                }
                let verdict = self.filter_ok(f0, theta, gp, alpha);
                if let FilterVerdict::ToMerit = verdict {
                    return LineSearch::Failed;
                }
                if let FilterVerdict::Accept { f_type } = verdict {
                    if self.eval_trial_derivs() {
                        self.filter_accepted(f_type, theta, f0);
                        return LineSearch::Accepted { alpha, soc: false };
                    }
                } else if alpha == 1.0 && !soc_tried {
                    soc_tried = true;
                    if self.trial.v.l1_violation() >= theta {
                        if let Some(q) = self.soc_step(&step.qp.p) {
                            self.set_trial(&q, 1.0);
                            if self.eval_trial_values() && self.screened_violations().is_none() {
                                // derivatives only of a corrected point the filter accepts
                                // (a tuple of both would differentiate every rejected one)
                                if let FilterVerdict::Accept { f_type } =
                                    self.filter_ok(f0, theta, gp, 1.0)
                                {
                                    if self.eval_trial_derivs() {
                                        self.filter_accepted(f_type, theta, f0);
                                        return LineSearch::Accepted {
                                            alpha: 1.0,
                                            soc: true,
                                        };
                                    }
                                }
                            }
                        }
                    }
                }
            }
            alpha *= self.s.backtrack_factor;
            if alpha < self.s.min_step.max(1e-4) {
                return LineSearch::Failed;
            }
        }
    }

    /// An accepted step from `(theta, f0)`: all but f-type ones enter the filter.
    fn filter_accepted(&mut self, f_type: bool, theta: f64, f0: f64) {
        if !f_type {
            self.filter
                .push(((1.0 - FILTER_GAMMA_T) * theta, f0 - FILTER_GAMMA_F * theta));
        }
    }

    /// Filter acceptance of `self.trial.v` (see [`Self::filter_search`]).
    fn filter_ok(&self, f0: f64, theta: f64, gp: f64, alpha: f64) -> FilterVerdict {
        let ft = self.trial.v.f;
        let tt = self.trial.v.l1_violation();
        let slack = 1e-14 * f0.abs().max(1.0);
        // Beyond Wächter & Biegler: away from feasibility, a violation growing past both
        // the current one and FILTER_GROWTH times the least of any iterate so far is left
        // to the merit search, or the filter trades a steady decrease of f for
        // violations swinging over orders of magnitude (gait 2 revolute).
        if theta > self.theta_min && tt > (FILTER_GROWTH * self.theta_best).max(theta) {
            return FilterVerdict::ToMerit;
        }
        if !(ft.is_finite() && tt.is_finite()) || tt >= self.theta_max {
            return FilterVerdict::Reject;
        }
        if self.filter.iter().any(|&(t, f)| tt >= t && ft >= f) {
            return FilterVerdict::Reject;
        }
        let m = alpha * gp;
        let switching = m < 0.0
            && (-m).powf(FILTER_S_F) * alpha.powf(1.0 - FILTER_S_F) > theta.powf(FILTER_S_T);
        if theta <= self.theta_min && switching {
            return if ft <= f0 + self.s.armijo * m + slack {
                FilterVerdict::Accept { f_type: true }
            } else {
                FilterVerdict::Reject
            };
        }
        if tt <= (1.0 - FILTER_GAMMA_T) * theta || ft <= f0 - FILTER_GAMMA_F * theta + slack {
            FilterVerdict::Accept { f_type: false }
        } else {
            FilterVerdict::Reject
        }
    }

    /// `trial.x = clip(cur.x + alpha p)`.
    fn set_trial(&mut self, p: &DVector<f64>, alpha: f64) {
        for j in 0..self.n {
            self.trial.x[j] = (self.cur.x[j] + alpha * p[j]).clamp(self.lower[j], self.upper[j]);
        }
    }

    /// Screened-out inequalities that the trial point violates.
    fn screened_violations(&self) -> Option<Vec<usize>> {
        self.s.screening?;
        let idx: Vec<usize> = (0..self.mi)
            .filter(|&i| !self.in_qp[i] && self.trial.v.ineq[i] > 0.0)
            .collect();
        if idx.is_empty() {
            None
        } else {
            Some(idx)
        }
    }

    /// Second-order correction: the QP at `x` with constants
    /// `c(x + p) - J p` (the trial values must be in `self.trial.v`).
    fn soc_step(&mut self, p: &DVector<f64>) -> Option<DVector<f64>> {
        self.soc_eq.copy_from(&self.trial.v.eq);
        self.soc_eq.gemv(-1.0, &self.cur.d.jac_eq, p, 1.0);
        for &r in &self.rows {
            self.soc_ineq[r] = self.trial.v.ineq[r] - row_dot(&self.cur.d.jac_ineq, r, p);
        }
        let (ce, ci) = (
            std::mem::take(&mut self.soc_eq),
            std::mem::take(&mut self.soc_ineq),
        );
        let r = self.working_set_solve(Some((&ce, &ci)));
        self.soc_eq = ce;
        self.soc_ineq = ci;
        match r.outcome {
            QpOutcome::Solved | QpOutcome::Inaccurate => Some(r.p),
            _ => None,
        }
    }

    /// Step length actually taken to the trial point.
    fn accept_trial(&mut self) -> f64 {
        self.sv.copy_from(&self.trial.x);
        self.sv -= &self.cur.x;
        inf_norm(&self.sv)
    }

    /// Quasi-Newton update with `s = trial.x - cur.x` (in `self.sv`) and
    /// `y = grad L(trial, lambda) - grad L(cur, lambda)`. Returns true on reset.
    fn hessian_update(&mut self) -> bool {
        let (c, t) = (&self.cur.d, &self.trial.d);
        // yc = (J_t - J_c)' lambda
        self.yc.gemv_tr(1.0, &t.jac_eq, &self.lam_eq, 0.0);
        self.yc.gemv_tr(-1.0, &c.jac_eq, &self.lam_eq, 1.0);
        self.yc.gemv_tr(1.0, &t.jac_ineq, &self.lam_ineq, 1.0);
        self.yc.gemv_tr(-1.0, &c.jac_ineq, &self.lam_ineq, 1.0);
        self.y.copy_from(&t.grad);
        self.y -= &c.grad;
        self.y += &self.yc;
        match self.hess.as_mut() {
            Some(h) => matches!(h.update(&self.sv, &self.y, &self.yc), BfgsUpdate::Reset),
            None => false,
        }
    }

    fn track_best(&mut self) {
        let viol = self.cur.v.max_violation();
        let f = self.cur.v.f;
        let point = || BestPoint {
            x: self.cur.x.iter().copied().collect(),
            f,
            max_violation: viol,
            iteration: self.iterations,
        };
        if viol <= self.s.tol_feasibility && self.best_feasible.as_ref().is_none_or(|b| f < b.f) {
            self.best_feasible = Some(point());
        }
        if self
            .least_violation
            .as_ref()
            .is_none_or(|b| viol < b.max_violation || (viol == b.max_violation && f < b.f))
        {
            self.least_violation = Some(point());
        }
    }

    fn most_violated(&self) -> Option<ConstraintViolation> {
        let mut worst: Option<(f64, ConstraintKind, usize)> = None;
        for (i, v) in self.cur.v.eq.iter().enumerate() {
            if v.abs() > 0.0 && worst.is_none_or(|w| v.abs() > w.0) {
                worst = Some((v.abs(), ConstraintKind::Equality, i));
            }
        }
        for (i, v) in self.cur.v.ineq.iter().enumerate() {
            if *v > 0.0 && worst.is_none_or(|w| *v > w.0) {
                worst = Some((*v, ConstraintKind::Inequality, i));
            }
        }
        worst.map(|(violation, kind, i)| ConstraintViolation {
            name: self.nlp.constraint_name(kind, i),
            violation,
        })
    }

    fn finish(mut self, status: Status, evaluated: bool) -> SqpSolution {
        let kkt = if evaluated && status != Status::EvaluationFailed {
            self.kkt()
        } else {
            KktResiduals::default()
        };
        let f = if evaluated { self.cur.v.f } else { f64::NAN };
        let max_violation = if evaluated {
            self.cur.v.max_violation()
        } else {
            f64::NAN
        };
        let most_violated = if evaluated {
            self.most_violated()
        } else {
            None
        };
        if self.s.verbose {
            eprintln!(
                "sqp: {:?} after {} iterations, f = {:.10e}, max violation = {:.3e}, kkt = {:.3e}",
                status,
                self.iterations,
                f,
                max_violation,
                kkt.max()
            );
            if let Some(w) = &most_violated {
                eprintln!(
                    "sqp: most violated constraint {} by {:.3e}",
                    w.name, w.violation
                );
            }
        }
        SqpSolution {
            x: self.cur.x.iter().copied().collect(),
            f,
            status,
            iterations: self.iterations,
            multipliers_eq: self.lam_eq.iter().copied().collect(),
            multipliers_ineq: self.lam_ineq.iter().copied().collect(),
            multipliers_bounds: self.mu_b.iter().copied().collect(),
            max_violation,
            most_violated,
            kkt,
            log: std::mem::take(&mut self.log),
            evaluations: self.n_eval,
            derivative_evaluations: self.n_deriv,
            qp_solves: self.qp.solves,
            time: {
                let total = self.started.elapsed().as_secs_f64();
                TimeSplit {
                    derivatives_s: self.t_deriv,
                    evaluations_s: self.t_eval,
                    qp_s: self.t_qp,
                    other_s: (total - self.t_deriv - self.t_eval - self.t_qp).max(0.0),
                }
            },
            best_feasible: self.best_feasible.take(),
            least_violation: self.least_violation.take(),
        }
    }
}

/// One line of the verbose log: the record and the most violated constraint at the
/// iteration's point.
fn print_record(r: &IterationRecord, worst: Option<&ConstraintViolation>) {
    let qp = match r.qp_status {
        QpStatus::Solved => "ok",
        QpStatus::Inaccurate => "inacc",
        QpStatus::Elastic => "elastic",
        QpStatus::Failed => "failed",
        QpStatus::None => "-",
    };
    let flags = format!(
        "{}{}",
        if r.soc { "s" } else { "" },
        if r.hessian_reset { "r" } else { "" }
    );
    eprintln!(
        "{:>5} {:>15.8e} {:>9.2e} {:>9.2e} {:>9.2e} {:>15.8e} {:>9.2e} {:>9.2e} {:>10} {:>5} {:>5}  {}",
        r.iteration,
        r.objective,
        r.max_violation,
        r.step_norm,
        r.kkt,
        r.merit,
        r.penalty,
        r.alpha,
        qp,
        r.qp_inequalities,
        flags,
        worst.map_or(String::new(), |w| w.name.clone())
    );
}
