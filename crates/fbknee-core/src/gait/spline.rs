//! Clamped cubic splines in time (paper §5.3, SPEC §9): positions at the knots, velocities
//! at the two ends, C² inside. Evaluated with first and second derivatives.

use crate::error::{check_finite, Error, Result};
use crate::scalar::{re_vec, Real};

/// A clamped cubic spline through `(t_i, y_i)` with end slopes `v0`, `vn` (generic over the
/// kernel's scalar: knot times, values and slopes may all carry tangents).
#[derive(Debug, Clone, PartialEq)]
pub struct CubicSpline<T: Real = f64> {
    t: Vec<T>,
    y: Vec<T>,
    /// Slopes at every knot (the interior ones solved for C² continuity).
    v: Vec<T>,
}

impl<T: Real> CubicSpline<T> {
    /// Builds the spline. Knots must be strictly increasing (at least two).
    pub fn new(t: &[T], y: &[T], v0: T, vn: T) -> Result<Self> {
        let n = t.len();
        if n < 2 || y.len() != n {
            return Err(Error::DimensionMismatch {
                what: "spline knots".into(),
                expected: n.max(2),
                got: y.len(),
            });
        }
        check_finite("spline knot times", &re_vec(t))?;
        check_finite("spline knot values", &re_vec(y))?;
        check_finite("spline end slopes", &[v0.re(), vn.re()])?;
        if t.windows(2).any(|w| w[1].re() <= w[0].re()) {
            return Err(Error::invalid(
                "spline knots",
                t[0].re(),
                "knot times must increase strictly",
            ));
        }
        let z = T::zero();
        let mut v = vec![z; n];
        v[0] = v0;
        v[n - 1] = vn;
        if n > 2 {
            // h_i v_{i-1} + 2 (h_{i-1} + h_i) v_i + h_{i-1} v_{i+1}
            //   = 3 (h_i s_{i-1} + h_{i-1} s_i), s_i the chord slopes: Thomas algorithm.
            let m = n - 2;
            let h: Vec<T> = t.windows(2).map(|w| w[1] - w[0]).collect();
            let s: Vec<T> = (0..n - 1).map(|i| (y[i + 1] - y[i]) / h[i]).collect();
            let mut diag = vec![z; m];
            let mut upper = vec![z; m];
            let mut lower = vec![z; m];
            let mut rhs = vec![z; m];
            let (two, three) = (T::cst(2.0), T::cst(3.0));
            for k in 0..m {
                let i = k + 1;
                lower[k] = h[i];
                diag[k] = two * (h[i - 1] + h[i]);
                upper[k] = h[i - 1];
                rhs[k] = three * (h[i] * s[i - 1] + h[i - 1] * s[i]);
            }
            rhs[0] -= lower[0] * v0;
            rhs[m - 1] -= upper[m - 1] * vn;
            for k in 1..m {
                let w = lower[k] / diag[k - 1];
                diag[k] -= w * upper[k - 1];
                let prev = rhs[k - 1];
                rhs[k] -= w * prev;
            }
            v[m] = rhs[m - 1] / diag[m - 1];
            for k in (0..m - 1).rev() {
                v[k + 1] = (rhs[k] - upper[k] * v[k + 2]) / diag[k];
            }
        }
        Ok(CubicSpline {
            t: t.to_vec(),
            y: y.to_vec(),
            v,
        })
    }

    /// The knot times.
    pub fn knots(&self) -> &[T] {
        &self.t
    }

    /// Position, velocity and acceleration at `t` (clamped to the knot range; the last
    /// piece is used at the end knot, the first at the start).
    pub fn eval(&self, t: T) -> [T; 3] {
        self.eval_with(&self.basis(t))
    }

    /// The Hermite basis at `t`: the piece, its length and the twelve basis values (and
    /// their first and second derivatives in the piece's coordinate), shared by every
    /// spline on the same knots ([`CubicSpline::eval_with`]).
    pub fn basis(&self, t: T) -> HermiteBasis<T> {
        let n = self.t.len();
        let mut i = match self.t[1..n - 1].iter().position(|&k| t.re() < k.re()) {
            Some(p) => p,
            None => n - 2,
        };
        if i > n - 2 {
            i = n - 2;
        }
        let (t0, t1) = (self.t[i], self.t[i + 1]);
        let h = t1 - t0;
        let s0 = (t - t0) / h;
        let s = if s0.re() < 0.0 {
            T::zero()
        } else if s0.re() > 1.0 {
            T::one()
        } else {
            s0
        };
        let k = T::cst;
        let s2 = s * s;
        let s3 = s2 * s;
        HermiteBasis {
            piece: i,
            knots: (t0, t1),
            h,
            h2: h * h,
            w: [
                k(2.0) * s3 - k(3.0) * s2 + k(1.0),
                s3 - k(2.0) * s2 + s,
                k(-2.0) * s3 + k(3.0) * s2,
                s3 - s2,
                k(6.0) * s2 - k(6.0) * s,
                k(3.0) * s2 - k(4.0) * s + k(1.0),
                k(-6.0) * s2 + k(6.0) * s,
                k(3.0) * s2 - k(2.0) * s,
                k(12.0) * s - k(6.0),
                k(6.0) * s - k(4.0),
                k(-12.0) * s + k(6.0),
                k(6.0) * s - k(2.0),
            ],
        }
    }

    /// Position, velocity and acceleration from a basis of [`CubicSpline::basis`] (of this
    /// spline or of one with the same knots).
    pub fn eval_with(&self, b: &HermiteBasis<T>) -> [T; 3] {
        let i = b.piece;
        debug_assert!(self.t[i].re() == b.knots.0.re() && self.t[i + 1].re() == b.knots.1.re());
        let h = b.h;
        let (y0, y1, v0, v1) = (self.y[i], self.y[i + 1], self.v[i] * h, self.v[i + 1] * h);
        let w = &b.w;
        [
            w[0] * y0 + w[1] * v0 + w[2] * y1 + w[3] * v1,
            (w[4] * y0 + w[5] * v0 + w[6] * y1 + w[7] * v1) / h,
            (w[8] * y0 + w[9] * v0 + w[10] * y1 + w[11] * v1) / b.h2,
        ]
    }
}

/// The cubic Hermite basis at one time ([`CubicSpline::basis`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HermiteBasis<T: Real = f64> {
    piece: usize,
    knots: (T, T),
    h: T,
    h2: T,
    /// `h00, h10, h01, h11`, their first and second derivatives in `s`.
    w: [T; 12],
}

/// Composite Simpson weights for `n` (even) intervals of width `h`.
pub fn simpson_weights<T: Real>(n: usize, h: T) -> Vec<T> {
    let mut w = vec![T::zero(); n + 1];
    for (k, wk) in w.iter_mut().enumerate() {
        *wk = T::cst(if k == 0 || k == n {
            1.0
        } else if k % 2 == 1 {
            4.0
        } else {
            2.0
        }) * h
            / T::cst(3.0);
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_and_is_c2() {
        let s = CubicSpline::new(&[0.0, 0.3, 1.0], &[1.0, -0.5, 2.0], 0.7, -1.2).unwrap();
        assert!((s.eval(0.0)[0] - 1.0).abs() < 1e-15);
        assert!((s.eval(0.3)[0] + 0.5).abs() < 1e-14);
        assert!((s.eval(1.0)[0] - 2.0).abs() < 1e-14);
        assert!((s.eval(0.0)[1] - 0.7).abs() < 1e-13);
        assert!((s.eval(1.0)[1] + 1.2).abs() < 1e-13);
        let (a, b) = (s.eval(0.3 - 1e-12), s.eval(0.3 + 1e-12));
        assert!(
            (a[1] - b[1]).abs() < 1e-9 && (a[2] - b[2]).abs() < 1e-9,
            "{a:?} {b:?}"
        );
        // Derivatives against differences.
        let h = 1e-6;
        for t in [0.1, 0.5, 0.9] {
            let (p, m, c) = (s.eval(t + h), s.eval(t - h), s.eval(t));
            assert!(((p[0] - m[0]) / (2.0 * h) - c[1]).abs() < 1e-7);
            assert!(((p[1] - m[1]) / (2.0 * h) - c[2]).abs() < 1e-6);
        }
    }

    #[test]
    fn reproduces_a_cubic_exactly() {
        let f = |t: f64| 1.0 + 2.0 * t - 3.0 * t * t + 0.5 * t * t * t;
        let df = |t: f64| 2.0 - 6.0 * t + 1.5 * t * t;
        let ts = [0.0, 0.4, 0.9, 1.5];
        let ys: Vec<f64> = ts.iter().map(|&t| f(t)).collect();
        let s = CubicSpline::new(&ts, &ys, df(0.0), df(1.5)).unwrap();
        for k in 0..30 {
            let t = 1.5 * k as f64 / 29.0;
            assert!((s.eval(t)[0] - f(t)).abs() < 1e-12);
        }
    }

    #[test]
    fn bad_knots_are_errors() {
        assert!(CubicSpline::new(&[0.0, 0.0], &[1.0, 2.0], 0.0, 0.0).is_err());
        assert!(CubicSpline::new(&[0.0, 1.0], &[1.0, f64::NAN], 0.0, 0.0).is_err());
        assert!(CubicSpline::new(&[0.0], &[1.0], 0.0, 0.0).is_err());
    }
}
