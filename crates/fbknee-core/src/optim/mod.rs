//! A sequential quadratic programming (SQP) solver for small dense
//! nonlinear programs
//!
//! ```text
//! min f(x)  s.t.  c_E(x) = 0,  c_I(x) <= 0,  l <= x <= u
//! ```
//!
//! that is, in LaTeX,
//!
//! $$
//! \min_{x \in \mathbb{R}^n} f(x) \quad \text{s.t.} \quad
//! c_{\mathcal{E}}(x) = 0,\quad c_{\mathcal{I}}(x) \le 0,\quad l \le x \le u,
//! $$
//!
//! with $f:\mathbb{R}^n\to\mathbb{R}$, $c_{\mathcal{E}}:\mathbb{R}^n\to\mathbb{R}^{m_E}$,
//! $c_{\mathcal{I}}:\mathbb{R}^n\to\mathbb{R}^{m_I}$ smooth and $l_j \in [-\infty, \infty)$,
//! $u_j \in (-\infty, \infty]$. The Lagrangian is
//! $L(x,\lambda,\mu) = f(x) + \lambda_E^\top c_E(x) + \lambda_I^\top c_I(x) + \mu^\top x$
//! with $\lambda_I \ge 0$ and $\mu_j \ge 0$ at an active upper bound, $\le 0$ at a lower one.
//!
//! The method follows Nocedal & Wright, *Numerical Optimization*, ch. 18:
//!
//! * each iteration solves the QP
//!   $\min_p \tfrac12 p^\top H p + \nabla f^\top p$ s.t.
//!   $c_E + J_E p = 0$, $c_I + J_I p \le 0$, $l - x \le p \le u - x$
//!   with [Clarabel](https://docs.rs/clarabel) (module `qp`), on a working set
//!   of the inequality rows that grows until the step satisfies all of them
//!   (the same step, fewer rows per solve: [`SqpSettings::qp_working_set`]);
//! * if the linearisation is inconsistent, an elastic QP (SNOPT style) with
//!   slacks penalised by $\rho \sum (v + w)$ gives the step; a point of
//!   nonzero violation that is stationary for the violation is reported as
//!   [`Status::Infeasible`];
//! * $H$ is a Powell-damped BFGS approximation of $\nabla^2_{xx} L$, or, when
//!   [`Nlp::residuals`] is provided, the structured secant model
//!   $2 J_r^\top J_r + A$ whose correction $A$ makes the whole model satisfy
//!   the Lagrangian's secant condition (or the plain Gauss–Newton variant with
//!   BFGS on the constraint part only; [`HessianMode`]);
//! * the step is globalised by a backtracking filter line search on
//!   (violation, $f$) (Wächter & Biegler 2005), falling back to backtracking
//!   on the ℓ1 merit $\phi(x;\mu) = f + \mu(\|c_E\|_1 + \|c_I^+\|_1)$
//!   ([`LineSearchMode`]), both with a second-order correction against the
//!   Maratos effect;
//! * iterates always satisfy the bounds; the run stops on scaled KKT residuals and a
//!   vanishing QP step ([`SqpSettings::tol_step`]).
//!
//! Usage: implement [`Nlp`] (derivatives default to finite differences, see
//! [`fd`]) and call [`Solver::solve`] with [`SqpSettings`]; the result is an
//! [`SqpSolution`] whose [`Status`] says how the run ended. `Err` is returned
//! only for invalid input ([`SqpError`]).
#![warn(missing_docs)]

pub mod bfgs;
pub mod error;
pub mod fd;
mod merit;
pub mod problem;
mod qp;
pub mod settings;
pub mod solution;
pub mod solver;

pub use bfgs::{BfgsUpdate, DampedBfgs};
pub use error::{EvalError, SqpError};
pub use fd::{check_derivatives, finite_difference_derivatives, DerivativeCheck};
pub use problem::{ConstraintKind, Derivatives, FdOptions, Nlp, ResidualsResult, Values};
pub use qp::QpStatus;
pub use settings::{HessianMode, LineSearchMode, SqpSettings};
pub use solution::{
    BestPoint, ConstraintViolation, IterationRecord, KktResiduals, SqpSolution, Status, TimeSplit,
};
pub use solver::{solve, Solver};
