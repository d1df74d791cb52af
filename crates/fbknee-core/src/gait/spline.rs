//! Clamped cubic splines in time (paper §5.3, SPEC §9): positions at the knots, velocities
//! at the two ends, C² inside. Evaluated with first and second derivatives.

use crate::error::{check_finite, Error, Result};

/// A clamped cubic spline through `(t_i, y_i)` with end slopes `v0`, `vn`.
#[derive(Debug, Clone, PartialEq)]
pub struct CubicSpline {
    t: Vec<f64>,
    y: Vec<f64>,
    /// Slopes at every knot (the interior ones solved for C² continuity).
    v: Vec<f64>,
}

impl CubicSpline {
    /// Builds the spline. Knots must be strictly increasing (at least two).
    pub fn new(t: &[f64], y: &[f64], v0: f64, vn: f64) -> Result<Self> {
        let n = t.len();
        if n < 2 || y.len() != n {
            return Err(Error::DimensionMismatch {
                what: "spline knots".into(),
                expected: n.max(2),
                got: y.len(),
            });
        }
        check_finite("spline knot times", t)?;
        check_finite("spline knot values", y)?;
        check_finite("spline end slopes", &[v0, vn])?;
        if t.windows(2).any(|w| w[1] <= w[0]) {
            return Err(Error::invalid(
                "spline knots",
                t[0],
                "knot times must increase strictly",
            ));
        }
        let mut v = vec![0.0; n];
        v[0] = v0;
        v[n - 1] = vn;
        if n > 2 {
            // h_i v_{i-1} + 2 (h_{i-1} + h_i) v_i + h_{i-1} v_{i+1}
            //   = 3 (h_i s_{i-1} + h_{i-1} s_i), s_i the chord slopes: Thomas algorithm.
            let m = n - 2;
            let h: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
            let s: Vec<f64> = (0..n - 1).map(|i| (y[i + 1] - y[i]) / h[i]).collect();
            let mut diag = vec![0.0; m];
            let mut upper = vec![0.0; m];
            let mut lower = vec![0.0; m];
            let mut rhs = vec![0.0; m];
            for k in 0..m {
                let i = k + 1;
                lower[k] = h[i];
                diag[k] = 2.0 * (h[i - 1] + h[i]);
                upper[k] = h[i - 1];
                rhs[k] = 3.0 * (h[i] * s[i - 1] + h[i - 1] * s[i]);
            }
            rhs[0] -= lower[0] * v0;
            rhs[m - 1] -= upper[m - 1] * vn;
            for k in 1..m {
                let w = lower[k] / diag[k - 1];
                diag[k] -= w * upper[k - 1];
                rhs[k] -= w * rhs[k - 1];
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
    pub fn knots(&self) -> &[f64] {
        &self.t
    }

    /// Position, velocity and acceleration at `t` (clamped to the knot range; the last
    /// piece is used at the end knot, the first at the start).
    pub fn eval(&self, t: f64) -> [f64; 3] {
        let n = self.t.len();
        let mut i = match self.t[1..n - 1].iter().position(|&k| t < k) {
            Some(p) => p,
            None => n - 2,
        };
        if i > n - 2 {
            i = n - 2;
        }
        let (t0, t1) = (self.t[i], self.t[i + 1]);
        let h = t1 - t0;
        let s = ((t - t0) / h).clamp(0.0, 1.0);
        let (y0, y1, v0, v1) = (self.y[i], self.y[i + 1], self.v[i] * h, self.v[i + 1] * h);
        // Cubic Hermite basis.
        let s2 = s * s;
        let s3 = s2 * s;
        let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
        let h10 = s3 - 2.0 * s2 + s;
        let h01 = -2.0 * s3 + 3.0 * s2;
        let h11 = s3 - s2;
        let d00 = 6.0 * s2 - 6.0 * s;
        let d10 = 3.0 * s2 - 4.0 * s + 1.0;
        let d01 = -6.0 * s2 + 6.0 * s;
        let d11 = 3.0 * s2 - 2.0 * s;
        let e00 = 12.0 * s - 6.0;
        let e10 = 6.0 * s - 4.0;
        let e01 = -12.0 * s + 6.0;
        let e11 = 6.0 * s - 2.0;
        [
            h00 * y0 + h10 * v0 + h01 * y1 + h11 * v1,
            (d00 * y0 + d10 * v0 + d01 * y1 + d11 * v1) / h,
            (e00 * y0 + e10 * v0 + e01 * y1 + e11 * v1) / (h * h),
        ]
    }
}

/// Composite Simpson weights for `n` (even) intervals of width `h`.
pub fn simpson_weights(n: usize, h: f64) -> Vec<f64> {
    let mut w = vec![0.0; n + 1];
    for (k, wk) in w.iter_mut().enumerate() {
        *wk = if k == 0 || k == n {
            1.0
        } else if k % 2 == 1 {
            4.0
        } else {
            2.0
        } * h
            / 3.0;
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
