//! Test fixtures: Hock–Schittkowski problems and a few small extras, each
#![allow(clippy::needless_range_loop)]
//! with analytic derivatives that can be switched off (finite differences).
#![allow(dead_code)]

use fbknee_core::optim::{fd, Derivatives, EvalError, Nlp, Values};
use nalgebra::DMatrix;

pub type EvalFn = fn(&[f64], &mut Values);
pub type DerivFn = fn(&[f64], &mut Derivatives);
pub type ResFn = fn(&[f64]) -> (Vec<f64>, DMatrix<f64>);

const INF: f64 = f64::INFINITY;

/// A test problem with its published start point and optimal objective.
#[derive(Clone)]
pub struct Fixture {
    pub name: &'static str,
    pub n: usize,
    pub me: usize,
    pub mi: usize,
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    pub x0: Vec<f64>,
    pub f_star: f64,
    pub eval: EvalFn,
    pub deriv: DerivFn,
    pub residuals: Option<ResFn>,
    /// Use `deriv`; otherwise the default finite differences.
    pub analytic: bool,
}

impl Fixture {
    pub fn with_fd(mut self) -> Self {
        self.analytic = false;
        self
    }
}

impl Nlp for Fixture {
    fn n(&self) -> usize {
        self.n
    }
    fn n_eq(&self) -> usize {
        self.me
    }
    fn n_ineq(&self) -> usize {
        self.mi
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (self.lower.clone(), self.upper.clone())
    }
    fn evaluate(&self, x: &[f64], out: &mut Values) -> Result<(), EvalError> {
        (self.eval)(x, out);
        Ok(())
    }
    fn derivatives(&self, x: &[f64], out: &mut Derivatives) -> Result<(), EvalError> {
        if self.analytic {
            out.grad.fill(0.0);
            out.jac_eq.fill(0.0);
            out.jac_ineq.fill(0.0);
            (self.deriv)(x, out);
            Ok(())
        } else {
            let opts = out.fd;
            fd::finite_difference_derivatives(self, x, &opts, out)
        }
    }
    fn residuals(&self, x: &[f64]) -> Option<Result<(Vec<f64>, DMatrix<f64>), EvalError>> {
        self.residuals.map(|r| Ok(r(x)))
    }
}

fn free(n: usize) -> (Vec<f64>, Vec<f64>) {
    (vec![-INF; n], vec![INF; n])
}

#[allow(clippy::too_many_arguments)]
fn fixture(
    name: &'static str,
    n: usize,
    me: usize,
    mi: usize,
    bounds: (Vec<f64>, Vec<f64>),
    x0: Vec<f64>,
    f_star: f64,
    eval: EvalFn,
    deriv: DerivFn,
) -> Fixture {
    Fixture {
        name,
        n,
        me,
        mi,
        lower: bounds.0,
        upper: bounds.1,
        x0,
        f_star,
        eval,
        deriv,
        residuals: None,
        analytic: true,
    }
}

// ---------------------------------------------------------------- HS6
pub fn hs6() -> Fixture {
    fn e(x: &[f64], v: &mut Values) {
        v.f = (1.0 - x[0]).powi(2);
        v.eq[0] = 10.0 * (x[1] - x[0] * x[0]);
    }
    fn d(x: &[f64], d: &mut Derivatives) {
        d.grad[0] = -2.0 * (1.0 - x[0]);
        d.jac_eq[(0, 0)] = -20.0 * x[0];
        d.jac_eq[(0, 1)] = 10.0;
    }
    fixture("HS6", 2, 1, 0, free(2), vec![-1.2, 1.0], 0.0, e, d)
}

/// HS6 with its least-squares structure `f = r^2`, `r = 1 - x1`.
pub fn hs6_residuals() -> Fixture {
    fn r(x: &[f64]) -> (Vec<f64>, DMatrix<f64>) {
        (
            vec![1.0 - x[0]],
            DMatrix::from_row_slice(1, 2, &[-1.0, 0.0]),
        )
    }
    Fixture {
        residuals: Some(r),
        ..hs6()
    }
}

// ---------------------------------------------------------------- HS7
pub fn hs7() -> Fixture {
    fn e(x: &[f64], v: &mut Values) {
        let a = 1.0 + x[0] * x[0];
        v.f = a.ln() - x[1];
        v.eq[0] = a * a + x[1] * x[1] - 4.0;
    }
    fn d(x: &[f64], d: &mut Derivatives) {
        let a = 1.0 + x[0] * x[0];
        d.grad[0] = 2.0 * x[0] / a;
        d.grad[1] = -1.0;
        d.jac_eq[(0, 0)] = 4.0 * x[0] * a;
        d.jac_eq[(0, 1)] = 2.0 * x[1];
    }
    fixture(
        "HS7",
        2,
        1,
        0,
        free(2),
        vec![2.0, 2.0],
        -(3.0_f64.sqrt()),
        e,
        d,
    )
}

// ---------------------------------------------------------------- HS10
pub fn hs10() -> Fixture {
    fn e(x: &[f64], v: &mut Values) {
        v.f = x[0] - x[1];
        v.ineq[0] = 3.0 * x[0] * x[0] - 2.0 * x[0] * x[1] + x[1] * x[1] - 1.0;
    }
    fn d(x: &[f64], d: &mut Derivatives) {
        d.grad[0] = 1.0;
        d.grad[1] = -1.0;
        d.jac_ineq[(0, 0)] = 6.0 * x[0] - 2.0 * x[1];
        d.jac_ineq[(0, 1)] = -2.0 * x[0] + 2.0 * x[1];
    }
    fixture("HS10", 2, 0, 1, free(2), vec![-10.0, 10.0], -1.0, e, d)
}

// ---------------------------------------------------------------- HS21
pub fn hs21() -> Fixture {
    fn e(x: &[f64], v: &mut Values) {
        v.f = 0.01 * x[0] * x[0] + x[1] * x[1] - 100.0;
        v.ineq[0] = 10.0 - 10.0 * x[0] + x[1];
    }
    fn d(x: &[f64], d: &mut Derivatives) {
        d.grad[0] = 0.02 * x[0];
        d.grad[1] = 2.0 * x[1];
        d.jac_ineq[(0, 0)] = -10.0;
        d.jac_ineq[(0, 1)] = 1.0;
    }
    fixture(
        "HS21",
        2,
        0,
        1,
        (vec![2.0, -50.0], vec![50.0, 50.0]),
        vec![-1.0, -1.0],
        -99.96,
        e,
        d,
    )
}

// ---------------------------------------------------------------- HS35
pub fn hs35() -> Fixture {
    fn e(x: &[f64], v: &mut Values) {
        let (a, b, c) = (x[0], x[1], x[2]);
        v.f = 9.0 - 8.0 * a - 6.0 * b - 4.0 * c
            + 2.0 * a * a
            + 2.0 * b * b
            + c * c
            + 2.0 * a * b
            + 2.0 * a * c;
        v.ineq[0] = a + b + 2.0 * c - 3.0;
    }
    fn d(x: &[f64], d: &mut Derivatives) {
        let (a, b, c) = (x[0], x[1], x[2]);
        d.grad[0] = -8.0 + 4.0 * a + 2.0 * b + 2.0 * c;
        d.grad[1] = -6.0 + 4.0 * b + 2.0 * a;
        d.grad[2] = -4.0 + 2.0 * c + 2.0 * a;
        d.jac_ineq[(0, 0)] = 1.0;
        d.jac_ineq[(0, 1)] = 1.0;
        d.jac_ineq[(0, 2)] = 2.0;
    }
    fixture(
        "HS35",
        3,
        0,
        1,
        (vec![0.0; 3], vec![INF; 3]),
        vec![0.5; 3],
        1.0 / 9.0,
        e,
        d,
    )
}

// ---------------------------------------------------------------- HS39
pub fn hs39() -> Fixture {
    fn e(x: &[f64], v: &mut Values) {
        v.f = -x[0];
        v.eq[0] = x[1] - x[0].powi(3) - x[2] * x[2];
        v.eq[1] = x[0] * x[0] - x[1] - x[3] * x[3];
    }
    fn d(x: &[f64], d: &mut Derivatives) {
        d.grad[0] = -1.0;
        d.jac_eq[(0, 0)] = -3.0 * x[0] * x[0];
        d.jac_eq[(0, 1)] = 1.0;
        d.jac_eq[(0, 2)] = -2.0 * x[2];
        d.jac_eq[(1, 0)] = 2.0 * x[0];
        d.jac_eq[(1, 1)] = -1.0;
        d.jac_eq[(1, 3)] = -2.0 * x[3];
    }
    fixture("HS39", 4, 2, 0, free(4), vec![2.0; 4], -1.0, e, d)
}

// ---------------------------------------------------------------- HS43
pub fn hs43() -> Fixture {
    fn e(x: &[f64], v: &mut Values) {
        let (a, b, c, w) = (x[0], x[1], x[2], x[3]);
        v.f = a * a + b * b + 2.0 * c * c + w * w - 5.0 * a - 5.0 * b - 21.0 * c + 7.0 * w;
        v.ineq[0] = a * a + b * b + c * c + w * w + a - b + c - w - 8.0;
        v.ineq[1] = a * a + 2.0 * b * b + c * c + 2.0 * w * w - a - w - 10.0;
        v.ineq[2] = 2.0 * a * a + b * b + c * c + 2.0 * a - b - w - 5.0;
    }
    fn d(x: &[f64], d: &mut Derivatives) {
        let (a, b, c, w) = (x[0], x[1], x[2], x[3]);
        let g = [2.0 * a - 5.0, 2.0 * b - 5.0, 4.0 * c - 21.0, 2.0 * w + 7.0];
        let j = [
            [2.0 * a + 1.0, 2.0 * b - 1.0, 2.0 * c + 1.0, 2.0 * w - 1.0],
            [2.0 * a - 1.0, 4.0 * b, 2.0 * c, 4.0 * w - 1.0],
            [4.0 * a + 2.0, 2.0 * b - 1.0, 2.0 * c, -1.0],
        ];
        for k in 0..4 {
            d.grad[k] = g[k];
            for (i, row) in j.iter().enumerate() {
                d.jac_ineq[(i, k)] = row[k];
            }
        }
    }
    fixture("HS43", 4, 0, 3, free(4), vec![0.0; 4], -44.0, e, d)
}

// ---------------------------------------------------------------- HS71
pub fn hs71() -> Fixture {
    fn e(x: &[f64], v: &mut Values) {
        v.f = x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2];
        v.ineq[0] = 25.0 - x[0] * x[1] * x[2] * x[3];
        v.eq[0] = x.iter().map(|t| t * t).sum::<f64>() - 40.0;
    }
    fn d(x: &[f64], d: &mut Derivatives) {
        let s = x[0] + x[1] + x[2];
        d.grad[0] = x[3] * (s + x[0]);
        d.grad[1] = x[0] * x[3];
        d.grad[2] = x[0] * x[3] + 1.0;
        d.grad[3] = x[0] * s;
        d.jac_ineq[(0, 0)] = -x[1] * x[2] * x[3];
        d.jac_ineq[(0, 1)] = -x[0] * x[2] * x[3];
        d.jac_ineq[(0, 2)] = -x[0] * x[1] * x[3];
        d.jac_ineq[(0, 3)] = -x[0] * x[1] * x[2];
        for k in 0..4 {
            d.jac_eq[(0, k)] = 2.0 * x[k];
        }
    }
    fixture(
        "HS71",
        4,
        1,
        1,
        (vec![1.0; 4], vec![5.0; 4]),
        vec![1.0, 5.0, 5.0, 1.0],
        17.014_017_3,
        e,
        d,
    )
}

// ---------------------------------------------------------------- HS76
pub fn hs76() -> Fixture {
    fn e(x: &[f64], v: &mut Values) {
        let (a, b, c, w) = (x[0], x[1], x[2], x[3]);
        v.f = a * a + 0.5 * b * b + c * c + 0.5 * w * w - a * c + c * w - a - 3.0 * b + c - w;
        v.ineq[0] = a + 2.0 * b + c + w - 5.0;
        v.ineq[1] = 3.0 * a + b + 2.0 * c - w - 4.0;
        v.ineq[2] = 1.5 - b - 4.0 * c;
    }
    fn d(x: &[f64], d: &mut Derivatives) {
        let (a, b, c, w) = (x[0], x[1], x[2], x[3]);
        let g = [
            2.0 * a - c - 1.0,
            b - 3.0,
            2.0 * c - a + w + 1.0,
            w + c - 1.0,
        ];
        let j = [
            [1.0, 2.0, 1.0, 1.0],
            [3.0, 1.0, 2.0, -1.0],
            [0.0, -1.0, -4.0, 0.0],
        ];
        for k in 0..4 {
            d.grad[k] = g[k];
            for (i, row) in j.iter().enumerate() {
                d.jac_ineq[(i, k)] = row[k];
            }
        }
    }
    fixture(
        "HS76",
        4,
        0,
        3,
        (vec![0.0; 4], vec![INF; 4]),
        vec![0.5; 4],
        -4.681_818_181,
        e,
        d,
    )
}

// ---------------------------------------------------------------- HS100
pub fn hs100() -> Fixture {
    fn e(x: &[f64], v: &mut Values) {
        v.f = (x[0] - 10.0).powi(2)
            + 5.0 * (x[1] - 12.0).powi(2)
            + x[2].powi(4)
            + 3.0 * (x[3] - 11.0).powi(2)
            + 10.0 * x[4].powi(6)
            + 7.0 * x[5] * x[5]
            + x[6].powi(4)
            - 4.0 * x[5] * x[6]
            - 10.0 * x[5]
            - 8.0 * x[6];
        v.ineq[0] =
            2.0 * x[0] * x[0] + 3.0 * x[1].powi(4) + x[2] + 4.0 * x[3] * x[3] + 5.0 * x[4] - 127.0;
        v.ineq[1] = 7.0 * x[0] + 3.0 * x[1] + 10.0 * x[2] * x[2] + x[3] - x[4] - 282.0;
        v.ineq[2] = 23.0 * x[0] + x[1] * x[1] + 6.0 * x[5] * x[5] - 8.0 * x[6] - 196.0;
        v.ineq[3] =
            4.0 * x[0] * x[0] + x[1] * x[1] - 3.0 * x[0] * x[1] + 2.0 * x[2] * x[2] + 5.0 * x[5]
                - 11.0 * x[6];
    }
    fn d(x: &[f64], d: &mut Derivatives) {
        let g = [
            2.0 * (x[0] - 10.0),
            10.0 * (x[1] - 12.0),
            4.0 * x[2].powi(3),
            6.0 * (x[3] - 11.0),
            60.0 * x[4].powi(5),
            14.0 * x[5] - 4.0 * x[6] - 10.0,
            4.0 * x[6].powi(3) - 4.0 * x[5] - 8.0,
        ];
        let j = [
            [
                4.0 * x[0],
                12.0 * x[1].powi(3),
                1.0,
                8.0 * x[3],
                5.0,
                0.0,
                0.0,
            ],
            [7.0, 3.0, 20.0 * x[2], 1.0, -1.0, 0.0, 0.0],
            [23.0, 2.0 * x[1], 0.0, 0.0, 0.0, 12.0 * x[5], -8.0],
            [
                8.0 * x[0] - 3.0 * x[1],
                2.0 * x[1] - 3.0 * x[0],
                4.0 * x[2],
                0.0,
                0.0,
                5.0,
                -11.0,
            ],
        ];
        for k in 0..7 {
            d.grad[k] = g[k];
            for (i, row) in j.iter().enumerate() {
                d.jac_ineq[(i, k)] = row[k];
            }
        }
    }
    fixture(
        "HS100",
        7,
        0,
        4,
        free(7),
        vec![1.0, 2.0, 0.0, 4.0, 0.0, 1.0, 1.0],
        680.630_057_3,
        e,
        d,
    )
}

// ---------------------------------------------------------------- HS118
/// Rows of the 29 linear inequalities `a'x + b <= 0` of HS118.
fn hs118_rows() -> Vec<(Vec<(usize, f64)>, f64)> {
    let mut rows = Vec::new();
    // 0 <= x[3j+o] - x[3j-3+o] + 7 <= ub_o, j = 1..4, o = 0,1,2 (0-based)
    let ub = [13.0, 14.0, 13.0];
    for j in 1..=4 {
        for (o, u) in ub.iter().enumerate() {
            let (hi, lo) = (3 * j + o, 3 * j - 3 + o);
            rows.push((vec![(hi, -1.0), (lo, 1.0)], -7.0)); // -(x_hi - x_lo + 7) <= 0
            rows.push((vec![(hi, 1.0), (lo, -1.0)], 7.0 - u)); // x_hi - x_lo + 7 - u <= 0
        }
    }
    for (k, rhs) in [60.0, 50.0, 70.0, 85.0, 100.0].iter().enumerate() {
        rows.push(((0..3).map(|t| (3 * k + t, -1.0)).collect(), *rhs));
    }
    rows
}

pub fn hs118() -> Fixture {
    fn e(x: &[f64], v: &mut Values) {
        let mut f = 0.0;
        for k in 0..5 {
            let (a, b, c) = (x[3 * k], x[3 * k + 1], x[3 * k + 2]);
            f += 2.3 * a + 1e-4 * a * a + 1.7 * b + 1e-4 * b * b + 2.2 * c + 1.5e-4 * c * c;
        }
        v.f = f;
        for (i, (row, b)) in hs118_rows().iter().enumerate() {
            v.ineq[i] = row.iter().map(|(j, a)| a * x[*j]).sum::<f64>() + b;
        }
    }
    fn d(x: &[f64], d: &mut Derivatives) {
        for k in 0..5 {
            d.grad[3 * k] = 2.3 + 2e-4 * x[3 * k];
            d.grad[3 * k + 1] = 1.7 + 2e-4 * x[3 * k + 1];
            d.grad[3 * k + 2] = 2.2 + 3e-4 * x[3 * k + 2];
        }
        for (i, (row, _)) in hs118_rows().iter().enumerate() {
            for (j, a) in row {
                d.jac_ineq[(i, *j)] = *a;
            }
        }
    }
    let mut lower = vec![8.0, 43.0, 3.0];
    let mut upper = vec![21.0, 57.0, 16.0];
    for _ in 1..5 {
        lower.extend([0.0, 0.0, 0.0]);
        upper.extend([90.0, 120.0, 60.0]);
    }
    let x0 = vec![
        20.0, 55.0, 15.0, 20.0, 60.0, 20.0, 20.0, 60.0, 20.0, 20.0, 60.0, 20.0, 20.0, 60.0, 20.0,
    ];
    fixture("HS118", 15, 0, 29, (lower, upper), x0, 664.820_450_0, e, d)
}

// ---------------------------------------------------------------- extras
/// Rosenbrock on the unit disc, from (0, 0): f* = 0.0456748 at (0.7864, 0.6177).
pub fn rosenbrock_disc() -> Fixture {
    fn e(x: &[f64], v: &mut Values) {
        v.f = (1.0 - x[0]).powi(2) + 100.0 * (x[1] - x[0] * x[0]).powi(2);
        v.ineq[0] = x[0] * x[0] + x[1] * x[1] - 1.0;
    }
    fn d(x: &[f64], d: &mut Derivatives) {
        let t = x[1] - x[0] * x[0];
        d.grad[0] = -2.0 * (1.0 - x[0]) - 400.0 * x[0] * t;
        d.grad[1] = 200.0 * t;
        d.jac_ineq[(0, 0)] = 2.0 * x[0];
        d.jac_ineq[(0, 1)] = 2.0 * x[1];
    }
    fixture(
        "Rosenbrock-disc",
        2,
        0,
        1,
        free(2),
        vec![0.0, 0.0],
        0.045_674_8,
        e,
        d,
    )
}

/// Rosenbrock on the disc with residuals `r = (1 - x, 10 (y - x^2))`.
pub fn rosenbrock_disc_residuals() -> Fixture {
    fn r(x: &[f64]) -> (Vec<f64>, DMatrix<f64>) {
        (
            vec![1.0 - x[0], 10.0 * (x[1] - x[0] * x[0])],
            DMatrix::from_row_slice(2, 2, &[-1.0, 0.0, -20.0 * x[0], 10.0]),
        )
    }
    Fixture {
        residuals: Some(r),
        ..rosenbrock_disc()
    }
}

/// min x + y s.t. x^2 + y^2 = 1 from the origin, where the linearised
/// constraint is inconsistent: f* = -sqrt(2).
pub fn circle_from_origin() -> Fixture {
    fn e(x: &[f64], v: &mut Values) {
        v.f = x[0] + x[1];
        v.eq[0] = x[0] * x[0] + x[1] * x[1] - 1.0;
    }
    fn d(x: &[f64], d: &mut Derivatives) {
        d.grad[0] = 1.0;
        d.grad[1] = 1.0;
        d.jac_eq[(0, 0)] = 2.0 * x[0];
        d.jac_eq[(0, 1)] = 2.0 * x[1];
    }
    fixture(
        "circle-origin",
        2,
        1,
        0,
        free(2),
        vec![0.0, 0.0],
        -(2.0_f64.sqrt()),
        e,
        d,
    )
}

/// min x^2 s.t. x^2 + 1 <= 0: infeasible everywhere.
pub fn infeasible_quadratic() -> Fixture {
    fn e(x: &[f64], v: &mut Values) {
        v.f = x[0] * x[0];
        v.ineq[0] = x[0] * x[0] + 1.0;
    }
    fn d(x: &[f64], d: &mut Derivatives) {
        d.grad[0] = 2.0 * x[0];
        d.jac_ineq[(0, 0)] = 2.0 * x[0];
    }
    fixture(
        "infeasible-quadratic",
        1,
        0,
        1,
        free(1),
        vec![1.0],
        f64::NAN,
        e,
        d,
    )
}

/// min x^2 + y^2 s.t. x + y >= 1 and x + y <= 0: contradicting constraints.
pub fn contradicting() -> Fixture {
    fn e(x: &[f64], v: &mut Values) {
        v.f = x[0] * x[0] + x[1] * x[1];
        v.ineq[0] = 1.0 - x[0] - x[1];
        v.ineq[1] = x[0] + x[1];
    }
    fn d(x: &[f64], d: &mut Derivatives) {
        d.grad[0] = 2.0 * x[0];
        d.grad[1] = 2.0 * x[1];
        d.jac_ineq[(0, 0)] = -1.0;
        d.jac_ineq[(0, 1)] = -1.0;
        d.jac_ineq[(1, 0)] = 1.0;
        d.jac_ineq[(1, 1)] = 1.0;
    }
    fixture(
        "contradicting",
        2,
        0,
        2,
        free(2),
        vec![3.0, -1.0],
        f64::NAN,
        e,
        d,
    )
}

/// The eleven Hock–Schittkowski problems of the suite.
pub fn hs_suite() -> Vec<Fixture> {
    vec![
        hs6(),
        hs7(),
        hs10(),
        hs21(),
        hs35(),
        hs39(),
        hs43(),
        hs71(),
        hs76(),
        hs100(),
        hs118(),
    ]
}

/// |f - f*| <= tol * max(1, |f*|)
pub fn close(f: f64, f_star: f64, tol: f64) -> bool {
    (f - f_star).abs() <= tol * f_star.abs().max(1.0)
}
