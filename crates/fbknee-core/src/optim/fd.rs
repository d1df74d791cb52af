//! Finite-difference derivative helpers: the default implementation of
//! [`Nlp::derivatives`], generic gradient/Jacobian helpers, and a checker
//! comparing analytic derivatives against finite differences.
//!
//! Every column is computed independently with the same arithmetic, so the
//! result is bit-for-bit identical whether it runs serially or on rayon's
//! thread pool, and whatever that pool's size.

use std::sync::OnceLock;

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::error::EvalError;
use super::problem::{ConstraintKind, Derivatives, FdOptions, Nlp, Values};

/// Default relative step, `eps^(1/3)` (optimal for central differences).
pub const DEFAULT_FD_STEP: f64 = 6.055_454_452_393_343e-6;

/// One finite-difference column: `d f / d x_j`, `d c_E / d x_j`, `d c_I / d x_j`.
struct Column {
    grad: f64,
    eq: Vec<f64>,
    ineq: Vec<f64>,
}

/// Per-thread scratch buffers.
struct Scratch {
    x: Vec<f64>,
    a: Values,
    b: Values,
}

impl Scratch {
    fn new(x: &[f64], m_eq: usize, m_ineq: usize) -> Self {
        Scratch {
            x: x.to_vec(),
            a: Values::new(m_eq, m_ineq),
            b: Values::new(m_eq, m_ineq),
        }
    }
}

/// The vector function being differentiated, with its output sizes and bounds.
struct Target<'a, E: ?Sized> {
    eval: &'a E,
    m_eq: usize,
    m_ineq: usize,
    bounds: Option<(&'a [f64], &'a [f64])>,
    opts: FdOptions,
}

impl<E> Target<'_, E>
where
    E: Fn(&[f64], &mut Values) -> Result<(), EvalError> + Sync + ?Sized,
{
    /// Evaluates into `out`, turning wrong sizes and non-finite values into errors.
    fn eval(&self, x: &[f64], out: &mut Values) -> Result<(), EvalError> {
        (self.eval)(x, out)?;
        if !out.has_shape(self.m_eq, self.m_ineq) {
            return Err(EvalError::undefined(
                "evaluate changed the size of its output",
            ));
        }
        if !out.is_finite() {
            return Err(EvalError::NonFinite("function values"));
        }
        Ok(())
    }

    /// Evaluates at `x` with component `j` replaced by `t`.
    fn eval_moved(
        &self,
        sc_x: &mut [f64],
        j: usize,
        t: f64,
        out: &mut Values,
    ) -> Result<(), EvalError> {
        if let Some((l, u)) = self.bounds {
            if self.opts.respect_bounds && (t < l[j] || t > u[j]) {
                return Err(EvalError::undefined(
                    "finite-difference point outside the bounds",
                ));
            }
        }
        let old = sc_x[j];
        sc_x[j] = t;
        let r = self.eval(sc_x, out);
        sc_x[j] = old;
        r
    }

    /// Central difference for column `j`, falling back to a one-sided
    /// three-point formula (then a two-point one) when one side cannot be
    /// evaluated (or lies outside the bounds with `respect_bounds`).
    fn column(
        &self,
        x: &[f64],
        j: usize,
        base: &OnceLock<Option<Values>>,
        sc: &mut Scratch,
    ) -> Result<Column, EvalError> {
        let xj = x[j];
        let h = self.opts.step * xj.abs().max(1.0);
        let (xp, xm) = (xj + h, xj - h);
        let rp = self.eval_moved(&mut sc.x, j, xp, &mut sc.a);
        let rm = self.eval_moved(&mut sc.x, j, xm, &mut sc.b);
        let forward = match (rp, rm) {
            (Ok(()), Ok(())) => {
                let d = xp - xm;
                return Ok(combine(&[(1.0 / d, &sc.a), (-1.0 / d, &sc.b)]));
            }
            (Ok(()), Err(_)) => true,
            (Err(_), Ok(())) => false,
            (Err(_), Err(e)) => {
                return Err(EvalError::FiniteDifference {
                    index: j,
                    reason: e.to_string(),
                });
            }
        };
        // One-sided: the good evaluation at x + s h is moved into `sc.a`.
        if !forward {
            std::mem::swap(&mut sc.a, &mut sc.b);
        }
        let s = if forward { 1.0 } else { -1.0 };
        let x1 = xj + s * h;
        let v0 = base
            .get_or_init(|| {
                let mut v = Values::new(self.m_eq, self.m_ineq);
                self.eval(x, &mut v).ok().map(|_| v)
            })
            .as_ref()
            .ok_or_else(|| EvalError::FiniteDifference {
                index: j,
                reason: "cannot evaluate at the base point".into(),
            })?;
        let h1 = x1 - xj;
        if self
            .eval_moved(&mut sc.x, j, xj + 2.0 * s * h, &mut sc.b)
            .is_ok()
        {
            // (-3 f0 + 4 f1 - f2) / (2 h1)
            let d = 2.0 * h1;
            Ok(combine(&[
                (-3.0 / d, v0),
                (4.0 / d, &sc.a),
                (-1.0 / d, &sc.b),
            ]))
        } else {
            Ok(combine(&[(-1.0 / h1, v0), (1.0 / h1, &sc.a)]))
        }
    }

    /// Fills `grad`, `jac_eq`, `jac_ineq` column by column.
    fn run(
        &self,
        x: &[f64],
        grad: &mut [f64],
        jac_eq: &mut DMatrix<f64>,
        jac_ineq: &mut DMatrix<f64>,
    ) -> Result<(), EvalError> {
        let n = x.len();
        let base = OnceLock::new();
        if self.opts.parallel && n > 1 {
            let cols: Vec<Result<Column, EvalError>> = (0..n)
                .into_par_iter()
                .map_init(
                    || Scratch::new(x, self.m_eq, self.m_ineq),
                    |sc, j| self.column(x, j, &base, sc),
                )
                .collect();
            for (j, c) in cols.into_iter().enumerate() {
                store(j, &c?, grad, jac_eq, jac_ineq);
            }
        } else {
            let mut sc = Scratch::new(x, self.m_eq, self.m_ineq);
            for j in 0..n {
                let c = self.column(x, j, &base, &mut sc)?;
                store(j, &c, grad, jac_eq, jac_ineq);
            }
        }
        Ok(())
    }
}

fn store(
    j: usize,
    c: &Column,
    grad: &mut [f64],
    jac_eq: &mut DMatrix<f64>,
    jac_ineq: &mut DMatrix<f64>,
) {
    if let Some(g) = grad.get_mut(j) {
        *g = c.grad;
    }
    for (i, v) in c.eq.iter().enumerate() {
        jac_eq[(i, j)] = *v;
    }
    for (i, v) in c.ineq.iter().enumerate() {
        jac_ineq[(i, j)] = *v;
    }
}

/// Linear combination `sum_k w_k v_k` of value buffers, as a column
/// (terms are added in the given order, so the result is reproducible).
fn combine(terms: &[(f64, &Values)]) -> Column {
    let (m_eq, m_ineq) = (terms[0].1.eq.len(), terms[0].1.ineq.len());
    let mut col = Column {
        grad: 0.0,
        eq: vec![0.0; m_eq],
        ineq: vec![0.0; m_ineq],
    };
    for (w, v) in terms {
        col.grad += w * v.f;
        for (c, e) in col.eq.iter_mut().zip(v.eq.iter()) {
            *c += w * e;
        }
        for (c, e) in col.ineq.iter_mut().zip(v.ineq.iter()) {
            *c += w * e;
        }
    }
    col
}

/// Central finite-difference gradient and Jacobians of `nlp` at `x`
/// (the default [`Nlp::derivatives`]); `2 n` evaluations, or more near a
/// point where one side cannot be evaluated.
///
/// `out` must have the sizes of `nlp`; it is fully overwritten on success.
pub fn finite_difference_derivatives<P: Nlp + ?Sized>(
    nlp: &P,
    x: &[f64],
    opts: &FdOptions,
    out: &mut Derivatives,
) -> Result<(), EvalError> {
    let (n, m_eq, m_ineq) = (nlp.n(), nlp.n_eq(), nlp.n_ineq());
    if x.len() != n || !out.has_shape(n, m_eq, m_ineq) {
        return Err(EvalError::undefined("finite differences: size mismatch"));
    }
    let eval = |z: &[f64], v: &mut Values| nlp.evaluate(z, v);
    let bounds = if opts.respect_bounds {
        Some(nlp.bounds())
    } else {
        None
    };
    if let Some((l, u)) = &bounds {
        if l.len() != n || u.len() != n {
            return Err(EvalError::undefined(
                "finite differences: bounds size mismatch",
            ));
        }
    }
    let target = Target {
        eval: &eval,
        m_eq,
        m_ineq,
        bounds: bounds.as_ref().map(|(l, u)| (l.as_slice(), u.as_slice())),
        opts: *opts,
    };
    let Derivatives {
        grad,
        jac_eq,
        jac_ineq,
        ..
    } = out;
    target.run(x, grad.as_mut_slice(), jac_eq, jac_ineq)
}

/// Central finite-difference gradient of a scalar function.
pub fn gradient<F>(f: F, x: &[f64], opts: &FdOptions) -> Result<DVector<f64>, EvalError>
where
    F: Fn(&[f64]) -> Result<f64, EvalError> + Sync,
{
    let eval = |z: &[f64], v: &mut Values| {
        v.f = f(z)?;
        Ok(())
    };
    let target = Target {
        eval: &eval,
        m_eq: 0,
        m_ineq: 0,
        bounds: None,
        opts: *opts,
    };
    let mut g = DVector::zeros(x.len());
    let (mut a, mut b) = (DMatrix::zeros(0, x.len()), DMatrix::zeros(0, x.len()));
    target.run(x, g.as_mut_slice(), &mut a, &mut b)?;
    Ok(g)
}

/// Central finite-difference Jacobian (`m x n`) of a vector function that
/// writes its `m` outputs into the given buffer.
pub fn jacobian<F>(f: F, x: &[f64], m: usize, opts: &FdOptions) -> Result<DMatrix<f64>, EvalError>
where
    F: Fn(&[f64], &mut DVector<f64>) -> Result<(), EvalError> + Sync,
{
    let eval = |z: &[f64], v: &mut Values| f(z, &mut v.eq);
    let target = Target {
        eval: &eval,
        m_eq: m,
        m_ineq: 0,
        bounds: None,
        opts: *opts,
    };
    let mut g = vec![0.0; 0];
    let mut jac = DMatrix::zeros(m, x.len());
    let mut empty = DMatrix::zeros(0, x.len());
    target.run(x, &mut g, &mut jac, &mut empty)?;
    Ok(jac)
}

/// Outcome of [`check_derivatives`]: the largest discrepancy between the
/// problem's own derivatives and finite differences, each measured as
/// `|analytic - fd| / max(1, |analytic|)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DerivativeCheck {
    /// Largest error in the objective gradient.
    pub grad_error: f64,
    /// Largest error in the equality Jacobian.
    pub jac_eq_error: f64,
    /// Largest error in the inequality Jacobian.
    pub jac_ineq_error: f64,
    /// Where the largest error overall is: (row name, variable name, error).
    pub worst: Option<(String, String, f64)>,
}

impl DerivativeCheck {
    /// Largest of the three errors.
    pub fn max_error(&self) -> f64 {
        self.grad_error
            .max(self.jac_eq_error)
            .max(self.jac_ineq_error)
    }
}

/// Largest error so far: (row, None = objective; column; error).
type Worst = (Option<(ConstraintKind, usize)>, usize, f64);

/// Compares `nlp.derivatives` (the analytic derivatives, if implemented)
/// with central finite differences at `x`.
pub fn check_derivatives<P: Nlp + ?Sized>(
    nlp: &P,
    x: &[f64],
    opts: &FdOptions,
) -> Result<DerivativeCheck, EvalError> {
    let (n, m_eq, m_ineq) = (nlp.n(), nlp.n_eq(), nlp.n_ineq());
    let mut analytic = Derivatives::new(n, m_eq, m_ineq);
    analytic.fd = *opts;
    nlp.derivatives(x, &mut analytic)?;
    if !analytic.has_shape(n, m_eq, m_ineq) {
        return Err(EvalError::undefined(
            "derivatives changed the size of its output",
        ));
    }
    let mut numeric = Derivatives::new(n, m_eq, m_ineq);
    finite_difference_derivatives(nlp, x, opts, &mut numeric)?;
    let rel = |a: f64, b: f64| (a - b).abs() / a.abs().max(1.0);
    // worst: (row: None = objective, Some((kind, i))), column, error
    let mut worst: Option<Worst> = None;
    let mut grad_error = 0.0_f64;
    for j in 0..n {
        let e = rel(analytic.grad[j], numeric.grad[j]);
        grad_error = grad_error.max(e);
        if worst.is_none_or(|w| e > w.2) {
            worst = Some((None, j, e));
        }
    }
    let mut jac_err = |a: &DMatrix<f64>, b: &DMatrix<f64>, kind: ConstraintKind| {
        let mut m = 0.0_f64;
        for j in 0..a.ncols() {
            for i in 0..a.nrows() {
                let e = rel(a[(i, j)], b[(i, j)]);
                m = m.max(e);
                if worst.is_none_or(|w| e > w.2) {
                    worst = Some((Some((kind, i)), j, e));
                }
            }
        }
        m
    };
    let jac_eq_error = jac_err(&analytic.jac_eq, &numeric.jac_eq, ConstraintKind::Equality);
    let jac_ineq_error = jac_err(
        &analytic.jac_ineq,
        &numeric.jac_ineq,
        ConstraintKind::Inequality,
    );
    let worst = worst.map(|(row, j, e)| {
        let row = match row {
            None => "f".to_string(),
            Some((kind, i)) => nlp.constraint_name(kind, i),
        };
        (row, nlp.variable_name(j), e)
    });
    Ok(DerivativeCheck {
        grad_error,
        jac_eq_error,
        jac_ineq_error,
        worst,
    })
}
