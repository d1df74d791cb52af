//! Results: the termination [`Status`], the [`SqpSolution`] with multipliers
//! and KKT residuals, the per-iteration [`IterationRecord`] log, and the
//! best points seen during the run.

use serde::{Deserialize, Serialize};

use super::qp::QpStatus;

/// Why the solver stopped. Non-convergence is reported here, never as an `Err`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Scaled KKT residuals are below their tolerances.
    Converged,
    /// Stopped at a point of nonzero violation that is stationary for the
    /// violation (or the elastic penalty reached its maximum): the
    /// constraints appear locally inconsistent.
    Infeasible,
    /// `max_iterations` steps were taken without convergence.
    MaxIterations,
    /// The line search could not make progress, even after a Hessian reset.
    StepTooSmall,
    /// The QP subproblem could not be solved, even after a Hessian reset.
    QpFailure,
    /// The problem cannot be evaluated (or differentiated) at the start point.
    EvaluationFailed,
    /// The caller asked the solver to stop ([`Nlp::interrupted`](super::Nlp::interrupted)).
    Interrupted,
}

impl Status {
    /// The status as a snake_case word (`converged`, `max_iterations`, ...), as serialised.
    pub fn name(self) -> &'static str {
        match self {
            Status::Converged => "converged",
            Status::Infeasible => "infeasible",
            Status::MaxIterations => "max_iterations",
            Status::StepTooSmall => "step_too_small",
            Status::QpFailure => "qp_failure",
            Status::EvaluationFailed => "evaluation_failed",
            Status::Interrupted => "interrupted",
        }
    }
}

impl std::fmt::Display for Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Scaled first-order optimality residuals at a point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct KktResiduals {
    /// `|grad f + J_E' l_E + J_I' l_I + mu_b|_inf / max(1, |(l_E, l_I, mu_b)|_inf)`.
    pub stationarity: f64,
    /// Largest constraint violation (absolute, bounds included).
    pub feasibility: f64,
    /// `max(|l_I,i c_I,i|, |mu_b,j| dist(x_j, bound)) / max(1, |multipliers|_inf)`.
    pub complementarity: f64,
}

impl KktResiduals {
    /// Largest of the three residuals.
    pub fn max(&self) -> f64 {
        self.stationarity
            .max(self.feasibility)
            .max(self.complementarity)
    }
}

/// One row of the iteration log (values at the iterate where the iteration started).
/// Equality ignores `elapsed_s`: two runs of the same problem compare equal whatever
/// their timing.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct IterationRecord {
    /// Iteration number (0 = start point).
    pub iteration: usize,
    /// Objective `f(x_k)`.
    pub objective: f64,
    /// Largest constraint violation at `x_k`.
    pub max_violation: f64,
    /// Infinity norm of the step actually taken from `x_k` (0 if none).
    pub step_norm: f64,
    /// Largest scaled KKT residual at `x_k` (with the QP multipliers).
    pub kkt: f64,
    /// ℓ1 merit at `x_k` with the penalty of this iteration.
    pub merit: f64,
    /// ℓ1 merit penalty `mu` used in this iteration.
    pub penalty: f64,
    /// Accepted step length (0 if no step was taken).
    pub alpha: f64,
    /// How the QP subproblem ended.
    pub qp_status: QpStatus,
    /// True if the second-order correction step was accepted.
    pub soc: bool,
    /// Number of inequality rows in the QP (less than `n_ineq` with screening).
    pub qp_inequalities: usize,
    /// True if the Hessian approximation was reset in this iteration.
    pub hessian_reset: bool,
    /// Wall-clock seconds from the solver's start until `x_k` was available (its values
    /// and derivatives evaluated; in the records of a restart that the gait optimisation
    /// kept, from the main run's start). Timing only: it varies from run to run, everything
    /// else in the record does not. 0 in logs written before this field existed.
    #[serde(default)]
    pub elapsed_s: f64,
}

impl PartialEq for IterationRecord {
    fn eq(&self, o: &Self) -> bool {
        // Exhaustive: a new field fails to compile here until it is compared (or skipped).
        let IterationRecord {
            iteration: _,
            objective: _,
            max_violation: _,
            step_norm: _,
            kkt: _,
            merit: _,
            penalty: _,
            alpha: _,
            qp_status: _,
            soc: _,
            qp_inequalities: _,
            hessian_reset: _,
            elapsed_s: _,
        } = self;
        self.iteration == o.iteration
            && self.objective == o.objective
            && self.max_violation == o.max_violation
            && self.step_norm == o.step_norm
            && self.kkt == o.kkt
            && self.merit == o.merit
            && self.penalty == o.penalty
            && self.alpha == o.alpha
            && self.qp_status == o.qp_status
            && self.soc == o.soc
            && self.qp_inequalities == o.qp_inequalities
            && self.hessian_reset == o.hessian_reset
    }
}

/// A point remembered during the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BestPoint {
    /// The point.
    pub x: Vec<f64>,
    /// Objective there.
    pub f: f64,
    /// Largest constraint violation there.
    pub max_violation: f64,
    /// Iteration at which it was the iterate.
    pub iteration: usize,
}

/// The most violated constraint at the returned point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConstraintViolation {
    /// Name from [`Nlp::constraint_name`](super::Nlp::constraint_name) or
    /// [`Nlp::variable_name`](super::Nlp::variable_name) for a bound.
    pub name: String,
    /// Amount of violation (`|c_E|`, `c_I`, or distance outside a bound).
    pub violation: f64,
}

/// Where an optimisation's time went (seconds of wall time on the solver's thread; a
/// derivative pass that runs in parallel counts its wall time).
///
/// Timings are not part of a result's identity: any two splits compare equal (as
/// [`IterationRecord`]'s `elapsed_s` is skipped), so runs can be compared bit for bit.
#[derive(Debug, Clone, Copy, Default, serde::Serialize, serde::Deserialize)]
pub struct TimeSplit {
    /// In `Nlp::derivatives` (and `Nlp::residuals`).
    pub derivatives_s: f64,
    /// In `Nlp::evaluate` (start and line-search trial points).
    pub evaluations_s: f64,
    /// Building and solving the QP (and LP) subproblems.
    pub qp_s: f64,
    /// Everything else (Hessian updates, filter, bookkeeping).
    pub other_s: f64,
}

impl PartialEq for TimeSplit {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl TimeSplit {
    /// The total.
    pub fn total_s(&self) -> f64 {
        self.derivatives_s + self.evaluations_s + self.qp_s + self.other_s
    }

    /// The sum of two splits (runs one after the other, or starts added up).
    pub fn plus(&self, o: &TimeSplit) -> TimeSplit {
        TimeSplit {
            derivatives_s: self.derivatives_s + o.derivatives_s,
            evaluations_s: self.evaluations_s + o.evaluations_s,
            qp_s: self.qp_s + o.qp_s,
            other_s: self.other_s + o.other_s,
        }
    }
}

/// Result of a solve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SqpSolution {
    /// Final iterate (see [`SqpSolution::best`] for the best point seen).
    pub x: Vec<f64>,
    /// Objective at `x` (NaN if the start point could not be evaluated).
    pub f: f64,
    /// Why the solver stopped.
    pub status: Status,
    /// Number of steps taken.
    pub iterations: usize,
    /// Multipliers of `c_E = 0` (from the last QP; `grad L = grad f + J_E' l_E + ...`).
    pub multipliers_eq: Vec<f64>,
    /// Multipliers of `c_I <= 0`, nonnegative.
    pub multipliers_ineq: Vec<f64>,
    /// Bound multipliers: positive at an active upper bound, negative at a lower one.
    pub multipliers_bounds: Vec<f64>,
    /// Largest constraint violation at `x`.
    pub max_violation: f64,
    /// The most violated constraint at `x`, if any is violated.
    pub most_violated: Option<ConstraintViolation>,
    /// Scaled KKT residuals at `x` with the multipliers above.
    pub kkt: KktResiduals,
    /// One record per iteration.
    pub log: Vec<IterationRecord>,
    /// Calls to `Nlp::evaluate` made by the solver (not counting those made
    /// inside a finite-difference `derivatives`).
    pub evaluations: usize,
    /// Calls to `Nlp::derivatives` (and `Nlp::residuals` in Gauss–Newton mode).
    pub derivative_evaluations: usize,
    /// Number of QP (and LP) subproblems solved by Clarabel.
    pub qp_solves: usize,
    /// Where the run's time went.
    pub time: TimeSplit,
    /// Lowest objective among the iterates with violation `<= tol_feasibility`.
    pub best_feasible: Option<BestPoint>,
    /// Iterate of lowest violation (ties: lower objective).
    pub least_violation: Option<BestPoint>,
}

impl SqpSolution {
    /// Best point seen: `best_feasible` if any iterate was feasible, else `least_violation`.
    pub fn best(&self) -> Option<&BestPoint> {
        self.best_feasible
            .as_ref()
            .or(self.least_violation.as_ref())
    }

    /// True if the status is [`Status::Converged`].
    pub fn converged(&self) -> bool {
        self.status == Status::Converged
    }
}
