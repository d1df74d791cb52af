//! Points of the biped as kinematic chains: `p = [H] + sum_k R(q_k) r_k`, a sum of
//! body-fixed vectors `r_k` (in the frame `u(q_k)`, `v(q_k)` of the body whose absolute
//! angle is coordinate `k`), optionally starting at the hip `H = (x_hip, y_hip)`.
//!
//! With `R(q) r = r.x u(q) + r.y v(q)`, `d/dq R(q) r = R(q) perp(r)` and
//! `d²/dq² R(q) r = -R(q) r`, so positions, Jacobians and `J̇ ẋ` follow in closed form.

use nalgebra::{DMatrix, DVector};

use crate::math::{perp, Vec2, V2};
use crate::scalar::Real;

/// `R(q) r = r.x u(q) + r.y v(q)`.
#[inline]
pub fn rot<T: Real>(q: T, r: &Vec2) -> V2<T> {
    rot_cs(q.cos(), q.sin(), r)
}

/// `R(q) r` from `cos q`, `sin q` (the same rounding as [`rot`] for `f64`).
#[inline]
fn rot_cs<T: Real>(c: T, s: T, r: &Vec2) -> V2<T> {
    rot_cs_t(c, s, &V2::new(T::cst(r.x), T::cst(r.y)))
}

/// [`rot_cs`] of an offset already of type `T` (a cast model constant).
#[inline]
fn rot_cs_t<T: Real>(c: T, s: T, r: &V2<T>) -> V2<T> {
    let (rx, ry) = (r.x, r.y);
    // `c rx - s ry` rounds as `c rx + (-s) ry` did, without negating a dual.
    V2::new(c * rx - s * ry, s * rx + c * ry)
}

/// `R(q) r` of an offset of type `T`.
#[inline]
pub fn rot_t<T: Real>(q: T, r: &V2<T>) -> V2<T> {
    rot_cs_t(q.cos(), q.sin(), r)
}

/// Maximum number of angle terms in a chain.
const MAX_TERMS: usize = 6;

/// Most coordinates a [`Trig`] table holds (the four-bar biped has 13).
pub const MAX_COORDS: usize = 16;

/// `cos` and `sin` of every coordinate of a state, computed once: the chains of one state
/// (a dozen bodies, the knee loops and the contacts, each a sum of rotated offsets) then
/// share them instead of calling `sin`/`cos` per term. Results are bitwise identical to
/// the per-term evaluation ([`rot`]).
#[derive(Debug, Clone, Copy)]
pub struct Trig<T: Real = f64> {
    cos: [T; MAX_COORDS],
    sin: [T; MAX_COORDS],
}

impl<T: Real> Trig<T> {
    /// The table of `x` (at most [`MAX_COORDS`] entries).
    pub fn new(x: &[T]) -> Trig<T> {
        assert!(x.len() <= MAX_COORDS, "Trig: {} coordinates", x.len());
        let mut t = Trig {
            cos: [T::one(); MAX_COORDS],
            sin: [T::zero(); MAX_COORDS],
        };
        for (k, q) in x.iter().enumerate() {
            t.cos[k] = q.cos();
            t.sin[k] = q.sin();
        }
        t
    }

    /// `R(x_k) r`, as [`rot`] computes it.
    #[inline]
    pub fn rot(&self, k: usize, r: &V2<T>) -> V2<T> {
        rot_cs_t(self.cos[k], self.sin[k], r)
    }
}

/// A point (or a relative vector) as a chain of body-fixed offsets. The offsets are model
/// constants of the kernel's scalar (`f64`, or cast to a dual number, possibly carrying
/// derivatives with respect to the model's parameters).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chain<T: Real = f64> {
    len: usize,
    terms: [(usize, V2<T>); MAX_TERMS],
    /// Hip coordinate indices `(x_hip, y_hip)` if the chain starts at the hip.
    hip: Option<(usize, usize)>,
}

impl<T: Real> Chain<T> {
    /// This chain with every offset mapped by `f` (a cast of its constants).
    pub fn map<U: Real>(&self, f: impl Fn(T) -> U) -> Chain<U> {
        let mut terms = [(0, V2::zeros()); MAX_TERMS];
        for (t, &(k, r)) in terms.iter_mut().zip(self.terms()) {
            *t = (k, V2::new(f(r.x), f(r.y)));
        }
        Chain {
            len: self.len,
            terms,
            hip: self.hip,
        }
    }

    /// A chain starting at the hip whose coordinates are `(ix, iy)`.
    pub fn from_hip(ix: usize, iy: usize) -> Self {
        Chain {
            len: 0,
            terms: [(0, V2::zeros()); MAX_TERMS],
            hip: Some((ix, iy)),
        }
    }

    /// A relative vector (no hip term).
    pub fn relative() -> Self {
        Chain {
            len: 0,
            terms: [(0, V2::zeros()); MAX_TERMS],
            hip: None,
        }
    }

    /// This chain followed by the offset `r` in the frame of angle coordinate `k`
    /// (merged with an existing term of the same coordinate).
    pub fn then(mut self, k: usize, r: V2<T>) -> Self {
        if let Some(t) = self.terms[..self.len].iter_mut().find(|t| t.0 == k) {
            t.1 += r;
            return self;
        }
        assert!(self.len < MAX_TERMS, "chain too long");
        self.terms[self.len] = (k, r);
        self.len += 1;
        self
    }

    /// `self - other` as a relative vector (hips cancel when both have one).
    pub fn minus(&self, other: &Chain<T>) -> Chain<T> {
        let mut c = Chain {
            len: 0,
            terms: [(0, V2::zeros()); MAX_TERMS],
            hip: if self.hip.is_some() && other.hip.is_none() {
                self.hip
            } else {
                None
            },
        };
        for &(k, r) in &self.terms[..self.len] {
            c = c.then(k, r);
        }
        for &(k, r) in &other.terms[..other.len] {
            c = c.then(k, -r);
        }
        c
    }

    /// The angle terms `(coordinate, body-fixed offset)`.
    pub fn terms(&self) -> &[(usize, V2<T>)] {
        &self.terms[..self.len]
    }

    /// The hip coordinates, if the chain starts at the hip.
    pub fn hip(&self) -> Option<(usize, usize)> {
        self.hip
    }

    /// Position at `x`.
    pub fn position(&self, x: &[T]) -> V2<T> {
        let mut p = match self.hip {
            Some((ix, iy)) => V2::new(x[ix], x[iy]),
            None => V2::zeros(),
        };
        for &(k, r) in self.terms() {
            p += rot_t(x[k], &r);
        }
        p
    }

    /// Velocity `J ẋ`, from the [`Trig`] table of the positions (the table belongs to the
    /// state: [`crate::dynamics::BipedData::trig`], or `Trig::new(x)`).
    pub fn velocity(&self, t: &Trig<T>, xd: &[T]) -> V2<T> {
        let mut p = match self.hip {
            Some((ix, iy)) => V2::new(xd[ix], xd[iy]),
            None => V2::zeros(),
        };
        for &(k, r) in self.terms() {
            p += t.rot(k, &perp(&r)) * xd[k];
        }
        p
    }

    /// Acceleration `J ẍ + J̇ ẋ`, from the [`Trig`] table of the positions (one pass over
    /// the terms: `R(q_k) r_k = -perp(R(q_k) perp(r_k))`).
    pub fn acceleration(&self, t: &Trig<T>, xd: &[T], xdd: &[T]) -> V2<T> {
        let mut p = match self.hip {
            Some((ix, iy)) => V2::new(xdd[ix], xdd[iy]),
            None => V2::zeros(),
        };
        for &(k, r) in self.terms() {
            let c = t.rot(k, &perp(&r));
            p += c * xdd[k] + perp(&c) * (xd[k] * xd[k]);
        }
        p
    }

    /// `J̇ ẋ = -sum_k q̇_k² R(q_k) r_k`, from the [`Trig`] table of the positions.
    pub fn jdot_xd(&self, t: &Trig<T>, xd: &[T]) -> V2<T> {
        self.jdot_xd_with(|k, r| t.rot(k, r), xd)
    }

    /// Writes the 2×n Jacobian into rows `row`, `row + 1` of `jac` (other columns zeroed),
    /// from the [`Trig`] table of the positions.
    pub fn jacobian_into(&self, t: &Trig<T>, jac: &mut DMatrix<T>, row: usize) {
        self.jacobian_with(|k, r| t.rot(k, r), jac, row);
    }

    fn jdot_xd_with(&self, rot: impl Fn(usize, &V2<T>) -> V2<T>, xd: &[T]) -> V2<T> {
        let mut p = V2::zeros();
        for &(k, r) in self.terms() {
            p -= rot(k, &r) * (xd[k] * xd[k]);
        }
        p
    }

    fn jacobian_with(
        &self,
        rot: impl Fn(usize, &V2<T>) -> V2<T>,
        jac: &mut DMatrix<T>,
        row: usize,
    ) {
        for j in 0..jac.ncols() {
            jac[(row, j)] = T::zero();
            jac[(row + 1, j)] = T::zero();
        }
        if let Some((ix, iy)) = self.hip {
            jac[(row, ix)] = T::one();
            jac[(row + 1, iy)] = T::one();
        }
        for &(k, r) in self.terms() {
            let c = rot(k, &perp(&r));
            jac[(row, k)] += c.x;
            jac[(row + 1, k)] += c.y;
        }
    }

    /// The structurally non-zero columns of `J` as `(coordinate, 2-vector)`: the hip's two
    /// (if any) then one per angle term; returns them, their count and the first angle
    /// term's index. `t` is the [`Trig`] table of the positions.
    #[allow(clippy::type_complexity)]
    fn columns(&self, t: &Trig<T>) -> ([(usize, V2<T>); MAX_TERMS + 2], usize, usize) {
        let mut cols: [(usize, V2<T>); MAX_TERMS + 2] = [(0, V2::zeros()); MAX_TERMS + 2];
        let mut nc = 0;
        if let Some((ix, iy)) = self.hip {
            cols[0] = (ix, V2::new(T::one(), T::zero()));
            cols[1] = (iy, V2::new(T::zero(), T::one()));
            nc = 2;
        }
        let terms0 = nc;
        for &(k, r) in self.terms() {
            cols[nc] = (k, t.rot(k, &perp(&r)));
            nc += 1;
        }
        (cols, nc, terms0)
    }

    /// Adds `m J^T (J ẍ + J̇ ẋ + g)` (2×n Jacobian of this chain, `g = (0, gravity)`) to
    /// `f`: the point mass's share of `A ẍ + h` without forming `A` (one pass over the
    /// chain's columns instead of their pairs). `t` is the [`Trig`] table of the positions.
    pub fn add_point_force(
        &self,
        m: T,
        gravity: f64,
        t: &Trig<T>,
        xd: &[T],
        xdd: &[T],
        f: &mut [T],
    ) {
        let (cols, nc, terms0) = self.columns(t);
        // J ẍ + J̇ ẋ, the angle terms' `R r_k = -perp(R perp(r_k))` from their columns.
        let mut a = V2::zeros();
        for (i, &(k, ck)) in cols[..nc].iter().enumerate() {
            a += ck * xdd[k];
            if i >= terms0 {
                a += perp(&ck) * (xd[k] * xd[k]);
            }
        }
        a.y += T::cst(gravity);
        let force = a * m;
        for &(k, ck) in &cols[..nc] {
            f[k] += ck.dot(&force);
        }
    }

    /// Adds `m J^T J` (2×n Jacobian of this chain) to the n×n matrix `a`, and
    /// `m J^T (J̇ ẋ + g)` to `h`, where `g = (0, gravity)`; the gravity part alone also goes
    /// into `grav`. Only the structurally non-zero columns are visited. `t` is the
    /// [`Trig`] table of the state's positions.
    #[allow(clippy::too_many_arguments)]
    pub fn add_point_mass(
        &self,
        m: T,
        gravity: f64,
        t: &Trig<T>,
        xd: &[T],
        a: &mut DMatrix<T>,
        h: &mut DVector<T>,
        grav: &mut DVector<T>,
    ) {
        // Columns of J: (index, 2-vector).
        let (cols, nc, _) = self.columns(t);
        let jdxd = self.jdot_xd(t, xd);
        let g = V2::new(T::zero(), T::cst(gravity));
        for i in 0..nc {
            let (ki, ci) = cols[i];
            for &(kj, cj) in &cols[..nc] {
                a[(ki, kj)] += m * ci.dot(&cj);
            }
            h[ki] += m * ci.dot(&(jdxd + g));
            grav[ki] += m * ci.dot(&g);
        }
    }
}
