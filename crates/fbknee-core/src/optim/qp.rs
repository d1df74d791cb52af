//! QP subproblems: assembles the (optionally elastic) SQP subproblem in
//! Clarabel's conic form `min 1/2 z'Pz + q'z  s.t.  Az + s = b, s in K` and
//! extracts the step and multipliers.
//!
//! Layout. Variables: the step `p` (n), then in elastic mode slacks `v, w`
//! for every equality and `v` for every QP inequality. Rows, zero cone first:
//! linearised equalities, fixed variables; then the nonnegative cone:
//! linearised inequalities, upper bounds, lower bounds, slack signs.
//! The CSC structure is built by hand with explicit zeros (never via
//! `CscMatrix::from`, which drops them), and `P` holds the upper triangle
//! only, which is all Clarabel reads.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// Bounds of magnitude at least this are treated as infinite.
pub(crate) const INF_BOUND: f64 = 1e20;

/// Outcome of one QP solve, as recorded in the iteration log.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum QpStatus {
    /// Clarabel reported `Solved`.
    Solved,
    /// Clarabel reported reduced accuracy (`AlmostSolved`, or a stop with small residuals).
    Inaccurate,
    /// The linearised constraints were inconsistent; the elastic QP gave the step.
    Elastic,
    /// The QP could not be solved.
    Failed,
    /// No QP was solved in this record.
    None,
}

/// Data of one subproblem (references only: copying it is cheap). Constraint rows:
/// `c_eq + J_eq p = 0`, `c_ineq[r] + J_ineq[r,:] p <= 0` for `r` in `rows`,
/// `lower <= p <= upper`.
#[derive(Clone, Copy)]
pub(crate) struct QpProblem<'a> {
    /// Curvature `H` (None: zero, i.e. an LP).
    pub h: Option<&'a DMatrix<f64>>,
    /// Linear term `g` (None: zero).
    pub g: Option<&'a DVector<f64>>,
    pub c_eq: &'a DVector<f64>,
    pub jac_eq: &'a DMatrix<f64>,
    /// Inequality constants, full length (only `rows` are used).
    pub c_ineq: &'a DVector<f64>,
    pub jac_ineq: &'a DMatrix<f64>,
    pub rows: &'a [usize],
    pub lower: &'a [f64],
    pub upper: &'a [f64],
    /// Elastic mode: ℓ1 penalty weight on the constraint slacks.
    pub elastic: Option<f64>,
}

/// Result of one subproblem.
#[derive(Debug, Clone)]
pub(crate) struct QpResult {
    pub p: DVector<f64>,
    pub lam_eq: DVector<f64>,
    /// Full length; zero for rows not in the QP.
    pub lam_ineq: DVector<f64>,
    /// `z_upper - z_lower` (or the fixed-variable multiplier).
    pub mu_bounds: DVector<f64>,
    pub outcome: QpOutcome,
    /// ℓ1 violation of the linearised QP rows at `p`.
    pub lin_violation: f64,
}

/// How the QP solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum QpOutcome {
    Solved,
    Inaccurate,
    Infeasible,
    Failed,
}

/// Reusable buffers for assembling subproblems.
#[derive(Debug)]
pub(crate) struct QpWorkspace {
    n: usize,
    a_colptr: Vec<usize>,
    a_rowval: Vec<usize>,
    a_nzval: Vec<f64>,
    p_colptr: Vec<usize>,
    p_rowval: Vec<usize>,
    p_nzval: Vec<f64>,
    q: Vec<f64>,
    b: Vec<f64>,
    fixed_row: Vec<Option<usize>>,
    upper_row: Vec<Option<usize>>,
    lower_row: Vec<Option<usize>>,
    pub tolerance: f64,
    pub max_iter: u32,
    pub solves: usize,
}

impl QpWorkspace {
    pub(crate) fn new(n: usize, tolerance: f64, max_iter: u32) -> Self {
        QpWorkspace {
            n,
            a_colptr: Vec::new(),
            a_rowval: Vec::new(),
            a_nzval: Vec::new(),
            p_colptr: Vec::new(),
            p_rowval: Vec::new(),
            p_nzval: Vec::new(),
            q: Vec::new(),
            b: Vec::new(),
            fixed_row: vec![None; n],
            upper_row: vec![None; n],
            lower_row: vec![None; n],
            tolerance,
            max_iter,
            solves: 0,
        }
    }

    /// Solves the subproblem; never panics (a Clarabel panic becomes `Failed`).
    pub(crate) fn solve(&mut self, qp: &QpProblem) -> QpResult {
        let n = self.n;
        let m_eq = qp.c_eq.len();
        let k = qp.rows.len();
        let n_slack = if qp.elastic.is_some() {
            2 * m_eq + k
        } else {
            0
        };
        let nv = n + n_slack;

        // --- row numbering
        let mut row = m_eq;
        for j in 0..n {
            let fixed = qp.lower[j] == qp.upper[j];
            self.fixed_row[j] = if fixed {
                row += 1;
                Some(row - 1)
            } else {
                None
            };
        }
        let n_zero = row;
        let ineq_base = row;
        row += k;
        for j in 0..n {
            self.upper_row[j] = if self.fixed_row[j].is_none() && qp.upper[j] < INF_BOUND {
                row += 1;
                Some(row - 1)
            } else {
                None
            };
        }
        for j in 0..n {
            self.lower_row[j] = if self.fixed_row[j].is_none() && qp.lower[j] > -INF_BOUND {
                row += 1;
                Some(row - 1)
            } else {
                None
            };
        }
        let slack_base = row;
        let m = row + n_slack;

        let mut result = QpResult {
            p: DVector::zeros(n),
            lam_eq: DVector::zeros(m_eq),
            lam_ineq: DVector::zeros(qp.c_ineq.len()),
            mu_bounds: DVector::zeros(n),
            outcome: QpOutcome::Failed,
            lin_violation: 0.0,
        };

        // --- b
        self.b.clear();
        self.b.extend(qp.c_eq.iter().map(|c| -c));
        for j in 0..n {
            if self.fixed_row[j].is_some() {
                self.b.push(qp.upper[j]);
            }
        }
        self.b.extend(qp.rows.iter().map(|&r| -qp.c_ineq[r]));
        for j in 0..n {
            if self.upper_row[j].is_some() {
                self.b.push(qp.upper[j]);
            }
        }
        for j in 0..n {
            if self.lower_row[j].is_some() {
                self.b.push(-qp.lower[j]);
            }
        }
        self.b.extend(std::iter::repeat_n(0.0, n_slack));

        // --- q
        self.q.clear();
        match qp.g {
            Some(g) => self.q.extend(g.iter()),
            None => self.q.extend(std::iter::repeat_n(0.0, n)),
        }
        self.q
            .extend(std::iter::repeat_n(qp.elastic.unwrap_or(0.0), n_slack));

        let all_finite = self.b.iter().chain(self.q.iter()).all(|v| v.is_finite())
            && qp.jac_eq.iter().all(|v| v.is_finite())
            && qp
                .rows
                .iter()
                .all(|&r| qp.jac_ineq.row(r).iter().all(|v| v.is_finite()))
            && qp.h.is_none_or(|h| h.iter().all(|v| v.is_finite()));
        if !all_finite {
            return result;
        }

        // --- no variables: the constant rows are either satisfied or not
        if nv == 0 {
            let ok = self.b[..n_zero].iter().all(|b| b.abs() <= self.tolerance)
                && self.b[n_zero..].iter().all(|b| *b >= -self.tolerance);
            result.outcome = if ok {
                QpOutcome::Solved
            } else {
                QpOutcome::Infeasible
            };
            return result;
        }

        // --- unconstrained: solve H p = -g directly
        if m == 0 {
            if let (Some(h), Some(g)) = (qp.h, qp.g) {
                if let Some(ch) = h.clone().cholesky() {
                    result.p = -ch.solve(g);
                    result.outcome = QpOutcome::Solved;
                }
            } else {
                result.outcome = QpOutcome::Solved;
            }
            return result;
        }

        // --- A (column major, rows increasing inside each column, explicit zeros kept)
        self.a_colptr.clear();
        self.a_rowval.clear();
        self.a_nzval.clear();
        self.a_colptr.push(0);
        for j in 0..n {
            for i in 0..m_eq {
                self.a_rowval.push(i);
                self.a_nzval.push(qp.jac_eq[(i, j)]);
            }
            if let Some(r) = self.fixed_row[j] {
                self.a_rowval.push(r);
                self.a_nzval.push(1.0);
            }
            for (t, &r) in qp.rows.iter().enumerate() {
                self.a_rowval.push(ineq_base + t);
                self.a_nzval.push(qp.jac_ineq[(r, j)]);
            }
            if let Some(r) = self.upper_row[j] {
                self.a_rowval.push(r);
                self.a_nzval.push(1.0);
            }
            if let Some(r) = self.lower_row[j] {
                self.a_rowval.push(r);
                self.a_nzval.push(-1.0);
            }
            self.a_colptr.push(self.a_rowval.len());
        }
        if qp.elastic.is_some() {
            // equality i: c + J p = v - w  ->  J p - v + w = -c
            for i in 0..m_eq {
                for sign in [-1.0, 1.0] {
                    let col = self.a_colptr.len() - 1 - n;
                    self.a_rowval.extend([i, slack_base + col]);
                    self.a_nzval.extend([sign, -1.0]);
                    self.a_colptr.push(self.a_rowval.len());
                }
            }
            // inequality t: c + J p <= v  ->  J p - v <= -c
            for t in 0..k {
                let col = self.a_colptr.len() - 1 - n;
                self.a_rowval.extend([ineq_base + t, slack_base + col]);
                self.a_nzval.extend([-1.0, -1.0]);
                self.a_colptr.push(self.a_rowval.len());
            }
        }

        // --- P: upper triangle of H only
        self.p_colptr.clear();
        self.p_rowval.clear();
        self.p_nzval.clear();
        self.p_colptr.push(0);
        for j in 0..nv {
            if let (Some(h), true) = (qp.h, j < n) {
                for i in 0..=j {
                    self.p_rowval.push(i);
                    self.p_nzval.push(0.5 * (h[(i, j)] + h[(j, i)]));
                }
            }
            self.p_colptr.push(self.p_rowval.len());
        }

        let mut cones = Vec::with_capacity(2);
        if n_zero > 0 {
            cones.push(SupportedConeT::ZeroConeT(n_zero));
        }
        if m > n_zero {
            cones.push(SupportedConeT::NonnegativeConeT(m - n_zero));
        }

        let a_mat = CscMatrix::new(
            m,
            nv,
            std::mem::take(&mut self.a_colptr),
            std::mem::take(&mut self.a_rowval),
            std::mem::take(&mut self.a_nzval),
        );
        let p_mat = CscMatrix::new(
            nv,
            nv,
            std::mem::take(&mut self.p_colptr),
            std::mem::take(&mut self.p_rowval),
            std::mem::take(&mut self.p_nzval),
        );

        // Clarabel prints by default: verbose must be switched off explicitly.
        let settings = DefaultSettings::<f64> {
            verbose: false,
            max_iter: self.max_iter,
            tol_gap_abs: self.tolerance,
            tol_gap_rel: self.tolerance,
            tol_feas: self.tolerance,
            presolve_enable: false,
            ..DefaultSettings::default()
        };

        self.solves += 1;
        let (q, b) = (&self.q, &self.b);
        let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            let mut solver = DefaultSolver::new(&p_mat, q, &a_mat, b, &cones, settings).ok()?;
            solver.solve();
            let s = &solver.solution;
            Some((
                s.status,
                s.x.clone(),
                s.z.clone(),
                s.s.clone(),
                s.r_prim,
                s.r_dual,
            ))
        }));

        // hand the buffers back for reuse
        self.a_colptr = a_mat.colptr;
        self.a_rowval = a_mat.rowval;
        self.a_nzval = a_mat.nzval;
        self.p_colptr = p_mat.colptr;
        self.p_rowval = p_mat.rowval;
        self.p_nzval = p_mat.nzval;

        let Ok(Some((status, x, mut z, slack, r_prim, r_dual))) = run else {
            return result;
        };
        result.outcome = match status {
            SolverStatus::Solved => QpOutcome::Solved,
            SolverStatus::AlmostSolved => QpOutcome::Inaccurate,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                return QpResult {
                    outcome: QpOutcome::Infeasible,
                    ..result
                };
            }
            SolverStatus::MaxIterations
            | SolverStatus::InsufficientProgress
            | SolverStatus::MaxTime
            | SolverStatus::NumericalError
                if r_prim.is_finite() && r_dual.is_finite() && r_prim < 1e-6 && r_dual < 1e-6 =>
            {
                QpOutcome::Inaccurate
            }
            _ => return result,
        };
        if x.len() != nv || z.len() != m || !x.iter().chain(z.iter()).all(|v| v.is_finite()) {
            return QpResult {
                outcome: QpOutcome::Failed,
                ..result
            };
        }

        result.p.copy_from_slice(&x[..n]);
        if qp.elastic.is_none() && qp.h.is_some() {
            let layout = Layout {
                m_eq,
                n_zero,
                ineq_base,
                m,
            };
            if let Some((p, zp)) = self.polish(qp, &layout, &z, &slack) {
                result.p = p;
                z = zp;
            }
        }
        result.lam_eq.copy_from_slice(&z[..m_eq]);
        for (t, &r) in qp.rows.iter().enumerate() {
            result.lam_ineq[r] = z[ineq_base + t].max(0.0);
        }
        for j in 0..n {
            result.mu_bounds[j] = if let Some(r) = self.fixed_row[j] {
                z[r]
            } else {
                self.upper_row[j].map_or(0.0, |r| z[r].max(0.0))
                    - self.lower_row[j].map_or(0.0, |r| z[r].max(0.0))
            };
        }
        result.lin_violation = lin_violation(qp, &result.p);
        result
    }
}

impl QpWorkspace {
    /// Solves the non-elastic `qp` on a working set of its rows: first on
    /// `work` (a subset of `qp.rows`), then again with the rows of `qp.rows`
    /// that the step violates added, until the step satisfies all of them
    /// (to `10 * tolerance * max(1, |c_r|)`). That step solves `qp` itself:
    /// its KKT conditions hold with zero multipliers on the rows left out.
    /// An infeasible working set proves `qp` infeasible. Falls back to
    /// solving `qp` whole after `max_rounds` subproblems, or when one fails.
    ///
    /// `mark` (length `qp.c_ineq.len()`) must be all false on entry and is
    /// left so; `work` holds the final working set on return. Returns the
    /// result and the number of Clarabel solves.
    pub(crate) fn solve_working_set(
        &mut self,
        qp: &QpProblem,
        work: &mut Vec<usize>,
        mark: &mut [bool],
        max_rounds: usize,
    ) -> (QpResult, usize) {
        debug_assert!(qp.elastic.is_none());
        for &r in work.iter() {
            mark[r] = true;
        }
        let mut solves = 0;
        let mut out = None;
        while solves < max_rounds {
            let res = self.solve(&QpProblem { rows: work, ..*qp });
            solves += 1;
            match res.outcome {
                QpOutcome::Solved | QpOutcome::Inaccurate => {}
                QpOutcome::Infeasible => {
                    out = Some(res);
                    break;
                }
                QpOutcome::Failed => break,
            }
            let before = work.len();
            for &r in qp.rows {
                if !mark[r] {
                    let v = qp.c_ineq[r] + row_dot(qp.jac_ineq, r, &res.p);
                    if v > 10.0 * self.tolerance * qp.c_ineq[r].abs().max(1.0) {
                        work.push(r);
                        mark[r] = true;
                    }
                }
            }
            if work.len() == before {
                out = Some(res);
                break;
            }
            // keep the rows in order: Clarabel then sees them as `qp.rows` would
            work.sort_unstable();
        }
        for &r in work.iter() {
            mark[r] = false;
        }
        match out {
            Some(res) => (res, solves),
            None => (self.solve(qp), solves + 1),
        }
    }
}

/// Row layout of an assembled (non-elastic) subproblem.
struct Layout {
    m_eq: usize,
    n_zero: usize,
    ineq_base: usize,
    m: usize,
}

impl QpWorkspace {
    /// Row `row` of `A` as (dense coefficients written into `out`, right-hand side).
    fn row_of(&self, qp: &QpProblem, lay: &Layout, row: usize, out: &mut [f64]) -> f64 {
        out.iter_mut().for_each(|v| *v = 0.0);
        if row < lay.m_eq {
            for (j, o) in out.iter_mut().enumerate() {
                *o = qp.jac_eq[(row, j)];
            }
            return -qp.c_eq[row];
        }
        if row >= lay.ineq_base && row < lay.ineq_base + qp.rows.len() {
            let r = qp.rows[row - lay.ineq_base];
            for (j, o) in out.iter_mut().enumerate() {
                *o = qp.jac_ineq[(r, j)];
            }
            return -qp.c_ineq[r];
        }
        for (j, o) in out.iter_mut().enumerate() {
            if self.fixed_row[j] == Some(row) || self.upper_row[j] == Some(row) {
                *o = 1.0;
                return qp.upper[j];
            }
            if self.lower_row[j] == Some(row) {
                *o = -1.0;
                return -qp.lower[j];
            }
        }
        0.0
    }

    /// Active-set polishing: re-solves the equality-constrained KKT system
    /// `[H A_a'; A_a 0] [p; z_a] = [-g; b_a]` on the rows the interior-point
    /// solution identifies as active (`z > s`), and keeps the result only if it
    /// is dual feasible and satisfies the inactive rows. This removes the
    /// interior-point centrality error, which dominates tiny steps near a solution.
    fn polish(
        &self,
        qp: &QpProblem,
        lay: &Layout,
        z: &[f64],
        s: &[f64],
    ) -> Option<(DVector<f64>, Vec<f64>)> {
        let (h, g) = (qp.h?, qp.g?);
        let n = self.n;
        let is_active: Vec<bool> = (0..lay.m).map(|i| i < lay.n_zero || z[i] > s[i]).collect();
        let active: Vec<usize> = (0..lay.m).filter(|&i| is_active[i]).collect();
        let na = active.len();
        if n == 0 || na > n {
            return None;
        }
        let dim = n + na;
        let mut kkt = DMatrix::zeros(dim, dim);
        let mut rhs = DVector::zeros(dim);
        for j in 0..n {
            for i in 0..n {
                kkt[(i, j)] = 0.5 * (h[(i, j)] + h[(j, i)]);
            }
            rhs[j] = -g[j];
        }
        let mut a = vec![0.0; n];
        for (k, &row) in active.iter().enumerate() {
            let b = self.row_of(qp, lay, row, &mut a);
            for j in 0..n {
                kkt[(n + k, j)] = a[j];
                kkt[(j, n + k)] = a[j];
            }
            rhs[n + k] = b;
        }
        let sol = kkt.clone().lu().solve(&rhs)?;
        if !sol.iter().all(|v| v.is_finite()) {
            return None;
        }
        // residual check (guards against a nearly singular system)
        let res = &kkt * &sol - &rhs;
        let scale = rhs.amax().max(1.0);
        if res.amax() > 1e-9 * scale {
            return None;
        }
        let p = sol.rows(0, n).into_owned();
        let zscale = z.iter().fold(1.0_f64, |m, v| m.max(v.abs()));
        let mut zp = vec![0.0; lay.m];
        for (k, &row) in active.iter().enumerate() {
            let v = sol[n + k];
            if row >= lay.n_zero && v < -1e-9 * zscale {
                return None;
            }
            zp[row] = if row >= lay.n_zero { v.max(0.0) } else { v };
        }
        for (row, &act) in is_active.iter().enumerate().skip(lay.n_zero) {
            if !act {
                let b = self.row_of(qp, lay, row, &mut a);
                let ap: f64 = a.iter().zip(p.iter()).map(|(x, y)| x * y).sum();
                if ap > b + 1e-9 * b.abs().max(1.0) {
                    return None;
                }
            }
        }
        Some((p, zp))
    }
}

/// Replaces the multipliers of a solved (non-elastic) subproblem by the least-norm ones
/// among those that keep its KKT conditions: `min 1/2 |z|^2` over the multipliers of the
/// rows and bounds active at the step (or carrying a multiplier above 1e-6 of the
/// largest), with `z >= 0` on inequalities and the stationarity `sum z_i grad c_i` kept
/// within `delta = 1e-8 max(1, |g|_inf)` (per component) of the one the solve returned;
/// multipliers of the other rows stay. Where the active gradients are (nearly) linearly
/// dependent, the set of multipliers is unbounded (or huge) and an interior-point solve
/// returns a point deep inside it: gait 2's heel strike at rest is a pair of opposite rows
/// per velocity component, on which Clarabel returns two equal multipliers of ~1.5e5 whose
/// difference, the only part that enters `grad L`, is ~1e-2. The ℓ1 merit's penalty
/// (`mu > |lambda|_inf`) and the scaled KKT test must not see those. Returns false (and
/// leaves `res` alone) when the small QP does not solve.
pub(crate) fn least_norm_multipliers(qp: &QpProblem, res: &mut QpResult, tolerance: f64) -> bool {
    let n = res.p.len();
    let m_eq = qp.c_eq.len();
    let p = &res.p;
    let act_tol = |c: f64| 10.0 * tolerance * c.abs().max(1.0);
    // variables: (kind, index, column)
    #[derive(Clone, Copy)]
    enum Var {
        Eq(usize),
        Ineq(usize),
        Upper(usize),
        Lower(usize),
        Fixed(usize),
    }
    let mut vars: Vec<Var> = (0..m_eq).map(Var::Eq).collect();
    let lam_big = 1e-6 * res.lam_ineq.amax().max(1.0);
    for &r in qp.rows {
        let v = qp.c_ineq[r] + row_dot(qp.jac_ineq, r, p);
        if v >= -act_tol(qp.c_ineq[r]) || res.lam_ineq[r] > lam_big {
            vars.push(Var::Ineq(r));
        }
    }
    for j in 0..n {
        if qp.lower[j] == qp.upper[j] {
            vars.push(Var::Fixed(j));
        } else {
            if qp.upper[j] < INF_BOUND
                && (p[j] >= qp.upper[j] - act_tol(qp.upper[j]) || res.mu_bounds[j] > 0.0)
            {
                vars.push(Var::Upper(j));
            }
            if qp.lower[j] > -INF_BOUND
                && (p[j] <= qp.lower[j] + act_tol(qp.lower[j]) || res.mu_bounds[j] < 0.0)
            {
                vars.push(Var::Lower(j));
            }
        }
    }
    let nz = vars.len();
    if nz == 0 {
        return false;
    }
    let col = |v: Var, out: &mut [f64]| {
        out.iter_mut().for_each(|o| *o = 0.0);
        match v {
            Var::Eq(i) => out
                .iter_mut()
                .enumerate()
                .for_each(|(j, o)| *o = qp.jac_eq[(i, j)]),
            Var::Ineq(r) => out
                .iter_mut()
                .enumerate()
                .for_each(|(j, o)| *o = qp.jac_ineq[(r, j)]),
            Var::Upper(j) | Var::Fixed(j) => out[j] = 1.0,
            Var::Lower(j) => out[j] = -1.0,
        }
    };
    // the stationarity contribution of every multiplier the solve returned, and of
    // those that stay (rows not active at the step)
    let mut target = vec![0.0; n];
    for i in 0..m_eq {
        for (j, t) in target.iter_mut().enumerate() {
            *t += res.lam_eq[i] * qp.jac_eq[(i, j)];
        }
    }
    for &r in qp.rows {
        let l = res.lam_ineq[r];
        if l != 0.0 {
            for (j, t) in target.iter_mut().enumerate() {
                *t += l * qp.jac_ineq[(r, j)];
            }
        }
    }
    for (j, t) in target.iter_mut().enumerate() {
        *t += res.mu_bounds[j];
    }
    let mut is_var_row = vec![false; qp.c_ineq.len()];
    let mut bound_var = vec![false; n];
    for v in &vars {
        match *v {
            Var::Ineq(r) => is_var_row[r] = true,
            Var::Upper(j) | Var::Lower(j) | Var::Fixed(j) => bound_var[j] = true,
            Var::Eq(_) => {}
        }
    }
    for &r in qp.rows {
        let l = res.lam_ineq[r];
        if l != 0.0 && !is_var_row[r] {
            for (j, t) in target.iter_mut().enumerate() {
                *t -= l * qp.jac_ineq[(r, j)];
            }
        }
    }
    for j in 0..n {
        if !bound_var[j] {
            target[j] -= res.mu_bounds[j];
        }
    }
    let gnorm = qp.g.map_or(0.0, |g| g.amax());
    let delta = 1e-8 * gnorm.max(1.0);
    // A: rows 0..n: M z <= target + delta; n..2n: -M z <= -target + delta; then -z <= 0
    let n_sign = vars
        .iter()
        .filter(|v| !matches!(v, Var::Eq(_) | Var::Fixed(_)))
        .count();
    let m_rows = 2 * n + n_sign;
    let mut colptr = vec![0usize];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    let mut c = vec![0.0; n];
    let mut sign_row = 2 * n;
    for v in &vars {
        col(*v, &mut c);
        for (j, &a) in c.iter().enumerate() {
            if a != 0.0 {
                rowval.push(j);
                nzval.push(a);
            }
        }
        for (j, &a) in c.iter().enumerate() {
            if a != 0.0 {
                rowval.push(n + j);
                nzval.push(-a);
            }
        }
        if !matches!(v, Var::Eq(_) | Var::Fixed(_)) {
            rowval.push(sign_row);
            nzval.push(-1.0);
            sign_row += 1;
        }
        colptr.push(rowval.len());
    }
    let a_mat = CscMatrix::new(m_rows, nz, colptr, rowval, nzval);
    let p_mat = CscMatrix::new(nz, nz, (0..=nz).collect(), (0..nz).collect(), vec![1.0; nz]);
    let q = vec![0.0; nz];
    let mut b = Vec::with_capacity(m_rows);
    b.extend(target.iter().map(|t| t + delta));
    b.extend(target.iter().map(|t| -t + delta));
    b.extend(std::iter::repeat_n(0.0, n_sign));
    let cones = [SupportedConeT::NonnegativeConeT(m_rows)];
    let settings = DefaultSettings::<f64> {
        verbose: false,
        max_iter: 100,
        tol_gap_abs: tolerance,
        tol_gap_rel: tolerance,
        tol_feas: tolerance,
        presolve_enable: false,
        ..DefaultSettings::default()
    };
    let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let mut solver = DefaultSolver::new(&p_mat, &q, &a_mat, &b, &cones, settings).ok()?;
        solver.solve();
        let st = solver.solution.status;
        matches!(st, SolverStatus::Solved | SolverStatus::AlmostSolved)
            .then(|| solver.solution.x.clone())
    }));
    let Ok(Some(z)) = run else {
        return false;
    };
    if z.len() != nz || !z.iter().all(|v| v.is_finite()) {
        return false;
    }
    for (m, _) in res
        .mu_bounds
        .iter_mut()
        .zip(&bound_var)
        .filter(|(_, b)| **b)
    {
        *m = 0.0;
    }
    for (v, &zk) in vars.iter().zip(&z) {
        match *v {
            Var::Eq(i) => res.lam_eq[i] = zk,
            Var::Ineq(r) => res.lam_ineq[r] = zk.max(0.0),
            Var::Upper(j) => res.mu_bounds[j] += zk.max(0.0),
            Var::Lower(j) => res.mu_bounds[j] -= zk.max(0.0),
            Var::Fixed(j) => res.mu_bounds[j] = zk,
        }
    }
    true
}

/// ℓ1 violation of the linearised QP rows at step `p`.
pub(crate) fn lin_violation(qp: &QpProblem, p: &DVector<f64>) -> f64 {
    let mut v = 0.0;
    for i in 0..qp.c_eq.len() {
        v += (qp.c_eq[i] + row_dot(qp.jac_eq, i, p)).abs();
    }
    for &r in qp.rows {
        v += (qp.c_ineq[r] + row_dot(qp.jac_ineq, r, p)).max(0.0);
    }
    v
}

/// `J[i, :] . p` without allocating.
pub(crate) fn row_dot(j: &DMatrix<f64>, i: usize, p: &DVector<f64>) -> f64 {
    j.row(i).iter().zip(p.iter()).map(|(a, b)| a * b).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ws() -> QpWorkspace {
        QpWorkspace::new(2, 1e-9, 200)
    }

    /// min 1/2 p'Hp + g'p, H = [[2, 1], [1, 2]], s.t. p0 + p1 = 1 (c = -1, J = [1 1]):
    /// the off-diagonal of H reaches Clarabel only through the upper triangle.
    #[test]
    fn equality_qp_with_coupled_hessian() {
        let h = DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 1.0, 2.0]);
        let g = DVector::from_vec(vec![1.0, -1.0]);
        let c_eq = DVector::from_vec(vec![-1.0]);
        let j_eq = DMatrix::from_row_slice(1, 2, &[1.0, 1.0]);
        let c_in = DVector::zeros(0);
        let j_in = DMatrix::zeros(0, 2);
        let inf = [f64::NEG_INFINITY, f64::NEG_INFINITY];
        let sup = [f64::INFINITY, f64::INFINITY];
        let qp = QpProblem {
            h: Some(&h),
            g: Some(&g),
            c_eq: &c_eq,
            jac_eq: &j_eq,
            c_ineq: &c_in,
            jac_ineq: &j_in,
            rows: &[],
            lower: &inf,
            upper: &sup,
            elastic: None,
        };
        let r = ws().solve(&qp);
        assert_eq!(r.outcome, QpOutcome::Solved);
        // KKT: H p + g + J' l = 0, p0 + p1 = 1 -> p = (-0.5, 1.5), l = -1.5
        assert!(
            (r.p[0] + 0.5).abs() < 1e-12 && (r.p[1] - 1.5).abs() < 1e-12,
            "{:?}",
            r.p
        );
        assert!((r.lam_eq[0] + 1.5).abs() < 1e-12, "{:?}", r.lam_eq);
    }

    #[test]
    fn inconsistent_rows_are_infeasible_and_elastic_is_not() {
        let h = DMatrix::identity(2, 2);
        let g = DVector::zeros(2);
        let c_eq = DVector::zeros(0);
        let j_eq = DMatrix::zeros(0, 2);
        // p0 <= -1 and -p0 <= -1 (p0 >= 1)
        let c_in = DVector::from_vec(vec![1.0, 1.0]);
        let j_in = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, -1.0, 0.0]);
        let inf = [f64::NEG_INFINITY; 2];
        let sup = [f64::INFINITY; 2];
        let mut qp = QpProblem {
            h: Some(&h),
            g: Some(&g),
            c_eq: &c_eq,
            jac_eq: &j_eq,
            c_ineq: &c_in,
            jac_ineq: &j_in,
            rows: &[0, 1],
            lower: &inf,
            upper: &sup,
            elastic: None,
        };
        assert_eq!(ws().solve(&qp).outcome, QpOutcome::Infeasible);
        qp.elastic = Some(10.0);
        let r = ws().solve(&qp);
        assert_eq!(r.outcome, QpOutcome::Solved);
        assert!((r.lin_violation - 2.0).abs() < 1e-6, "{}", r.lin_violation);
        assert!(r.lam_ineq.iter().all(|l| *l <= 10.0 + 1e-6));
    }

    #[test]
    fn bounds_multipliers_and_polish() {
        // min 1/2 |p|^2 - 3 p0 with p0 <= 1: p0 = 1 on its bound, multiplier 2
        let h = DMatrix::identity(2, 2);
        let g = DVector::from_vec(vec![-3.0, 0.0]);
        let e = DVector::zeros(0);
        let je = DMatrix::zeros(0, 2);
        let lo = [-5.0, -5.0];
        let hi = [1.0, 5.0];
        let qp = QpProblem {
            h: Some(&h),
            g: Some(&g),
            c_eq: &e,
            jac_eq: &je,
            c_ineq: &e,
            jac_ineq: &je,
            rows: &[],
            lower: &lo,
            upper: &hi,
            elastic: None,
        };
        let r = ws().solve(&qp);
        // polished: exact to round-off, not just to the interior-point tolerance
        assert!(
            (r.p[0] - 1.0).abs() < 1e-14 && r.p[1].abs() < 1e-14,
            "{:?}",
            r.p
        );
        assert!((r.mu_bounds[0] - 2.0).abs() < 1e-12, "{:?}", r.mu_bounds);
    }

    /// A QP with many rows, few of them active: the working-set solve, started
    /// from a few rows, reaches the whole QP's step and multipliers, in fewer
    /// rows per solve; a working set that is infeasible reports infeasibility.
    #[test]
    fn working_set_matches_the_whole_qp() {
        let (n, m) = (6, 300);
        let mut state = 0x2545_F491_4F6C_DD1Du64;
        let mut rnd = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let l = DMatrix::from_fn(n, n, |_, _| rnd());
        let h = &l * l.transpose() + DMatrix::identity(n, n);
        let g = DVector::from_fn(n, |_, _| 5.0 * rnd());
        let j = DMatrix::from_fn(m, n, |_, _| rnd());
        // c_r + J_r p <= 0: mostly slack at p = 0, so the unconstrained minimiser
        // -H^{-1} g violates a handful of rows
        let c = DVector::from_fn(m, |_, _| -1.0 - rnd().abs());
        let e = DVector::zeros(0);
        let je = DMatrix::zeros(0, n);
        let rows: Vec<usize> = (0..m).collect();
        let (lo, hi) = (vec![-10.0; n], vec![10.0; n]);
        let qp = QpProblem {
            h: Some(&h),
            g: Some(&g),
            c_eq: &e,
            jac_eq: &je,
            c_ineq: &c,
            jac_ineq: &j,
            rows: &rows,
            lower: &lo,
            upper: &hi,
            elastic: None,
        };
        let mut w = QpWorkspace::new(n, 1e-9, 200);
        let whole = w.solve(&qp);
        assert_eq!(whole.outcome, QpOutcome::Solved);
        let active = whole.lam_ineq.iter().filter(|v| **v > 1e-8).count();
        assert!((1..=n).contains(&active), "{active} active rows");
        let mut work = vec![0, 1, 2];
        let mut mark = vec![false; m];
        let (ws, solves) = w.solve_working_set(&qp, &mut work, &mut mark, 20);
        assert_eq!(ws.outcome, QpOutcome::Solved);
        assert!(
            solves >= 2 && work.len() < m / 4,
            "{solves} solves, {} rows",
            work.len()
        );
        assert!(mark.iter().all(|b| !b));
        assert!((&ws.p - &whole.p).amax() < 1e-7, "{} vs {}", ws.p, whole.p);
        assert!((&ws.lam_ineq - &whole.lam_ineq).amax() < 1e-6);
        for r in 0..m {
            assert!(c[r] + row_dot(&j, r, &ws.p) <= 1e-8, "row {r} violated");
        }
        // a working set with two contradicting rows is infeasible, as is the whole QP
        let mut c2 = c.clone();
        let mut j2 = j.clone();
        c2[7] = 1.0;
        c2[8] = 1.0;
        for k in 0..n {
            j2[(8, k)] = -j2[(7, k)];
        }
        let qp2 = QpProblem {
            c_ineq: &c2,
            jac_ineq: &j2,
            ..qp
        };
        let mut work = vec![7, 8];
        let (r, solves) = w.solve_working_set(&qp2, &mut work, &mut mark, 20);
        assert_eq!((r.outcome, solves), (QpOutcome::Infeasible, 1));
        assert_eq!(w.solve(&qp2).outcome, QpOutcome::Infeasible);
    }

    /// Pins two Clarabel 0.11 behaviours the assembly relies on: `P` is read
    /// from its upper triangle only (a lower-triangle `P` silently loses its
    /// off-diagonal), and `CscMatrix::from` drops explicit zeros.
    #[test]
    fn clarabel_reads_upper_triangle_only() {
        let solve_with = |p: CscMatrix<f64>| {
            let a = CscMatrix::new(1, 2, vec![0, 1, 2], vec![0, 0], vec![1.0, 1.0]);
            let s = DefaultSettings::<f64> {
                verbose: false,
                ..DefaultSettings::default()
            };
            let cones = [SupportedConeT::ZeroConeT(1)];
            let mut solver = DefaultSolver::new(&p, &[0.0, 0.0], &a, &[1.0], &cones, s).unwrap();
            solver.solve();
            solver.solution.x.clone()
        };
        // H = [[1, 0.9], [0.9, 4]], min 1/2 p'Hp s.t. p0 + p1 = 1
        let upper = CscMatrix::new(2, 2, vec![0, 1, 3], vec![0, 0, 1], vec![1.0, 0.9, 4.0]);
        let lower = CscMatrix::new(2, 2, vec![0, 2, 3], vec![0, 1, 1], vec![1.0, 0.9, 4.0]);
        let xu = solve_with(upper);
        let xl = solve_with(lower);
        // exact: p = H^{-1} 1 / (1' H^{-1} 1) = (3.1, 0.1) / 3.2
        assert!((xu[0] - 3.1 / 3.2).abs() < 1e-6, "{xu:?}");
        assert!(
            (xl[0] - 0.8).abs() < 1e-6,
            "lower triangle read as diag(1, 4): {xl:?}"
        );
        let dense: CscMatrix<f64> = CscMatrix::from(&[[1.0, 0.0], [0.0, 2.0]]);
        assert_eq!(dense.nnz(), 2);
    }
}
