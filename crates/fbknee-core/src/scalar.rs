//! The scalar of the numeric kernel (as Pinocchio's `Scalar` template parameter and
//! Clarabel's `FloatT`): every function of the kernel that computes with state or parameter
//! values is generic over `T: Real`, and runs on `f64` for values or on a forward-mode dual
//! number ([`Dual`], `num-dual`'s `DualSVec64<N>`) for exact first derivatives in `N`
//! directions at once.
//!
//! The model's constants live in `f64` ([`crate::dynamics::Biped`] from a model) and are
//! cast to `T` once (`Biped::cast`, Pinocchio's `model.cast<T>()`): as constants (no
//! tangents) for derivatives in the state, or with some of them seeded as variables (the
//! four-bar's lengths, the masses) for derivatives in the model's parameters.
//!
//! Two rules keep derivatives exact *and* cheap (docs/MODEL.md, "Exact derivatives"):
//! - **no dual numbers through factorisations**: a linear system `A x = b` whose entries
//!   carry tangents is factorised once on its real part, in `f64`, and the tangents follow
//!   from `x' = A⁻¹ (b' - A' x)` with the same factors ([`Real::solve_in_place`]);
//! - **no dual numbers through iterations**: an iterative solve (a Newton, a bisection) runs
//!   in `f64` on the real parts and its root is lifted to `T` by the implicit-function rule,
//!   `x' = -g'(x)/g_x`, one Newton step on the defining equation `g(x, p) = 0`
//!   ([`Real::implicit`]). The real part of the root is left exactly as the `f64` solve
//!   returned it, so `T = f64` reproduces the values of an `f64`-only kernel bit for bit.

use nalgebra::{DMatrix, RealField};
use num_dual::{Derivative, DualSVec64};

use crate::dynamics::small_lu::SmallLu;

/// A forward-mode dual number with `N` tangent directions.
pub type Dual<const N: usize> = DualSVec64<N>;

/// The scalar of the kernel: `f64`, or a dual number that carries first derivatives.
pub trait Real: RealField + Copy + std::fmt::Debug + Send + Sync + 'static {
    /// Number of tangent directions (0 for `f64`).
    const DIRECTIONS: usize;

    /// The real part (the value).
    fn re(&self) -> f64;

    /// A constant (no tangent).
    fn cst(v: f64) -> Self;

    /// Tangent `k` (0 for `f64` or a constant).
    fn tangent(&self, k: usize) -> f64;

    /// The independent variable `v` with tangent `e_k` (`v` itself for `f64`; a constant
    /// when `k` is beyond the directions).
    fn variable(v: f64, k: usize) -> Self;

    /// Whether this value carries no tangent (always for `f64`).
    fn is_constant(&self) -> bool;

    /// `value` with every tangent of `like` multiplied by `slope`: the lift of an iterative
    /// solve's root through its defining equation ([`Real::implicit`]) and of any scalar
    /// function whose derivative is known in `f64`.
    fn with_tangents_of(value: f64, like: &Self, slope: f64) -> Self;

    /// The implicit-function lift of a root `x0` (found in `f64`) of `g(x, p) = 0`: `g` is
    /// the defining function evaluated at `(x0, p)` on `T` (its tangents are `dg/dp p'`),
    /// `g_x` its derivative in `x` at the root. Returns `x0` with tangents `-g'/g_x`; the
    /// real part stays `x0` exactly.
    #[inline]
    fn implicit(x0: f64, g: &Self, g_x: f64) -> Self {
        Self::with_tangents_of(x0, g, -1.0 / g_x)
    }

    /// Solves a factored system in place ([`LinearSystem::solve`]): the real part by the
    /// `f64` factors, the tangents by `x' = A⁻¹ (b' - A' x)` with the same factors.
    /// `false` when the real part is singular or a result is not finite.
    fn solve_factored(sys: &LinearSystem<Self>, b: &mut [Self]) -> bool;

    /// Solves the `n x n` system `a x = b` in place (`a` column-major, `n * n` entries,
    /// `b` of `n`): LU with partial pivoting on the real part of `a`, the tangents by the
    /// same factors. `false` when the real part is singular or a result is not finite.
    fn solve_in_place(n: usize, a: &[Self], b: &mut [Self]) -> bool {
        LinearSystem::new(n, |r, c| a[r + c * n]).solve(b)
    }
}

/// Factors the real part of a column-major `n x n` matrix: on the stack up to 16 unknowns
/// ([`SmallLu`], bitwise equal to nalgebra's LU), else nalgebra's.
#[allow(clippy::large_enum_variant)]
enum Factors {
    Small(SmallLu),
    Large(nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>),
}

impl Factors {
    fn new(n: usize, re: impl Fn(usize) -> f64) -> Factors {
        match SmallLu::zeros(n) {
            Some(mut lu) => {
                for c in 0..n {
                    for r in 0..n {
                        lu.set(r, c, re(r + c * n));
                    }
                }
                lu.factor();
                Factors::Small(lu)
            }
            None => Factors::Large(DMatrix::from_fn(n, n, |r, c| re(r + c * n)).lu()),
        }
    }

    fn solve(&self, b: &mut [f64]) -> bool {
        let ok = match self {
            Factors::Small(lu) => lu.solve(b),
            Factors::Large(lu) => {
                let mut v = nalgebra::DVector::from_column_slice(b);
                let ok = lu.solve_mut(&mut v);
                b.copy_from_slice(v.as_slice());
                ok
            }
        };
        ok && b.iter().all(|v| v.is_finite())
    }
}

/// A square linear system `A x = b` factored once on the real part of `A` (LU with
/// partial pivoting, in `f64`): solves for any number of right-hand sides, their values and
/// tangents ([`Real::solve_factored`]). For `f64` it keeps no copy of `A` and allocates
/// nothing up to 16 unknowns.
pub struct LinearSystem<T: Real> {
    n: usize,
    /// `A`, column-major, kept only when `T` carries tangents.
    a: Vec<T>,
    lu: Factors,
}

impl<T: Real> LinearSystem<T> {
    /// Factors the `n x n` matrix whose entry `(r, c)` is `entry(r, c)`.
    pub fn new(n: usize, entry: impl Fn(usize, usize) -> T) -> Self {
        let a: Vec<T> = if T::DIRECTIONS > 0 {
            (0..n * n).map(|i| entry(i % n, i / n)).collect()
        } else {
            Vec::new()
        };
        let lu = if T::DIRECTIONS > 0 {
            Factors::new(n, |i| a[i].re())
        } else {
            Factors::new(n, |i| entry(i % n, i / n).re())
        };
        LinearSystem { n, a, lu }
    }

    /// Number of unknowns.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Solves `A x = b` in place; `false` when `A` is singular or a result is not finite.
    pub fn solve(&self, b: &mut [T]) -> bool {
        debug_assert_eq!(b.len(), self.n);
        T::solve_factored(self, b)
    }
}

impl Real for f64 {
    const DIRECTIONS: usize = 0;

    #[inline]
    fn re(&self) -> f64 {
        *self
    }

    #[inline]
    fn cst(v: f64) -> Self {
        v
    }

    #[inline]
    fn tangent(&self, _k: usize) -> f64 {
        0.0
    }

    #[inline]
    fn variable(v: f64, _k: usize) -> Self {
        v
    }

    #[inline]
    fn is_constant(&self) -> bool {
        true
    }

    #[inline]
    fn with_tangents_of(value: f64, _like: &Self, _slope: f64) -> Self {
        value
    }

    #[inline]
    fn solve_factored(sys: &LinearSystem<f64>, b: &mut [f64]) -> bool {
        sys.lu.solve(b)
    }
}

impl<const N: usize> Real for Dual<N> {
    const DIRECTIONS: usize = N;

    #[inline]
    fn re(&self) -> f64 {
        self.re
    }

    #[inline]
    fn cst(v: f64) -> Self {
        Dual::from_re(v)
    }

    #[inline]
    fn tangent(&self, k: usize) -> f64 {
        self.eps.0.as_ref().map_or(0.0, |e| e[k])
    }

    #[inline]
    fn variable(v: f64, k: usize) -> Self {
        if k < N {
            Dual::from_re(v).derivative(k)
        } else {
            Dual::from_re(v)
        }
    }

    #[inline]
    fn is_constant(&self) -> bool {
        self.eps
            .0
            .as_ref()
            .is_none_or(|e| e.iter().all(|d| *d == 0.0))
    }

    #[inline]
    fn with_tangents_of(value: f64, like: &Self, slope: f64) -> Self {
        Dual::new(
            value,
            Derivative::new(like.eps.0.as_ref().map(|e| e * slope)),
        )
    }

    fn solve_factored(sys: &LinearSystem<Self>, b: &mut [Self]) -> bool {
        let (n, a, lu) = (sys.n, &sys.a, &sys.lu);
        let mut x: Vec<f64> = b.iter().map(|v| v.re).collect();
        if !lu.solve(&mut x) {
            return false;
        }
        // x' = A^-1 (b' - A' x), one solve per direction, skipped where nothing moves.
        let mut tangents = vec![[0.0; N]; n];
        let mut any = false;
        for (r, t) in tangents.iter_mut().enumerate() {
            if let Some(e) = &b[r].eps.0 {
                t.copy_from_slice(e.as_slice());
                any = true;
            }
        }
        for c in 0..n {
            for r in 0..n {
                if let Some(e) = &a[r + c * n].eps.0 {
                    let xc = x[c];
                    for (t, d) in tangents[r].iter_mut().zip(e.iter()) {
                        *t -= d * xc;
                    }
                    any = true;
                }
            }
        }
        if any {
            let mut col = vec![0.0; n];
            let mut out = vec![nalgebra::SVector::<f64, N>::zeros(); n];
            for k in 0..N {
                for r in 0..n {
                    col[r] = tangents[r][k];
                }
                if col.iter().all(|v| *v == 0.0) {
                    continue;
                }
                if !lu.solve(&mut col) {
                    return false;
                }
                for r in 0..n {
                    out[r][k] = col[r];
                }
            }
            for r in 0..n {
                b[r] = Dual::new(x[r], Derivative::some(out[r]));
            }
        } else {
            for r in 0..n {
                b[r] = Dual::from_re(x[r]);
            }
        }
        true
    }
}

/// A constant of type `T` (shorthand for [`Real::cst`]).
#[inline]
pub fn c<T: Real>(v: f64) -> T {
    T::cst(v)
}

/// The real parts of a slice.
pub fn re_vec<T: Real>(v: &[T]) -> Vec<f64> {
    v.iter().map(|x| x.re()).collect()
}

/// Constants of type `T` from a slice of `f64`.
pub fn lift_vec<T: Real>(v: &[f64]) -> Vec<T> {
    v.iter().map(|&x| T::cst(x)).collect()
}

/// `n` independent variables: `x[k]` with tangent `e_k` (directions beyond `x`'s length stay
/// zero).
pub fn seed<const N: usize>(x: &[f64]) -> Vec<Dual<N>> {
    x.iter()
        .enumerate()
        .map(|(k, &v)| {
            if k < N {
                Dual::from_re(v).derivative(k)
            } else {
                Dual::from_re(v)
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dual_solve_matches_the_derivative_of_the_solution() {
        // A(p) x = b(p) with A = [[2 + p0, 1], [p1, 3]], b = [1, p0 p1].
        let p = [0.3, -0.7];
        let f = |p: &[f64]| {
            let a = [2.0 + p[0], p[1], 1.0, 3.0];
            let mut b = [1.0, p[0] * p[1]];
            assert!(f64::solve_in_place(2, &a, &mut b));
            b
        };
        let d = seed::<2>(&p);
        let a = [c::<Dual<2>>(2.0) + d[0], d[1], c(1.0), c(3.0)];
        let mut b = [c::<Dual<2>>(1.0), d[0] * d[1]];
        assert!(Dual::<2>::solve_in_place(2, &a, &mut b));
        let x0 = f(&p);
        for k in 0..2 {
            let h = 1e-6;
            let mut pp = p;
            let mut pm = p;
            pp[k] += h;
            pm[k] -= h;
            let (xp, xm) = (f(&pp), f(&pm));
            for r in 0..2 {
                assert_eq!(b[r].re, x0[r]);
                let fd = (xp[r] - xm[r]) / (2.0 * h);
                assert!((b[r].tangent(k) - fd).abs() < 1e-8, "{r} {k}");
            }
        }
    }

    #[test]
    fn implicit_lift_of_a_square_root() {
        // x = sqrt(p): g(x, p) = x² - p, g_x = 2x.
        let p = seed::<1>(&[2.0])[0];
        let x0 = 2f64.sqrt();
        let g = c::<Dual<1>>(x0) * c::<Dual<1>>(x0) - p;
        let x = Dual::<1>::implicit(x0, &g, 2.0 * x0);
        assert_eq!(x.re, x0);
        assert!((x.tangent(0) - 0.5 / x0).abs() < 1e-15);
    }
}
