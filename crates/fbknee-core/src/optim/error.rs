//! Error types: `SqpError` for invalid input to the solver, `EvalError` for a
//! problem that cannot be evaluated at a given point.

use thiserror::Error;

/// Invalid input to [`Solver::solve`](super::Solver::solve).
///
/// Only bad input is reported this way; a run that does not converge is
/// described by [`Status`](super::Status) on the returned solution.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SqpError {
    /// A vector handed to or returned by the problem has the wrong length.
    #[error("dimension mismatch in {what}: expected {expected}, found {found}")]
    DimensionMismatch {
        /// Which quantity has the wrong size (e.g. `"x0"`, `"lower bounds"`).
        what: &'static str,
        /// Size implied by `Nlp::n`, `Nlp::n_eq` or `Nlp::n_ineq`.
        expected: usize,
        /// Size actually found.
        found: usize,
    },
    /// The starting point holds a NaN or an infinity.
    #[error("x0[{index}] is not finite ({value})")]
    NonFiniteStart {
        /// Index of the offending component.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// A bound is NaN.
    #[error("bound on variable {index} is NaN")]
    NanBound {
        /// Index of the variable.
        index: usize,
    },
    /// `lower > upper`, `lower = +inf` or `upper = -inf` for some variable.
    #[error("inconsistent bounds on variable {index}: lower {lower}, upper {upper}")]
    InvertedBounds {
        /// Index of the variable.
        index: usize,
        /// Its lower bound.
        lower: f64,
        /// Its upper bound.
        upper: f64,
    },
    /// A setting is out of its valid range, or incompatible with the problem.
    #[error("invalid setting `{name}`: {reason}")]
    InvalidSetting {
        /// Name of the field of [`SqpSettings`](super::SqpSettings).
        name: &'static str,
        /// Why it was rejected.
        reason: String,
    },
}

/// The problem cannot be evaluated at the requested point.
///
/// The solver treats this as a rejected trial point and backtracks; only at
/// the starting point does it end the run (status
/// [`EvaluationFailed`](super::Status::EvaluationFailed)).
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum EvalError {
    /// The model is undefined here (e.g. the mechanism cannot be assembled).
    #[error("cannot evaluate: {0}")]
    Undefined(String),
    /// A value came out NaN or infinite.
    #[error("non-finite value in {0}")]
    NonFinite(&'static str),
    /// Finite differences failed on both sides of a variable.
    #[error("finite differences failed for variable {index}: {reason}")]
    FiniteDifference {
        /// Index of the variable whose column could not be formed.
        index: usize,
        /// The evaluation error met on the last side tried.
        reason: String,
    },
}

impl EvalError {
    /// Shorthand for [`EvalError::Undefined`].
    pub fn undefined(msg: impl Into<String>) -> Self {
        EvalError::Undefined(msg.into())
    }
}
