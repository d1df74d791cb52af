//! Quasi-Newton Hessian approximations: Powell-damped BFGS (N&W Procedure
//! 18.2) with initial scaling and reset on breakdown; the Gauss–Newton
//! model `2 J_r^T J_r + B_c` (damped BFGS on the constraint curvature); and
//! the structured secant model `2 J_r^T J_r + A`, whose correction `A` is
//! updated so that the whole model satisfies the Lagrangian's secant
//! condition (Dennis, Martínez & Tapia 1989). All are kept positive definite.

use nalgebra::{DMatrix, DVector};

/// True for a finite, strictly positive number (false for NaN).
fn positive(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

/// What a [`DampedBfgs::update`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BfgsUpdate {
    /// Updated with damping factor `theta` (1 = plain BFGS).
    Updated {
        /// Powell's damping factor in (0, 1].
        theta: f64,
    },
    /// The step was zero or non-finite: nothing changed.
    Skipped,
    /// The update broke down (loss of positive definiteness): reset to a scaled identity.
    Reset,
}

/// Powell-damped BFGS approximation `B` of a Hessian, always positive definite.
#[derive(Debug, Clone)]
pub struct DampedBfgs {
    b: DMatrix<f64>,
    damping: f64,
    initial_scale: f64,
    /// Scale used on reset (last accepted `y'y / s'y`).
    scale: f64,
    /// Apply the `y'y / s'y` scaling (N&W 6.20) before the next update.
    rescale_next: bool,
    bs: DVector<f64>,
    r: DVector<f64>,
    chol: DMatrix<f64>,
    resets: usize,
}

impl DampedBfgs {
    /// `B = initial_scale * I` of size `n`, with damping threshold `damping`
    /// (0.2 in N&W). The first update rescales `B` by `y'y / s'y`.
    pub fn new(n: usize, initial_scale: f64, damping: f64) -> Self {
        let s = if initial_scale.is_finite() && initial_scale > 0.0 {
            initial_scale
        } else {
            1.0
        };
        DampedBfgs {
            b: DMatrix::identity(n, n) * s,
            damping,
            initial_scale: s,
            scale: s,
            rescale_next: true,
            bs: DVector::zeros(n),
            r: DVector::zeros(n),
            chol: DMatrix::zeros(n, n),
            resets: 0,
        }
    }

    /// The current approximation.
    pub fn matrix(&self) -> &DMatrix<f64> {
        &self.b
    }

    /// Number of resets so far.
    pub fn resets(&self) -> usize {
        self.resets
    }

    /// Resets to `scale * I` (the last good curvature scale) and re-enables initial scaling.
    pub fn reset(&mut self) {
        self.b.fill(0.0);
        self.b.fill_diagonal(self.scale);
        self.rescale_next = true;
        self.resets += 1;
    }

    /// Damped BFGS update with step `s` and gradient change `y`.
    pub fn update(&mut self, s: &DVector<f64>, y: &DVector<f64>) -> BfgsUpdate {
        let n = self.b.nrows();
        if s.len() != n || y.len() != n {
            return BfgsUpdate::Skipped;
        }
        let ss = s.dot(s);
        if !positive(ss) || !y.iter().all(|v| v.is_finite()) {
            return BfgsUpdate::Skipped;
        }
        let sy = s.dot(y);
        if self.rescale_next && sy > 1e-12 * ss.sqrt() * y.norm() {
            let g = (y.dot(y) / sy).clamp(1e-8, 1e8);
            self.b.fill(0.0);
            self.b.fill_diagonal(g);
            self.scale = g;
            self.rescale_next = false;
        }
        self.bs.gemv(1.0, &self.b, s, 0.0);
        let sbs = s.dot(&self.bs);
        let bmax = self.b.diagonal().amax().max(f64::MIN_POSITIVE);
        if !positive(sbs - 1e-14 * ss * bmax) {
            self.reset();
            return BfgsUpdate::Reset;
        }
        let theta = if sy >= self.damping * sbs {
            1.0
        } else {
            (1.0 - self.damping) * sbs / (sbs - sy)
        };
        // r = theta y + (1 - theta) B s
        self.r.copy_from(y);
        self.r.scale_mut(theta);
        self.r.axpy(1.0 - theta, &self.bs, 1.0);
        let sr = s.dot(&self.r);
        if !positive(sr - 1e-14 * sbs) {
            self.reset();
            return BfgsUpdate::Reset;
        }
        // B <- B - (Bs)(Bs)'/s'Bs + r r'/s'r
        self.b.ger(-1.0 / sbs, &self.bs, &self.bs, 1.0);
        self.b.ger(1.0 / sr, &self.r, &self.r, 1.0);
        // symmetrise against round-off
        for j in 0..n {
            for i in 0..j {
                let v = 0.5 * (self.b[(i, j)] + self.b[(j, i)]);
                self.b[(i, j)] = v;
                self.b[(j, i)] = v;
            }
        }
        if !self.is_positive_definite() {
            self.reset();
            return BfgsUpdate::Reset;
        }
        if theta == 1.0 && sy > 0.0 {
            self.scale = (y.dot(y) / sy).clamp(1e-8, 1e8);
        }
        BfgsUpdate::Updated { theta }
    }

    /// In-place Cholesky test on a scratch copy (no allocation).
    fn is_positive_definite(&mut self) -> bool {
        let n = self.b.nrows();
        self.chol.copy_from(&self.b);
        let a = &mut self.chol;
        for j in 0..n {
            let mut d = a[(j, j)];
            for k in 0..j {
                d -= a[(j, k)] * a[(j, k)];
            }
            if !positive(d) {
                return false;
            }
            let d = d.sqrt();
            a[(j, j)] = d;
            for i in (j + 1)..n {
                let mut v = a[(i, j)];
                for k in 0..j {
                    v -= a[(i, k)] * a[(j, k)];
                }
                a[(i, j)] = v / d;
            }
        }
        true
    }

    /// The scale a fresh approximation would start from.
    pub fn initial_scale(&self) -> f64 {
        self.initial_scale
    }
}

/// The Hessian model used by the solver.
#[derive(Debug, Clone)]
pub(crate) enum HessianApprox {
    /// Damped BFGS on the whole Lagrangian.
    Bfgs(DampedBfgs),
    /// `2 J_r^T J_r` plus damped BFGS `B_c` on the constraint part.
    GaussNewton {
        /// Current `2 J_r^T J_r`.
        jtj: DMatrix<f64>,
        /// Constraint-curvature part.
        bc: DampedBfgs,
    },
    /// `2 J_r^T J_r + A` with the structured secant update of `A`.
    Structured(StructuredSecant),
}

/// The structured secant model `H = 2 J_r^T J_r + A`.
///
/// `2 J_r^T J_r` is exact first-order information; `A` stands for what it
/// misses, the residuals' second-order term `2 sum_k r_k grad^2 r_k` and the
/// constraint curvature `sum_i lambda_i grad^2 c_i`. That term need not be
/// positive definite, so `A` is not kept definite on its own: each update
/// applies a Powell-damped BFGS step to the whole matrix `2 J_+^T J_+ + A`
/// (Gauss–Newton part at the new point) with the full Lagrangian gradient
/// change, and stores `A = H_+ - 2 J_+^T J_+`. `H` stays positive definite;
/// when the sum of the new Gauss–Newton part and the old `A` is not, `A`
/// restarts from a small multiple of the identity.
#[derive(Debug, Clone)]
pub(crate) struct StructuredSecant {
    /// Current `2 J_r^T J_r`.
    jtj: DMatrix<f64>,
    /// The correction `A` (symmetric, possibly indefinite).
    a: DMatrix<f64>,
    /// Scratch BFGS on the whole matrix.
    work: DampedBfgs,
}

impl StructuredSecant {
    fn new(jtj: DMatrix<f64>, damping: f64) -> Self {
        let n = jtj.nrows();
        let mut s = StructuredSecant {
            a: DMatrix::zeros(n, n),
            work: DampedBfgs::new(n, 1.0, damping),
            jtj,
        };
        s.restart_correction();
        s
    }

    /// `A = 1e-4 * mean(diag(2 J'J)) * I` (at least `1e-4 I`).
    fn restart_correction(&mut self) {
        let n = self.jtj.nrows();
        let scale = 1e-4 * (self.jtj.trace() / n.max(1) as f64).max(1.0);
        self.a.fill(0.0);
        self.a.fill_diagonal(scale);
    }

    /// Update with `jtj` already at the new point ([`HessianApprox::set_residual_jacobian`]).
    fn update(&mut self, s: &DVector<f64>, y: &DVector<f64>) -> BfgsUpdate {
        self.work.b.copy_from(&self.jtj);
        self.work.b += &self.a;
        self.work.rescale_next = false;
        if !self.work.is_positive_definite() {
            self.restart_correction();
            self.work.b.copy_from(&self.jtj);
            self.work.b += &self.a;
        }
        let r = self.work.update(s, y);
        match r {
            BfgsUpdate::Updated { .. } => {
                self.a.copy_from(&self.work.b);
                self.a -= &self.jtj;
            }
            BfgsUpdate::Reset => self.restart_correction(),
            BfgsUpdate::Skipped => {}
        }
        r
    }
}

/// `out = jtj + correction + 1e-10 max(1, max diag) I`.
fn jtj_plus(out: &mut DMatrix<f64>, jtj: &DMatrix<f64>, correction: &DMatrix<f64>) {
    out.copy_from(jtj);
    *out += correction;
    let reg = 1e-10 * out.diagonal().amax().max(1.0);
    for i in 0..out.nrows() {
        out[(i, i)] += reg;
    }
}

impl HessianApprox {
    /// Writes the current positive definite approximation into `out`.
    pub(crate) fn assemble(&self, out: &mut DMatrix<f64>) {
        match self {
            HessianApprox::Bfgs(b) => out.copy_from(b.matrix()),
            HessianApprox::GaussNewton { jtj, bc } => jtj_plus(out, jtj, bc.matrix()),
            HessianApprox::Structured(st) => jtj_plus(out, &st.jtj, &st.a),
        }
    }

    /// The structured secant model from the start point's `2 J_r^T J_r`.
    pub(crate) fn structured(jtj: DMatrix<f64>, damping: f64) -> Self {
        HessianApprox::Structured(StructuredSecant::new(jtj, damping))
    }

    /// Stores `2 J_r^T J_r` (Gauss–Newton and structured modes).
    pub(crate) fn set_residual_jacobian(&mut self, jr: &DMatrix<f64>) {
        let jtj = match self {
            HessianApprox::GaussNewton { jtj, .. } => jtj,
            HessianApprox::Structured(st) => &mut st.jtj,
            HessianApprox::Bfgs(_) => return,
        };
        if jr.ncols() == jtj.ncols() {
            jtj.gemm_tr(2.0, jr, jr, 0.0);
        }
    }

    /// Quasi-Newton update: `y_full` is the change of the Lagrangian
    /// gradient, `y_constraints` the change of its constraint part. The
    /// structured model expects `set_residual_jacobian` at the new point first.
    pub(crate) fn update(
        &mut self,
        s: &DVector<f64>,
        y_full: &DVector<f64>,
        y_constraints: &DVector<f64>,
    ) -> BfgsUpdate {
        match self {
            HessianApprox::Bfgs(b) => b.update(s, y_full),
            HessianApprox::GaussNewton { bc, .. } => bc.update(s, y_constraints),
            HessianApprox::Structured(st) => st.update(s, y_full),
        }
    }

    /// Resets the quasi-Newton part.
    pub(crate) fn reset(&mut self) {
        match self {
            HessianApprox::Bfgs(b) => b.reset(),
            HessianApprox::GaussNewton { bc, .. } => bc.reset(),
            HessianApprox::Structured(st) => {
                st.restart_correction();
                st.work.resets += 1;
            }
        }
    }

    /// True when the model uses the residual Jacobian (Gauss–Newton or structured).
    pub(crate) fn is_gauss_newton(&self) -> bool {
        matches!(
            self,
            HessianApprox::GaussNewton { .. } | HessianApprox::Structured(_)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn secant_condition_without_damping() {
        let mut b = DampedBfgs::new(3, 1.0, 0.2);
        let s = DVector::from_vec(vec![1.0, 0.5, -0.2]);
        let y = DVector::from_vec(vec![2.0, 1.5, -0.1]);
        assert!(matches!(b.update(&s, &y), BfgsUpdate::Updated { theta } if theta == 1.0));
        let bs = b.matrix() * &s;
        assert!((bs - &y).amax() < 1e-12);
    }

    #[test]
    fn negative_curvature_is_damped_and_stays_positive_definite() {
        let mut b = DampedBfgs::new(2, 1.0, 0.2);
        let s = DVector::from_vec(vec![1.0, 0.0]);
        let y = DVector::from_vec(vec![-1.0, 0.3]);
        match b.update(&s, &y) {
            BfgsUpdate::Updated { theta } => assert!(theta < 1.0),
            other => panic!("{other:?}"),
        }
        assert!(b.matrix().clone().cholesky().is_some());
    }

    #[test]
    fn zero_step_is_skipped_and_reset_restores_scaled_identity() {
        let mut b = DampedBfgs::new(2, 3.0, 0.2);
        assert_eq!(
            b.update(&DVector::zeros(2), &DVector::zeros(2)),
            BfgsUpdate::Skipped
        );
        b.reset();
        assert_eq!(b.matrix()[(0, 0)], 3.0);
        assert_eq!(b.matrix()[(0, 1)], 0.0);
        assert_eq!(b.resets(), 1);
    }
}
