//! Closed-loop biped dynamics: the reference states, structural properties (symmetry,
//! positive definiteness, Jacobians against finite differences), energy conservation in
//! passive flight, Newton's balance, inverse ∘ forward round trips, full vs reduced model,
//! and the four-bar → revolute limit.

mod common;

use common::{assert_close_rel, reference, vec_of, Rng};
use fbknee_core::dynamics::{Biped, Contact};
use fbknee_core::kinematics::leg::FlexionBranch;
use fbknee_core::{KneeKind, Model};
use nalgebra::{DMatrix, DVector};

fn biped_for(name: &str) -> Biped {
    let kind: KneeKind = name.parse().unwrap();
    Biped::default_with(kind)
}

fn flat(m: &DMatrix<f64>) -> Vec<f64> {
    // Row-major, as numpy's ravel.
    let mut v = Vec::with_capacity(m.len());
    for r in 0..m.nrows() {
        for c in 0..m.ncols() {
            v.push(m[(r, c)]);
        }
    }
    v
}

#[test]
fn reference_single_support_states_reproduced() {
    let r = reference();
    let tol = 1e-9;
    for case in r["single_support_cases"].as_array().unwrap() {
        let knee = case["knee"].as_str().unwrap();
        let b = biped_for(knee);
        let what = |k: &str| format!("{knee}/{}: {k}", case["seed"]);
        let s = b
            .complete_single_support(
                &vec_of(&case["q6"]),
                &vec_of(&case["qd6"]),
                &vec_of(&case["qdd6"]),
            )
            .unwrap();
        assert_close_rel(&what("x"), &s.x, &vec_of(&case["x"]), tol);
        assert_close_rel(&what("xd"), &s.xd, &vec_of(&case["xd"]), tol);
        assert_close_rel(&what("xdd"), &s.xdd, &vec_of(&case["xdd"]), tol);
        let mut d = b.data();
        b.compute(&s.x, &s.xd, &mut d).unwrap();
        assert_close_rel(&what("M"), &flat(&d.mass_matrix), &vec_of(&case["M"]), tol);
        assert_close_rel(&what("h"), d.bias.as_slice(), &vec_of(&case["h"]), tol);
        assert_close_rel(
            &what("gravity"),
            d.gravity.as_slice(),
            &vec_of(&case["gravity"]),
            tol,
        );
        assert_close_rel(
            &what("D_Gamma"),
            &flat(&d.actuation),
            &vec_of(&case["D_Gamma"]),
            tol,
        );
        assert_close_rel(
            &what("J_loop"),
            &flat(&d.loop_jacobian),
            &vec_of(&case["J_loop"]),
            tol,
        );
        assert_close_rel(
            &what("Jdot_loop_xd"),
            d.loop_bias.as_slice(),
            &vec_of(&case["Jdot_loop_xd"]),
            tol,
        );
        let (jc, jcd) = b.contact_jacobian(Contact::Flat(0), &s.x, &s.xd);
        assert_close_rel(&what("J_c1"), &flat(&jc), &vec_of(&case["J_c1"]), tol);
        assert_close_rel(
            &what("Jdot_c1_xd"),
            jcd.as_slice(),
            &vec_of(&case["Jdot_c1_xd"]),
            tol,
        );
        let f = b
            .inverse_dynamics_single_support(&s.x, &s.xd, &s.xdd, &mut d)
            .unwrap();
        assert_close_rel(&what("Gamma"), &f.torques, &vec_of(&case["Gamma"]), tol);
        assert_close_rel(
            &what("f_loop"),
            &f.loop_forces,
            &vec_of(&case["f_loop"]),
            tol,
        );
        assert_close_rel(&what("r1"), &f.reaction, &vec_of(&case["r1"]), tol);
        assert_close_rel(
            &what("zmp"),
            &[f.zmp_x],
            &[case["zmp_x_rel_ankle1"].as_f64().unwrap()],
            tol,
        );
        let com = b.com(&s.x);
        assert_close_rel(&what("com"), &[com.x, com.y], &vec_of(&case["com"]), tol);
        assert_close_rel(
            &what("mass"),
            &[b.total_mass()],
            &[case["total_mass"].as_f64().unwrap()],
            tol,
        );
        assert_close_rel(
            &what("kinetic"),
            &[b.kinetic_energy(&s.x, &s.xd)],
            &[case["kinetic"].as_f64().unwrap()],
            tol,
        );
        assert_close_rel(
            &what("potential"),
            &[b.potential_energy(&s.x)],
            &[case["potential"].as_f64().unwrap()],
            tol,
        );
        let red = b.reduced_model(&s.x, &s.xd, &mut d).unwrap();
        assert_close_rel(
            &what("reduced_M"),
            &flat(&red.mass_matrix),
            &vec_of(&case["reduced_M"]),
            tol,
        );
        assert_close_rel(
            &what("reduced_h"),
            red.bias.as_slice(),
            &vec_of(&case["reduced_h"]),
            tol,
        );
    }
}

#[test]
fn reference_standing_heights() {
    let r = reference();
    for knee in ["crossed", "open", "revolute"] {
        let st = &r["standing"][knee];
        let b = biped_for(knee);
        assert!((b.total_mass() - st["total_mass"].as_f64().unwrap()).abs() < 1e-12);
        // Shin vertical, straight knee, trunk upright, both legs together.
        let s = b
            .complete_single_support(&[0.0; 6], &[0.0; 6], &[0.0; 6])
            .unwrap();
        let hip_y = s.x[b.layout().hip_y];
        let hip_x = s.x[b.layout().hip_x];
        assert!(
            (hip_y - st["hip_height_shin_vertical"].as_f64().unwrap()).abs() < 1e-12,
            "{knee} {hip_y}"
        );
        assert!((hip_x - st["hip_x_offset_shin_vertical"].as_f64().unwrap()).abs() < 1e-12);
        assert!((b.com(&s.x).y - st["com_height_shin_vertical"].as_f64().unwrap()).abs() < 1e-12);
        let top = b.trunk_top().position(&s.x).y;
        assert!((top - st["top_of_trunk_height"].as_f64().unwrap()).abs() < 1e-12);
    }
}

const KNEES: [&str; 3] = ["crossed", "open", "revolute"];

/// A random single-support state of moderate size (flexions inside the usable range).
fn random_ss(b: &Biped, rng: &mut Rng) -> fbknee_core::dynamics::State {
    let q = [
        rng.uniform(-0.4, 0.4),
        rng.uniform(-0.4, 0.4),
        rng.uniform(-0.2, 0.6),
        rng.uniform(-0.4, 0.4),
        rng.uniform(-0.6, 0.2),
        rng.uniform(-0.2, 0.2),
    ];
    let qd: Vec<f64> = (0..6).map(|_| rng.uniform(-2.0, 2.0)).collect();
    let qdd: Vec<f64> = (0..6).map(|_| rng.uniform(-5.0, 5.0)).collect();
    b.complete_single_support(&q, &qd, &qdd).unwrap()
}

#[test]
fn mass_matrix_symmetric_positive_definite() {
    let mut rng = Rng(7);
    for knee in KNEES {
        let b = biped_for(knee);
        let mut d = b.data();
        for _ in 0..50 {
            let s = random_ss(&b, &mut rng);
            b.compute(&s.x, &s.xd, &mut d).unwrap();
            let a = &d.mass_matrix;
            assert!((a - a.transpose()).abs().max() < 1e-15);
            let eig = a.clone().symmetric_eigen();
            assert!(
                eig.eigenvalues.min() > 0.0,
                "{knee}: {}",
                eig.eigenvalues.min()
            );
            assert!(a.clone().cholesky().is_some());
        }
    }
}

#[test]
fn jacobians_and_jdot_match_finite_differences() {
    let mut rng = Rng(11);
    let h = 1e-6;
    for knee in KNEES {
        let b = biped_for(knee);
        let n = b.n();
        for _ in 0..10 {
            let s = random_ss(&b, &mut rng);
            // Perturb every coordinate (loops need not hold for a Jacobian check).
            let x: Vec<f64> = s.x.iter().map(|v| v + rng.uniform(-0.05, 0.05)).collect();
            let xd: Vec<f64> = (0..n).map(|_| rng.uniform(-2.0, 2.0)).collect();
            let contacts = [
                Contact::Flat(0),
                Contact::Heel(1),
                Contact::Toe(0),
                Contact::Flat(1),
            ];
            let value = |x: &[f64]| -> Vec<f64> {
                let mut v = b.loop_residual(x);
                for c in contacts {
                    v.extend(b.contact_position(c, x));
                }
                v
            };
            let (j, jd) = b.constraint_jacobian(&x, &xd, &contacts);
            for col in 0..n {
                let (mut xp, mut xm) = (x.clone(), x.clone());
                xp[col] += h;
                xm[col] -= h;
                let (vp, vm) = (value(&xp), value(&xm));
                for row in 0..j.nrows() {
                    let fd = (vp[row] - vm[row]) / (2.0 * h);
                    assert!(
                        (j[(row, col)] - fd).abs() < 1e-7,
                        "{knee} J[{row},{col}] {} vs {fd}",
                        j[(row, col)]
                    );
                }
            }
            // J̇ ẋ = d/dt (J(x + t ẋ)) ẋ.
            let xp: Vec<f64> = x.iter().zip(&xd).map(|(a, v)| a + h * v).collect();
            let xm: Vec<f64> = x.iter().zip(&xd).map(|(a, v)| a - h * v).collect();
            let (jp, _) = b.constraint_jacobian(&xp, &xd, &contacts);
            let (jm, _) = b.constraint_jacobian(&xm, &xd, &contacts);
            let fd = (jp - jm) / (2.0 * h) * DVector::from_column_slice(&xd);
            for row in 0..j.nrows() {
                assert!(
                    (jd[row] - fd[row]).abs() < 1e-6 * (1.0 + fd[row].abs()),
                    "{knee} Jdot xd[{row}]"
                );
            }
        }
    }
}

#[test]
fn completed_states_satisfy_constraints_to_all_orders() {
    let mut rng = Rng(3);
    for knee in KNEES {
        let b = biped_for(knee);
        for _ in 0..20 {
            let s = random_ss(&b, &mut rng);
            let contacts = [Contact::Flat(0)];
            let (j, jd) = b.constraint_jacobian(&s.x, &s.xd, &contacts);
            let mut pos = b.loop_residual(&s.x);
            let c = b.contact_position(Contact::Flat(0), &s.x);
            pos.extend([c[0], c[1] - 0.0, c[2]]);
            assert!(pos.iter().all(|v| v.abs() < 1e-12), "{knee} {pos:?}");
            let vel = &j * DVector::from_column_slice(&s.xd);
            assert!(vel.amax() < 1e-12);
            let acc = &j * DVector::from_column_slice(&s.xdd) + jd;
            assert!(acc.amax() < 1e-10);
        }
    }
}

/// Classical RK4 on `(x, ẋ)` in flight, zero torques, loops enforced at acceleration level.
fn flight_energy_drift(knee: &str) -> f64 {
    let b = biped_for(knee);
    let mut rng = Rng(5);
    let s = random_ss(&b, &mut rng);
    let n = b.n();
    let mut d = b.data();
    let zero = [0.0; 6];
    let mut y: Vec<f64> = s.x.iter().chain(&s.xd).copied().collect();
    let energy = |y: &[f64]| b.kinetic_energy(&y[..n], &y[n..]) + b.potential_energy(&y[..n]);
    let e0 = energy(&y);
    let mut f = |y: &[f64]| -> Vec<f64> {
        let fd = b
            .forward_dynamics(&y[..n], &y[n..], &zero, &[], &mut d)
            .unwrap();
        y[n..].iter().copied().chain(fd.xdd).collect()
    };
    let dt = 2e-4;
    let mut worst: f64 = 0.0;
    for _ in 0..5000 {
        let k1 = f(&y);
        let y2: Vec<f64> = y.iter().zip(&k1).map(|(a, k)| a + 0.5 * dt * k).collect();
        let k2 = f(&y2);
        let y3: Vec<f64> = y.iter().zip(&k2).map(|(a, k)| a + 0.5 * dt * k).collect();
        let k3 = f(&y3);
        let y4: Vec<f64> = y.iter().zip(&k3).map(|(a, k)| a + dt * k).collect();
        let k4 = f(&y4);
        for i in 0..2 * n {
            y[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        worst = worst.max(((energy(&y) - e0) / e0).abs());
    }
    // The loops stay closed too.
    assert!(
        b.loop_residual(&y[..n]).iter().all(|r| r.abs() < 1e-9),
        "{knee} loop drift"
    );
    worst
}

#[test]
fn passive_flight_conserves_energy() {
    for knee in KNEES {
        let drift = flight_energy_drift(knee);
        assert!(
            drift < 1e-8,
            "{knee}: relative energy drift {drift:e} over 1 s"
        );
    }
}

/// Newton's balance m a_CoM = sum r + m g, with a_CoM by differencing the CoM positions.
#[test]
fn newton_balance_single_and_double_support() {
    for knee in KNEES {
        let b = biped_for(knee);
        let m = b.total_mass();
        let g = b.model().gravity;
        let mut d = b.data();
        // Smooth single-support trajectory.
        let q = |t: f64| -> [Vec<f64>; 3] {
            let a = [0.3, 0.1, 0.3, -0.2, -0.3, 0.05];
            let c = [0.0, 0.05, 0.3, -0.1, -0.4, 0.0];
            let w = [2.0, 3.0, 2.5, 1.5, 3.5, 1.0];
            let p = (0..6).map(|i| c[i] + a[i] * (w[i] * t).sin()).collect();
            let v = (0..6).map(|i| a[i] * w[i] * (w[i] * t).cos()).collect();
            let acc = (0..6)
                .map(|i| -a[i] * w[i] * w[i] * (w[i] * t).sin())
                .collect();
            [p, v, acc]
        };
        let hstep = 1e-4;
        for k in 0..10 {
            let t = 0.1 * k as f64;
            let com_at = |t: f64| {
                let [p, v, a] = q(t);
                b.com(&b.complete_single_support(&p, &v, &a).unwrap().x)
            };
            let acc = (com_at(t + hstep) - com_at(t) * 2.0 + com_at(t - hstep)) / (hstep * hstep);
            let [p, v, a] = q(t);
            let s = b.complete_single_support(&p, &v, &a).unwrap();
            let f = b
                .inverse_dynamics_single_support(&s.x, &s.xd, &s.xdd, &mut d)
                .unwrap();
            let (ex, ey) = (
                m * acc.x - f.reaction[0],
                m * acc.y - (f.reaction[1] - m * g),
            );
            assert!(
                ex.abs() < 1e-4 * m * g && ey.abs() < 1e-4 * m * g,
                "{knee} SS t={t}: {ex} {ey}"
            );
        }
        // Smooth double-support trajectory.
        let step = 0.45;
        let qds = |t: f64| -> [Vec<f64>; 3] {
            let a = [0.05, -0.05, 0.05, 0.05, 0.02];
            let c = [0.1, -0.15, 0.25, 0.3, 0.0];
            let w = [2.0, 3.0, 2.5, 1.5, 1.0];
            let p = (0..5).map(|i| c[i] + a[i] * (w[i] * t).sin()).collect();
            let v = (0..5).map(|i| a[i] * w[i] * (w[i] * t).cos()).collect();
            let acc = (0..5)
                .map(|i| -a[i] * w[i] * w[i] * (w[i] * t).sin())
                .collect();
            [p, v, acc]
        };
        for k in 0..10 {
            let t = 0.05 * k as f64;
            let complete = |t: f64| {
                let [p, v, a] = qds(t);
                b.complete_double_support(&p, &v, &a, step, FlexionBranch::Flexed)
                    .unwrap()
            };
            let acc = (b.com(&complete(t + hstep).x) - b.com(&complete(t).x) * 2.0
                + b.com(&complete(t - hstep).x))
                / (hstep * hstep);
            let s = complete(t);
            let fx_rear = 20.0 * (1.0 + t);
            let f = b
                .inverse_dynamics_double_support(&s.x, &s.xd, &s.xdd, fx_rear, &mut d)
                .unwrap();
            let rx = f.front_heel[0] + f.rear_toe[0];
            let ry = f.front_heel[1] + f.rear_toe[1];
            let (ex, ey) = (m * acc.x - rx, m * acc.y - (ry - m * g));
            assert!(
                ex.abs() < 1e-4 * m * g && ey.abs() < 1e-4 * m * g,
                "{knee} DS t={t}: {ex} {ey}"
            );
            // The analytic CoM acceleration agrees with the differenced one.
            let ca = b.com_acceleration(&s.x, &s.xd, &s.xdd);
            assert!((ca - acc).norm() < 1e-4);
            // Contact points stay put.
            let heel = b.contact_position(Contact::Heel(0), &s.x);
            let toe = b.contact_position(Contact::Toe(1), &s.x);
            let f0 = &b.model().foot;
            assert!((heel[0] + f0.heel_to_ankle).abs() < 1e-12 && heel[1].abs() < 1e-12);
            assert!(
                (toe[0] - (f0.length - f0.heel_to_ankle - step)).abs() < 1e-12
                    && toe[1].abs() < 1e-12
            );
        }
    }
}

#[test]
fn inverse_then_forward_round_trip_and_full_equals_reduced() {
    let mut rng = Rng(21);
    for knee in KNEES {
        let b = biped_for(knee);
        let mut d = b.data();
        for _ in 0..20 {
            let s = random_ss(&b, &mut rng);
            let f = b
                .inverse_dynamics_single_support(&s.x, &s.xd, &s.xdd, &mut d)
                .unwrap();
            let fw = b
                .forward_dynamics(&s.x, &s.xd, &f.torques, &[Contact::Flat(0)], &mut d)
                .unwrap();
            assert_close_rel(&format!("{knee} xdd"), &fw.xdd, &s.xdd, 1e-9);
            let mut lam = f.loop_forces.clone();
            lam.extend(f.reaction);
            assert_close_rel(&format!("{knee} multipliers"), &fw.multipliers, &lam, 1e-8);
            let r = b
                .inverse_dynamics_single_support_reduced(&s.x, &s.xd, &s.xdd, &mut d)
                .unwrap();
            assert_close_rel(
                &format!("{knee} reduced torques"),
                &r.torques,
                &f.torques,
                1e-9,
            );
            assert_close_rel(
                &format!("{knee} reduced loops"),
                &r.loop_forces,
                &f.loop_forces,
                1e-8,
            );
            assert_close_rel(
                &format!("{knee} reduced reaction"),
                &r.reaction,
                &f.reaction,
                1e-8,
            );
            // ZMP by paper Eq. (26), SPEC sign.
            let ft = &b.model().foot;
            let zmp = (ft.com_forward * ft.mass * b.model().gravity
                - ft.ankle_height * f.reaction[0]
                - f.torques[0])
                / f.reaction[1];
            assert!((zmp - f.zmp_x).abs() < 1e-9);
        }
        // Double support round trip.
        let p = [0.1, -0.15, 0.25, 0.3, 0.0];
        let v = [0.3, -0.5, 0.4, 0.2, 0.1];
        let a = [1.0, 2.0, -1.0, 0.5, -0.3];
        let s = b
            .complete_double_support(&p, &v, &a, 0.45, FlexionBranch::Flexed)
            .unwrap();
        let f = b
            .inverse_dynamics_double_support(&s.x, &s.xd, &s.xdd, 35.0, &mut d)
            .unwrap();
        let fw = b
            .forward_dynamics(
                &s.x,
                &s.xd,
                &f.torques,
                &[Contact::Heel(0), Contact::Toe(1)],
                &mut d,
            )
            .unwrap();
        assert_close_rel(&format!("{knee} DS xdd"), &fw.xdd, &s.xdd, 1e-8);
        let nl = b.n_loop();
        assert!((fw.multipliers[nl + 2] - 35.0).abs() < 1e-7, "rear toe fx");
    }
}

#[test]
fn four_bar_tends_to_revolute_as_bars_shrink() {
    let rev = biped_for("revolute");
    let q = [0.2, 0.1, 0.4, -0.2, -0.3, 0.05];
    let qd = [1.0, -0.5, 0.8, 1.2, -1.5, 0.2];
    let qdd = [2.0, -3.0, 4.0, 1.0, -2.0, 0.5];
    let sr = rev.complete_single_support(&q, &qd, &qdd).unwrap();
    let fr = rev
        .inverse_dynamics_single_support(&sr.x, &sr.xd, &sr.xdd, &mut rev.data())
        .unwrap();
    for motor in [
        fbknee_core::MotorPlace::Flexion,
        fbknee_core::MotorPlace::ShinB,
    ] {
        let mut errs = Vec::new();
        for eps in [1e-1, 1e-2, 1e-3] {
            let mut m = Model::with_knee(KneeKind::Crossed);
            m.knee.motor = motor;
            for l in [&mut m.knee.a, &mut m.knee.b, &mut m.knee.c, &mut m.knee.d] {
                *l *= eps;
            }
            m.knee.mass_b *= eps;
            m.knee.mass_d *= eps;
            let b = Biped::new(&m).unwrap();
            let s = b.complete_single_support(&q, &qd, &qdd).unwrap();
            let f = b
                .inverse_dynamics_single_support(&s.x, &s.xd, &s.xdd, &mut b.data())
                .unwrap();
            let mut t = f.torques;
            // A motor on a bar carries the flexion torque divided by d alpha / d theta.
            let th = b.flexions(&s.x);
            let fb = b.knee().four_bar().unwrap();
            t[2] *= fb.motor(th[0]).unwrap().d1;
            t[5] *= fb.motor(th[1]).unwrap().d1;
            let err = t
                .iter()
                .zip(&fr.torques)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            errs.push(err);
        }
        let scale = fr.torques.iter().map(|t| t.abs()).fold(0.0, f64::max);
        assert!(errs[2] < 2e-3 * scale, "{motor:?}: {errs:?}");
        assert!(
            errs[0] > errs[1] && errs[1] > errs[2],
            "{motor:?}: monotone {errs:?}"
        );
    }
}

#[test]
fn bad_states_are_typed_errors() {
    let b = biped_for("crossed");
    let mut d = b.data();
    let e = b.compute(&[0.0; 5], &[0.0; 13], &mut d).unwrap_err();
    assert!(matches!(e, fbknee_core::Error::DimensionMismatch { .. }));
    let mut x = vec![0.0; 13];
    x[3] = f64::NAN;
    let e = b.compute(&x, &[0.0; 13], &mut d).unwrap_err();
    assert!(matches!(e, fbknee_core::Error::NotFinite { .. }));
    let e = b
        .complete_single_support(&[0.0; 6], &[0.0; 5], &[0.0; 6])
        .unwrap_err();
    assert!(matches!(e, fbknee_core::Error::DimensionMismatch { .. }));
    // A rear leg that cannot reach its toe.
    let e = b
        .complete_double_support(&[0.0; 5], &[0.0; 5], &[0.0; 5], 2.0, FlexionBranch::Flexed)
        .unwrap_err();
    assert!(matches!(e, fbknee_core::Error::OutOfReach { .. }), "{e}");
}

#[test]
#[should_panic(expected = "Biped: `x` has 12 entries, expected 13")]
fn accessors_refuse_a_state_of_the_wrong_length() {
    let b = Biped::new(&Model::default()).unwrap();
    let _ = b.com(&[0.0; 12]);
}

#[test]
fn generalized_forces_are_the_mass_matrix_times_accelerations_plus_bias() {
    let mut rng = common::Rng(0x005e_edf0);
    for knee in [KneeKind::Crossed, KneeKind::Open, KneeKind::Revolute] {
        let b = Biped::default_with(knee);
        let n = b.n();
        let mut d = b.data();
        for _ in 0..20 {
            let x: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let xd: Vec<f64> = (0..n).map(|_| rng.uniform(-3.0, 3.0)).collect();
            let xdd: Vec<f64> = (0..n).map(|_| rng.uniform(-10.0, 10.0)).collect();
            b.compute(&x, &xd, &mut d).unwrap();
            let want = &d.mass_matrix * nalgebra::DVector::from_column_slice(&xdd) + &d.bias;
            let got = b.generalized_forces(&d, &xd, &xdd);
            let scale = want.amax().max(1.0);
            assert!((got - &want).amax() <= 1e-12 * scale, "{knee:?}");
        }
    }
}
