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

/// `C_W` and the constraints of chart values `z` on a model (None where it cannot be built
/// or evaluated there).
fn chart_values(model: &Model, kind: GaitKind, z: &[f64]) -> Option<Vec<f64>> {
    let g = Gait::new(model, kind, kmh_to_mps(2.2)).ok()?;
    let e = GaitProblem::new(g).ok()?.evaluate_chart(z, false).ok()?;
    let mut out = vec![e.criterion];
    out.extend(e.constraints);
    Some(out)
}

/// Exact derivatives with respect to the model's parameters (the four-bar's a, b, c, d and
/// bar masses, the segment masses) against a 5-point stencil over rebuilt models, at fixed
/// chart values near the built-in start. Columns are scaled by the parameter's value
/// (`p dg/dp`, comparable across lengths and masses); every entry within 1e-6 of its row's
/// largest (at least 1e-5 (1 + |g|)).
#[allow(clippy::needless_range_loop)]
fn check_model(kind: GaitKind, knee: KneeKind, n_points: usize, seed: u64) {
    use fbknee_core::ModelParam;
    let model = Model::with_knee(knee);
    let exact = problem(kind, knee, DerivativeMethod::Exact);
    let params: Vec<ModelParam> = ModelParam::ALL
        .into_iter()
        .filter(|p| knee.is_four_bar() || !p.is_four_bar())
        .collect();
    let mut rng = Rng(seed);
    let zs: Vec<Vec<f64>> = points(&exact, &mut rng, n_points)
        .iter()
        .map(|y| exact.from_scaled(y))
        .collect();
    let sens: Vec<_> = zs
        .iter()
        .map(|z| exact.model_sensitivity(z, &params).unwrap())
        .collect();
    // The pass's values are the f64 kernel's.
    for (z, s) in zs.iter().zip(&sens) {
        let e = exact.evaluate_chart(z, false).unwrap();
        assert!((s.criterion - e.criterion).abs() <= 1e-12 * e.criterion.abs());
        assert_eq!(s.constraints.len(), e.constraints.len());
    }
    // stencil[j][point] = p_j * d[f, g]/dp_j.
    let mut fd = vec![vec![Vec::new(); zs.len()]; params.len()];
    for (j, p) in params.iter().enumerate() {
        let v0 = p.value(&model);
        let h = 1e-3 * v0.abs();
        let at = |s: f64| {
            let mut m = model.clone();
            p.set(&mut m, v0 + s * h);
            zs.iter()
                .map(|z| chart_values(&m, kind, z))
                .collect::<Vec<_>>()
        };
        let (p2, p1, m1, m2) = (at(2.0), at(1.0), at(-1.0), at(-2.0));
        for k in 0..zs.len() {
            if let (Some(a), Some(b), Some(c), Some(d)) = (&p2[k], &p1[k], &m1[k], &m2[k]) {
                fd[j][k] = (0..a.len())
                    .map(|i| v0 * (-a[i] + 8.0 * b[i] - 8.0 * c[i] + d[i]) / (12.0 * h))
                    .collect();
            }
        }
    }
    let (mut worst, mut checked) = (0.0_f64, 0);
    for (k, s) in sens.iter().enumerate() {
        if fd.iter().any(|col| col[k].is_empty()) {
            continue;
        }
        checked += 1;
        for i in 0..=s.constraints.len() {
            let ex = |j: usize| {
                let v = params[j].value(&model);
                v * if i == 0 {
                    s.criterion_gradient[j]
                } else {
                    s.constraint_jacobian[(i - 1, j)]
                }
            };
            // Rows that do not depend on the model (joint stops of chart angles) see the
            // stencil's round-off, ~1e-12 |g|: a floor of 1e-5 (1 + |g|) for them.
            let value = if i == 0 {
                s.criterion
            } else {
                s.constraints[i - 1]
            };
            let scale = (0..params.len())
                .map(|j| fd[j][k][i].abs())
                .fold(1e-5 * (1.0 + value.abs()), f64::max);
            for j in 0..params.len() {
                let err = (ex(j) - fd[j][k][i]).abs() / scale;
                worst = worst.max(err);
                assert!(
                    err <= 1e-6,
                    "{kind:?} {knee:?} point {k}: row {i}, d/d {}: exact {}, 5-point {} \
                     (row scale {scale:e}, relative error {err:e})",
                    params[j],
                    ex(j),
                    fd[j][k][i]
                );
            }
        }
    }
    assert!(
        checked * 4 >= n_points * 3,
        "{kind:?} {knee:?}: {checked} points checked"
    );
    eprintln!(
        "{kind:?} {knee:?}: model parameters, {checked} points, worst relative error {worst:e}"
    );
}

#[test]
fn gait1_model_parameter_derivatives_match_a_five_point_stencil() {
    for (knee, seed) in [
        (KneeKind::Crossed, 31),
        (KneeKind::Open, 32),
        (KneeKind::Revolute, 33),
    ] {
        check_model(GaitKind::One, knee, 4, seed);
    }
}

#[test]
fn gait2_model_parameter_derivatives_match_a_five_point_stencil() {
    for (knee, seed) in [
        (KneeKind::Crossed, 41),
        (KneeKind::Open, 42),
        (KneeKind::Revolute, 43),
    ] {
        check_model(GaitKind::Two, knee, 4, seed);
    }
}

#[test]
fn model_sensitivity_refuses_bad_parameter_lists() {
    use fbknee_core::ModelParam;
    let p = problem(GaitKind::One, KneeKind::Revolute, DerivativeMethod::Exact);
    let z = p
        .chart_from_params(&initial_guess(p.gait()).unwrap())
        .unwrap();
    assert!(p.model_sensitivity(&z, &[ModelParam::KneeA]).is_err());
    assert!(p
        .model_sensitivity(&z, &[ModelParam::ShinMass, ModelParam::ShinMass])
        .is_err());
    let s = p.model_sensitivity(&z, &[]).unwrap();
    assert!(s.criterion > 0.0 && s.criterion_gradient.is_empty());
}
