//! Solver settings: [`SqpSettings`] with documented defaults, and their validation.

use serde::{Deserialize, Serialize};

use super::error::SqpError;
use super::fd::DEFAULT_FD_STEP;

/// How the Hessian of the Lagrangian is approximated. Always positive definite.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum HessianMode {
    /// Powell-damped BFGS on the Lagrangian (Nocedal & Wright, Procedure 18.2).
    Bfgs,
    /// `2 J_r^T J_r` from [`Nlp::residuals`](super::Nlp::residuals), plus damped
    /// BFGS on the constraint curvature; requires `residuals` to return `Some`.
    /// Ignores the residuals' own curvature `2 sum r_k grad^2 r_k`.
    GaussNewton,
    /// `2 J_r^T J_r + A`, the structured secant model (Dennis, Martínez & Tapia
    /// 1989): `A` is updated so that the whole model satisfies the secant
    /// condition of the Lagrangian, so it learns the residuals' curvature as well
    /// as the constraints'; requires `residuals` to return `Some`. On the gait
    /// problems it needs 1-6x fewer iterations than `GaussNewton` (docs/MODEL.md).
    Structured,
    /// `Structured` if `residuals` returns `Some` at the start point, else BFGS.
    #[default]
    Auto,
}

/// How a step is accepted along the QP direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum LineSearchMode {
    /// Backtracking on the ℓ1 merit `f + mu (|c_E|_1 + |c_I^+|_1)` (N&W Algorithm 18.3).
    Merit,
    /// Backtracking filter on `(violation, f)` (Wächter & Biegler 2005), with the
    /// ℓ1 merit search as fallback when the filter rejects every step length down
    /// to 1e-4, for elastic steps, and (away from feasibility) for a trial point
    /// whose violation exceeds both the current one and 100 times the least
    /// violation of an iterate so far. Needs no penalty parameter, so a point
    /// that is almost feasible is not held back by a huge `mu` (the Maratos
    /// crawl of the merit search); on the gait problems it finds far better
    /// optima (docs/MODEL.md).
    #[default]
    Filter,
}

/// Settings of the SQP solver. Every field has a default (see [`Default`]);
/// deserialising a partial document fills the rest with defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SqpSettings {
    /// Maximum number of SQP iterations (steps). Default: 200.
    pub max_iterations: usize,
    /// Tolerance on `|grad L|_inf / max(1, |multipliers|_inf)`. With
    /// `least_norm_multipliers` the test also passes when the QP step's first-order change
    /// of the objective is that small, `|g'p| <= tol_stationarity * max(1, |f|)` (SLSQP's
    /// test): the least-norm multipliers no longer inflate the scale, and `grad L = -H p`
    /// can stay well above the tolerance through a large Hessian model at a point that no
    /// step improves. Default: 1e-6.
    pub tol_stationarity: f64,
    /// Tolerance on the largest constraint violation (absolute). Default: 1e-6.
    pub tol_feasibility: f64,
    /// Tolerance on `max_i |lambda_i c_i| / max(1, |multipliers|_inf)` (bounds included). Default: 1e-6.
    pub tol_complementarity: f64,
    /// Convergence also requires the QP step to satisfy `|p|_inf <= tol_step * max(1, |x|_inf)`:
    /// at a KKT point the step vanishes, while the scaled residuals above can pass far from
    /// one when some multipliers are huge. Default: 1e-3.
    pub tol_step: f64,
    /// Declare `Infeasible` when the best first-order decrease of the violation is below this fraction of it. Default: 1e-6.
    pub tol_infeasibility: f64,
    /// Hessian approximation. Default: `HessianMode::Auto`.
    pub hessian: HessianMode,
    /// Powell damping threshold of the BFGS update (N&W 18.2 uses 0.2). Default: 0.2.
    pub bfgs_damping: f64,
    /// Initial penalty `mu` of the ℓ1 merit `f + mu (|c_E|_1 + |c_I^+|_1)`. Default: 1.0.
    pub penalty_initial: f64,
    /// Relative margin added when the penalty is raised above its lower bound (N&W 18.36). Default: 0.1.
    pub penalty_margin: f64,
    /// Armijo sufficient-decrease parameter `eta` in (0, 0.5). Default: 1e-4.
    pub armijo: f64,
    /// Backtracking factor `tau` in (0, 1). Default: 0.5.
    pub backtrack_factor: f64,
    /// Smallest step length before the line search gives up. Default: 1e-10.
    pub min_step: f64,
    /// Try a second-order correction when the full step is rejected (Maratos effect). Default: true.
    pub second_order_correction: bool,
    /// Initial penalty `rho` on the slacks of the elastic QP. Default: 100.0.
    pub elastic_penalty_initial: f64,
    /// Factor by which `rho` grows when the elastic QP needs more weight on feasibility. Default: 10.0.
    pub elastic_penalty_growth: f64,
    /// Largest elastic penalty `rho`. Default: 1e8.
    pub elastic_penalty_max: f64,
    /// Step acceptance. Default: `LineSearchMode::Filter`.
    pub line_search: LineSearchMode,
    /// Solve each QP on a working set of its inequality rows: those with
    /// `c_i / max(1, |grad c_i|) > -t` or a positive multiplier first, then the
    /// rows its step violates, until the step satisfies every row of the QP.
    /// The step is the same as with every row at once; each Clarabel solve sees
    /// fewer rows. A small `t` is cheapest: a few more solves of far smaller QPs
    /// (gait 2 at 0.0002: ~55 rows per solve for ~20 active, 1.5 solves per QP).
    /// `None`: every row in one solve. Default: Some(0.0002).
    pub qp_working_set: Option<f64>,
    /// Constraint screening: only inequalities with `c_i / max(1, |grad c_i|) > -threshold` enter the QP (others are re-added if a trial point violates them). Default: None (all enter).
    pub screening: Option<f64>,
    /// Relative finite-difference step of the default derivatives. Default: 6.055e-6 (`eps^(1/3)`).
    pub fd_step: f64,
    /// Evaluate finite-difference columns in parallel with rayon (same result either way). Default: true.
    pub fd_parallel: bool,
    /// Keep finite-difference points inside the bounds (one-sided at a bound). Default: false.
    pub fd_respect_bounds: bool,
    /// Replace each QP's multipliers by the least-norm ones that keep its KKT conditions
    /// (a second, small Clarabel solve per iteration): where the active constraint
    /// gradients are linearly dependent the interior-point multipliers are arbitrary and
    /// may be huge, and the merit penalty and the scaled KKT test inherit them. On the
    /// gait problems it finds slightly lower optima in more iterations (gait 2, 16 rows,
    /// four starts, the heel landing at rest: -0.5% geometric-mean `C_W` for +41% time;
    /// docs/MODEL.md), so it is off by default. Default: false.
    pub least_norm_multipliers: bool,
    /// Tolerance handed to Clarabel (gap and feasibility). Default: 1e-9.
    pub qp_tolerance: f64,
    /// Maximum number of Clarabel iterations per QP. Default: 200.
    pub qp_max_iterations: u32,
    /// Print the iteration log to stderr. Default: false.
    pub verbose: bool,
}

impl Default for SqpSettings {
    fn default() -> Self {
        SqpSettings {
            max_iterations: 200,
            tol_stationarity: 1e-6,
            tol_feasibility: 1e-6,
            tol_complementarity: 1e-6,
            tol_step: 1e-3,
            tol_infeasibility: 1e-6,
            hessian: HessianMode::Auto,
            bfgs_damping: 0.2,
            penalty_initial: 1.0,
            penalty_margin: 0.1,
            armijo: 1e-4,
            backtrack_factor: 0.5,
            min_step: 1e-10,
            second_order_correction: true,
            line_search: LineSearchMode::Filter,
            qp_working_set: Some(2e-4),
            elastic_penalty_initial: 100.0,
            elastic_penalty_growth: 10.0,
            elastic_penalty_max: 1e8,
            screening: None,
            fd_step: DEFAULT_FD_STEP,
            fd_parallel: true,
            fd_respect_bounds: false,
            least_norm_multipliers: false,
            qp_tolerance: 1e-9,
            qp_max_iterations: 200,
            verbose: false,
        }
    }
}

fn bad(name: &'static str, reason: impl Into<String>) -> SqpError {
    SqpError::InvalidSetting {
        name,
        reason: reason.into(),
    }
}

fn positive(name: &'static str, v: f64) -> Result<(), SqpError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(bad(name, format!("must be finite and > 0, got {v}")))
    }
}

fn open_interval(name: &'static str, v: f64, lo: f64, hi: f64) -> Result<(), SqpError> {
    if v > lo && v < hi {
        Ok(())
    } else {
        Err(bad(name, format!("must lie in ({lo}, {hi}), got {v}")))
    }
}

impl SqpSettings {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), SqpError> {
        if self.max_iterations == 0 {
            return Err(bad("max_iterations", "must be at least 1"));
        }
        positive("tol_stationarity", self.tol_stationarity)?;
        positive("tol_feasibility", self.tol_feasibility)?;
        positive("tol_complementarity", self.tol_complementarity)?;
        positive("tol_infeasibility", self.tol_infeasibility)?;
        positive("tol_step", self.tol_step)?;
        open_interval("bfgs_damping", self.bfgs_damping, 0.0, 1.0)?;
        positive("penalty_initial", self.penalty_initial)?;
        if !(self.penalty_margin.is_finite() && self.penalty_margin >= 0.0) {
            return Err(bad(
                "penalty_margin",
                format!("must be finite and >= 0, got {}", self.penalty_margin),
            ));
        }
        open_interval("armijo", self.armijo, 0.0, 0.5)?;
        open_interval("backtrack_factor", self.backtrack_factor, 0.0, 1.0)?;
        open_interval("min_step", self.min_step, 0.0, 1.0)?;
        positive("elastic_penalty_initial", self.elastic_penalty_initial)?;
        if !(self.elastic_penalty_growth.is_finite() && self.elastic_penalty_growth > 1.0) {
            return Err(bad(
                "elastic_penalty_growth",
                format!(
                    "must be finite and > 1, got {}",
                    self.elastic_penalty_growth
                ),
            ));
        }
        positive("elastic_penalty_max", self.elastic_penalty_max)?;
        if self.elastic_penalty_max < self.elastic_penalty_initial {
            return Err(bad(
                "elastic_penalty_max",
                "must be >= elastic_penalty_initial",
            ));
        }
        if let Some(t) = self.screening {
            positive("screening", t)?;
        }
        if let Some(t) = self.qp_working_set {
            positive("qp_working_set", t)?;
        }
        open_interval("fd_step", self.fd_step, 0.0, 0.1)?;
        open_interval("qp_tolerance", self.qp_tolerance, 0.0, 1e-2)?;
        if self.qp_max_iterations == 0 {
            return Err(bad("qp_max_iterations", "must be at least 1"));
        }
        Ok(())
    }
}
