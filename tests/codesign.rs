//! Co-design (issue 20): the joint NLP's exact derivatives against a 5-point stencil
//! (lengths, through the bar-mass rule, and charts), bounds that pin the lengths to Table 1
//! give Table 1's optimum, a bound set that admits no linkage is an error before any
//! optimisation, and a quick co-design that improves on Table 1's best and satisfies every
//! constraint at the samples, on the 4x finer grid and over the knee's range.

use fbknee_core::codesign::linkage::LinkageRules;
use fbknee_core::codesign::problem::{model_with_lengths, CodesignProblem, LENGTH_SCALE};
use fbknee_core::codesign::{codesign, CodesignSettings, CodesignSpec};
use fbknee_core::gait::optimize::{optimize, OptimizeSettings};
use fbknee_core::gait::problem::GaitProblem;
use fbknee_core::gait::{kmh_to_mps, Gait, GaitKind, FEASIBILITY_TOLERANCE};
use fbknee_core::kinematics::fourbar::FourBar;
use fbknee_core::model::CodesignTable;
use fbknee_core::optim::{Derivatives, Nlp, Values};
use fbknee_core::{Error, KneeKind, Model, MotorPlace};

const SAMPLES: usize = 12;

fn gait(m: &Model, kind: GaitKind, v: f64) -> Gait {
    Gait::new(m, kind, kmh_to_mps(v))
        .unwrap()
        .with_ss_samples(SAMPLES)
        .unwrap()
}

fn problem(kind: GaitKind, knee: KneeKind, speeds: &[f64]) -> (CodesignProblem, Vec<f64>) {
    let m = Model::with_knee(knee);
    let t = CodesignTable::default();
    let rho = t.mass_per_metre(&m.knee);
    let fb = FourBar::from_params(&m.knee).unwrap();
    let rules = LinkageRules::new(&fb, 0.0, 100f64.to_radians(), 2.0, 0.02, 0.02).unwrap();
    let mut templates = Vec::new();
    let mut charts = Vec::new();
    for v in speeds {
        let g = gait(&m, kind, *v);
        let r = optimize(&g, None, &OptimizeSettings::default()).unwrap();
        charts.push(r.chart.clone());
        templates.push(GaitProblem::new(g).unwrap());
    }
    let labels = speeds.iter().map(|v| format!("{v} km/h")).collect();
    let w = vec![1.0; speeds.len()];
    let p = CodesignProblem::new(&m, templates, labels, &w, t.bounds(), rho, rules).unwrap();
    let x = p
        .variables([m.knee.a, m.knee.b, m.knee.c, m.knee.d], &charts)
        .unwrap();
    (p, x)
}

fn stacked(p: &CodesignProblem, x: &[f64]) -> Vec<f64> {
    let mut v = Values::new(0, p.n_ineq());
    p.evaluate(x, &mut v).unwrap();
    let mut out = vec![v.f];
    out.extend(v.ineq.iter());
    out.extend(p.residuals(x).unwrap().unwrap().0);
    out
}

/// Exact derivatives of `[f, g, r]` against the 5-point stencil, for the length columns
/// and a few chart columns of each speed.
fn check_derivatives(p: &CodesignProblem, x: &[f64], cols: &[usize]) -> f64 {
    let mut d = Derivatives::new(p.n(), 0, p.n_ineq());
    p.derivatives(x, &mut d).unwrap();
    let (_, jr) = p.residuals(x).unwrap().unwrap();
    let mut worst: f64 = 0.0;
    for &j in cols {
        let h = 1e-4 * x[j].abs().max(1.0);
        let at = |s: f64| {
            let mut y = x.to_vec();
            y[j] += s * h;
            stacked(p, &y)
        };
        let (p2, p1, m1, m2) = (at(2.0), at(1.0), at(-1.0), at(-2.0));
        let n_g = p.n_ineq();
        for i in 0..p2.len() {
            let fd = (-p2[i] + 8.0 * p1[i] - 8.0 * m1[i] + m2[i]) / (12.0 * h);
            let exact = if i == 0 {
                d.grad[j]
            } else if i <= n_g {
                d.jac_ineq[(i - 1, j)]
            } else {
                jr[(i - 1 - n_g, j)]
            };
            let err = (fd - exact).abs() / (1.0 + exact.abs());
            assert!(
                err < 2e-5,
                "row {i} column {} ({}): exact {exact:e} fd {fd:e}",
                j,
                p.variable_name(j)
            );
            worst = worst.max(err);
        }
    }
    worst
}

#[test]
fn joint_derivatives_match_finite_differences_gait1_two_speeds() {
    let (p, x) = problem(GaitKind::One, KneeKind::Crossed, &[1.5, 2.9]);
    assert_eq!(p.free_lengths(), &[0, 1, 2, 3]);
    let second = 4 + p.templates()[0].n();
    let cols = [0, 1, 2, 3, 4, 9, 14, second, second + 5];
    let w = check_derivatives(&p, &x, &cols);
    eprintln!("gait 1 worst relative error {w:e}");
}

#[test]
fn joint_derivatives_match_finite_differences_open_and_gait2() {
    let (p, x) = problem(GaitKind::One, KneeKind::Open, &[2.2]);
    check_derivatives(&p, &x, &[0, 1, 2, 3]);
    let (p, x) = problem(GaitKind::Two, KneeKind::Crossed, &[2.2]);
    check_derivatives(&p, &x, &[0, 1, 2, 3, 4, 13]);
}

#[test]
fn bar_masses_follow_the_lengths() {
    let m = Model::default();
    let rho = CodesignTable::default().mass_per_metre(&m.knee);
    let w = model_with_lengths(&m, [0.02, 0.05, 0.02, 0.03], rho);
    assert!((w.knee.mass_b - 0.3 / 0.035 * 0.05).abs() < 1e-15);
    assert!((w.knee.mass_d - 0.3 / 0.025 * 0.03).abs() < 1e-15);
    // Table 1's lengths keep Table 1's masses.
    let t = model_with_lengths(&m, [m.knee.a, m.knee.b, m.knee.c, m.knee.d], rho);
    assert!(t.knee.mass_b == 0.3 && t.knee.mass_d == 0.3);
    assert_eq!(t, m);
    let _ = LENGTH_SCALE;
}

fn spec(model: Model, motor: MotorPlace) -> CodesignSpec {
    CodesignSpec {
        model,
        gait: GaitKind::One,
        motors: vec![motor],
        speeds_kmh: vec![2.2],
        weights: vec![],
        samples: Some(SAMPLES),
        settings: CodesignSettings {
            references: false,
            ..CodesignSettings::quick()
        },
    }
}

#[test]
fn pinned_bounds_give_table_1s_optimum() {
    let mut m = Model::default();
    let k = m.knee.clone();
    m.codesign = Some(CodesignTable {
        a: Some([k.a, k.a]),
        b: Some([k.b, k.b]),
        c: Some([k.c, k.c]),
        d: Some([k.d, k.d]),
        ..CodesignTable::default()
    });
    let r = codesign(&spec(m, MotorPlace::ShinB)).unwrap();
    let w = r.winner();
    assert_eq!(w.lengths, [k.a, k.b, k.c, k.d]);
    assert_eq!(w.masses, [k.mass_b, k.mass_d]);
    let s = &w.speeds[0];
    assert!(w.feasible, "{:?}", s.max_violation);
    // The same linkage: the joint SQP can only move the gait, from Table 1's best optimum.
    assert!(
        s.criterion <= s.start_criterion * (1.0 + 1e-9),
        "{} vs {}",
        s.criterion,
        s.start_criterion
    );
    assert!((s.criterion / s.start_criterion - 1.0).abs() < 1e-3);
}

#[test]
fn bounds_admitting_no_linkage_are_an_error_before_any_optimisation() {
    // b far longer than a, c and d allow: no assembly over 0-100 deg on one branch
    // without a dead point, wherever in the box.
    let m = Model {
        codesign: Some(CodesignTable {
            a: Some([0.010, 0.011]),
            c: Some([0.010, 0.011]),
            b: Some([0.050, 0.060]),
            d: Some([0.010, 0.011]),
            ..CodesignTable::default()
        }),
        ..Model::default()
    };
    let t0 = std::time::Instant::now();
    let e = codesign(&spec(m, MotorPlace::ShinB)).unwrap_err();
    assert!(matches!(e, Error::InvalidParameter { .. }), "{e}");
    assert!(e.to_string().contains("codesign bounds"), "{e}");
    // No optimisation ran: the refusal costs a design scan only.
    assert!(t0.elapsed().as_secs_f64() < 30.0);
    // Bounds that are not bounds at all are refused by the model check.
    let m = Model {
        codesign: Some(CodesignTable {
            b: Some([0.05, 0.02]),
            ..CodesignTable::default()
        }),
        ..Model::default()
    };
    assert!(m.validate().is_err());
}

#[test]
fn quick_codesign_improves_on_table_1_and_satisfies_every_constraint() {
    let r = codesign(&spec(Model::default(), MotorPlace::ShinB)).unwrap();
    let w = r.winner();
    let s = &w.speeds[0];
    assert!(w.feasible);
    assert!(s.max_violation <= FEASIBILITY_TOLERANCE);
    assert!(
        s.max_violation_fine <= 1e-3,
        "fine grid {}",
        s.max_violation_fine
    );
    assert!(w.linkage.singularities_in_range.is_empty());
    assert!(w.linkage.ok());
    assert!(w.linkage.min_discriminant > 0.0 && w.linkage.min_motor_ratio > 0.0);
    // The margins hold on the 4x finer grid but for round-off between coarse flexions.
    assert!(
        w.linkage.max_violation_fine <= 1e-3,
        "{}",
        w.linkage.max_violation_fine
    );
    assert!(s.min_mu >= w.model.run.mu_min - 1e-6);
    assert!(s.criterion <= s.start_criterion * (1.0 + 1e-9));
    for (i, l) in w.lengths.iter().enumerate() {
        let b = r.bounds[i];
        assert!(*l >= b[0] - 1e-12 && *l <= b[1] + 1e-12);
    }
    // The winner evaluates as a model of its own: its gait's C_W on the winner model.
    w.model.validate().unwrap();
    let g = gait(&w.model, GaitKind::One, 2.2);
    let e = GaitProblem::new(g)
        .unwrap()
        .evaluate_chart(&s.chart, false)
        .unwrap();
    assert!((e.criterion - s.criterion).abs() <= 1e-9 * s.criterion);
    eprintln!(
        "quick co-design: {:.4} vs Table 1 {:.4}, lengths {:?}",
        s.criterion, s.start_criterion, w.lengths
    );
}

#[test]
fn a_co_designed_linkage_has_a_built_in_start() {
    // The open knee's gait-1 winner with motor thigh_c (docs/CODESIGN.md): the posture
    // heuristic cannot assemble it at 102.6 deg, so its built-in start is Table 1's in
    // the joint-space chart; `fbknee optimize --model winner.toml` starts from it.
    let mut m = Model::with_knee(KneeKind::Open);
    m.knee.motor = MotorPlace::ThighC;
    m.knee.a = 0.020476;
    m.knee.b = 0.016835;
    m.knee.c = 0.013450;
    m.knee.d = 0.010000;
    m.validate().unwrap();
    let g = gait(&m, GaitKind::One, 2.2);
    let p = fbknee_core::gait::initial::initial_guess(&g).unwrap();
    let e = g.evaluate(&p, false).unwrap();
    assert!(e.criterion.is_finite());
    // Table 1's own start is untouched by the fallback.
    let t = gait(&Model::with_knee(KneeKind::Open), GaitKind::One, 2.2);
    let p1 = fbknee_core::gait::initial::initial_guess(&t).unwrap();
    assert_eq!(p1.len(), p.len());
}
