//! Problem definition: the [`Nlp`] trait the solver minimises, and the
//! preallocated buffers ([`Values`], [`Derivatives`]) it fills.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use super::error::EvalError;
use super::fd;

/// Which family a constraint belongs to (used for naming and reporting).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ConstraintKind {
    /// An equality `c_E(x)_i = 0`.
    Equality,
    /// An inequality `c_I(x)_i <= 0`.
    Inequality,
}

/// Objective and constraint values at one point.
#[derive(Debug, Clone, PartialEq)]
pub struct Values {
    /// Objective `f(x)`.
    pub f: f64,
    /// Equality constraint values `c_E(x)` (feasible when zero).
    pub eq: DVector<f64>,
    /// Inequality constraint values `c_I(x)` (feasible when `<= 0`).
    pub ineq: DVector<f64>,
}

impl Values {
    /// Zero-filled buffer for `n_eq` equalities and `n_ineq` inequalities.
    pub fn new(n_eq: usize, n_ineq: usize) -> Self {
        Values {
            f: 0.0,
            eq: DVector::zeros(n_eq),
            ineq: DVector::zeros(n_ineq),
        }
    }

    /// Largest constraint violation `max(|c_E|_inf, max_i max(c_I,i, 0))`.
    pub fn max_violation(&self) -> f64 {
        let e = self.eq.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        self.ineq.iter().fold(e, |a, v| a.max(*v))
    }

    /// ℓ1 violation `|c_E|_1 + sum_i max(c_I,i, 0)`.
    pub fn l1_violation(&self) -> f64 {
        self.eq.iter().map(|v| v.abs()).sum::<f64>()
            + self.ineq.iter().map(|v| v.max(0.0)).sum::<f64>()
    }

    /// True when `f` and every constraint value are finite.
    pub fn is_finite(&self) -> bool {
        self.f.is_finite()
            && self.eq.iter().all(|v| v.is_finite())
            && self.ineq.iter().all(|v| v.is_finite())
    }

    /// True when the buffer still has the given sizes.
    pub fn has_shape(&self, n_eq: usize, n_ineq: usize) -> bool {
        self.eq.len() == n_eq && self.ineq.len() == n_ineq
    }
}

/// Options read by the default finite-difference [`Nlp::derivatives`].
///
/// The solver sets them from [`SqpSettings`](super::SqpSettings) before each call.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FdOptions {
    /// Relative step: `h_j = step * max(1, |x_j|)`.
    pub step: f64,
    /// Evaluate the columns on rayon's thread pool (results do not depend on it).
    pub parallel: bool,
    /// Never evaluate outside the bounds: one-sided differences at a bound.
    pub respect_bounds: bool,
}

impl Default for FdOptions {
    fn default() -> Self {
        FdOptions {
            step: fd::DEFAULT_FD_STEP,
            parallel: true,
            respect_bounds: false,
        }
    }
}

/// First derivatives at one point (dense).
#[derive(Debug, Clone, PartialEq)]
pub struct Derivatives {
    /// Gradient of the objective, length `n`.
    pub grad: DVector<f64>,
    /// Jacobian of `c_E`, `n_eq x n`.
    pub jac_eq: DMatrix<f64>,
    /// Jacobian of `c_I`, `n_ineq x n`.
    pub jac_ineq: DMatrix<f64>,
    /// Options for the default finite-difference implementation.
    pub fd: FdOptions,
}

impl Derivatives {
    /// Zero-filled buffer for a problem of the given sizes.
    pub fn new(n: usize, n_eq: usize, n_ineq: usize) -> Self {
        Derivatives {
            grad: DVector::zeros(n),
            jac_eq: DMatrix::zeros(n_eq, n),
            jac_ineq: DMatrix::zeros(n_ineq, n),
            fd: FdOptions::default(),
        }
    }

    /// True when every entry is finite.
    pub fn is_finite(&self) -> bool {
        self.grad.iter().all(|v| v.is_finite())
            && self.jac_eq.iter().all(|v| v.is_finite())
            && self.jac_ineq.iter().all(|v| v.is_finite())
    }

    /// True when the buffer still has the given sizes.
    pub fn has_shape(&self, n: usize, n_eq: usize, n_ineq: usize) -> bool {
        self.grad.len() == n
            && self.jac_eq.shape() == (n_eq, n)
            && self.jac_ineq.shape() == (n_ineq, n)
    }
}

/// Residuals `r(x)` and their Jacobian `J_r(x)` (`len(r) x n`), for
/// objectives of the form `f(x) = sum_k r_k(x)^2`.
pub type ResidualsResult = Result<(Vec<f64>, DMatrix<f64>), EvalError>;

/// A smooth nonlinear program
/// `min f(x)  s.t.  c_E(x) = 0,  c_I(x) <= 0,  l <= x <= u`.
///
/// The trait is object safe and `Sync`, so `&dyn Nlp` can be handed to the
/// solver and evaluated from rayon threads by the finite-difference helper.
pub trait Nlp: Sync {
    /// Number of variables `n`.
    fn n(&self) -> usize;

    /// Number of equality constraints `c_E(x) = 0`.
    fn n_eq(&self) -> usize;

    /// Number of inequality constraints `c_I(x) <= 0`.
    fn n_ineq(&self) -> usize;

    /// Lower and upper bounds on `x`, each of length `n`; entries may be `±inf`.
    fn bounds(&self) -> (Vec<f64>, Vec<f64>);

    /// Fills `f`, `c_E`, `c_I` at `x`.
    ///
    /// An `Err` means "cannot evaluate here": the solver treats the point as
    /// a rejected trial point and backtracks; it never aborts because of it.
    fn evaluate(&self, x: &[f64], out: &mut Values) -> Result<(), EvalError>;

    /// Fills the gradient of `f` and the Jacobians of `c_E`, `c_I` at `x`.
    ///
    /// The default uses central finite differences
    /// ([`fd::finite_difference_derivatives`]) with the options in `out.fd`.
    fn derivatives(&self, x: &[f64], out: &mut Derivatives) -> Result<(), EvalError> {
        let opts = out.fd;
        fd::finite_difference_derivatives(self, x, &opts, out)
    }

    /// Optional least-squares structure: if `f(x) = sum_k r_k(x)^2`, return
    /// `Some(Ok((r, J_r)))` so the solver may use the Gauss–Newton Hessian
    /// `2 J_r^T J_r`. The default is `None` (no such structure).
    fn residuals(&self, _x: &[f64]) -> Option<ResidualsResult> {
        None
    }

    /// Name of constraint `i` of the given kind, for reports. Default: `c_E[i]` / `c_I[i]`.
    fn constraint_name(&self, kind: ConstraintKind, i: usize) -> String {
        match kind {
            ConstraintKind::Equality => format!("c_E[{i}]"),
            ConstraintKind::Inequality => format!("c_I[{i}]"),
        }
    }

    /// Whether the caller asked the solver to stop (checked once per iteration; the
    /// solver then ends with [`Status::Interrupted`](super::Status::Interrupted) and its
    /// best point). Default: never.
    fn interrupted(&self) -> bool {
        false
    }

    /// Name of variable `j`, for reports. Default: `x[j]`.
    fn variable_name(&self, j: usize) -> String {
        format!("x[{j}]")
    }
}
