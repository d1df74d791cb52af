//! Exact derivatives of the gait NLP (forward-mode dual numbers through the kernel) against a
//! 5-point finite-difference stencil of the `f64` kernel, at random points near the built-in
//! start, for both gaits and every knee kind; and the exact pass's values against the `f64`
//! evaluation (the same numbers: the dual kernel's real parts are the `f64` kernel's).

mod common;

use common::Rng;
use fbknee_core::gait::problem::{DerivativeMethod, GaitProblem};
use fbknee_core::gait::{initial::initial_guess, kmh_to_mps, Gait, GaitKind};
use fbknee_core::optim::{Derivatives, Nlp, Values};
use fbknee_core::{KneeKind, Model};
use nalgebra::DMatrix;

fn problem(kind: GaitKind, knee: KneeKind, method: DerivativeMethod) -> GaitProblem {
    let g = Gait::new(&Model::with_knee(knee), kind, kmh_to_mps(2.2)).unwrap();
    GaitProblem::new(g).unwrap().with_derivatives(method)
}

/// `[f, g]` at scaled `y` (None where the kernel cannot evaluate).
fn values(p: &GaitProblem, y: &[f64]) -> Option<Vec<f64>> {
    let mut v = Values::new(p.n_eq(), p.n_ineq());
    p.evaluate(y, &mut v).ok()?;
    let mut out = vec![v.f];
    out.extend(v.ineq.iter());
    Some(out)
}

/// The 5-point stencil `(-f(2h) + 8 f(h) - 8 f(-h) + f(-2h)) / 12h` of `[f, g]`, columns in
/// the scaled variables.
fn stencil(p: &GaitProblem, y: &[f64], h: f64) -> Option<DMatrix<f64>> {
    let m = 1 + p.n_ineq();
    let mut jac = DMatrix::zeros(m, y.len());
    for j in 0..y.len() {
        let at = |s: f64| {
            let mut z = y.to_vec();
            z[j] += s * h;
            values(p, &z)
        };
        let (p2, p1, m1, m2) = (at(2.0)?, at(1.0)?, at(-1.0)?, at(-2.0)?);
        for i in 0..m {
            jac[(i, j)] = (-p2[i] + 8.0 * p1[i] - 8.0 * m1[i] + m2[i]) / (12.0 * h);
        }
    }
    Some(jac)
}

/// Random scaled points near the built-in start where the stencil can be taken.
fn points(p: &GaitProblem, rng: &mut Rng, count: usize) -> Vec<Vec<f64>> {
    let g = p.gait();
    let z0 = p.chart_from_params(&initial_guess(g).unwrap()).unwrap();
    let y0 = p.to_scaled(&z0);
    let mut out = Vec::new();
    let mut tries = 0;
    while out.len() < count && tries < 40 * count {
        tries += 1;
        let y: Vec<f64> = y0.iter().map(|v| v + rng.uniform(-0.05, 0.05)).collect();
        if values(p, &y).is_some() {
            out.push(y);
        }
    }
    assert_eq!(out.len(), count, "assemblable points");
    out
}

/// Exact derivatives agree with the stencil row by row: every entry within `tol` of the
/// row's largest entry (a relative error per row, the rows' scales differing by orders of
/// magnitude).
fn check(kind: GaitKind, knee: KneeKind, n_points: usize, seed: u64) {
    let exact = problem(kind, knee, DerivativeMethod::Exact);
    let mut rng = Rng(seed);
    let (mut worst, mut checked) = (0.0_f64, 0);
    for y in points(&exact, &mut rng, n_points) {
        let mut d = Derivatives::new(exact.n(), 0, exact.n_ineq());
        exact.derivatives(&y, &mut d).unwrap();
        let Some(fd) = stencil(&exact, &y, 1e-4) else {
            continue;
        };
        checked += 1;
        for i in 0..fd.nrows() {
            let row_exact: Vec<f64> = if i == 0 {
                d.grad.iter().copied().collect()
            } else {
                d.jac_ineq.row(i - 1).iter().copied().collect()
            };
            let scale = fd.row(i).amax().max(1e-8);
            for (j, e) in row_exact.iter().enumerate() {
                let err = (e - fd[(i, j)]).abs() / scale;
                worst = worst.max(err);
                assert!(
                    err <= 1e-6,
                    "{kind:?} {knee:?}: row {i} ({}), column {j} ({}): exact {e}, 5-point {} \
                     (row scale {scale:e}, relative error {err:e})",
                    exact.constraint_name(
                        fbknee_core::optim::ConstraintKind::Inequality,
                        i.max(1) - 1
                    ),
                    exact.variable_name(j),
                    fd[(i, j)],
                );
            }
        }
    }
    assert!(
        checked * 4 >= n_points * 3,
        "{kind:?} {knee:?}: {checked} points checked"
    );
    eprintln!("{kind:?} {knee:?}: {checked} points, worst relative error {worst:e}");
}

#[test]
fn gait1_exact_derivatives_match_a_five_point_stencil() {
    for (knee, seed) in [
        (KneeKind::Crossed, 11),
        (KneeKind::Open, 12),
        (KneeKind::Revolute, 13),
    ] {
        check(GaitKind::One, knee, 20, seed);
    }
}

#[test]
fn gait2_exact_derivatives_match_a_five_point_stencil() {
    for (knee, seed) in [
        (KneeKind::Crossed, 21),
        (KneeKind::Open, 22),
        (KneeKind::Revolute, 23),
    ] {
        check(GaitKind::Two, knee, 20, seed);
    }
}

#[test]
fn exact_and_fd_problems_agree_on_values_and_residuals() {
    for kind in [GaitKind::One, GaitKind::Two] {
        for knee in [KneeKind::Crossed, KneeKind::Revolute] {
            let exact = problem(kind, knee, DerivativeMethod::Exact);
            let fd = problem(kind, knee, DerivativeMethod::Fd);
            let z0 = exact
                .chart_from_params(&initial_guess(exact.gait()).unwrap())
                .unwrap();
            let y = exact.to_scaled(&z0);
            let (re, rf) = (
                exact.residuals(&y).unwrap().unwrap(),
                fd.residuals(&y).unwrap().unwrap(),
            );
            // The residuals (values) are the f64 kernel's up to the dual type's rounding
            // (num-dual divides through reciprocals).
            let scale_r = rf.0.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
            for (a, b) in re.0.iter().zip(&rf.0) {
                assert!(
                    (a - b).abs() <= 1e-12 * scale_r,
                    "{kind:?} {knee:?}: residual value {a} vs {b}"
                );
            }
            // Their Jacobians agree to the accuracy of central differences.
            let scale = rf.1.amax();
            let err = (&re.1 - &rf.1).amax() / scale;
            assert!(err < 1e-5, "{kind:?} {knee:?}: residual Jacobian {err:e}");
        }
    }
}
